//! `[sim.plant]`: the simulated bicycle's true make-up, apart from the controller's
//! model (the preset the configuration names).
//!
//! A real bicycle is not its preset: its masses are measured roughly, its IMU is bolted
//! on a few degrees off, a lead or an encoder is wired the other way round, its gearbox
//! has friction and backlash, its driver adds delay. This section says how the simulated
//! one differs; with nothing given it is the model exactly (and the simulation is what
//! it was before the section existed, bit for bit). The controller never reads it: it
//! is the simulator's (and the offline loop's) alone, and the simulator's `start` event
//! records it.
//!
//! ```toml
//! [sim.plant]
//! bike = { bike_mass_kg = 9.9, bike_com_height_m = 0.24 }   # any of the preset's [bike]
//! motor = { torque_constant_nm_per_a = 4.95 }               # any of the preset's [motor]
//! imu_mounting_deg = [2.0, -1.0, 0.5]   # the IMU's axes rotated from the frame's: roll, pitch, yaw
//! gyro_signs = [1, 1, 1]                # -1: that gyro axis is wired (or mounted) reversed
//! accel_signs = [1, 1, 1]
//! encoder_sign = -1
//! encoder_zero_deg = 4.0                # what the encoder reads with the pendulum centred
//! motor_sign = 1                        # -1: the motor's leads are swapped
//! current_sign = 1                      # -1: the current sense is reversed
//! voltage_gain = 1.02                   # the motor sees the driver's voltage 2 % high
//! joint_coulomb_friction_nm = 0.05
//! joint_viscous_friction_nm_s = 0.01
//! gearbox_backlash_deg = 1.0
//! actuation_delay_ms = 2.0
//! ```
//!
//! The same keys at the top level of a file of their own are `standstilld sim --plant
//! FILE`.

use serde::{Deserialize, Serialize};
use standstill_controller::ControllerError;
use standstill_dynamics::{LateralParams, MotorParams};

/// Overrides of a lateral preset's `[bike]` (each `None`: the preset's value).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BikeOverrides {
    /// Frame mass, kg.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bike_mass_kg: Option<f64>,
    /// Frame centre-of-mass height, m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bike_com_height_m: Option<f64>,
    /// Frame roll inertia about the ground line, kg m^2.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bike_roll_inertia_kg_m2: Option<f64>,
    /// Pendulum mass, kg.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pendulum_mass_kg: Option<f64>,
    /// Pendulum hinge height, m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pendulum_hinge_height_m: Option<f64>,
    /// Hinge to the pendulum's centre of mass, m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pendulum_length_m: Option<f64>,
    /// Pendulum inertia `I_xx` about its centre of mass, kg m^2.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pendulum_inertia_xx_kg_m2: Option<f64>,
    /// Pendulum inertia `I_yy` about its centre of mass, kg m^2.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pendulum_inertia_yy_kg_m2: Option<f64>,
    /// Pendulum inertia `I_zz` (hinge axis) about its centre of mass, kg m^2.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pendulum_inertia_zz_kg_m2: Option<f64>,
    /// Gravity, m/s^2.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gravity_m_s2: Option<f64>,
}

/// Overrides of a preset's `[motor]`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotorOverrides {
    /// Armature resistance, ohm.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub resistance_ohm: Option<f64>,
    /// Armature inductance, H.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub inductance_h: Option<f64>,
    /// Torque constant (and back-EMF constant), N m/A.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub torque_constant_nm_per_a: Option<f64>,
}

