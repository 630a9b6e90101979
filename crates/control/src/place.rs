//! Pole placement. SKELETON: filled in by the linear-algebra work.

use nalgebra::DMatrix;

use crate::{Complex64, ControlError};

/// The gain `K` (1 x n) that puts the eigenvalues of `A - B K` at `poles`, for a
/// single-input `(A, B)`.
///
/// # Errors
/// Shapes, non-finite entries, [`ControlError::NotControllable`],
/// [`ControlError::PolesNotConjugate`], [`ControlError::Inaccurate`].
pub fn place(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    poles: &[Complex64],
) -> Result<DMatrix<f64>, ControlError> {
    let _ = (a, b, poles);
    todo!()
}
