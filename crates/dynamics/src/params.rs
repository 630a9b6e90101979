//! Parameter sets: typed structs loaded from the TOML presets in `presets/`.
//!
//! SKELETON: field names and types are the agreed interface; the loading and range
//! checks are filled in by the dynamics work (issue 2).

use serde::{Deserialize, Serialize};
use std::path::Path;

use crate::DynamicsError;

/// Standard gravity used when a preset does not give one, m/s^2.
pub const GRAVITY_M_S2: f64 = 9.81;

/// The lateral-pendulum bicycle (the paper's eqs. 4-11).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LateralParams {
    /// Bicycle mass `M`, kg.
    pub bike_mass_kg: f64,
    /// Height of the bicycle's centre of mass above the ground `H`, m.
    pub bike_com_height_m: f64,
    /// Roll inertia of the bicycle about the rear-wheel ground line `I_r`, kg m^2.
    pub bike_roll_inertia_kg_m2: f64,
    /// Pendulum mass `m_n`, kg.
    pub pendulum_mass_kg: f64,
    /// Height of the pendulum hinge above the ground `h_n`, m.
    pub pendulum_hinge_height_m: f64,
    /// Distance of the pendulum's centre of mass from its hinge `L`, m.
    pub pendulum_length_m: f64,
    /// Pendulum inertia about its centre of mass, `I_xx`, kg m^2.
    pub pendulum_inertia_xx_kg_m2: f64,
    /// Pendulum inertia about its centre of mass, `I_yy`, kg m^2.
    pub pendulum_inertia_yy_kg_m2: f64,
    /// Pendulum inertia about its centre of mass, `I_zz` (hinge axis), kg m^2.
    pub pendulum_inertia_zz_kg_m2: f64,
    /// Gravity, m/s^2.
    pub gravity_m_s2: f64,
}

/// The two-link vertical-pendulum bicycle (the paper's eqs. 11-12).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VerticalParams {
    /// Bicycle mass `m1`, kg.
    pub bike_mass_kg: f64,
    /// Height of the bicycle's centre of mass above the ground line `L_g1`, m.
    pub bike_com_height_m: f64,
    /// Roll inertia of the bicycle about its own centre of mass `I1`, kg m^2.
    pub bike_inertia_com_kg_m2: f64,
    /// Pendulum mass `m2`, kg.
    pub pendulum_mass_kg: f64,
    /// Height of the pendulum hinge above the ground line `L1`, m.
    pub pendulum_hinge_height_m: f64,
    /// Distance of the pendulum's centre of mass from its hinge `L_g2`, m.
    pub pendulum_length_m: f64,
    /// Pendulum inertia about its own centre of mass `I2`, kg m^2.
    pub pendulum_inertia_kg_m2: f64,
    /// Gravity, m/s^2.
    pub gravity_m_s2: f64,
}

/// The paper's DC motor: `U' = -(R/L) U + (k_t/L) V - (k_t^2/L) n'`, `U` the torque.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotorParams {
    /// Armature resistance `R`, ohm.
    pub resistance_ohm: f64,
    /// Armature inductance `L`, H.
    pub inductance_h: f64,
    /// Torque constant `k_t`, N m/A (equal to the back-EMF constant, V s/rad).
    pub torque_constant_nm_per_a: f64,
    /// Supply voltage limit, V (the command saturates at +-this).
    pub voltage_limit_v: f64,
}

/// Which bicycle a preset describes, with its parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum BikeParams {
    /// A lateral-pendulum bicycle.
    Lateral(LateralParams),
    /// A vertical-pendulum bicycle.
    Vertical(VerticalParams),
}

/// The paper's pole-placement design study for a preset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DesignParams {
    /// The closed-loop poles the paper's genetic algorithm found, 1/s.
    pub poles: Vec<f64>,
    /// Motor torque limit of the study, N m.
    pub torque_limit_nm: f64,
    /// Initial roll angle of the study, deg.
    pub initial_roll_deg: f64,
    /// Initial roll rate of the study, deg/s.
    pub initial_roll_rate_deg_s: f64,
}

/// The paper's digital LQR on the motor model (its implementation section).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DlqrParams {
    /// Diagonal of the state weight `Q` (5 entries).
    pub q_diag: Vec<f64>,
    /// Input weight `R`.
    pub r: f64,
    /// Sampling period, s.
    pub dt_s: f64,
    /// Initial roll rate of the study, deg/s.
    pub initial_roll_rate_deg_s: f64,
}

/// One parameter set of the paper, as read from `presets/NAME.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Preset {
    /// The preset's name (the file stem), e.g. `small-bike-lateral`.
    pub name: String,
    /// One line saying which bicycle of the paper this is.
    pub description: String,
    /// The bicycle and its pendulum.
    pub bike: BikeParams,
    /// The DC motor, which a model includes or not.
    pub motor: MotorParams,
    /// The paper's pole-placement study on this bicycle.
    pub design: DesignParams,
    /// The paper's DLQR study, where the paper gives one for this bicycle.
    pub dlqr: Option<DlqrParams>,
    /// Names of the fields whose values the paper does not give (chosen by us).
    pub assumed: Vec<String>,
}

impl Preset {
    /// Parses and validates a preset from TOML text; `origin` names the file in errors.
    ///
    /// # Errors
    /// [`DynamicsError::Preset`] naming the file, the field and the bound.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, DynamicsError> {
        let _ = (text, origin);
        todo!("issue 2: parse and validate")
    }

    /// Reads and validates a preset file.
    ///
    /// # Errors
    /// [`DynamicsError::Io`] or [`DynamicsError::Preset`].
    pub fn load(path: &Path) -> Result<Self, DynamicsError> {
        let _ = path;
        todo!("issue 2: read file")
    }
}

/// Names of the presets compiled into this crate.
pub fn preset_names() -> &'static [&'static str] {
    &[
        "small-bike-lateral",
        "small-bike-vertical",
        "large-bike-lateral",
    ]
}

/// One of the presets compiled into this crate, by name.
///
/// # Errors
/// [`DynamicsError::UnknownPreset`] listing the known names.
pub fn builtin_preset(name: &str) -> Result<Preset, DynamicsError> {
    let _ = name;
    todo!("issue 2: include_str! the presets")
}