/// The simulated bicycle's make-up (see the module docs). The default is the model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantConfig {
    /// The frame's and pendulum's true parameters where they differ from the preset.
    pub bike: BikeOverrides,
    /// The motor's true parameters where they differ from the preset.
    pub motor: MotorOverrides,
    /// The IMU's axes against the frame's: rotations about x (roll), y (pitch) and z
    /// (yaw), deg, applied in the order z, y, x (the IMU's axes are the frame's turned
    /// by `Rz(yaw) Ry(pitch) Rx(roll)`).
    pub imu_mounting_deg: [f64; 3],
    /// The sign of each gyro axis as the driver reports it (1 or -1).
    pub gyro_signs: [i8; 3],
    /// The sign of each accelerometer axis as the driver reports it (1 or -1).
    pub accel_signs: [i8; 3],
    /// The encoder's direction against the pendulum angle's (1 or -1).
    pub encoder_sign: i8,
    /// What the encoder reads with the pendulum centred, deg (its zero is elsewhere).
    pub encoder_zero_deg: f64,
    /// The motor's direction against the driver's voltage (1 or -1: the leads swapped).
    pub motor_sign: i8,
    /// The current sense's direction against the driver's voltage (1 or -1).
    pub current_sign: i8,
    /// The motor's terminals see the driver's voltage times this (a driver whose
    /// output, or whose supply, is off by a few percent): the loop's gain at the
    /// plant's input, which `check`'s gain margins are about.
    pub voltage_gain: f64,
    /// Coulomb (dry) friction torque at the pendulum's joint, N m.
    pub joint_coulomb_friction_nm: f64,
    /// Viscous friction at the pendulum's joint, N m s/rad.
    pub joint_viscous_friction_nm_s: f64,
    /// The gearbox's backlash: the play between the motor's output and the pendulum,
    /// deg (the encoder, on the motor's side as a motor controller's is, sees the
    /// motor's side of it).
    pub gearbox_backlash_deg: f64,
    /// The motor's rotor inertia seen at the pendulum's joint, kg m^2 (only with
    /// backlash: the motor's side then moves on its own inside the play).
    pub gearbox_inertia_kg_m2: f64,
    /// Extra delay from the driver's voltage to the motor's terminals, ms.
    pub actuation_delay_ms: f64,
}

impl Default for PlantConfig {
    fn default() -> Self {
        Self {
            bike: BikeOverrides::default(),
            motor: MotorOverrides::default(),
            imu_mounting_deg: [0.0; 3],
            gyro_signs: [1; 3],
            accel_signs: [1; 3],
            encoder_sign: 1,
            encoder_zero_deg: 0.0,
            motor_sign: 1,
            current_sign: 1,
            voltage_gain: 1.0,
            joint_coulomb_friction_nm: 0.0,
            joint_viscous_friction_nm_s: 0.0,
            gearbox_backlash_deg: 0.0,
            gearbox_inertia_kg_m2: 0.002,
            actuation_delay_ms: 0.0,
        }
    }
}

