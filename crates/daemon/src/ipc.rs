//! The transport of the contract: its iceoryx2 (0.10) services, opened the same way on
//! both sides.
//!
//! | service                 | payload           | publisher          | subscriber         |
//! |-------------------------|-------------------|--------------------|--------------------|
//! | `<prefix>/sensor`       | [`SensorSample`]  | the motor driver   | `standstilld run`  |
//! | `<prefix>/raw`          | [`RawSensorSample`] | the motor driver (raw mode) | `standstilld run` |
//! | `<prefix>/command`      | [`MotorCommand`]  | `standstilld run`  | the motor driver   |
//!
//! The payloads, their layout, frames and signs are `standstill_controller::contract`
//! (mirrored for C in `include/standstill_ipc.h`). `<prefix>` is the configured service
//! prefix (`standstill` by default); the demo and the tests use a unique one per run so
//! that parallel instances never collide. Both services are publish-subscribe with safe
//! overflow (the oldest unread sample is overwritten, so a reader always finds the
//! newest), a subscriber buffer of [`SUBSCRIBER_BUFFER_SIZE`] and no history: a late
//! joiner waits for the next sample. Each admits one publisher: a second `run`, or a
//! second driver, on the same prefix fails to start with
//! [`DaemonError::AlreadyRunning`].

use iceoryx2::port::publisher::{Publisher, PublisherCreateError};
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use standstill_controller::contract::{
    ArmRequest, DaemonStatus, MotorCommand, RawSensorSample, SensorSample,
};

use crate::DaemonError;

/// Depth of each subscriber's buffer; with safe overflow the newest samples are kept.
pub const SUBSCRIBER_BUFFER_SIZE: usize = 16;

/// The name of the sensor service under `prefix` (`<prefix>/sensor`).
pub fn sensor_service_name(prefix: &str) -> String {
    format!("{}/sensor", prefix.trim_end_matches('/'))
}

/// The name of the raw-sensor service under `prefix` (`<prefix>/raw`): the driver's
/// [`RawSensorSample`]s, for the daemon's estimator.
pub fn raw_service_name(prefix: &str) -> String {
    format!("{}/raw", prefix.trim_end_matches('/'))
}

/// The name of the command service under `prefix` (`<prefix>/command`).
pub fn command_service_name(prefix: &str) -> String {
    format!("{}/command", prefix.trim_end_matches('/'))
}

/// The name of the arm service under `prefix` (`<prefix>/arm`): [`ArmRequest`]s from
/// `standstilld arm` / `disarm` to the daemon.
pub fn arm_service_name(prefix: &str) -> String {
    format!("{}/arm", prefix.trim_end_matches('/'))
}

/// The name of the status service under `prefix` (`<prefix>/status`): the daemon's
/// [`DaemonStatus`], the loop's newest, published every millisecond by the daemon's
/// operator thread.
pub fn status_service_name(prefix: &str) -> String {
    format!("{}/status", prefix.trim_end_matches('/'))
}

/// How many tools may hold an arm publisher at once.
pub const MAX_ARM_PUBLISHERS: usize = 4;

/// The iceoryx2 service flavour: inter-process, single-threaded ports.
pub(crate) type IpcService = ipc::Service;
/// A publisher of `T` on one of the contract's services.
pub(crate) type Pub<T> = Publisher<IpcService, T, ()>;
/// A subscriber of `T` on one of the contract's services.
pub(crate) type Sub<T> = Subscriber<IpcService, T, ()>;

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

fn service_name(name: &str) -> Result<ServiceName, DaemonError> {
    name.try_into()
        .map_err(|e| DaemonError::ipc(format!("service name `{name}`"), e))
}

macro_rules! open_service {
    ($node:expr, $name:expr, $payload:ty) => {{ open_service!($node, $name, $payload, 1) }};
    ($node:expr, $name:expr, $payload:ty, $max_publishers:expr) => {{
        let name = service_name(&$name)?;
        $node
            .service_builder(&name)
            .publish_subscribe::<$payload>()
            .enable_safe_overflow(true)
            .subscriber_max_buffer_size(SUBSCRIBER_BUFFER_SIZE)
            .history_size(0)
            // One driver publishes samples, one daemon commands and reports its status:
            // a second of either is refused when it creates its publisher
            // (`publisher_error`). Several operators' tools may ask to arm.
            .max_publishers($max_publishers)
            .max_subscribers(4)
            .max_nodes(8)
            .open_or_create()
            .map_err(|e| DaemonError::ipc(format!("opening service `{}`", $name), e))
    }};
}

/// The error of a publisher that could not be created: a second publisher on a
/// service that admits one is named as such (one daemon and one driver per bike).
fn publisher_error(error: PublisherCreateError, service: &str, role: &'static str) -> DaemonError {
    match error {
        PublisherCreateError::ExceedsMaxSupportedPublishers => DaemonError::AlreadyRunning {
            service: service.to_owned(),
            role,
        },
        other => DaemonError::ipc(format!("creating the publisher of `{service}`"), other),
    }
}

/// The sensor service's publisher (the driver side).
pub(crate) fn sensor_publisher(
    node: &Node<IpcService>,
    prefix: &str,
) -> Result<Pub<SensorSample>, DaemonError> {
    let service = open_service!(node, sensor_service_name(prefix), SensorSample)?;
    service
        .publisher_builder()
        .create()
        .map_err(|e| publisher_error(e, &sensor_service_name(prefix), "motor driver"))
}

