//! Linearization about an operating point.

use nalgebra::{SMatrix, SVector};

use crate::Model;

/// `(A, B) = (df/dx, df/du)` at `(x0, u0)`, from the model's analytic Jacobians.
///
/// The tests hold the Jacobians of every model to central finite differences of `f`.
///
/// # Example
/// ```
/// # use standstill_dynamics::{builtin_preset, linearize, BikeParams, LateralBike, WithMotor};
/// # use standstill_dynamics::nalgebra::{Vector1, Vector5};
/// let preset = builtin_preset("small-bike-lateral")?;
/// let BikeParams::Lateral(p) = preset.bike else { unreachable!() };
/// let model = WithMotor::new(LateralBike::new(p), preset.motor);
/// let (a, b) = linearize(&model, &Vector5::zeros(), &Vector1::new(0.0));
/// // Upright is unstable: an eigenvalue in the right half plane.
/// let eigen = a.complex_eigenvalues();
/// assert!(eigen.iter().any(|l| l.re > 0.0));
/// assert!((b[4] - 5.5 / 0.9650).abs() < 1e-12); // k_t / L
/// # Ok::<(), standstill_dynamics::DynamicsError>(())
/// ```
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
