//! The transport of the contract: its iceoryx2 (0.10) services, each described once by
//! a [`Channel`] and opened the same way on both sides, in a root directory of the
//! service's user's own ([`prepare_runtime`]).
//!
//! | service                          | payload               | publisher                     | subscriber                      |
//! |----------------------------------|-----------------------|-------------------------------|---------------------------------|
//! | `<prefix>/sensor` ([`SENSOR`])   | [`SensorSample`]      | the motor driver              | `standstilld run`               |
//! | `<prefix>/raw` ([`RAW`])         | [`RawSensorSample`]   | the motor driver, in raw mode | `standstilld run`, in raw mode  |
//! | `<prefix>/command` ([`COMMAND`]) | [`MotorCommand`]      | `standstilld run`             | the motor driver                |
//!
//! The payloads, their layout, frames and signs are `standstill_contract`
//! (mirrored for C in `include/standstill_ipc.h`). `<prefix>` is the configured service
//! prefix (`standstill` by default); the demo and the tests use a unique one per run so
//! that parallel instances never collide. Every service is publish-subscribe with safe
//! overflow (the oldest unread sample is overwritten, so a reader always finds the
//! newest), a subscriber buffer of [`SUBSCRIBER_BUFFER_SIZE`] and no history: a late
//! joiner waits for the next sample. Either side opens the service, or creates it when
//! it is the first. Each admits one publisher: a second `run`, or a second driver, on
//! the same prefix fails to start with [`DriverError::AlreadyRunning`].
//!
//! Operators do not use iceoryx2: `arm`, `disarm` and `status` speak to the daemon on
//! its Unix socket (`crate::operator`), which checks who asks; nothing an operator's
//! tool does touches the shared memory.
//!
//! **Who can reach the services.** iceoryx2 keeps its service and node files under its
//! root and its memory in `/dev/shm`. The root is `<runtime_dir>/iceoryx2`: at start-up
//! [`prepare_runtime`] creates it (mode 0750) or refuses to run when it, or the runtime
//! directory, is not the user's own or is writable by anyone else, or when anything
//! below it belongs to another user; so every service found there was made by the
//! daemon's user, and no other user can create, block or join one. iceoryx2's node
//! counter is a world-writable segment of `/dev/shm`; the units give the daemon and its
//! driver a private `/dev/shm` of their own (`BindPaths=`), which
//! `ipc.require_private_shm` makes a condition of running.

use core::fmt::Debug;
use core::marker::PhantomData;

use iceoryx2::port::publisher::{Publisher, PublisherCreateError};
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;
use std::os::unix::fs::{DirBuilderExt, MetadataExt, PermissionsExt};
use std::path::{Path as FsPath, PathBuf};

use standstill_contract::{MotorCommand, RawSensorSample, SensorSample};

use crate::DriverError;
use crate::ipc_config::IpcConfig;

/// Depth of each subscriber's buffer; with safe overflow the newest samples are kept.
/// As deep as the daemon's estimator's batch (`standstill_controller::estimator::RAW_BATCH`,
/// which the daemon asserts equal): at 1 kHz a 100 Hz tick takes 10 raw samples, a
/// late one more, and the estimator uses every one.
pub const SUBSCRIBER_BUFFER_SIZE: usize = 32;

/// How many nodes may use one service at once.
const MAX_NODES: usize = 8;

/// The iceoryx2 service flavour: inter-process, single-threaded ports.
pub type IpcService = ipc::Service;
/// A publisher of `T` on one of the contract's services.
pub type Pub<T> = Publisher<IpcService, T, ()>;
/// A subscriber of `T` on one of the contract's services.
pub type Sub<T> = Subscriber<IpcService, T, ()>;

