//! The one trait every bicycle model implements.

use nalgebra::{SMatrix, SVector};

/// Indices of the state vector, shared by every model of this crate.
///
/// Both bicycles use `[roll, roll_rate, pendulum_angle, pendulum_rate]`; the motor
/// models append the motor torque.
pub mod state {
    /// Roll angle of the bicycle about the rear-wheel ground line, rad (`x_r`, `theta1`).
    pub const ROLL: usize = 0;
    /// Roll rate, rad/s.
    pub const ROLL_RATE: usize = 1;
    /// Pendulum angle about its hinge, rad (`n` for the lateral pendulum, `theta2`
    /// relative to the frame for the vertical one).
    pub const PENDULUM_ANGLE: usize = 2;
    /// Pendulum rate, rad/s.
    pub const PENDULUM_RATE: usize = 3;
    /// Motor torque, N m (motor models only).
    pub const MOTOR_TORQUE: usize = 4;
}

/// A continuous-time model `x' = f(x, u)` with `NX` states and `NU` inputs.
///
/// Evaluating `f`, the Jacobians or the energy allocates nothing.
pub trait Model<const NX: usize, const NU: usize>: Send + Sync {
    /// The state derivative `x' = f(x, u)`.
    fn f(&self, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> SVector<f64, NX>;

    /// The analytic Jacobians `(df/dx, df/du)` at `(x, u)`.
    fn jacobians(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> (SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>);

    /// Mechanical energy (kinetic + potential) in J. For a motor model this is the
    /// energy of the bicycle and pendulum; the motor torque state stores none.
    fn energy(&self, x: &SVector<f64, NX>) -> f64;

    /// Names of the states, in order (e.g. `"roll"`).
    fn state_names(&self) -> [&'static str; NX];

    /// Names of the inputs, in order (e.g. `"motor_torque"`, `"voltage"`).
    fn input_names(&self) -> [&'static str; NU];
}
