//! # standstill-dynamics
//!
//! The paper's bicycles as exact, allocation-free models on fixed-size nalgebra types:
//!
//! - [`LateralBike`]: the lateral-pendulum bicycle, eqs. (4)-(11) of the paper with the
//!   corrected potential energy (see `docs/paper.md`), state
//!   `[roll, roll_rate, pendulum_angle, pendulum_rate]`, input the motor torque.
//! - [`VerticalBike`]: the two-link vertical-pendulum bicycle, eqs. (11)-(12), same state
//!   layout, input the torque on the pendulum joint.
//! - [`WithMotor`]: either bicycle driven by the paper's DC motor; the motor torque
//!   becomes a fifth state and the input is the motor voltage.
//! - [`WhippleBike`]: the linear Whipple benchmark bicycle of Meijaard et al. (2007)
//!   from its 25 parameters ([`WhippleParams`]), state `[roll, steer, roll_rate,
//!   steer_rate]`, input the steer torque; its weave and capsize speeds.
//! - [`WhipplePendulum`]: the benchmark bicycle at standstill with a lateral pendulum
//!   on its rear frame, driven by the pendulum, the handlebar or both
//!   ([`WhippleActuator`]).
//!
//! Around them: fixed-step [`rk4_step`] and adaptive [`dopri5`] integration,
//! [`linearize`], and zero-order-hold discretization [`c2d`] by the matrix exponential.
//! Parameters come from the TOML presets in `presets/` ([`Preset`]).
//!
//! Two places where the models depart from the paper's printed text, both derived and
//! pinned by tests (`scripts/derive_models.py` derives every model from its Lagrangian
//! with sympy): the lateral bike's potential energy is `docs/paper.md`'s corrected
//! `g (M H + m_n h_n) cos x_r + m_n g L sin n sin x_r`, and the vertical bike's mass
//! matrix has `M12 = g + b cos th2`, not the printed `a + b cos th2` (see [`VerticalBike`]).
//!
//! # Example
//! ```
//! use standstill_dynamics::{builtin_preset, c2d, linearize, rk4_step, BikeParams, LateralBike, WithMotor};
//! use standstill_dynamics::nalgebra::{DMatrix, Vector1, Vector5};
//!
//! let preset = builtin_preset("small-bike-lateral")?;
//! let BikeParams::Lateral(bike) = preset.bike else { unreachable!() };
//! let plant = WithMotor::new(LateralBike::new(bike), preset.motor);
//!
//! // Simulate 0.1 s from a 20 deg/s roll rate with the motor off.
//! let mut x = Vector5::new(0.0, 20f64.to_radians(), 0.0, 0.0, 0.0);
//! for _ in 0..100 {
//!     x = rk4_step(&plant, &x, &Vector1::new(0.0), 1e-3);
//! }
//! assert!(x[0] > 0.0);
//!
//! // The discrete plant the DLQR is designed on.
//! let (a, b) = linearize(&plant, &Vector5::zeros(), &Vector1::new(0.0));
//! let (ad, bd) = c2d(
//!     &DMatrix::from_column_slice(5, 5, a.as_slice()),
//!     &DMatrix::from_column_slice(5, 1, b.as_slice()),
//!     0.01,
//! )?;
//! assert_eq!((ad.shape(), bd.shape()), ((5, 5), (5, 1)));
//! # Ok::<(), standstill_dynamics::DynamicsError>(())
//! ```
#![forbid(unsafe_code)]

mod discretize;
mod error;
mod integrate;
mod lateral;
mod linearize;
mod model;
mod motor;
mod params;
pub mod sensors;
mod trig;
mod two_dof;
mod vertical;
mod whipple;
mod whipple_pendulum;

pub use discretize::{c2d, c2d_fixed, discrete_linearization, expm};
pub use error::DynamicsError;
pub use integrate::{DopriOptions, DopriStats, dopri5, rk4_step};
pub use lateral::LateralBike;
pub use linearize::linearize;
pub use model::{Model, state};
pub use motor::WithMotor;
pub use params::{
    BikeParams, DesignParams, DlqrParams, GRAVITY_M_S2, LateralParams, MotorParams, Preset,
    PrintedPlant, ReportedFigures, VerticalParams, builtin_preset, preset_names,
};
pub use vertical::VerticalBike;
pub use whipple::{WhippleBike, WhippleMatrices, WhippleParams};
pub use whipple_pendulum::{WhippleActuator, WhipplePendulum};

/// Re-exported so that users name the same matrix types as this crate.
pub use nalgebra;
