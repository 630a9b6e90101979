//! The parameters the fit moves and the combinations of them it reports.
//!
//! The fit works on the logarithms of the lateral bicycle's physical parameters (a
//! step in them is relative, and a product of parameters is a sum), plus two sensor
//! nuisances: the gyro's bias and the current sense's offset. Gravity and the supply
//! limit are not fitted: gravity is known, and a voltage limit is the supply's.

use standstill_dynamics::nalgebra::{Vector1, Vector5};
use standstill_dynamics::{
    BikeParams, LateralBike, LateralParams, Model, MotorParams, Preset, WithMotor, linearize,
};

use crate::IdentifyError;

/// The physical parameters fitted, by their dotted name in a preset.
pub const FITTED: [&str; 12] = [
    "bike.bike_mass_kg",
    "bike.bike_com_height_m",
    "bike.bike_roll_inertia_kg_m2",
    "bike.pendulum_mass_kg",
    "bike.pendulum_hinge_height_m",
    "bike.pendulum_length_m",
    "bike.pendulum_inertia_xx_kg_m2",
    "bike.pendulum_inertia_yy_kg_m2",
    "bike.pendulum_inertia_zz_kg_m2",
    "motor.resistance_ohm",
    "motor.inductance_h",
    "motor.torque_constant_nm_per_a",
];

/// Index of the gyro bias in the fit's parameter vector.
pub const GYRO_BIAS: usize = FITTED.len();
/// Index of the current sense's offset.
pub const CURRENT_OFFSET: usize = FITTED.len() + 1;
/// The length of the fit's parameter vector.
pub const N_THETA: usize = FITTED.len() + 2;

/// The lateral bicycle with its motor: the part of a preset the fit moves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Physical {
    /// The bicycle.
    pub bike: LateralParams,
    /// The motor.
    pub motor: MotorParams,
}

impl Physical {
    /// The lateral bicycle of `preset`.
    ///
    /// # Errors
    /// [`IdentifyError::Input`] for a vertical-pendulum preset (not supported yet).
    pub fn of(preset: &Preset) -> Result<Self, IdentifyError> {
        match preset.bike {
            BikeParams::Lateral(bike) => Ok(Self {
                bike,
                motor: preset.motor,
            }),
            BikeParams::Vertical(_) => Err(IdentifyError::input(
                format!("preset {}", preset.name),
                "is a vertical-pendulum bicycle; identification fits the lateral one only",
            )),
        }
    }

    /// The model the fit simulates.
    pub fn model(&self) -> WithMotor<LateralBike> {
        WithMotor::new(LateralBike::new(self.bike), self.motor)
    }

    /// The fitted parameters' values, in [`FITTED`]'s order.
    pub fn values(&self) -> [f64; 12] {
        let (b, m) = (&self.bike, &self.motor);
        [
            b.bike_mass_kg,
            b.bike_com_height_m,
            b.bike_roll_inertia_kg_m2,
            b.pendulum_mass_kg,
            b.pendulum_hinge_height_m,
            b.pendulum_length_m,
            b.pendulum_inertia_xx_kg_m2,
            b.pendulum_inertia_yy_kg_m2,
            b.pendulum_inertia_zz_kg_m2,
            m.resistance_ohm,
            m.inductance_h,
            m.torque_constant_nm_per_a,
        ]
    }

    /// This bicycle with the fitted parameters set to `v` (in [`FITTED`]'s order).
    pub fn with_values(&self, v: &[f64; 12]) -> Self {
        let mut out = *self;
        let (b, m) = (&mut out.bike, &mut out.motor);
        [
            b.bike_mass_kg,
            b.bike_com_height_m,
            b.bike_roll_inertia_kg_m2,
            b.pendulum_mass_kg,
            b.pendulum_hinge_height_m,
            b.pendulum_length_m,
            b.pendulum_inertia_xx_kg_m2,
            b.pendulum_inertia_yy_kg_m2,
            b.pendulum_inertia_zz_kg_m2,
            m.resistance_ohm,
            m.inductance_h,
            m.torque_constant_nm_per_a,
        ] = *v;
        out
    }

    /// The fit's parameter vector: the logarithms, then the nuisances.
    pub fn theta(&self, gyro_bias_rad_s: f64, current_offset_a: f64) -> [f64; N_THETA] {
        let v = self.values();
        let mut theta = [0.0; N_THETA];
        for (t, v) in theta.iter_mut().zip(v) {
            *t = v.ln();
        }
        theta[GYRO_BIAS] = gyro_bias_rad_s;
        theta[CURRENT_OFFSET] = current_offset_a;
        theta
    }

