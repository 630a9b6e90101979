//! The crate's error type.

use standstill_control::ControlError;
use standstill_dynamics::DynamicsError;

/// What can go wrong when certifying a region.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CertifyError {
    /// Matrices or vectors of mismatched sizes.
    #[error("shape mismatch: {what}")]
    Shape {
        /// Which sizes, and what they should be.
        what: String,
    },
    /// An input holds a NaN or an infinity.
    #[error("{what} has a non-finite entry")]
    NonFinite {
        /// Which input.
        what: &'static str,
    },
    /// An input is out of its range.
    #[error("invalid {what}: {reason}")]
    InvalidArgument {
        /// Which input.
        what: &'static str,
        /// Why it is refused.
        reason: String,
    },
    /// clarabel did not solve the SDP (infeasible: no certified ellipsoid of this form
    /// exists, for instance because `A - b K` is not Schur stable; unbounded: the loop
    /// is globally stable along the direction; or a numerical failure).
    #[error("the SDP was not solved: clarabel's status is {status}")]
    NotSolved {
        /// clarabel's status, as it prints it.
        status: String,
    },
    /// The solver's answer failed the check made afterwards (an LMI with a negative
    /// eigenvalue beyond the tolerance, `Q` not positive definite, or a vertex that
    /// does not decrease the Lyapunov function).
    #[error("the SDP's answer failed its check: {detail}")]
    CheckFailed {
        /// What failed, with the numbers.
        detail: String,
    },
    /// The solver could not be set up.
    #[error("clarabel could not be set up: {detail}")]
    Setup {
        /// clarabel's message.
        detail: String,
    },
    /// A control-crate call failed (the DLQR gain).
    #[error(transparent)]
    Control(#[from] ControlError),
    /// A dynamics-crate call failed (preset, discretization).
    #[error(transparent)]
    Dynamics(#[from] DynamicsError),
}
