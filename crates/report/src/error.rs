//! The crate's error type.

use thiserror::Error;

/// Everything that can go wrong making a report.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ReportError {
    /// A log could not be read: it does not exist, or it is not an MCAP log of this
    /// schema (the message names the file).
    #[error(transparent)]
    Log(#[from] standstill_log::LogError),
    /// The page would be written over one of the logs it shows.
    #[error("{path}: the report would overwrite this log; give another --out")]
    WouldOverwrite {
        /// The log.
        path: String,
    },
    /// The page could not be written.
    #[error("{path}: cannot write the report: {source}")]
    Write {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
}
