//! A bicycle driven by the paper's DC motor (its implementation section).
//!
//! The motor torque `U` becomes the fifth state and the armature voltage the input:
//!
//! ```text
//! U' = -(R/L) U + (k_t/L) V_in - (k_t^2/L) n'
//! ```
//!
//! (the armature current is `U / k_t`; the back-EMF `k_t n'` opposes the pendulum rate).
//! The bicycle itself is driven by `U`. The voltage is not saturated here: saturation is
//! the controller's (or the simulator's) business, at `MotorParams::voltage_limit_v`.

use nalgebra::{SMatrix, SVector};

use crate::{Model, MotorParams};

/// Bicycle `B` (a 4-state torque-input model) driven by the paper's DC motor:
/// state `[roll, roll_rate, pendulum_angle, pendulum_rate, motor_torque]`, input the
/// motor voltage.
///
/// # Example
/// ```
/// # use standstill_dynamics::{builtin_preset, BikeParams, LateralBike, Model, WithMotor};
/// # use standstill_dynamics::nalgebra::{Vector1, Vector5};
/// let preset = builtin_preset("small-bike-lateral")?;
/// let BikeParams::Lateral(p) = preset.bike else { unreachable!() };
/// let model = WithMotor::new(LateralBike::new(p), preset.motor);
/// // At rest, 10 V builds up torque at k_t / L * 10 N m/s.
/// let xdot = model.f(&Vector5::zeros(), &Vector1::new(10.0));
/// assert!((xdot[4] - 5.5 / 0.9650 * 10.0).abs() < 1e-12);
/// # Ok::<(), standstill_dynamics::DynamicsError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WithMotor<B> {
    /// The bicycle.
    pub bike: B,
    /// The motor.
    pub motor: MotorParams,
}

impl<B> WithMotor<B> {
    /// The bicycle `bike` driven by `motor`.
    pub fn new(bike: B, motor: MotorParams) -> Self {
        Self { bike, motor }
    }

    /// The motor law's coefficients `(R/L, k_t/L, k_t^2/L)`.
    #[inline(always)]
    fn coefficients(&self) -> (f64, f64, f64) {
        let inv_l = 1.0 / self.motor.inductance_h;
        let kt = self.motor.torque_constant_nm_per_a;
        (
            self.motor.resistance_ohm * inv_l,
            kt * inv_l,
            kt * kt * inv_l,
        )
    }
}

/// The bicycle's part of a motor-model state.
#[inline(always)]
fn bike_state(x: &SVector<f64, 5>) -> SVector<f64, 4> {
    SVector::<f64, 4>::new(x[0], x[1], x[2], x[3])
}

impl<B: Model<4, 1>> Model<5, 1> for WithMotor<B> {
    // Always inlined: a call would spill every vector register the integrators hold
    // live (dopri5 and rk4_step evaluate f six and four times per step).
    #[inline(always)]
    fn f(&self, x: &SVector<f64, 5>, u: &SVector<f64, 1>) -> SVector<f64, 5> {
        let torque = SVector::<f64, 1>::new(x[4]);
        let bike = self.bike.f(&bike_state(x), &torque);
        let (r_l, kt_l, kt2_l) = self.coefficients();
        let torque_rate = -r_l * x[4] + kt_l * u[0] - kt2_l * x[3];
        SVector::<f64, 5>::new(bike[0], bike[1], bike[2], bike[3], torque_rate)
    }

    fn jacobians(
        &self,
        x: &SVector<f64, 5>,
        u: &SVector<f64, 1>,
    ) -> (SMatrix<f64, 5, 5>, SMatrix<f64, 5, 1>) {
        let _ = u;
        let torque = SVector::<f64, 1>::new(x[4]);
        let (a4, b4) = self.bike.jacobians(&bike_state(x), &torque);
        let (r_l, kt_l, kt2_l) = self.coefficients();
        let mut a = SMatrix::<f64, 5, 5>::zeros();
        a.fixed_view_mut::<4, 4>(0, 0).copy_from(&a4);
        // The bicycle's torque input is the fifth state.
        a.fixed_view_mut::<4, 1>(0, 4).copy_from(&b4);
        a[(4, 3)] = -kt2_l;
        a[(4, 4)] = -r_l;
        let mut b = SMatrix::<f64, 5, 1>::zeros();
        b[4] = kt_l;
        (a, b)
    }

    fn energy(&self, x: &SVector<f64, 5>) -> f64 {
        self.bike.energy(&bike_state(x))
    }

    fn state_names(&self) -> [&'static str; 5] {
        [
            "roll",
            "roll_rate",
            "pendulum_angle",
            "pendulum_rate",
            "motor_torque",
        ]
    }

    fn input_names(&self) -> [&'static str; 1] {
        ["voltage"]
    }
}
