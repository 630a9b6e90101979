//! The crate's error type.

use standstill_controller::ControllerError;
use thiserror::Error;

/// Everything that can go wrong in the daemon, the simulator and the demo.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum DaemonError {
    /// The configuration, the preset or the gains it gives (exit status 2 when
    /// [`ControllerError::is_config_error`]).
    #[error(transparent)]
    Controller(#[from] ControllerError),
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
    /// No daemon answered on its status service in time.
    #[error(
        "no standstilld answered on `{service}` within {waited_ms} ms (is `standstilld run` running with this prefix?)"
    )]
    NoDaemon {
        /// The status service.
        service: String,
        /// How long the tool waited, ms.
        waited_ms: u64,
    },
    /// The control crate refused a computation (e.g. a recovery search's settings).
    #[error("control: {0}")]
    Control(#[from] standstill_control::ControlError),
    /// The MCAP log could not be written or read.
    #[error("log: {0}")]
    Log(#[from] standstill_log::LogError),
    /// `standstilld report`: a log could not be read or its page not written.
    #[error("report: {0}")]
    Report(#[from] standstill_report::ReportError),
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
    /// The demo's effective configuration could not be written as TOML.
    #[error("cannot write the demo's configuration: {0}")]
    DemoConfig(#[source] toml::ser::Error),
    /// A child process of the demo failed (exited early or did not stop).
    #[error("demo: {0}")]
    Demo(String),
    /// `realtime.mode = "required"` and a real-time setting could not be applied.
    #[error(
        "real time is required (realtime.mode = \"required\") but not achieved: {}",
        failures.join("; ")
    )]
    RealtimeRequired {
        /// What failed, one line per setting.
        failures: Vec<String>,
    },
    /// The logger thread panicked; the log may be incomplete.
    #[error("the logger thread panicked; the log may be incomplete")]
    LoggerPanicked,
    /// The live view (`--live`) could not start.
    #[error("live view on {address}: {reason}")]
    Live {
        /// The address asked for.
        address: String,
        /// Why it could not start.
        reason: String,
    },
}

impl DaemonError {
    /// Whether the error is the user's configuration (exit status 2) rather than a
    /// run-time failure.
    pub fn is_config_error(&self) -> bool {
        match self {
            Self::Controller(e) => e.is_config_error(),
            // Restarting cannot help: the machine does not grant what the file requires.
            Self::FaultSpec { .. } | Self::RealtimeRequired { .. } => true,
            _ => false,
        }
    }

    /// A [`DaemonError::Ipc`] from any of iceoryx2's error types.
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
