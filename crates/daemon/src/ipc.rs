//! The transport of the contract: its iceoryx2 (0.10) services, each described once by
//! a [`Channel`] and opened the same way on both sides.
//!
//! | service                          | payload               | publisher                                                            | subscriber                             |
//! |----------------------------------|-----------------------|----------------------------------------------------------------------|----------------------------------------|
//! | `<prefix>/sensor` ([`SENSOR`])   | [`SensorSample`]      | the motor driver                                                     | `standstilld run`                      |
//! | `<prefix>/raw` ([`RAW`])         | [`RawSensorSample`]   | the motor driver, in raw mode                                        | `standstilld run`, in raw mode         |
//! | `<prefix>/command` ([`COMMAND`]) | [`MotorCommand`]      | `standstilld run`                                                    | the motor driver                       |
//! | `<prefix>/arm` ([`ARM`])         | [`ArmRequest`]        | `standstilld arm`, `disarm` (up to [`MAX_ARM_PUBLISHERS`] at once)   | `standstilld run`'s operator thread    |
//! | `<prefix>/status` ([`STATUS`])   | [`DaemonStatus`]      | `standstilld run`'s operator thread, every millisecond               | `standstilld arm`, `disarm`, `status`  |
//!
//! The payloads, their layout, frames and signs are `standstill_controller::contract`
//! (the sensor, raw and command services are mirrored for C in
//! `include/standstill_ipc.h`). `<prefix>` is the configured service prefix
//! (`standstill` by default); the demo and the tests use a unique one per run so that
//! parallel instances never collide. Every service is publish-subscribe with safe
//! overflow (the oldest unread sample is overwritten, so a reader always finds the
//! newest), a subscriber buffer of [`SUBSCRIBER_BUFFER_SIZE`] and no history: a late
//! joiner waits for the next sample. Either side opens the service, or creates it when
//! it is the first. All but the arm service admit one publisher: a second `run`, or a
//! second driver, on the same prefix fails to start with
//! [`DaemonError::AlreadyRunning`]; several operators' tools may ask to arm at once.

use core::fmt::Debug;
use core::marker::PhantomData;

use iceoryx2::port::publisher::{Publisher, PublisherCreateError};
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;
use standstill_controller::contract::{
    ArmRequest, DaemonStatus, MotorCommand, RawSensorSample, SensorSample,
};

use crate::DaemonError;

/// Depth of each subscriber's buffer; with safe overflow the newest samples are kept.
/// As deep as the estimator's batch: at 1 kHz a 100 Hz tick takes 10 raw samples, a
/// late one more, and the estimator uses every one.
pub const SUBSCRIBER_BUFFER_SIZE: usize = standstill_controller::estimator::RAW_BATCH;

/// How many tools may hold an arm publisher at once.
pub const MAX_ARM_PUBLISHERS: usize = 4;

/// How many nodes may use one service at once.
const MAX_NODES: usize = 8;

/// The iceoryx2 service flavour: inter-process, single-threaded ports.
pub(crate) type IpcService = ipc::Service;
/// A publisher of `T` on one of the contract's services.
pub(crate) type Pub<T> = Publisher<IpcService, T, ()>;
/// A subscriber of `T` on one of the contract's services.
pub(crate) type Sub<T> = Subscriber<IpcService, T, ()>;

/// One of the contract's services, described once for both sides: its payload `T`, its
/// name under the prefix, who publishes and who subscribes, and how many of each it
/// admits. The five are the constants [`SENSOR`], [`RAW`], [`COMMAND`], [`ARM`] and
/// [`STATUS`]; each side opens its port with `publisher` or `subscriber` (crate-only,
/// as the ports' types are), which set the same service up (safe overflow,
/// [`SUBSCRIBER_BUFFER_SIZE`], no history), opening it or creating it when first.
#[derive(Debug)]
pub struct Channel<T> {
    /// The service's name after the prefix, with its leading `/` (`/sensor`).
    pub suffix: &'static str,
    /// What it carries, as error messages name its ports (`sensor`, `raw-sensor`).
    pub what: &'static str,
    /// Who publishes (`motor driver`, `standstilld run`); named by
    /// [`DaemonError::AlreadyRunning`] when the service is `exclusive`.
    pub publisher_role: &'static str,
    /// Who subscribes.
    pub subscriber_role: &'static str,
    /// How many publishers the service admits at once.
    pub max_publishers: usize,
    /// How many subscribers the service admits at once.
    pub max_subscribers: usize,
    /// Whether a publisher beyond `max_publishers` is a second process in the same
    /// role (one daemon and one driver per bike), refused with
    /// [`DaemonError::AlreadyRunning`]; otherwise it is an ordinary IPC error.
    pub exclusive: bool,
    payload: PhantomData<fn() -> T>,
}

impl<T> Clone for Channel<T> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<T> Copy for Channel<T> {}