/// One of the contract's services, described once for both sides: its payload `T`, its
/// name under the prefix, who publishes and who subscribes, and how many of each it
/// admits. The three are the constants [`SENSOR`], [`RAW`] and [`COMMAND`]; each side
/// opens its port with `publisher` or `subscriber`, which set the same service up (safe overflow,
/// [`SUBSCRIBER_BUFFER_SIZE`], no history), opening it or creating it when first.
#[derive(Debug)]
pub struct Channel<T> {
    /// The service's name after the prefix, with its leading `/` (`/sensor`).
    pub suffix: &'static str,
    /// What it carries, as error messages name its ports (`sensor`, `raw-sensor`).
    pub what: &'static str,
    /// Who publishes (`motor driver`, `standstilld run`); named by
    /// [`DriverError::AlreadyRunning`].
    pub publisher_role: &'static str,
    /// Who subscribes.
    pub subscriber_role: &'static str,
    /// How many publishers the service admits at once.
    pub max_publishers: usize,
    /// How many subscribers the service admits at once.
    pub max_subscribers: usize,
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
    ) -> Result<PortFactory<IpcService, T, ()>, DriverError> {
        let name = self.service_name(prefix);
        let service_name: ServiceName = name
            .as_str()
            .try_into()
            .map_err(|e| DriverError::ipc(format!("service name `{name}`"), e))?;
        node.service_builder(&service_name)
            .publish_subscribe::<T>()
            .enable_safe_overflow(true)
            .subscriber_max_buffer_size(SUBSCRIBER_BUFFER_SIZE)
            .history_size(0)
            .max_publishers(self.max_publishers)
            .max_subscribers(self.max_subscribers)
            .max_nodes(MAX_NODES)
            .open_or_create()
            .map_err(|e| DriverError::ipc(format!("opening service `{name}`"), e))
    }

    /// This side's publisher on the service under `prefix`.
    ///
    /// # Errors
    /// [`DriverError::AlreadyRunning`] when another process publishes there already
    /// (one daemon and one driver per bike); [`DriverError::Ipc`] otherwise.
    pub fn publisher(&self, node: &Node<IpcService>, prefix: &str) -> Result<Pub<T>, DriverError> {
        self.open(node, prefix)?
            .publisher_builder()
            .create()
            .map_err(|error| {
                let service = self.service_name(prefix);
                match error {
                    PublisherCreateError::ExceedsMaxSupportedPublishers => {
                        DriverError::AlreadyRunning {
                            service,
                            role: self.publisher_role,
                        }
                    }
                    other => DriverError::ipc(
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
    /// [`DriverError::Ipc`].
    pub fn subscriber(&self, node: &Node<IpcService>, prefix: &str) -> Result<Sub<T>, DriverError> {
        self.open(node, prefix)?
            .subscriber_builder()
            .buffer_size(SUBSCRIBER_BUFFER_SIZE)
            .create()
            .map_err(|e| {
                let service = self.service_name(prefix);
                DriverError::ipc(
                    format!("creating the {} subscriber of `{service}`", self.what),
                    e,
                )
            })
    }
}

/// A node of this process, after cleaning up what dead nodes left behind.
pub struct Endpoint {
    /// The iceoryx2 node the ports are made on.
    pub node: Node<IpcService>,
    /// Dead nodes whose resources were removed at start-up.
    pub dead_nodes_cleaned: u64,
    /// Dead nodes that could not be removed (no permission, or being removed).
    pub dead_nodes_failed: u64,
    /// Where its files are and whether `/dev/shm` is private, for the start-up event.
    pub runtime: RuntimeReport,
}

/// Creates this process's node in the runtime's iceoryx2 root, after
/// [`prepare_runtime`]. Signal handling stays with the daemon (its own SIGTERM/SIGINT
/// flag), so iceoryx2 installs none.
///
/// # Errors
/// [`DriverError::UnsafeRuntime`] from [`prepare_runtime`]; [`DriverError::Ipc`].
pub fn create_node(name: &str, ipc: &IpcConfig) -> Result<Endpoint, DriverError> {
    let runtime = prepare_runtime(ipc)?;
    // iceoryx2 warns that it found no config file and uses its defaults, which is what
    // standstilld wants but for the root; keep its errors.
    set_log_level(LogLevel::Error);
    let node_name: NodeName = name
        .try_into()
        .map_err(|e| DriverError::ipc(format!("node name `{name}`"), e))?;
    let mut root = runtime
        .iceoryx2_root
        .as_os_str()
        .as_encoded_bytes()
        .to_vec();
    root.push(b'/');
    let root = Path::new(&root).map_err(|e| {
        DriverError::ipc(
            format!("iceoryx2 root `{}`", runtime.iceoryx2_root.display()),
            e,
        )
    })?;
    let mut config = Config::default();
    config.global.set_root_path(&root);
    let node = NodeBuilder::new()
        .name(&node_name)
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<IpcService>()
        .map_err(|e| {
            DriverError::ipc(
                format!("creating the node in `{}`", runtime.iceoryx2_root.display()),
                e,
            )
        })?;
    let cleanup = node.try_cleanup_dead_nodes();
    Ok(Endpoint {
        node,
        dead_nodes_cleaned: cleanup.cleanups,
        dead_nodes_failed: cleanup.failed_cleanups,
        runtime,
    })
}

/// The runtime directory as [`prepare_runtime`] found it.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct RuntimeReport {
    /// The runtime directory.
    pub runtime_dir: PathBuf,
    /// iceoryx2's root in it.
    pub iceoryx2_root: PathBuf,
    /// `/dev/shm`'s owner.
    pub shm_owner: u32,
    /// `/dev/shm`'s mode bits (`0o1777` when shared with every user).
    pub shm_mode: u32,
    /// Whether `/dev/shm` is private: owned by this user, writable by nobody else.
    pub shm_private: bool,
}

/// How deep below iceoryx2's root [`prepare_runtime`] looks for another user's
/// files (iceoryx2 0.10 keeps them two levels down).
const ROOT_SCAN_DEPTH: usize = 4;

/// Makes sure that the runtime directory and iceoryx2's root in it are this user's
/// alone before any node is created there: each is created when missing (the runtime
/// directory 0755, as the operators' socket in it must be reachable; the root 0750),
/// must be a directory (not a link) owned by the effective user and not writable by
/// group or others (the root not open to others at all), and nothing below the root
/// may belong to another user. With `ipc.require_private_shm`, `/dev/shm` must be
/// private too.
///
/// # Errors
/// [`DriverError::UnsafeRuntime`] naming the path and what is wrong with it;
/// [`DriverError::Os`] when a directory cannot be created or read.
pub fn prepare_runtime(ipc: &IpcConfig) -> Result<RuntimeReport, DriverError> {
    let uid = nix::unistd::Uid::effective().as_raw();
    let runtime_dir = ipc.runtime_dir();
    let iceoryx2_root = ipc.iceoryx2_root();
    ensure_private_dir(&runtime_dir, 0o755, 0o022, uid)?;
    ensure_private_dir(&iceoryx2_root, 0o750, 0o027, uid)?;
    refuse_foreign_entries(&iceoryx2_root, uid, ROOT_SCAN_DEPTH)?;
    let shm = std::fs::metadata("/dev/shm").map_err(|source| DriverError::Os {
        context: "reading /dev/shm".into(),
        source,
    })?;
    let shm_mode = shm.permissions().mode() & 0o7777;
    let shm_private = shm.uid() == uid && shm_mode & 0o022 == 0;
    if ipc.require_private_shm && !shm_private {
        return Err(DriverError::UnsafeRuntime {
            path: PathBuf::from("/dev/shm"),
            problem: format!(
                "it is shared (owner uid {}, mode {shm_mode:04o}) but ipc.require_private_shm is set: any local user can write iceoryx2's node counter there and make a new node hang (run under the units, which give the daemon and its driver a private /dev/shm, or set ipc.require_private_shm = false on a machine of your own)",
                shm.uid()
            ),
        });
    }
    Ok(RuntimeReport {
        runtime_dir,
        iceoryx2_root,
        shm_owner: shm.uid(),
        shm_mode,
        shm_private,
    })
}

/// Creates `dir` with `mode` when missing (the parent must exist), then checks that it
/// is a directory owned by `uid` without any of the `forbidden` mode bits.
fn ensure_private_dir(
    dir: &FsPath,
    mode: u32,
    forbidden: u32,
    uid: u32,
) -> Result<(), DriverError> {
    match std::fs::DirBuilder::new().mode(mode).create(dir) {
        // The umask may have taken bits away that the directory needs (the runtime
        // directory's search bit for the operators' socket).
        Ok(()) => std::fs::set_permissions(dir, std::fs::Permissions::from_mode(mode)).map_err(
            |source| DriverError::Os {
                context: format!("setting the mode of `{}`", dir.display()),
                source,
            },
        )?,
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(source) => {
            return Err(DriverError::Os {
                context: format!("creating `{}`", dir.display()),
                source,
            });
        }
    }
    let meta = std::fs::symlink_metadata(dir).map_err(|source| DriverError::Os {
        context: format!("reading `{}`", dir.display()),
        source,
    })?;
    let unsafe_because = |problem: String| DriverError::UnsafeRuntime {
        path: dir.to_path_buf(),
        problem,
    };
    if !meta.file_type().is_dir() {
        return Err(unsafe_because(
            "it is not a directory (a link or a file is refused)".into(),
        ));
    }
    if meta.uid() != uid {
        return Err(unsafe_because(format!(
            "it belongs to uid {}, not to this daemon's user (uid {uid}); another user may have made it first: remove it, or set ipc.runtime_dir to a directory of this user's",
            meta.uid()
        )));
    }
    let bits = meta.permissions().mode() & 0o7777;
    if bits & forbidden != 0 {
        return Err(unsafe_because(format!(
            "its mode {bits:04o} lets other users in (at most {:04o}): `chmod {:o} {}`",
            0o777 & !forbidden,
            bits & 0o777 & !forbidden,
            dir.display()
        )));
    }
    Ok(())
}

/// Refuses when an entry below `dir`, down to `depth` levels, belongs to another user.
fn refuse_foreign_entries(dir: &FsPath, uid: u32, depth: usize) -> Result<(), DriverError> {
    if depth == 0 {
        return Ok(());
    }
    let entries = std::fs::read_dir(dir).map_err(|source| DriverError::Os {
        context: format!("reading `{}`", dir.display()),
        source,
    })?;
    for entry in entries.flatten() {
        let Ok(meta) = entry.metadata() else {
            // Gone since it was listed (another process of this user cleaning up).
            continue;
        };
        if meta.uid() != uid {
            return Err(DriverError::UnsafeRuntime {
                path: entry.path(),
                problem: format!(
                    "it belongs to uid {}, not to this daemon's user (uid {uid}), so a service there may not be this bike's: remove it",
                    meta.uid()
                ),
            });
        }
        if meta.is_dir() {
            refuse_foreign_entries(&entry.path(), uid, depth - 1)?;
        }
    }
    Ok(())
}

/// Sets up the port's connections to the other side's ports that exist now (iceoryx2
/// otherwise does it inside the next `receive` or `send`, which maps their memory and
/// allocates). A failure is left for that next call to report.
pub fn connect_now(port: &impl iceoryx2::port::update_connections::UpdateConnections) {
    let _ = port.update_connections();
}

/// Takes every pending sample and returns the newest (the loop wants the latest
/// state, not a backlog). A receive error counts as nothing received.
pub fn drain_newest<T: Copy + core::fmt::Debug + ZeroCopySend>(subscriber: &Sub<T>) -> Option<T> {
    let mut newest = None;
    while let Ok(Some(sample)) = subscriber.receive() {
        newest = Some(*sample);
    }
    newest
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A configuration whose runtime directory is a fresh one under the system's
    /// temporary directory.
    fn scratch(name: &str) -> (IpcConfig, PathBuf) {
        let dir =
            std::env::temp_dir().join(format!("standstill-unit-ipc-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let ipc = IpcConfig {
            service_prefix: format!("standstill-unit-ipc-{name}-{}", std::process::id()),
            runtime_dir: Some(dir.clone()),
            ..IpcConfig::default()
        };
        (ipc, dir)
    }

    #[test]
    fn service_names_sit_under_the_prefix() {
        assert_eq!(SENSOR.service_name("standstill"), "standstill/sensor");
        assert_eq!(COMMAND.service_name("a/b/"), "a/b/command");
        assert_eq!(RAW.service_name("p"), "p/raw");
    }

    #[test]
    fn a_second_publisher_is_refused_by_role() {
        let (ipc, dir) = scratch("second");
        let prefix = ipc.service_prefix.clone();
        let endpoint = create_node("standstilld-ipc-test", &ipc).expect("a node");
        let node = &endpoint.node;
        let _command = COMMAND
            .publisher(node, &prefix)
            .expect("the command publisher");
        match COMMAND.publisher(node, &prefix).map(|_| ()) {
            Err(DriverError::AlreadyRunning { service, role }) => {
                assert_eq!(service, format!("{prefix}/command"));
                assert_eq!(role, "standstilld run");
            }
            other => panic!("a second command publisher: {other:?}"),
        }
        let _subscriber = COMMAND.subscriber(node, &prefix).expect("a subscriber");
        // The node's files are in the runtime's own root, not in iceoryx2's default.
        let root = ipc.iceoryx2_root();
        assert!(
            std::fs::read_dir(&root).expect("the root").next().is_some(),
            "nothing in {}",
            root.display()
        );
        assert_eq!(endpoint.runtime.iceoryx2_root, root);
        drop(_subscriber);
        drop(_command);
        drop(endpoint);
        let _ = std::fs::remove_dir_all(dir);
    }

    #[test]
    fn the_runtime_is_made_private_and_an_open_one_is_refused() {
        let (ipc, dir) = scratch("modes");
        let report = prepare_runtime(&ipc).expect("a fresh runtime");
        let mode = |p: &FsPath| std::fs::metadata(p).expect("exists").permissions().mode() & 0o777;
        assert_eq!(mode(&dir), 0o755);
        assert_eq!(mode(&report.iceoryx2_root), 0o750);
        // Writable by the group: refused, naming the directory and the mode.
        std::fs::set_permissions(
            &report.iceoryx2_root,
            std::fs::Permissions::from_mode(0o770),
        )
        .expect("chmod");
        match prepare_runtime(&ipc) {
            Err(DriverError::UnsafeRuntime { path, problem }) => {
                assert_eq!(path, report.iceoryx2_root);
                assert!(problem.contains("0770"), "{problem}");
            }
            other => panic!("a group-writable root: {other:?}"),
        }
        std::fs::set_permissions(
            &report.iceoryx2_root,
            std::fs::Permissions::from_mode(0o750),
        )
        .expect("chmod");
        std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o1777)).expect("chmod");
        let error = prepare_runtime(&ipc).expect_err("a world-writable runtime directory");
        assert!(
            matches!(error, DriverError::UnsafeRuntime { .. }),
            "{error}"
        );
        assert!(
            error.to_string().contains(&dir.display().to_string()),
            "{error}"
        );
        std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o755)).expect("chmod");
        // A link in the runtime directory's place is refused too.
        let (linked, link) = scratch("link");
        std::os::unix::fs::symlink(&dir, &link).expect("a link");
        match prepare_runtime(&linked) {
            Err(DriverError::UnsafeRuntime { path, problem }) => {
                assert_eq!(path, link);
                assert!(problem.contains("not a directory"), "{problem}");
            }
            other => panic!("a link: {other:?}"),
        }
        let _ = std::fs::remove_file(link);
        let _ = std::fs::remove_dir_all(dir);
    }

    #[test]
    fn a_shared_dev_shm_is_refused_only_when_a_private_one_is_required() {
        let (mut ipc, dir) = scratch("shm");
        let shm = std::fs::metadata("/dev/shm").expect("/dev/shm");
        let report = prepare_runtime(&ipc).expect("not required");
        assert_eq!(report.shm_mode, shm.permissions().mode() & 0o7777);
        ipc.require_private_shm = true;
        let required = prepare_runtime(&ipc);
        if report.shm_private {
            assert!(required.is_ok(), "{required:?}");
        } else {
            match required {
                Err(DriverError::UnsafeRuntime { path, problem }) => {
                    assert_eq!(path, PathBuf::from("/dev/shm"));
                    assert!(problem.contains("require_private_shm"), "{problem}");
                }
                other => panic!("a shared /dev/shm: {other:?}"),
            }
        }
        let _ = std::fs::remove_dir_all(dir);
    }
}
