//! The Whipple benchmark bicycle at standstill with a lateral pendulum on its rear frame:
//! the handlebar, the pendulum, or both, under one model, so that the mechanisms can be
//! compared on the same bicycle.
//!
//! Generalized coordinates `q = [roll, pendulum, steer]`. At `v = 0` the benchmark's
//! equations are `M_w [roll'', steer''] + g K0 [roll, steer] = [T_roll, T_steer]`; the
//! pendulum is the lateral pendulum of [`crate::LateralBike`] (its hinge at height
//! `h_n` on the rear frame, swinging in the frame's horizontal plane), linearized at
//! upright with the pendulum centred. Its terms, from the same kinetic and potential
//! energy as `LateralBike`'s, add to the roll row and make a row of their own:
//!
//! ```text
//! M = [[M_w,rr + Iyy + m_n h_n^2, -m_n L h_n, M_w,rs],
//!      [-m_n L h_n,                Izz + m_n L^2, 0],
//!      [M_w,sr,                    0,             M_w,ss]]
//! K = [[g K0_rr - g m_n h_n, m_n g L, g K0_rs],
//!      [m_n g L,             0,       0],
//!      [g K0_sr,             0,       g K0_ss]]
//! M q'' + K q = [0, T_pendulum, T_steer]
//! ```
//!
//! The pendulum does not touch the steer: it rides on the rear frame, and at standstill
//! the front frame feels the rear frame only through the roll. At speed the benchmark's
//! `C1` and `K2` would change with the added mass; this model is for standstill only.
//!
//! The state is `[roll, roll_rate, pendulum_angle, pendulum_rate, steer, steer_rate]`,
//! so that the crate's [`crate::state`] indices (roll, pendulum) read it as they read
//! the paper's bicycles.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

use crate::{DynamicsError, LateralParams, Model, WhippleParams};

/// What drives one input of [`WhipplePendulum`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WhippleActuator {
    /// A torque on the pendulum's hinge, N m.
    PendulumTorque,
    /// A torque on the handlebar (the steer axis), N m.
    SteerTorque,
}

impl WhippleActuator {
    /// The row of `q = [roll, pendulum, steer]` the torque acts on.
    fn coordinate(self) -> usize {
        match self {
            Self::PendulumTorque => 1,
            Self::SteerTorque => 2,
        }
    }

    /// Its name in [`Model::input_names`].
    fn name(self) -> &'static str {
        match self {
            Self::PendulumTorque => "pendulum_torque",
            Self::SteerTorque => "steer_torque",
        }
    }
}

/// The benchmark bicycle at standstill with a lateral pendulum, driven by the `NU`
/// actuators it is built with (6 states; see the module docs).
///
/// # Example
/// ```
/// # use standstill_dynamics::{builtin_preset, BikeParams, WhippleActuator, WhipplePendulum, WhippleParams};
/// let BikeParams::Lateral(p) = builtin_preset("large-bike-lateral")?.bike else { unreachable!() };
/// let both = WhipplePendulum::standstill(
///     &WhippleParams::benchmark(),
///     &p,
///     [WhippleActuator::PendulumTorque, WhippleActuator::SteerTorque],
/// )?;
/// // The pendulum's torque moves the pendulum and, through the coupling, the roll.
/// let b = both.input_matrix();
/// assert!(b[(3, 0)] > 0.0 && b[(1, 0)] != 0.0);
/// # Ok::<(), standstill_dynamics::DynamicsError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WhipplePendulum<const NU: usize> {
    mass: Matrix3<f64>,
    stiffness: Matrix3<f64>,
    actuators: [WhippleActuator; NU],
    a: SMatrix<f64, 6, 6>,
    b: SMatrix<f64, 6, NU>,
}

/// Position of each coordinate of `q = [roll, pendulum, steer]` in the state, and of its
/// rate.
const ANGLE: [usize; 3] = [0, 2, 4];
const RATE: [usize; 3] = [1, 3, 5];

