//! The driver's own file (`vesc.toml`): where the VESC and the IMU are, how the
//! encoder counts, which way the motor turns, and where the daemon's file is.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::VescError;

/// `vesc.toml`. Every key is named in an error.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VescConfig {
    /// The daemon's configuration file, whose `[ipc]` and `sensors.mode` the driver
    /// follows (default `/etc/standstill/standstilld.toml`).
    #[serde(default = "default_daemon_config")]
    pub daemon_config: PathBuf,
    /// The VESC's serial line (`/dev/ttyACM0`, `/dev/ttyS1`).
    pub serial_port: PathBuf,
    /// Its speed, baud (115200 by default; the telemetry reply is about 70 bytes, so
    /// at 115200 baud a poll takes about 7 ms: use 460800 or more for 500 Hz).
    #[serde(default = "default_baud")]
    pub baud: u32,
    /// The IMU's IIO device directory (`/sys/bus/iio/devices/iio:device0`).
    pub iio_device: PathBuf,
    /// Each IMU axis's sign against the body frame (x forward, y left, z up).
    #[serde(default = "default_signs")]
    pub imu_axis_signs: [f64; 3],
    /// Tachometer steps per turn of the pendulum: 6 x the motor's pole pairs x the
    /// gearbox ratio.
    pub counts_per_rev: u32,
    /// +1 when the tachometer counts up as the pendulum turns positive, -1 otherwise.
    #[serde(default = "one")]
    pub encoder_sign: f64,
    /// +1 when a positive duty drives the pendulum positive, -1 otherwise.
    #[serde(default = "one")]
    pub motor_sign: f64,
    /// The tachometer's count with the pendulum at its centre.
    #[serde(default)]
    pub encoder_zero_counts: i64,
    /// The motor's voltage limit, V: every command is clamped to it.
    pub voltage_limit_v: f64,
    /// A file whose first character is `1` while the bicycle's arming switch is closed
    /// (a GPIO's `value` in sysfs).
    pub arm_switch_file: PathBuf,
    /// Samples a second.
    #[serde(default = "default_rate")]
    pub rate_hz: f64,
    /// How long to wait for the VESC's reply, ms; a reply that does not come marks
    /// the sample with a motor fault.
    #[serde(default = "default_reply_timeout")]
    pub reply_timeout_ms: u64,
}

fn default_daemon_config() -> PathBuf {
    PathBuf::from("/etc/standstill/standstilld.toml")
}
fn default_baud() -> u32 {
    115_200
}
fn default_signs() -> [f64; 3] {
    [1.0; 3]
}
fn one() -> f64 {
    1.0
}
fn default_rate() -> f64 {
    500.0
}
fn default_reply_timeout() -> u64 {
    5
}

impl VescConfig {
    /// Reads and checks `path`; relative paths in it are the file's directory's.
    ///
    /// # Errors
    /// [`VescError::Config`] naming the file and the key.
    pub fn load(path: &Path) -> Result<Self, VescError> {
        let error = |key: &str, problem: String| VescError::Config {
            path: path.to_path_buf(),
            key: key.to_owned(),
            problem,
        };
        let text = std::fs::read_to_string(path).map_err(|e| error("(file)", e.to_string()))?;
        let mut config: Self = toml::from_str(&text).map_err(|e| {
            let key = e.message().split('`').nth(1).unwrap_or("(file)").to_owned();
            error(&key, e.message().to_owned())
        })?;
        let base = path.parent().unwrap_or(Path::new("."));
        for p in [
            &mut config.daemon_config,
            &mut config.serial_port,
            &mut config.iio_device,
            &mut config.arm_switch_file,
        ] {
            if p.is_relative() {
                *p = base.join(&*p);
            }
        }
        config
            .validate()
            .map_err(|(key, problem)| error(key, problem))?;
        Ok(config)
    }

    fn validate(&self) -> Result<(), (&'static str, String)> {
        if !crate::serial::BAUD_RATES.contains(&self.baud) {
            return Err((
                "baud",
                format!(
                    "{} is not one of {:?}",
                    self.baud,
                    crate::serial::BAUD_RATES
                ),
            ));
        }
        if self.counts_per_rev == 0 {
            return Err(("counts_per_rev", "must be positive".into()));
        }
        for (key, sign) in [
            ("encoder_sign", self.encoder_sign),
            ("motor_sign", self.motor_sign),
        ] {
            if sign != 1.0 && sign != -1.0 {
                return Err((key, format!("must be 1 or -1, not {sign}")));
            }
        }
        if self.imu_axis_signs.iter().any(|&s| s != 1.0 && s != -1.0) {
            return Err((
                "imu_axis_signs",
                format!("each must be 1 or -1, not {:?}", self.imu_axis_signs),
            ));
        }
        if !(self.voltage_limit_v.is_finite() && self.voltage_limit_v > 0.0) {
            return Err((
                "voltage_limit_v",
                format!("must be positive, not {}", self.voltage_limit_v),
            ));
        }
        if !(self.rate_hz.is_finite() && (10.0..=5000.0).contains(&self.rate_hz)) {
            return Err((
                "rate_hz",
                format!("must be within [10, 5000], not {}", self.rate_hz),
            ));
        }
        if !(1..=1000).contains(&self.reply_timeout_ms) {
            return Err((
                "reply_timeout_ms",
                format!("must be within [1, 1000], not {}", self.reply_timeout_ms),
            ));
        }
        Ok(())
    }
}
