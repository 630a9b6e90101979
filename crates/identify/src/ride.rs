//! A ride as the fit sees it: raw samples and the voltages the motor was given, on one
//! time axis in seconds.

use crate::IdentifyError;

/// One raw sample of the bike computer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RideSample {
    /// When the encoder and the current were read, s.
    pub t_s: f64,
    /// When the IMU sampled, s.
    pub imu_t_s: f64,
    /// The gyro's roll axis (body x), rad/s.
    pub gyro_x_rad_s: f64,
    /// The specific force along body y, m/s^2.
    pub accel_y_m_s2: f64,
    /// The encoder's pendulum angle, rad.
    pub pendulum_angle_rad: f64,
    /// The armature current, A.
    pub current_a: f64,
}

/// A motor command: from `t_s` on, `voltage_v` (0 when the motor is off).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VoltageStep {
    /// When it acts, s.
    pub t_s: f64,
    /// The voltage after saturation, V.
    pub voltage_v: f64,
    /// Whether the daemon was balancing (voltage mode): only then is the bicycle free,
    /// as the model has it, rather than held by a person.
    pub balancing: bool,
}

/// A recorded (or simulated) ride.
#[derive(Debug, Clone, PartialEq)]
pub struct Ride {
    /// Where it came from, for messages.
    pub name: String,
    /// The raw samples, in time order.
    pub samples: Vec<RideSample>,
    /// The commands, in time order.
    pub commands: Vec<VoltageStep>,
    /// The IMU's height above the ground line, m (`sensors.imu_height_m`).
    pub imu_height_m: f64,
    /// One encoder count, rad (the encoder's quantization).
    pub encoder_resolution_rad: f64,
}

impl Ride {
    /// Checks that the ride can be fitted: samples and commands in time order, finite.
    ///
    /// # Errors
    /// [`IdentifyError::Input`] naming the ride and what is wrong.
    pub fn validate(&self) -> Result<(), IdentifyError> {
        let bad = |reason: String| IdentifyError::input(format!("ride {}", self.name), reason);
        if self.samples.len() < 2 {
            return Err(bad(format!(
                "has {} raw samples; a ride needs raw sensors (`sensors.mode = \"raw\"`, the `/raw_samples` or `/raw` channel)",
                self.samples.len()
            )));
        }
        if self.commands.is_empty() {
            return Err(bad("has no motor command (`/command`)".into()));
        }
        if !(self.imu_height_m.is_finite() && self.imu_height_m >= 0.0) {
            return Err(bad(format!(
                "imu_height_m {} is not a height",
                self.imu_height_m
            )));
        }
        if !(self.encoder_resolution_rad.is_finite() && self.encoder_resolution_rad > 0.0) {
            return Err(bad(format!(
                "encoder resolution {} rad is not positive",
                self.encoder_resolution_rad
            )));
        }
        for (i, s) in self.samples.iter().enumerate() {
            let values = [
                s.t_s,
                s.imu_t_s,
                s.gyro_x_rad_s,
                s.accel_y_m_s2,
                s.pendulum_angle_rad,
                s.current_a,
            ];
            if values.iter().any(|v| !v.is_finite()) {
                return Err(bad(format!("sample {i} has a value that is not finite")));
            }
            if i > 0 && s.t_s <= self.samples[i - 1].t_s {
                return Err(bad(format!("sample {i} is not after the one before it")));
            }
        }
        for (i, c) in self.commands.iter().enumerate() {
            if !(c.t_s.is_finite() && c.voltage_v.is_finite()) {
                return Err(bad(format!("command {i} has a value that is not finite")));
            }
            if i > 0 && c.t_s < self.commands[i - 1].t_s {
                return Err(bad(format!("command {i} is before the one before it")));
            }
        }
        Ok(())
    }

    /// The index of the command acting at `t_s` (the last one at or before it).
    pub fn command_at(&self, t_s: f64) -> Option<usize> {
        let n = self.commands.partition_point(|c| c.t_s <= t_s);
        n.checked_sub(1)
    }

    /// The voltage acting at `t_s`: the newest command's, 0 before the first.
    pub fn voltage_at(&self, t_s: f64) -> f64 {
        self.command_at(t_s)
            .map_or(0.0, |i| self.commands[i].voltage_v)
    }

    /// The spans `[from, to)` of time during which the daemon was balancing.
    pub fn balancing_spans(&self) -> Vec<(f64, f64)> {
        let mut spans = Vec::new();
        let mut from = None;
        for c in &self.commands {
            match (from, c.balancing) {
                (None, true) => from = Some(c.t_s),
                (Some(f), false) => {
                    spans.push((f, c.t_s));
                    from = None;
                }
                _ => {}
            }
        }
        if let (Some(f), Some(last)) = (from, self.samples.last()) {
            spans.push((f, last.t_s));
        }
        spans
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ride() -> Ride {
        let sample = |t: f64| RideSample {
            t_s: t,
            imu_t_s: t,
            gyro_x_rad_s: 0.0,
            accel_y_m_s2: 0.0,
            pendulum_angle_rad: 0.0,
            current_a: 0.0,
        };
        Ride {
            name: "r".into(),
            samples: (0..10).map(|i| sample(i as f64 * 0.1)).collect(),
            commands: vec![
                VoltageStep {
                    t_s: 0.0,
                    voltage_v: 0.0,
                    balancing: false,
                },
                VoltageStep {
                    t_s: 0.2,
                    voltage_v: 1.0,
                    balancing: true,
                },
                VoltageStep {
                    t_s: 0.5,
                    voltage_v: 2.0,
                    balancing: true,
                },
                VoltageStep {
                    t_s: 0.7,
                    voltage_v: 0.0,
                    balancing: false,
                },
            ],
            imu_height_m: 0.5,
            encoder_resolution_rad: 1e-3,
        }
    }

    #[test]
    fn the_voltage_is_the_newest_commands_and_the_spans_are_the_balancing_ones() {
        let r = ride();
        assert_eq!(r.voltage_at(-1.0), 0.0);
        assert_eq!(r.voltage_at(0.2), 1.0);
        assert_eq!(r.voltage_at(0.69), 2.0);
        assert_eq!(r.balancing_spans(), vec![(0.2, 0.7)]);
        r.validate().expect("valid");
    }

    #[test]
    fn a_bad_ride_is_named_with_what_is_wrong() {
        let mut r = ride();
        r.samples[3].current_a = f64::NAN;
        assert!(
            r.validate()
                .expect_err("nan")
                .to_string()
                .contains("sample 3")
        );
        let mut r = ride();
        r.samples[4].t_s = 0.0;
        assert!(
            r.validate()
                .expect_err("order")
                .to_string()
                .contains("sample 4 is not after")
        );
        let mut r = ride();
        r.imu_height_m = -1.0;
        assert!(
            r.validate()
                .expect_err("height")
                .to_string()
                .contains("imu_height_m")
        );
        let mut r = ride();
        r.commands.clear();
        assert!(
            r.validate()
                .expect_err("none")
                .to_string()
                .contains("/command")
        );
    }
}