/// The driver's measurements, the exact state (`sensors.mode = "ideal"`).
pub const SENSOR: Channel<SensorSample> = Channel {
    suffix: "/sensor",
    what: "sensor",
    publisher_role: "motor driver",
    subscriber_role: "standstilld run",
    max_publishers: 1,
    max_subscribers: 4,
    exclusive: true,
    payload: PhantomData,
};

/// The driver's raw measurements, for the daemon's estimator (`sensors.mode = "raw"`).
pub const RAW: Channel<RawSensorSample> = Channel {
    suffix: "/raw",
    what: "raw-sensor",
    publisher_role: "motor driver",
    subscriber_role: "standstilld run",
    max_publishers: 1,
    max_subscribers: 4,
    exclusive: true,
    payload: PhantomData,
};

/// The daemon's motor commands, to the driver.
pub const COMMAND: Channel<MotorCommand> = Channel {
    suffix: "/command",
    what: "command",
    publisher_role: "standstilld run",
    subscriber_role: "motor driver",
    max_publishers: 1,
    max_subscribers: 4,
    exclusive: true,
    payload: PhantomData,
};

/// Arm and disarm requests from the operator's tools to the daemon's operator thread;
/// several tools may ask at once.
pub const ARM: Channel<ArmRequest> = Channel {
    suffix: "/arm",
    what: "arm",
    publisher_role: "standstilld arm / disarm",
    subscriber_role: "standstilld run",
    max_publishers: MAX_ARM_PUBLISHERS,
    max_subscribers: 4,
    exclusive: false,
    payload: PhantomData,
};

/// The daemon's status (the loop's newest, published every millisecond by its operator
/// thread), for `arm`, `disarm` and `status`.
pub const STATUS: Channel<DaemonStatus> = Channel {
    suffix: "/status",
    what: "status",
    publisher_role: "standstilld run",
    subscriber_role: "standstilld arm / disarm / status",
    max_publishers: 1,
    max_subscribers: 4,
    exclusive: true,
    payload: PhantomData,
};

impl<T> Channel<T> {
    /// The service's name under `prefix` (`<prefix>/sensor`; a trailing `/` of the
    /// prefix is dropped).
    pub fn service_name(&self, prefix: &str) -> String {
        format!("{}{}", prefix.trim_end_matches('/'), self.suffix)
    }
}

impl<T: Debug + ZeroCopySend> Channel<T> {
    /// Opens the service under `prefix`, or creates it when this side is the first.
    fn open(
        &self,
        node: &Node<IpcService>,
        prefix: &str,
    ) -> Result<PortFactory<IpcService, T, ()>, DaemonError> {
        let name = self.service_name(prefix);
        let service_name: ServiceName = name
            .as_str()
            .try_into()
            .map_err(|e| DaemonError::ipc(format!("service name `{name}`"), e))?;
        node.service_builder(&service_name)
            .publish_subscribe::<T>()
            .enable_safe_overflow(true)
            .subscriber_max_buffer_size(SUBSCRIBER_BUFFER_SIZE)
            .history_size(0)
            .max_publishers(self.max_publishers)
            .max_subscribers(self.max_subscribers)
            .max_nodes(MAX_NODES)
            .open_or_create()
            .map_err(|e| DaemonError::ipc(format!("opening service `{name}`"), e))
    }

    /// This side's publisher on the service under `prefix`.
    ///
    /// # Errors
    /// [`DaemonError::AlreadyRunning`] when the service is `exclusive` and another
    /// process publishes there already; [`DaemonError::Ipc`] otherwise.
    pub(crate) fn publisher(
        &self,
        node: &Node<IpcService>,
        prefix: &str,
    ) -> Result<Pub<T>, DaemonError> {
        self.open(node, prefix)?
            .publisher_builder()
            .create()
            .map_err(|error| {
                let service = self.service_name(prefix);
                match error {
                    PublisherCreateError::ExceedsMaxSupportedPublishers if self.exclusive => {
                        DaemonError::AlreadyRunning {
                            service,
                            role: self.publisher_role,
                        }
                    }
                    other => DaemonError::ipc(
                        format!("creating the {} publisher of `{service}`", self.what),
                        other,
                    ),
                }
            })
    }

    /// This side's subscriber on the service under `prefix`, with a buffer of
    /// [`SUBSCRIBER_BUFFER_SIZE`].
    ///
    /// # Errors
    /// [`DaemonError::Ipc`].
    pub(crate) fn subscriber(
        &self,
        node: &Node<IpcService>,
        prefix: &str,
    ) -> Result<Sub<T>, DaemonError> {
        self.open(node, prefix)?
            .subscriber_builder()
            .buffer_size(SUBSCRIBER_BUFFER_SIZE)
            .create()
            .map_err(|e| {
                let service = self.service_name(prefix);
                DaemonError::ipc(
                    format!("creating the {} subscriber of `{service}`", self.what),
                    e,
                )
            })
    }
}