    /// This bicycle at the fit's parameter vector `theta`.
    pub fn at(&self, theta: &[f64]) -> Self {
        let v: [f64; 12] = std::array::from_fn(|i| theta[i].exp());
        self.with_values(&v)
    }
}

/// A combination of the physical parameters the fit reports.
#[derive(Debug, Clone, Copy)]
pub struct CombinationDef {
    /// Its name, a field name with its unit.
    pub name: &'static str,
    /// What it is, in words.
    pub description: &'static str,
    /// Its value for a bicycle.
    pub value: fn(&Physical) -> f64,
}

/// `Ir'' + Iyy`: the roll inertia about the ground line with the pendulum centred.
fn roll_inertia(p: &Physical) -> f64 {
    let b = &p.bike;
    b.bike_roll_inertia_kg_m2
        + b.pendulum_mass_kg * b.pendulum_hinge_height_m * b.pendulum_hinge_height_m
        + b.pendulum_inertia_yy_kg_m2
}

/// `g (M H + m_n h_n)`: the gravity moment per radian of roll.
fn roll_stiffness(p: &Physical) -> f64 {
    let b = &p.bike;
    b.gravity_m_s2
        * (b.bike_mass_kg * b.bike_com_height_m + b.pendulum_mass_kg * b.pendulum_hinge_height_m)
}

/// The open-loop plant's unstable eigenvalue (the largest real part), 1/s.
fn open_loop_pole(p: &Physical) -> f64 {
    let (a, _) = linearize(&p.model(), &Vector5::zeros(), &Vector1::new(0.0));
    a.complex_eigenvalues()
        .iter()
        .map(|e| e.re)
        .fold(f64::NEG_INFINITY, f64::max)
}

/// The combinations a ride of the balancing bicycle determines, in the model's terms:
/// about upright its equations are linear in these (the roll inertia, the two gravity
/// moments, the pendulum's inertia about its hinge, the coupling), and the motor's
/// three constants come through the current. The bicycle's mass and its centre of
/// mass height, for one, enter only as `M H`.
pub const COMBINATIONS: [CombinationDef; 10] = [
    CombinationDef {
        name: "unstable_pole_locked_1_s",
        description: "the roll's unstable pole with the pendulum locked, sqrt(g (M H + m_n h_n) / (I_r + m_n h_n^2 + Iyy))",
        value: |p| (roll_stiffness(p) / roll_inertia(p)).sqrt(),
    },
    CombinationDef {
        name: "open_loop_pole_1_s",
        description: "the unstable eigenvalue of the whole plant with its motor, voltage held at zero",
        value: open_loop_pole,
    },
    CombinationDef {
        name: "roll_inertia_kg_m2",
        description: "the roll inertia about the ground line, pendulum centred: I_r + m_n h_n^2 + Iyy",
        value: roll_inertia,
    },
    CombinationDef {
        name: "roll_stiffness_n_m_per_rad",
        description: "the gravity moment per radian of roll: g (M H + m_n h_n)",
        value: roll_stiffness,
    },
    CombinationDef {
        name: "pendulum_inertia_hinge_kg_m2",
        description: "the pendulum's effective inertia about its hinge: Izz + m_n L^2",
        value: |p| {
            let b = &p.bike;
            b.pendulum_inertia_zz_kg_m2 + b.pendulum_mass_kg * b.pendulum_length_m.powi(2)
        },
    },
    CombinationDef {
        name: "pendulum_gravity_moment_n_m",
        description: "the pendulum's gravity moment: m_n g L",
        value: |p| p.bike.pendulum_mass_kg * p.bike.gravity_m_s2 * p.bike.pendulum_length_m,
    },
    CombinationDef {
        name: "coupling_kg_m2",
        description: "the inertial coupling of roll and pendulum: m_n L h_n",
        value: |p| {
            let b = &p.bike;
            b.pendulum_mass_kg * b.pendulum_length_m * b.pendulum_hinge_height_m
        },
    },
    CombinationDef {
        name: "resistance_ohm",
        description: "the motor's armature resistance R",
        value: |p| p.motor.resistance_ohm,
    },
    CombinationDef {
        name: "inductance_h",
        description: "the motor's armature inductance L",
        value: |p| p.motor.inductance_h,
    },
    CombinationDef {
        name: "torque_constant_nm_per_a",
        description: "the motor's torque constant k_t",
        value: |p| p.motor.torque_constant_nm_per_a,
    },
];

/// The roll acceleration of `model` at `x` under `voltage` (what the IMU's lateral
/// specific force sees besides gravity).
pub fn roll_acceleration(model: &WithMotor<LateralBike>, x: &Vector5<f64>, voltage: f64) -> f64 {
    model.f(x, &Vector1::new(voltage))[1]
}
