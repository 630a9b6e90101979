//! Eigenvalues, controllability and stability: the checks the daemon runs at start-up and
//! the synthesis code runs before it iterates.

use nalgebra::DMatrix;

use crate::linalg::{check_finite, check_shape, check_square, eigenvalues_unchecked, staircase};
use crate::{Complex64, ControlError};

/// Whether a system is continuous (`x' = A x`) or discrete (`x[k+1] = A x[k]`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimeDomain {
    /// Continuous time: stable means every eigenvalue has a negative real part.
    Continuous,
    /// Discrete time: stable means every eigenvalue lies inside the unit circle.
    Discrete,
}

impl TimeDomain {
    /// Whether the eigenvalue `z` is (strictly) stable in this domain.
    fn is_stable_eigenvalue(self, z: Complex64) -> bool {
        match self {
            TimeDomain::Continuous => z.re < 0.0,
            TimeDomain::Discrete => z.norm() < 1.0,
        }
    }
}

/// Eigenvalues of a square matrix, by a Schur iteration with a cap.
///
/// The matrix is balanced (a diagonal similarity by powers of two), then reduced by
/// nalgebra's implicit double-shift QR iteration with at most `60 n` iterations.
/// Complex eigenvalues come in conjugate pairs; the order is that of the Schur form.
///
/// # Example
/// ```
/// use standstill_control::Complex64;
/// use standstill_control::analysis::eigenvalues;
/// use nalgebra::DMatrix;
/// let rotation = DMatrix::from_row_slice(2, 2, &[0.0, 2.0, -2.0, 0.0]);
/// let mut eig = eigenvalues(&rotation)?;
/// eig.sort_by(|a, b| a.im.total_cmp(&b.im));
/// assert!((eig[0] - Complex64::new(0.0, -2.0)).norm() < 1e-14);
/// # Ok::<(), standstill_control::ControlError>(())
/// ```
///
/// # Errors
/// [`ControlError::Shape`] for a non-square or empty matrix, [`ControlError::NonFinite`],
/// [`ControlError::NoConvergence`] when the iteration reaches its cap.
pub fn eigenvalues(a: &DMatrix<f64>) -> Result<Vec<Complex64>, ControlError> {
    check_square(a, "A")?;
    check_finite(a, "a")?;
    eigenvalues_unchecked(a)
}

/// Largest eigenvalue modulus.
///
/// # Errors
/// As [`eigenvalues`].
pub fn spectral_radius(a: &DMatrix<f64>) -> Result<f64, ControlError> {
    Ok(eigenvalues(a)?.iter().map(|z| z.norm()).fold(0.0, f64::max))
}

/// Whether `A` is stable in the given time domain: every eigenvalue strictly in the open
/// left half-plane (continuous) or strictly inside the unit circle (discrete).
///
/// # Example
/// ```
/// use standstill_control::analysis::{is_stable, TimeDomain};
/// use nalgebra::DMatrix;
/// let a = DMatrix::from_row_slice(2, 2, &[0.5, 1.0, 0.0, -0.9]);
/// assert!(is_stable(&a, TimeDomain::Discrete)?);
/// assert!(!is_stable(&a, TimeDomain::Continuous)?);
/// # Ok::<(), standstill_control::ControlError>(())
/// ```
///
/// # Errors
/// As [`eigenvalues`].
pub fn is_stable(a: &DMatrix<f64>, domain: TimeDomain) -> Result<bool, ControlError> {
    Ok(eigenvalues(a)?
        .into_iter()
        .all(|z| domain.is_stable_eigenvalue(z)))
}

/// Checks the shapes and entries of a pair `(A, B)`; returns the state dimension.
pub(crate) fn check_pair(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Result<usize, ControlError> {
    let n = check_square(a, "A")?;
    if b.ncols() == 0 {
        return Err(ControlError::Shape {
            what: "B must have at least one column".into(),
        });
    }
    check_shape(b, "B", n, b.ncols())?;
    check_finite(a, "a")?;
    check_finite(b, "b")?;
    Ok(n)
}

/// Whether `(A, B)` is controllable (numerically, by a staircase reduction).
///
/// The pair is reduced to the controllability staircase form by orthogonal similarity
/// transformations; the rank of each block is decided by its singular values against a
/// relative tolerance (`10 n eps` of `||B||_F` for the first block, of `||A||_F` for
/// the others). This is far better conditioned than the rank of the controllability
/// matrix `[B, AB, A^2 B, ...]`, whose columns grow like powers of `A`.
///
/// # Example
/// ```
/// use standstill_control::analysis::is_controllable;
/// use nalgebra::DMatrix;
/// // The double integrator driven through its velocity is controllable...
/// let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
/// assert!(is_controllable(&a, &DMatrix::from_row_slice(2, 1, &[0.0, 1.0]))?);
/// // ...driven through its position it is not.
/// assert!(!is_controllable(&a, &DMatrix::from_row_slice(2, 1, &[1.0, 0.0]))?);
/// # Ok::<(), standstill_control::ControlError>(())
/// ```
///
/// # Errors
/// [`ControlError::Shape`] when `A` is not square or `B` has not as many rows as `A`,
/// [`ControlError::NonFinite`], [`ControlError::NoConvergence`] if an SVD reaches its
/// iteration cap.
pub fn is_controllable(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Result<bool, ControlError> {
    let n = check_pair(a, b)?;
    Ok(staircase(a, b)?.controllable_dim == n)
}

/// The first mode of `(A, B)` that is not stable in `domain` and cannot be moved by
/// feedback, if any (the pair must have been checked).
pub(crate) fn unstabilizable_mode(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    domain: TimeDomain,
) -> Result<Option<Complex64>, ControlError> {
    let n = a.nrows();
    let reduced = staircase(a, b)?;
    let k = reduced.controllable_dim;
    if k == n {
        return Ok(None);
    }
    let uncontrollable = reduced
        .a_transformed
        .view((k, k), (n - k, n - k))
        .into_owned();
    Ok(eigenvalues_unchecked(&uncontrollable)?
        .into_iter()
        .find(|&z| !domain.is_stable_eigenvalue(z)))
}

/// Whether every mode of `(A, B)` that is not stable in `domain` is controllable.
///
/// The staircase reduction of [`is_controllable`] splits off the uncontrollable part of
/// `A`; the pair is stabilizable when that part is stable (strictly) in `domain`.
///
/// # Example
/// ```
/// use standstill_control::analysis::{is_stabilizable, TimeDomain};
/// use nalgebra::DMatrix;
/// // Mode 2 cannot be reached by the input: stabilizable only while it is stable.
/// let b = DMatrix::from_row_slice(2, 1, &[1.0, 0.0]);
/// let a = DMatrix::from_row_slice(2, 2, &[2.0, 1.0, 0.0, -1.0]);
/// assert!(is_stabilizable(&a, &b, TimeDomain::Continuous)?);
/// let a = DMatrix::from_row_slice(2, 2, &[2.0, 1.0, 0.0, 1.0]);
/// assert!(!is_stabilizable(&a, &b, TimeDomain::Continuous)?);
/// # Ok::<(), standstill_control::ControlError>(())
/// ```
///
/// # Errors
/// As [`is_controllable`] and [`eigenvalues`].
pub fn is_stabilizable(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    domain: TimeDomain,
) -> Result<bool, ControlError> {
    check_pair(a, b)?;
    Ok(unstabilizable_mode(a, b, domain)?.is_none())
}
