//! The driver kit's one error type.

use std::path::PathBuf;

/// What went wrong opening or using a driver's link to the daemon.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DriverError {
    /// An iceoryx2 operation failed.
    #[error("iceoryx2: {context}: {source}")]
    Ipc {
        /// What was being done.
        context: String,
        /// iceoryx2's error (each call has its own error type).
        source: Box<dyn std::error::Error + Send + Sync + 'static>,
    },
    /// Another process already publishes on a service that admits one publisher.
    #[error(
        "another {role} is already publishing on `{service}`: one daemon and one driver per bike (stop it, or give this one another ipc.service_prefix)"
    )]
    AlreadyRunning {
        /// The service.
        service: String,
        /// Who publishes there (`standstilld run`, `motor driver`).
        role: &'static str,
    },
    /// The runtime directory, iceoryx2's root in it or `/dev/shm` is not the user's
    /// own.
    #[error("unsafe runtime `{}`: {problem}", path.display())]
    UnsafeRuntime {
        /// The directory or file at fault.
        path: PathBuf,
        /// What is wrong with it, and what to do.
        problem: String,
    },
    /// An operating-system call failed.
    #[error("{context}: {source}")]
    Os {
        /// What was being done.
        context: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The configuration file (its `[ipc]` and `[sensors]` sections) or a setting is
    /// wrong: the key and why.
    #[error("{}: `{key}`: {problem}", path.as_ref().map_or_else(|| "driver settings".to_owned(), |p| p.display().to_string()))]
    Settings {
        /// The file, when the settings came from one.
        path: Option<PathBuf>,
        /// The dotted key at fault (`ipc.service_prefix`, `sensors.mode`).
        key: String,
        /// What is wrong with it.
        problem: String,
    },
    /// A sample of the other kind than the link publishes (a raw sample on a link in
    /// the ideal mode, or a state on one in the raw mode).
    #[error(
        "this driver publishes {publishes} samples (sensors.mode), not {given} ones: publish the kind the daemon's configuration asks for"
    )]
    WrongSampleKind {
        /// What the link publishes.
        publishes: &'static str,
        /// What was given.
        given: &'static str,
    },
}

impl DriverError {
    /// An iceoryx2 error while doing `context`.
    pub fn ipc(
        context: impl Into<String>,
        error: impl std::error::Error + Send + Sync + 'static,
    ) -> Self {
        Self::Ipc {
            context: context.into(),
            source: Box::new(error),
        }
    }
}
