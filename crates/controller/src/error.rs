//! The crate's error type.

use thiserror::Error;

/// Everything that can go wrong in loading a configuration, synthesizing its gains and
/// replaying a log.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ControllerError {
    /// The configuration file could not be read.
    #[error("cannot read config {path}: {source}")]
    ConfigIo {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The configuration is malformed (TOML syntax, an unknown key, a wrong type).
    #[error("{path}: {}", source.to_string().trim_end())]
    ConfigParse {
        /// The file.
        path: String,
        /// The parser's error, which names the key and the line.
        source: toml::de::Error,
    },
    /// A configuration value is out of its range or inconsistent with another.
    #[error("{path}: key `{key}`: {reason}")]
    ConfigValue {
        /// The file.
        path: String,
        /// The offending key, dotted (`limits.max_sample_age_ms`).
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
    /// A step of the gain synthesis failed.
    #[error("gain synthesis failed: {step}: {source}")]
    Synthesis {
        /// The step (`dlqr`, `eigenvalues of A - B K`, ...).
        step: &'static str,
        /// The solver's error.
        source: standstill_control::ControlError,
    },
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
    /// A log could not be read.
    #[error("log: {0}")]
    Log(#[from] standstill_log::LogError),
    /// A log lacks what a replay needs (a channel, a field, the controller's
    /// parameters), or its channels disagree in length.
    #[error("cannot replay {what}: {reason}")]
    Replay {
        /// What was being replayed.
        what: String,
        /// What is missing or inconsistent.
        reason: String,
    },
}

impl ControllerError {
    /// Whether the error is the user's configuration (a daemon exits with status 2)
    /// rather than a run-time failure.
    pub fn is_config_error(&self) -> bool {
        matches!(
            self,
            Self::ConfigIo { .. }
                | Self::ConfigParse { .. }
                | Self::ConfigValue { .. }
                | Self::Preset { .. }
                | Self::Synthesis { .. }
                | Self::UnstableClosedLoop { .. }
        )
    }
}
