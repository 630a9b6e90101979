//! Eigenvalues, controllability and stability. SKELETON: filled in by the linear-algebra work.

use nalgebra::DMatrix;

use crate::{Complex64, ControlError};

/// Whether a system is continuous (`x' = A x`) or discrete (`x[k+1] = A x[k]`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimeDomain {
    /// Continuous time: stable means every eigenvalue has a negative real part.
    Continuous,
    /// Discrete time: stable means every eigenvalue lies inside the unit circle.
    Discrete,
}

/// Eigenvalues of a square matrix, by a Schur iteration with a cap.
///
/// # Errors
/// Shapes, non-finite entries, [`ControlError::NoConvergence`].
pub fn eigenvalues(a: &DMatrix<f64>) -> Result<Vec<Complex64>, ControlError> {
    let _ = a;
    todo!()
}

/// Largest eigenvalue modulus.
///
/// # Errors
/// As [`eigenvalues`].
pub fn spectral_radius(a: &DMatrix<f64>) -> Result<f64, ControlError> {
    let _ = a;
    todo!()
}

/// Whether `A` is stable in the given time domain.
///
/// # Errors
/// As [`eigenvalues`].
pub fn is_stable(a: &DMatrix<f64>, domain: TimeDomain) -> Result<bool, ControlError> {
    let _ = (a, domain);
    todo!()
}

/// Whether `(A, B)` is controllable (numerically, by a staircase reduction).
///
/// # Errors
/// Shapes, non-finite entries.
pub fn is_controllable(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Result<bool, ControlError> {
    let _ = (a, b);
    todo!()
}

/// Whether every mode of `(A, B)` that is not stable in `domain` is controllable.
///
/// # Errors
/// As [`eigenvalues`].
pub fn is_stabilizable(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    domain: TimeDomain,
) -> Result<bool, ControlError> {
    let _ = (a, b, domain);
    todo!()
}
