//! The reference driver's errors.

use std::path::PathBuf;

/// What stops the VESC driver.
#[derive(Debug, thiserror::Error)]
pub enum VescError {
    /// The driver's or the daemon's configuration is wrong.
    #[error("{}: `{key}`: {problem}", path.display())]
    Config {
        /// The file.
        path: PathBuf,
        /// The key at fault.
        key: String,
        /// What is wrong.
        problem: String,
    },
    /// The serial line cannot be opened or used.
    #[error("serial line `{}`: {problem}", path.display())]
    Serial {
        /// The tty.
        path: PathBuf,
        /// What failed.
        problem: String,
    },
    /// The IMU cannot be read.
    #[error("IMU `{}`: {problem}", path.display())]
    Imu {
        /// The file.
        path: PathBuf,
        /// What failed.
        problem: String,
    },
    /// The link to the daemon.
    #[error(transparent)]
    Driver(#[from] standstill_driver::DriverError),
}

impl VescError {
    /// Whether the configuration is at fault (exit status 2).
    pub fn is_config_error(&self) -> bool {
        matches!(
            self,
            Self::Config { .. } | Self::Driver(standstill_driver::DriverError::Settings { .. })
        )
    }
}