/// A node of this process, after cleaning up what dead nodes left behind.
pub(crate) struct Endpoint {
    pub(crate) node: Node<IpcService>,
    /// Dead nodes whose resources were removed at start-up.
    pub(crate) dead_nodes_cleaned: u64,
    /// Dead nodes that could not be removed (no permission, or being removed).
    pub(crate) dead_nodes_failed: u64,
}

/// Creates this process's node. Signal handling stays with the daemon (its own
/// SIGTERM/SIGINT flag), so iceoryx2 installs none.
pub(crate) fn create_node(name: &str) -> Result<Endpoint, DaemonError> {
    // iceoryx2 warns that it found no config file and uses its defaults, which is what
    // standstilld wants; keep its errors.
    set_log_level(LogLevel::Error);
    let node_name: NodeName = name
        .try_into()
        .map_err(|e| DaemonError::ipc(format!("node name `{name}`"), e))?;
    let node = NodeBuilder::new()
        .name(&node_name)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<IpcService>()
        .map_err(|e| DaemonError::ipc("creating the node", e))?;
    let cleanup = node.try_cleanup_dead_nodes();
    Ok(Endpoint {
        node,
        dead_nodes_cleaned: cleanup.cleanups,
        dead_nodes_failed: cleanup.failed_cleanups,
    })
}

/// Sets up the port's connections to the other side's ports that exist now (iceoryx2
/// otherwise does it inside the next `receive` or `send`, which maps their memory and
/// allocates). A failure is left for that next call to report.
pub(crate) fn connect_now(port: &impl iceoryx2::port::update_connections::UpdateConnections) {
    let _ = port.update_connections();
}

/// The oldest pending sample, if any: the loop handles one arm request per tick, so
/// that each gets its own tick, result and status (a person cannot ask faster than the
/// loop runs). A receive error counts as nothing received.
pub(crate) fn receive_oldest<T: Copy + core::fmt::Debug + ZeroCopySend>(
    subscriber: &Sub<T>,
) -> Option<T> {
    match subscriber.receive() {
        Ok(Some(sample)) => Some(*sample),
        _ => None,
    }
}

/// Every sample waiting on `subscriber`, oldest first, into a raw batch (a full batch
/// drops its oldest and counts them). A receive error ends the batch.
pub(crate) fn drain_raw(
    subscriber: &Sub<RawSensorSample>,
) -> standstill_controller::estimator::RawBatch {
    let mut batch = standstill_controller::estimator::RawBatch::default();
    while let Ok(Some(sample)) = subscriber.receive() {
        batch.push(*sample);
    }
    batch
}

/// Takes every pending sample and returns the newest (the loop wants the latest
/// state, not a backlog). A receive error counts as nothing received.
pub(crate) fn drain_newest<T: Copy + core::fmt::Debug + ZeroCopySend>(
    subscriber: &Sub<T>,
) -> Option<T> {
    let mut newest = None;
    while let Ok(Some(sample)) = subscriber.receive() {
        newest = Some(*sample);
    }
    newest
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn service_names_sit_under_the_prefix() {
        assert_eq!(SENSOR.service_name("standstill"), "standstill/sensor");
        assert_eq!(COMMAND.service_name("a/b/"), "a/b/command");
        let names = [
            RAW.service_name("p"),
            ARM.service_name("p"),
            STATUS.service_name("p"),
        ];
        assert_eq!(names, ["p/raw", "p/arm", "p/status"]);
    }

    #[test]
    fn a_second_publisher_is_refused_by_role_except_among_the_arm_tools() {
        let prefix = format!("standstill-unit-ipc-{}", std::process::id());
        let endpoint = create_node("standstilld-ipc-test").expect("a node");
        let node = &endpoint.node;
        let _status = STATUS
            .publisher(node, &prefix)
            .expect("the status publisher");
        match STATUS.publisher(node, &prefix).map(|_| ()) {
            Err(DaemonError::AlreadyRunning { service, role }) => {
                assert_eq!(service, format!("{prefix}/status"));
                assert_eq!(role, "standstilld run");
            }
            other => panic!("a second status publisher: {other:?}"),
        }
        let _subscriber = STATUS
            .subscriber(node, &prefix)
            .expect("a status subscriber");
        let _tools: Vec<Pub<ArmRequest>> = (0..MAX_ARM_PUBLISHERS)
            .map(|_| ARM.publisher(node, &prefix).expect("an arm tool"))
            .collect();
        // One tool too many is an IPC error, not another daemon.
        match ARM.publisher(node, &prefix).map(|_| ()) {
            Err(DaemonError::Ipc { context, .. }) => assert!(context.contains("arm"), "{context}"),
            other => panic!("one arm tool too many: {other:?}"),
        }
        let _requests = ARM.subscriber(node, &prefix).expect("the arm subscriber");
    }
}