/// The sensor service's subscriber (the daemon side).
pub(crate) fn sensor_subscriber(
    node: &Node<IpcService>,
    prefix: &str,
) -> Result<Sub<SensorSample>, DaemonError> {
    let service = open_service!(node, sensor_service_name(prefix), SensorSample)?;
    service
        .subscriber_builder()
        .buffer_size(SUBSCRIBER_BUFFER_SIZE)
        .create()
        .map_err(|e| DaemonError::ipc("creating the sensor subscriber", e))
}

/// The raw-sensor service's publisher (the driver side, in raw mode).
pub(crate) fn raw_publisher(
    node: &Node<IpcService>,
    prefix: &str,
) -> Result<Pub<RawSensorSample>, DaemonError> {
    let service = open_service!(node, raw_service_name(prefix), RawSensorSample)?;
    service
        .publisher_builder()
        .create()
        .map_err(|e| publisher_error(e, &raw_service_name(prefix), "motor driver"))
}

/// The raw-sensor service's subscriber (the daemon side, in raw mode).
pub(crate) fn raw_subscriber(
    node: &Node<IpcService>,
    prefix: &str,
) -> Result<Sub<RawSensorSample>, DaemonError> {
    let service = open_service!(node, raw_service_name(prefix), RawSensorSample)?;
    service
        .subscriber_builder()
        .buffer_size(SUBSCRIBER_BUFFER_SIZE)
        .create()
        .map_err(|e| DaemonError::ipc("creating the raw-sensor subscriber", e))
}

/// The command service's publisher (the daemon side).
pub(crate) fn command_publisher(
    node: &Node<IpcService>,
    prefix: &str,
) -> Result<Pub<MotorCommand>, DaemonError> {
    let service = open_service!(node, command_service_name(prefix), MotorCommand)?;
    service
        .publisher_builder()
        .create()
        .map_err(|e| publisher_error(e, &command_service_name(prefix), "standstilld run"))
}

/// The command service's subscriber (the driver side).
pub(crate) fn command_subscriber(
    node: &Node<IpcService>,
    prefix: &str,
) -> Result<Sub<MotorCommand>, DaemonError> {
    let service = open_service!(node, command_service_name(prefix), MotorCommand)?;
    service
        .subscriber_builder()
        .buffer_size(SUBSCRIBER_BUFFER_SIZE)
        .create()
        .map_err(|e| DaemonError::ipc("creating the command subscriber", e))
}

/// The arm service's publisher (an operator's tool).
pub(crate) fn arm_publisher(
    node: &Node<IpcService>,
    prefix: &str,
) -> Result<Pub<ArmRequest>, DaemonError> {
    let service = open_service!(
        node,
        arm_service_name(prefix),
        ArmRequest,
        MAX_ARM_PUBLISHERS
    )?;
    service
        .publisher_builder()
        .create()
        .map_err(|e| DaemonError::ipc("creating the arm publisher", e))
}

/// The arm service's subscriber (the daemon side).
pub(crate) fn arm_subscriber(
    node: &Node<IpcService>,
    prefix: &str,
) -> Result<Sub<ArmRequest>, DaemonError> {
    let service = open_service!(
        node,
        arm_service_name(prefix),
        ArmRequest,
        MAX_ARM_PUBLISHERS
    )?;
    service
        .subscriber_builder()
        .buffer_size(SUBSCRIBER_BUFFER_SIZE)
        .create()
        .map_err(|e| DaemonError::ipc("creating the arm subscriber", e))
}

/// The status service's publisher (the daemon side; one per bike).
pub(crate) fn status_publisher(
    node: &Node<IpcService>,
    prefix: &str,
) -> Result<Pub<DaemonStatus>, DaemonError> {
    let service = open_service!(node, status_service_name(prefix), DaemonStatus)?;
    service
        .publisher_builder()
        .create()
        .map_err(|e| publisher_error(e, &status_service_name(prefix), "standstilld run"))
}

/// The status service's subscriber (any tool).
pub(crate) fn status_subscriber(
    node: &Node<IpcService>,
    prefix: &str,
) -> Result<Sub<DaemonStatus>, DaemonError> {
    let service = open_service!(node, status_service_name(prefix), DaemonStatus)?;
    service
        .subscriber_builder()
        .buffer_size(SUBSCRIBER_BUFFER_SIZE)
        .create()
        .map_err(|e| DaemonError::ipc("creating the status subscriber", e))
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

/// Takes every pending sample and returns the newest (the loop wants the latest
/// measurement, not a backlog). A receive error counts as nothing received.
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
        assert_eq!(sensor_service_name("standstill"), "standstill/sensor");
        assert_eq!(command_service_name("a/b/"), "a/b/command");
    }

    #[test]
    fn type_names_are_the_documented_ones() {
        // SAFETY: `type_name` is unsafe only because a wrong name breaks the IPC type
        // check; reading it is harmless.
        #[allow(unsafe_code)]
        let names = unsafe { (SensorSample::type_name(), MotorCommand::type_name()) };
        assert_eq!(
            names,
            ("standstill.SensorSample.v1", "standstill.MotorCommand.v2")
        );
    }
}
