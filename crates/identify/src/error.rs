//! What can go wrong: bad input (named), a ride that does not excite the bicycle, a fit
//! that does not converge.

use standstill_dynamics::DynamicsError;
use standstill_log::LogError;

/// An identification's error.
#[derive(Debug, thiserror::Error)]
pub enum IdentifyError {
    /// An input is missing or out of range; `what` names it.
    #[error("{what}: {reason}")]
    Input {
        /// The argument, field or channel.
        what: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The rides do not move the bicycle enough to tell its parameters; the message
    /// says what is missing and what to do.
    #[error("the rides do not excite the bicycle enough: {0}")]
    NotExciting(String),
    /// The optimizer stopped without a fit.
    #[error("the fit failed: {0}")]
    Fit(String),
    /// A log that does not read.
    #[error(transparent)]
    Log(#[from] LogError),
    /// A preset that does not load or validate.
    #[error(transparent)]
    Dynamics(#[from] DynamicsError),
}

impl IdentifyError {
    /// An [`IdentifyError::Input`] naming `what`.
    pub fn input(what: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::Input {
            what: what.into(),
            reason: reason.into(),
        }
    }
}