impl PlantConfig {
    /// Parses a plant file (`sim --plant FILE`: the section's keys at its top level);
    /// `origin` names it in errors.
    ///
    /// # Errors
    /// [`ControllerError::ConfigParse`] naming a wrong key with its line,
    /// [`ControllerError::ConfigValue`] naming a wrong value.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ControllerError> {
        let plant: Self = toml::from_str(text).map_err(|source| ControllerError::ConfigParse {
            path: origin.to_owned(),
            source,
        })?;
        plant.validate(origin, "")?;
        Ok(plant)
    }

    /// Reads and parses a plant file.
    ///
    /// # Errors
    /// As [`PlantConfig::from_toml_str`], and an unreadable file.
    pub fn load(path: &std::path::Path) -> Result<Self, ControllerError> {
        let text = std::fs::read_to_string(path).map_err(|source| ControllerError::ConfigIo {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// Whether this is the model exactly (nothing overridden, nothing added).
    pub fn is_model(&self) -> bool {
        *self == Self::default()
    }

    /// Checks every value; keys in errors are `prefix` + the key (`"sim.plant."` in a
    /// configuration, `""` in a plant file of its own).
    ///
    /// # Errors
    /// [`ControllerError::ConfigValue`] naming the first offending key.
    pub fn validate(&self, origin: &str, prefix: &str) -> Result<(), ControllerError> {
        let bad = |key: &str, reason: String| ControllerError::ConfigValue {
            path: origin.to_owned(),
            key: format!("{prefix}{key}"),
            reason,
        };
        let in_range = |key: &str, v: f64, lo: f64, hi: f64| {
            if v.is_finite() && v >= lo && v <= hi {
                Ok(())
            } else {
                Err(bad(key, format!("{v} is outside [{lo}, {hi}]")))
            }
        };
        let sign = |key: &str, v: i8| {
            if v == 1 || v == -1 {
                Ok(())
            } else {
                Err(bad(key, format!("{v} is not a sign: give 1 or -1")))
            }
        };
        let b = &self.bike;
        let positive = [
            ("bike.bike_mass_kg", b.bike_mass_kg),
            ("bike.bike_com_height_m", b.bike_com_height_m),
            ("bike.bike_roll_inertia_kg_m2", b.bike_roll_inertia_kg_m2),
            ("bike.pendulum_mass_kg", b.pendulum_mass_kg),
            ("bike.pendulum_hinge_height_m", b.pendulum_hinge_height_m),
            ("bike.pendulum_length_m", b.pendulum_length_m),
            (
                "bike.pendulum_inertia_xx_kg_m2",
                b.pendulum_inertia_xx_kg_m2,
            ),
            (
                "bike.pendulum_inertia_yy_kg_m2",
                b.pendulum_inertia_yy_kg_m2,
            ),
            (
                "bike.pendulum_inertia_zz_kg_m2",
                b.pendulum_inertia_zz_kg_m2,
            ),
            ("bike.gravity_m_s2", b.gravity_m_s2),
            ("motor.resistance_ohm", self.motor.resistance_ohm),
            ("motor.inductance_h", self.motor.inductance_h),
            (
                "motor.torque_constant_nm_per_a",
                self.motor.torque_constant_nm_per_a,
            ),
        ];
        for (key, value) in positive {
            if let Some(v) = value
                && !(v.is_finite() && v > 0.0 && v < 1e4)
            {
                return Err(bad(key, format!("{v} must be positive and below 1e4")));
            }
        }
        for (axis, v) in ["roll", "pitch", "yaw"].iter().zip(self.imu_mounting_deg) {
            in_range(&format!("imu_mounting_deg ({axis})"), v, -180.0, 180.0)?;
        }
        for (i, s) in self.gyro_signs.iter().enumerate() {
            sign(&format!("gyro_signs[{i}]"), *s)?;
        }
        for (i, s) in self.accel_signs.iter().enumerate() {
            sign(&format!("accel_signs[{i}]"), *s)?;
        }
        sign("encoder_sign", self.encoder_sign)?;
        sign("motor_sign", self.motor_sign)?;
        sign("current_sign", self.current_sign)?;
        in_range("encoder_zero_deg", self.encoder_zero_deg, -180.0, 180.0)?;
        in_range("voltage_gain", self.voltage_gain, 0.1, 10.0)?;
        in_range(
            "joint_coulomb_friction_nm",
            self.joint_coulomb_friction_nm,
            0.0,
            100.0,
        )?;
        in_range(
            "joint_viscous_friction_nm_s",
            self.joint_viscous_friction_nm_s,
            0.0,
            100.0,
        )?;
        in_range("gearbox_backlash_deg", self.gearbox_backlash_deg, 0.0, 20.0)?;
        in_range(
            "gearbox_inertia_kg_m2",
            self.gearbox_inertia_kg_m2,
            1e-5,
            1.0,
        )?;
        in_range("actuation_delay_ms", self.actuation_delay_ms, 0.0, 100.0)?;
        Ok(())
    }

    /// The preset's frame and pendulum with the overrides applied.
    pub fn bike_params(&self, preset: &LateralParams) -> LateralParams {
        let b = &self.bike;
        LateralParams {
            bike_mass_kg: b.bike_mass_kg.unwrap_or(preset.bike_mass_kg),
            bike_com_height_m: b.bike_com_height_m.unwrap_or(preset.bike_com_height_m),
            bike_roll_inertia_kg_m2: b
                .bike_roll_inertia_kg_m2
                .unwrap_or(preset.bike_roll_inertia_kg_m2),
            pendulum_mass_kg: b.pendulum_mass_kg.unwrap_or(preset.pendulum_mass_kg),
            pendulum_hinge_height_m: b
                .pendulum_hinge_height_m
                .unwrap_or(preset.pendulum_hinge_height_m),
            pendulum_length_m: b.pendulum_length_m.unwrap_or(preset.pendulum_length_m),
            pendulum_inertia_xx_kg_m2: b
                .pendulum_inertia_xx_kg_m2
                .unwrap_or(preset.pendulum_inertia_xx_kg_m2),
            pendulum_inertia_yy_kg_m2: b
                .pendulum_inertia_yy_kg_m2
                .unwrap_or(preset.pendulum_inertia_yy_kg_m2),
            pendulum_inertia_zz_kg_m2: b
                .pendulum_inertia_zz_kg_m2
                .unwrap_or(preset.pendulum_inertia_zz_kg_m2),
            gravity_m_s2: b.gravity_m_s2.unwrap_or(preset.gravity_m_s2),
        }
    }

    /// The preset's motor with the overrides applied (the supply is the preset's).
    pub fn motor_params(&self, preset: &MotorParams) -> MotorParams {
        let m = &self.motor;
        MotorParams {
            resistance_ohm: m.resistance_ohm.unwrap_or(preset.resistance_ohm),
            inductance_h: m.inductance_h.unwrap_or(preset.inductance_h),
            torque_constant_nm_per_a: m
                .torque_constant_nm_per_a
                .unwrap_or(preset.torque_constant_nm_per_a),
            voltage_limit_v: preset.voltage_limit_v,
        }
    }

    /// The rotation from the frame's axes to the IMU's: a vector `v` of the frame reads
    /// `R v` in the IMU's axes (`R = (Rz(yaw) Ry(pitch) Rx(roll))^T`).
    pub fn imu_rotation(&self) -> nalgebra::Matrix3<f64> {
        let [roll, pitch, yaw] = self.imu_mounting_deg.map(f64::to_radians);
        let mounting = nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::z_axis(), yaw)
            * nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::y_axis(), pitch)
            * nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::x_axis(), roll);
        mounting.inverse().into_inner()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err_text(text: &str) -> String {
        match PlantConfig::from_toml_str(text, "plant.toml") {
            Ok(p) => panic!("accepted a bad plant: {text} as {p:?}"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn nothing_given_is_the_model() {
        let plant = PlantConfig::from_toml_str("", "plant.toml").expect("the default");
        assert!(plant.is_model());
        let given = PlantConfig::from_toml_str("bike = { bike_mass_kg = 9.9 }", "p.toml")
            .expect("an override");
        assert!(!given.is_model());
    }

    #[test]
    fn a_wrong_key_or_value_is_named() {
        assert!(err_text("bike = { bike_mass = 9.9 }").contains("bike_mass"));
        assert!(err_text("motor_sign = 2").contains("motor_sign"));
        assert!(err_text("gyro_signs = [1, 0, 1]").contains("gyro_signs[1]"));
        assert!(err_text("bike = { pendulum_mass_kg = -1.0 }").contains("bike.pendulum_mass_kg"));
        assert!(err_text("gearbox_backlash_deg = 40.0").contains("gearbox_backlash_deg"));
        assert!(err_text("actuation_delay_ms = nan").contains("actuation_delay_ms"));
        assert!(err_text("friction = 1.0").contains("friction"));
    }

    #[test]
    fn the_overrides_replace_only_what_they_name() {
        let preset = standstill_dynamics::builtin_preset("small-bike-lateral").expect("a preset");
        let standstill_dynamics::BikeParams::Lateral(bike) = preset.bike else {
            panic!("lateral");
        };
        let plant = PlantConfig::from_toml_str(
            "bike = { bike_mass_kg = 9.9 }\nmotor = { torque_constant_nm_per_a = 4.95 }",
            "p.toml",
        )
        .expect("overrides");
        let params = plant.bike_params(&bike);
        assert_eq!(params.bike_mass_kg, 9.9);
        assert_eq!(
            LateralParams {
                bike_mass_kg: bike.bike_mass_kg,
                ..params
            },
            bike
        );
        let motor = plant.motor_params(&preset.motor);
        assert_eq!(motor.torque_constant_nm_per_a, 4.95);
        assert_eq!(motor.resistance_ohm, preset.motor.resistance_ohm);
    }

    /// The rotation is orthonormal, the identity with no offsets, and a pure roll
    /// offset turns the frame's +z towards the IMU's +y by its sine.
    #[test]
    fn the_mounting_rotation_turns_the_frame_into_the_imus_axes() {
        let level = PlantConfig::default().imu_rotation();
        assert_eq!(level, nalgebra::Matrix3::identity());
        let plant = PlantConfig {
            imu_mounting_deg: [3.0, -2.0, 10.0],
            ..PlantConfig::default()
        };
        let r = plant.imu_rotation();
        assert!((r.transpose() * r - nalgebra::Matrix3::identity()).norm() < 1e-12);
        assert!((r.determinant() - 1.0).abs() < 1e-12);
        let rolled = PlantConfig {
            imu_mounting_deg: [3.0, 0.0, 0.0],
            ..PlantConfig::default()
        }
        .imu_rotation();
        let up = rolled * nalgebra::Vector3::new(0.0, 0.0, 1.0);
        let s = 3f64.to_radians().sin();
        assert!((up - nalgebra::Vector3::new(0.0, s, 3f64.to_radians().cos())).norm() < 1e-12);
    }
}
