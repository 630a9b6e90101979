//! Linearization about an operating point.

use nalgebra::{SMatrix, SVector};

use crate::Model;

/// `(A, B) = (df/dx, df/du)` at `(x0, u0)`, from the model's analytic Jacobians.
pub fn linearize<M, const NX: usize, const NU: usize>(
    model: &M,
    x0: &SVector<f64, NX>,
    u0: &SVector<f64, NU>,
) -> (SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>)
where
    M: Model<NX, NU> + ?Sized,
{
    model.jacobians(x0, u0)
}
