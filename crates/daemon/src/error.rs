//! The crate's error type.

use thiserror::Error;

/// Everything that can go wrong in the daemon, the simulator and the demo.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum DaemonError {
    /// The configuration file could not be read.
    #[error("cannot read config {path}: {source}")]
    ConfigIo {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The configuration is malformed (TOML syntax, an unknown key, a wrong type).
    #[error("{path}: {message}")]
    ConfigParse {
        /// The file.
        path: String,
        /// The parser's message, which names the key and the line.
        message: String,
    },
    /// A configuration value is out of its range or inconsistent with another.
    #[error("{path}: key `{key}`: {reason}")]
    ConfigValue {
        /// The file.
        path: String,
        /// The offending key, dotted (`limits.stale_ticks`).
        key: String,
        /// What is wrong, with the bound.
        reason: String,
    },
    /// The preset named by the configuration could not be loaded.
    #[error("{path}: key `preset`: {source}")]
    Preset {
        /// The configuration file.
        path: String,
        /// The cause.
        source: standstill_dynamics::DynamicsError,
    },
    /// The gains could not be synthesized.
    #[error("gain synthesis failed: {0}")]
    Synthesis(String),
    /// The closed loop `A - B K` would not be stable.
    #[error(
        "the closed loop would be unstable: spectral radius of A - B K is {spectral_radius:.6} (must be < 1); gains K = {gains:?}"
    )]
    UnstableClosedLoop {
        /// The largest eigenvalue modulus of the discrete closed loop.
        spectral_radius: f64,
        /// The gains that were checked.
        gains: [f64; 5],
    },
    /// An iceoryx2 operation failed.
    #[error("iceoryx2: {context}: {message}")]
    Ipc {
        /// What was being done.
        context: String,
        /// iceoryx2's error.
        message: String,
    },
    /// The MCAP log could not be written or read.
    #[error("log: {0}")]
    Log(#[from] standstill_log::LogError),
    /// A fault specification given to `sim --fault` is malformed.
    #[error("bad --fault `{spec}`: {reason}")]
    FaultSpec {
        /// The specification as given.
        spec: String,
        /// What is wrong, with the expected grammar.
        reason: String,
    },
    /// An operating-system call failed.
    #[error("{context}: {source}")]
    Os {
        /// What was being done.
        context: String,
        /// The cause.
        source: std::io::Error,
    },
    /// A child process of the demo failed.
    #[error("demo: {0}")]
    Demo(String),
}

impl DaemonError {
    /// Whether the error is the user's configuration (exit status 2) rather than a
    /// run-time failure.
    pub fn is_config_error(&self) -> bool {
        matches!(
            self,
            Self::ConfigIo { .. }
                | Self::ConfigParse { .. }
                | Self::ConfigValue { .. }
                | Self::Preset { .. }
                | Self::Synthesis(_)
                | Self::UnstableClosedLoop { .. }
                | Self::FaultSpec { .. }
        )
    }

    /// An [`DaemonError::Ipc`] from any displayable iceoryx2 error.
    pub fn ipc(context: impl Into<String>, error: impl std::fmt::Debug) -> Self {
        Self::Ipc {
            context: context.into(),
            message: format!("{error:?}"),
        }
    }
}
