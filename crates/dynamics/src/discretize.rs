//! Zero-order-hold discretization. SKELETON: bodies filled in by the linear-algebra work.

use nalgebra::DMatrix;

use crate::DynamicsError;

/// The matrix exponential `exp(A)` (Pade approximant with scaling and squaring).
///
/// # Errors
/// A non-square or non-finite `A`.
pub fn expm(a: &DMatrix<f64>) -> Result<DMatrix<f64>, DynamicsError> {
    let _ = a;
    todo!()
}

/// Zero-order-hold discretization `(Ad, Bd)` of `x' = A x + B u` with period `dt`, from
/// the exponential of the augmented matrix `[[A, B], [0, 0]] dt`.
///
/// # Errors
/// Mismatched shapes, non-finite entries, `dt` not positive and finite.
pub fn c2d(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    dt: f64,
) -> Result<(DMatrix<f64>, DMatrix<f64>), DynamicsError> {
    let _ = (a, b, dt);
    todo!()
}