impl<const NU: usize> WhipplePendulum<NU> {
    /// The bicycle `bike` at standstill with the pendulum of `pendulum` (its mass, hinge
    /// height, length and inertias; the bicycle fields and the gravity of `pendulum` are
    /// not used: the benchmark's own hold), driven by `actuators`.
    ///
    /// # Errors
    /// Those of [`WhippleParams::matrices`]; [`DynamicsError::InvalidArgument`] naming
    /// the field if a pendulum parameter it uses is not positive and finite, or if an
    /// actuator is given twice.
    pub fn standstill(
        bike: &WhippleParams,
        pendulum: &LateralParams,
        actuators: [WhippleActuator; NU],
    ) -> Result<Self, DynamicsError> {
        for (name, value) in [
            ("pendulum_mass_kg", pendulum.pendulum_mass_kg),
            ("pendulum_hinge_height_m", pendulum.pendulum_hinge_height_m),
            ("pendulum_length_m", pendulum.pendulum_length_m),
            (
                "pendulum_inertia_yy_kg_m2",
                pendulum.pendulum_inertia_yy_kg_m2,
            ),
            (
                "pendulum_inertia_zz_kg_m2",
                pendulum.pendulum_inertia_zz_kg_m2,
            ),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(DynamicsError::InvalidArgument {
                    what: "pendulum",
                    reason: format!("{name} must be positive and finite, got {value}"),
                });
            }
        }
        for (i, a) in actuators.iter().enumerate() {
            if actuators[..i].contains(a) {
                return Err(DynamicsError::InvalidArgument {
                    what: "actuators",
                    reason: format!("{a:?} is given twice"),
                });
            }
        }
        let w = bike.matrices()?;
        let g = w.g;
        let (m_n, h, l) = (
            pendulum.pendulum_mass_kg,
            pendulum.pendulum_hinge_height_m,
            pendulum.pendulum_length_m,
        );
        let mass = Matrix3::new(
            w.m[(0, 0)] + pendulum.pendulum_inertia_yy_kg_m2 + m_n * h * h,
            -m_n * l * h,
            w.m[(0, 1)],
            -m_n * l * h,
            pendulum.pendulum_inertia_zz_kg_m2 + m_n * l * l,
            0.0,
            w.m[(1, 0)],
            0.0,
            w.m[(1, 1)],
        );
        let stiffness = Matrix3::new(
            g * w.k0[(0, 0)] - g * m_n * h,
            m_n * g * l,
            g * w.k0[(0, 1)],
            m_n * g * l,
            0.0,
            0.0,
            g * w.k0[(1, 0)],
            0.0,
            g * w.k0[(1, 1)],
        );
        let inverse = mass
            .cholesky()
            .ok_or_else(|| DynamicsError::InvalidArgument {
                what: "pendulum",
                reason: "the mass matrix with the pendulum is not positive definite".into(),
            })?
            .inverse();
        let minus_minv_k = -(inverse * stiffness);
        let mut a = SMatrix::<f64, 6, 6>::zeros();
        for i in 0..3 {
            a[(ANGLE[i], RATE[i])] = 1.0;
            for j in 0..3 {
                a[(RATE[i], ANGLE[j])] = minus_minv_k[(i, j)];
            }
        }
        let mut b = SMatrix::<f64, 6, NU>::zeros();
        for (column, actuator) in actuators.iter().enumerate() {
            let c = actuator.coordinate();
            for i in 0..3 {
                b[(RATE[i], column)] = inverse[(i, c)];
            }
        }
        Ok(Self {
            mass,
            stiffness,
            actuators,
            a,
            b,
        })
    }

    /// The mass matrix `M` of `q = [roll, pendulum, steer]`.
    pub fn mass_matrix(&self) -> &Matrix3<f64> {
        &self.mass
    }

    /// The stiffness `K` (gravity included) of `M q'' + K q = f`.
    pub fn stiffness_matrix(&self) -> &Matrix3<f64> {
        &self.stiffness
    }

    /// `A` of `x' = A x + B u`.
    pub fn state_matrix(&self) -> &SMatrix<f64, 6, 6> {
        &self.a
    }

    /// `B` of `x' = A x + B u`, one column per actuator.
    pub fn input_matrix(&self) -> &SMatrix<f64, 6, NU> {
        &self.b
    }

    /// The actuators, in the order of the inputs.
    pub fn actuators(&self) -> &[WhippleActuator; NU] {
        &self.actuators
    }
}

impl<const NU: usize> Model<6, NU> for WhipplePendulum<NU> {
    #[inline]
    fn f(&self, x: &SVector<f64, 6>, u: &SVector<f64, NU>) -> SVector<f64, 6> {
        self.a * x + self.b * u
    }

    fn jacobians(
        &self,
        _x: &SVector<f64, 6>,
        _u: &SVector<f64, NU>,
    ) -> (SMatrix<f64, 6, 6>, SMatrix<f64, 6, NU>) {
        (self.a, self.b)
    }

    /// `1/2 q'^T M q' + 1/2 q^T K q`, relative to upright: conserved with no input
    /// (the linear equations at standstill have no damping).
    fn energy(&self, x: &SVector<f64, 6>) -> f64 {
        let q = Vector3::new(x[ANGLE[0]], x[ANGLE[1]], x[ANGLE[2]]);
        let qd = Vector3::new(x[RATE[0]], x[RATE[1]], x[RATE[2]]);
        0.5 * qd.dot(&(self.mass * qd)) + 0.5 * q.dot(&(self.stiffness * q))
    }

    fn state_names(&self) -> [&'static str; 6] {
        [
            "roll",
            "roll_rate",
            "pendulum_angle",
            "pendulum_rate",
            "steer",
            "steer_rate",
        ]
    }

    fn input_names(&self) -> [&'static str; NU] {
        self.actuators.map(WhippleActuator::name)
    }
}
