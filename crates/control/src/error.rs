//! The crate's error type.

use thiserror::Error;

/// Everything that can go wrong in this crate.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ControlError {
    /// Matrix dimensions do not fit together.
    #[error("shape mismatch: {what}")]
    Shape {
        /// What was expected and what was given.
        what: String,
    },
    /// A matrix holds NaN or infinity.
    #[error("`{what}` has a non-finite entry")]
    NonFinite {
        /// Which argument.
        what: &'static str,
    },
    /// `R` is not symmetric positive definite.
    #[error("R is not positive definite")]
    RNotPositiveDefinite,
    /// `Q - N R^-1 N'` is not symmetric positive semidefinite where a method needs it
    /// to be (the Riccati solvers do not: they solve an indefinite weight whenever the
    /// stabilizing solution exists, and say [`ControlError::NoStabilizingSolution`]
    /// when it does not).
    #[error("Q - N R^-1 N' is not positive semidefinite (smallest eigenvalue {min_eigenvalue:e})")]
    QNotPositiveSemidefinite {
        /// Its smallest eigenvalue.
        min_eigenvalue: f64,
    },
    /// A Riccati equation with an indefinite state weight `Q - N R^-1 N'` has no
    /// stabilizing solution (or none the solver could reach): what was tried and what
    /// failed.
    #[error("{what}: no stabilizing solution with the indefinite weight Q - N R^-1 N' ({detail})")]
    NoStabilizingSolution {
        /// Which equation (`dare`, `care`).
        what: &'static str,
        /// What failed: the closed loop that is not stable, the iteration that broke
        /// down, the residual that was too large.
        detail: String,
    },
    /// `(A, B)` is not stabilizable: some unstable mode cannot be moved.
    #[error("(A, B) is not stabilizable: mode {mode} cannot be moved")]
    NotStabilizable {
        /// The uncontrollable unstable eigenvalue, as text.
        mode: String,
    },
    /// `(A, C)` is not detectable: some unstable mode cannot be seen in the measurements
    /// (the dual of [`ControlError::NotStabilizable`]; an estimator needs detectability).
    #[error("(A, C) is not detectable: mode {mode} is not observable through C")]
    NotDetectable {
        /// The unobservable eigenvalue on or outside the stability boundary, as text.
        mode: String,
    },
    /// `(A, B)` is not controllable (pole placement needs it).
    #[error("(A, B) is not controllable")]
    NotControllable,
    /// The requested poles are not closed under complex conjugation.
    #[error("poles are not closed under complex conjugation")]
    PolesNotConjugate,
    /// A pole is requested more often than the input matrix has independent columns:
    /// with `rank(B) = r`, at most `r` independent closed-loop eigenvectors share one
    /// eigenvalue, so a diagonalizable closed loop cannot repeat a pole more than `r`
    /// times.
    #[error("pole {pole} is requested {multiplicity} times, more than rank(B) = {rank}")]
    PoleMultiplicity {
        /// The repeated pole, as text.
        pole: String,
        /// How many times it is requested.
        multiplicity: usize,
        /// The rank of `B`.
        rank: usize,
    },
    /// An iteration hit its cap without converging.
    #[error("{what} did not converge within {iterations} iterations")]
    NoConvergence {
        /// Which algorithm.
        what: &'static str,
        /// The cap.
        iterations: usize,
    },
    /// The solution failed its own check (residual or achieved poles).
    #[error("{what}: check failed ({detail})")]
    Inaccurate {
        /// Which result.
        what: &'static str,
        /// The figure that failed.
        detail: String,
    },
    /// An argument is out of range.
    #[error("invalid argument `{what}`: {reason}")]
    InvalidArgument {
        /// Which argument.
        what: &'static str,
        /// Why.
        reason: String,
    },
    /// An error from the dynamics crate.
    #[error(transparent)]
    Dynamics(#[from] standstill_dynamics::DynamicsError),
}
