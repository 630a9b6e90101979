//! The crate's error type.

use thiserror::Error;

/// Everything that can go wrong writing or reading a log.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum LogError {
    /// The file could not be created, written or read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The log file to create exists already: a log is never overwritten.
    #[error(
        "{path} exists already; a log is never overwritten (move it away or choose another name)"
    )]
    AlreadyExists {
        /// The file.
        path: String,
    },
    /// The file is not a readable MCAP log of this schema.
    #[error("{path}: {reason}")]
    Format {
        /// The file.
        path: String,
        /// What is wrong.
        reason: String,
    },
    /// The mcap library failed to write the log (usually an I/O error underneath).
    #[error("{path}: writing the MCAP log failed: {source}")]
    Mcap {
        /// The file.
        path: String,
        /// The cause.
        source: mcap::McapError,
    },
}
