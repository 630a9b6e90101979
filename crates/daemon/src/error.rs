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
    /// The driver kit refused something that is not a transport failure (its settings,
    /// a sample of the wrong kind).
    #[error(transparent)]
    Driver(standstill_driver::DriverError),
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
    /// No daemon answered on its operators' socket in time.
    #[error(
        "no standstilld answered on `{}` within {waited_ms} ms{}",
        socket.display(),
        reason.as_ref().map_or(
            " (is `standstilld run` running with this prefix and runtime directory?)".to_string(),
            |r| format!(" ({r}; is `standstilld run` running with this prefix and runtime directory?)")
        )
    )]
    NoDaemon {
        /// The operators' socket.
        socket: std::path::PathBuf,
        /// How long the tool waited, ms.
        waited_ms: u64,
        /// What the connection said, when it was refused rather than unanswered.
        reason: Option<String>,
    },
    /// The operators' socket refused this user.
    #[error(
        "permission denied: `{}` is for the daemon's user and the group `{group}`, and this user (uid {uid}) is in neither (an administrator adds you with `usermod -aG {group} USER`; then log in again)",
        socket.display()
    )]
    PermissionDenied {
        /// The operators' socket.
        socket: std::path::PathBuf,
        /// The operators' group (`ipc.operators_group`).
        group: String,
        /// The caller's uid.
        uid: u32,
    },
    /// The daemon answered a tool's request with an error of its own.
    #[error("standstilld refused the request: {0}")]
    OperatorRefused(String),
    /// The runtime directory, iceoryx2's root or `/dev/shm` would let another user in.
    #[error("unsafe runtime `{}`: {problem}", path.display())]
    UnsafeRuntime {
        /// The directory or file at fault.
        path: std::path::PathBuf,
        /// What is wrong with it, and what to do.
        problem: String,
    },
    /// The control crate refused a computation (e.g. a recovery search's settings).
    #[error(transparent)]
    Control(#[from] standstill_control::ControlError),
    /// The MCAP log could not be written or read (the message names the file).
    #[error(transparent)]
    Log(#[from] standstill_log::LogError),
    /// `standstilld report`: a log could not be read or its page not written (the
    /// message names the file).
    #[error(transparent)]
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
    /// A child process of the demo exited while the demo still needed it.
    #[error("demo: `{child}` exited early ({status}); see its messages above")]
    DemoChildExited {
        /// `standstilld run` or `standstilld sim`.
        child: &'static str,
        /// How it exited.
        status: std::process::ExitStatus,
    },
    /// A child process of the demo ended with a failure after it was stopped.
    #[error("demo: `{child}` failed ({status}); see its messages above")]
    DemoChildFailed {
        /// `standstilld run` or `standstilld sim`.
        child: &'static str,
        /// How it exited.
        status: std::process::ExitStatus,
    },
    /// A child process of the demo did not stop on SIGTERM and was killed.
    #[error("demo: `{child}` did not stop within {grace:?} of SIGTERM and was killed ({status})")]
    DemoChildKilled {
        /// `standstilld run` or `standstilld sim`.
        child: &'static str,
        /// How long it was given.
        grace: std::time::Duration,
        /// How it ended.
        status: std::process::ExitStatus,
    },
    /// The demo's daemon never started balancing (no arm accepted, or no release).
    #[error(
        "demo: the daemon did not start balancing within {waited:?}{}",
        last_answer.as_ref().map_or(String::new(), |a| format!(" (last answer: {a})"))
    )]
    DemoNotBalancing {
        /// How long the demo waited.
        waited: std::time::Duration,
        /// The daemon's last answer to an arm request, as `standstilld arm` prints it.
        last_answer: Option<String>,
    },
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
    /// `--live` on an address beyond loopback without `--live-token-file`: anyone who
    /// can reach the address could watch (exit status 2).
    #[error(
        "live view on {address}: not a loopback address, so clients must give a token: pass --live-token-file PATH (a file of mode 0600 whose first line is the token, at least {min} characters), or serve on 127.0.0.1",
        min = crate::live_gate::TOKEN_MIN_CHARS
    )]
    LiveTokenRequired {
        /// The address asked for.
        address: String,
    },
    /// The live view's token file is refused: unreadable, readable or writable by
    /// others, or not holding a token long enough (exit status 2).
    #[error("live view on {address}: token file {}: {reason}", path.display())]
    LiveTokenFile {
        /// The address asked for.
        address: String,
        /// The token file, as given.
        path: std::path::PathBuf,
        /// What is wrong with it (never the token).
        reason: String,
    },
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
            Self::Driver(e) => matches!(e, standstill_driver::DriverError::Settings { .. }),
            // Restarting cannot help: the machine does not grant what the file requires.
            // Restarting cannot help either: the directory stays another user's (or
            // open) until an administrator changes it, and the live view's command line
            // or token file must change.
            Self::FaultSpec { .. }
            | Self::RealtimeRequired { .. }
            | Self::UnsafeRuntime { .. }
            | Self::LiveTokenRequired { .. }
            | Self::LiveTokenFile { .. } => true,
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The message and its chain of sources, as a reporter that walks `source()`
    /// prints them.
    fn chain(error: &dyn std::error::Error) -> Vec<String> {
        let mut messages = vec![error.to_string()];
        let mut source = error.source();
        while let Some(e) = source {
            messages.push(e.to_string());
            source = e.source();
        }
        messages
    }

    #[test]
    fn a_wrapped_error_says_its_message_once() {
        let log = standstill_log::LogError::AlreadyExists {
            path: "run.mcap".into(),
        };
        let inner = log.to_string();
        let report = standstill_report::ReportError::WouldOverwrite {
            path: "run.mcap".into(),
        };
        let report_inner = report.to_string();
        let control = standstill_control::ControlError::InvalidArgument {
            what: "tolerance",
            reason: "must be positive".into(),
        };
        let control_inner = control.to_string();
        for (error, inner) in [
            (DaemonError::from(log), inner),
            (DaemonError::from(report), report_inner),
            (DaemonError::from(control), control_inner),
        ] {
            // `standstilld` prints the message alone: it is the inner one, whole.
            assert_eq!(error.to_string(), inner);
            let all = chain(&error).join(": ");
            assert_eq!(all.matches(&inner).count(), 1, "{all}");
        }
    }

    #[test]
    fn the_demos_errors_name_the_child_and_how_it_ended() {
        use std::os::unix::process::ExitStatusExt;
        let status = std::process::ExitStatus::from_raw(256);
        let e = DaemonError::DemoChildFailed {
            child: "standstilld run",
            status,
        };
        assert_eq!(
            e.to_string(),
            "demo: `standstilld run` failed (exit status: 1); see its messages above"
        );
        let e = DaemonError::DemoNotBalancing {
            waited: std::time::Duration::from_secs(30),
            last_answer: None,
        };
        assert_eq!(
            e.to_string(),
            "demo: the daemon did not start balancing within 30s"
        );
        let e = DaemonError::DemoNotBalancing {
            waited: std::time::Duration::from_secs(30),
            last_answer: Some("arm refused: latched".into()),
        };
        assert!(
            e.to_string()
                .ends_with(" (last answer: arm refused: latched)"),
            "{e}"
        );
    }
}
