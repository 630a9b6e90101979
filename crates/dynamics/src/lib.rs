//! # standstill-dynamics
//!
//! The paper's bicycles as exact, allocation-free models on fixed-size nalgebra types:
//!
//! - [`LateralBike`]: the lateral-pendulum bicycle, eqs. (4)-(11) of the paper with the
//!   corrected potential energy (see `shared/paper/NOTES.md`), state
//!   `[roll, roll_rate, pendulum_angle, pendulum_rate]`, input the motor torque.
//! - [`VerticalBike`]: the two-link vertical-pendulum bicycle, eqs. (11)-(12), same state
//!   layout, input the torque on the pendulum joint.
//! - [`WithMotor`]: either bicycle driven by the paper's DC motor; the motor torque
//!   becomes a fifth state and the input is the motor voltage.
//!
//! Around them: fixed-step [`rk4_step`] and adaptive [`dopri5`] integration,
//! [`linearize`], and zero-order-hold discretization [`c2d`] by the matrix exponential.
//! Parameters come from the TOML presets in `presets/` ([`Preset`]).
#![forbid(unsafe_code)]

mod discretize;
mod error;
mod integrate;
mod lateral;
mod linearize;
mod model;
mod motor;
mod params;
mod vertical;

pub use discretize::{c2d, expm};
pub use error::DynamicsError;
pub use integrate::{DopriOptions, DopriStats, dopri5, rk4_step};
pub use lateral::LateralBike;
pub use linearize::linearize;
pub use model::{Model, state};
pub use motor::WithMotor;
pub use params::{
    BikeParams, DesignParams, DlqrParams, GRAVITY_M_S2, LateralParams, MotorParams, Preset,
    VerticalParams, builtin_preset, preset_names,
};
pub use vertical::VerticalBike;

/// Re-exported so that users name the same matrix types as this crate.
pub use nalgebra;
