//! The controller's configuration: the sections of the daemon's TOML file (example:
//! `deploy/standstilld.toml`) that decide what the motor does: the preset, the rate,
//! the law and its gains, the MPC, the limits, arming and the sensors.
//!
//! The schema lives here, beside the controller it configures, so that every reader
//! of a configuration (the daemon, `standstilld check`, the wheel's `replay`) parses
//! it the same way and rejects the same mistakes. The sections only the daemon acts
//! on ([`DAEMON_SECTIONS`]: `ipc`, `log`, `realtime`, `sim`) are the daemon's own
//! (`standstill-daemon`'s `config` module); this parser accepts them unread.
//!
//! Every section has defaults, so an empty file is the default configuration; every
//! key that is given is checked. Unknown keys are rejected by the parser (the message
//! names the key and the line), values out of range by [`Config::validate`] (the
//! message names the dotted key and the bound). `check` and `run` both go through
//! [`Config::load`], so they report the same errors.

use serde::de::IgnoredAny;
use serde::{Deserialize, Serialize};
use standstill_control::digital::bryson_weights;
use std::path::{Path, PathBuf};

use crate::ControllerError;

/// The whole configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    /// A built-in preset name (`small-bike-lateral`) or the path of a preset file
    /// (ending in `.toml`, relative to the configuration file).
    pub preset: String,
    /// Control-loop rate, Hz (1 to 1000). The gains are synthesized for this rate.
    pub rate_hz: f64,
    /// The law that proposes the voltage while balancing: `dlqr` (`V = -K x`, the
    /// default) or `mpc` (the model-predictive controller of `[mpc]`, with the DLQR
    /// law as its fallback in any tick its solve fails or overruns its budget).
    pub controller: ControllerKind,
    /// How the gains are obtained.
    pub gains: GainsConfig,
    /// The model-predictive controller (`controller = "mpc"`).
    pub mpc: MpcConfig,
    /// Safety limits.
    pub limits: LimitsConfig,
    /// How a person arms the controller.
    pub arming: ArmingConfig,
    /// What the driver measures, and how the daemon estimates the state from it.
    pub sensors: SensorsConfig,
    // The daemon's own sections ([`DAEMON_SECTIONS`]): accepted whatever they hold and
    // left to the daemon, which parses and checks them from the same text.
    #[serde(rename = "ipc", skip_serializing)]
    daemon_ipc: Unread,
    #[serde(rename = "log", skip_serializing)]
    daemon_log: Unread,
    #[serde(rename = "realtime", skip_serializing)]
    daemon_realtime: Unread,
    #[serde(rename = "sim", skip_serializing)]
    daemon_sim: Unread,
}

/// The sections of a configuration file that only the daemon reads (its transport,
/// its log, its real-time set-up, its simulated driver): this parser accepts them
/// without looking inside, so that a daemon's file configures the controller
/// anywhere (the wheel's replay, `standstilld check`); `standstill-daemon` parses and
/// checks them.
pub const DAEMON_SECTIONS: [&str; 4] = ["ipc", "log", "realtime", "sim"];

/// A section this parser accepts without reading it (any value; all are equal).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
struct Unread;

impl<'de> Deserialize<'de> for Unread {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        IgnoredAny::deserialize(deserializer).map(|_| Unread)
    }
}

/// The law that sets the voltage while balancing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerKind {
    /// The digital LQR `V = -K x`, saturated: allocation-free, a few ns a tick.
    #[default]
    Dlqr,
    /// The linear MPC of `[mpc]` (clarabel), solved by the daemon's loop each
    /// balancing tick; the DLQR law acts in any tick whose solve fails, gives a
    /// non-finite voltage or overruns `mpc.budget_ms`.
    Mpc,
}

impl ControllerKind {
    /// `dlqr` or `mpc`, as the configuration spells it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Dlqr => "dlqr",
            Self::Mpc => "mpc",
        }
    }
}

/// The model-predictive controller: a horizon of predicted ticks on the same discrete
/// plant as the DLQR, the motor's voltage limit as its input box, an optional box on
/// the pendulum angle, and the DLQR's Riccati solution as its terminal weight (so
/// that, no limit active, it commands exactly `-K x`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MpcConfig {
    /// Predicted ticks `N` (1 to 1000).
    pub horizon: usize,
    /// The time a tick's solve may take, ms (0 to the loop's period): a solve that
    /// takes longer is not used (the DLQR law acts, and the record says why). The
    /// solve is not interrupted; the budget decides only whether its result is used.
    pub budget_ms: f64,
    /// Diagonal of the state weight `Q` (as `gains.q_diag`); absent: `gains.q_diag`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub q_diag: Option<[f64; 5]>,
    /// Input weight `R` (as `gains.r`); absent: `gains.r`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub r: Option<f64>,
    /// A box `|pendulum angle| <= this` on every predicted tick, deg (at most
    /// `limits.max_pendulum_angle_deg`); absent: no state box, only the voltage limit.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_pendulum_angle_deg: Option<f64>,
    /// Iteration cap of the interior-point solver (1 to 1000).
    pub max_iterations: u32,
}

impl Default for MpcConfig {
    fn default() -> Self {
        Self {
            horizon: 50,
            budget_ms: 3.0,
            q_diag: None,
            r: None,
            max_pendulum_angle_deg: None,
            max_iterations: 100,
        }
    }
}

impl MpcConfig {
    /// The weights the MPC uses: its own, else the DLQR's (`gains`); `None` when
    /// neither gives them (explicit gains `k` and no `mpc.q_diag`/`mpc.r`).
    pub fn weights(&self, gains: &GainsConfig) -> Option<([f64; 5], f64)> {
        Some((self.q_diag.or(gains.q_diag)?, self.r.or(gains.r)?))
    }
}

/// Which sample the driver sends and the daemon reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SensorMode {
    /// The exact state (`SensorSample` on `<prefix>/sensor`): the simulator's ideal
    /// mode, or a driver that estimates on its own.
    Ideal,
    /// Raw measurements (`RawSensorSample` on `<prefix>/raw`): gyro, accelerometer,
    /// encoder, current; the daemon estimates the state.
    Raw,
}

impl SensorMode {
    /// `ideal` or `raw`, as the configuration spells it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Ideal => "ideal",
            Self::Raw => "raw",
        }
    }
}

/// The daemon's state estimator in raw mode. There is one: the complementary filter
/// the project had was removed (it wobbled the bicycle by 1.7 deg RMS at rest, because
/// the encoder's difference fed its quantization into the gain's pendulum-rate term and
/// any filter on it destabilized the loop; see `docs/estimator.md`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EstimatorKind {
    /// An extended Kalman filter on the motor model, with the gyro's bias and the
    /// current sense's offset as states, on every sample.
    Kalman,
}

impl EstimatorKind {
    /// `kalman`, as the configuration spells it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Kalman => "kalman",
        }
    }
}

/// The sensors a bike computer has, and the estimator. The figures default to a
/// common MEMS IMU (Bosch BMI088: gyro noise 0.014 deg/s/sqrt(Hz), accelerometer 175
/// ug/sqrt(Hz) at its +-6 g range, gyro +-2000 deg/s), a 1024-line quadrature encoder
/// on the pendulum and a shunt current sense; the estimator assumes the same figures
/// the simulator draws from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorsConfig {
    /// `ideal` (exact state) or `raw` (measurements and the estimator).
    pub mode: SensorMode,
    /// The estimator of raw mode: `kalman` (the only one).
    pub estimator: EstimatorKind,
    /// Height of the IMU above the ground line, on the frame's centre plane, m.
    pub imu_height_m: f64,
    /// Gyro white-noise density, deg/s/sqrt(Hz).
    pub gyro_noise_density_deg_s_rt_hz: f64,
    /// Gyro bias random walk, deg/s/sqrt(s) (the estimator's bias model).
    pub gyro_bias_walk_deg_s_rt_s: f64,
    /// Gyro full-scale range, deg/s; a reading at or beyond it is saturated.
    pub gyro_range_deg_s: f64,
    /// Accelerometer white-noise density, micro-g/sqrt(Hz).
    pub accel_noise_density_ug_rt_hz: f64,
    /// Accelerometer full-scale range, g.
    pub accel_range_g: f64,
    /// Lines of the pendulum's quadrature encoder (4 counts a line).
    pub encoder_lines: u32,
    /// The driver measures the motor current.
    pub current_measured: bool,
    /// RMS noise of the current sense, A.
    pub current_noise_a: f64,
    /// The driver's sample rate, Hz: the noise of one sample is for it (the
    /// estimator uses every sample).
    pub sample_rate_hz: f64,
    /// The Kalman filter's trust in the model: the density of the unmodelled roll
    /// acceleration (wind, a hand, model error), rad/s^2/sqrt(Hz). A push is no part
    /// of it: the filter detects pushes (`push_gate_sigma`).
    pub model_roll_acc_noise_rad_s2_rt_hz: f64,
    /// The same for the pendulum's acceleration (friction, cogging), rad/s^2/sqrt(Hz).
    pub model_pendulum_acc_noise_rad_s2_rt_hz: f64,
    /// The filter's trust in the motor's law from the commanded voltage to the torque,
    /// N m/sqrt(s): larger, it takes the torque more from the current sense and less
    /// from the command, which is what keeps the loop's margins at the plant input (a
    /// driver or supply a few percent off) at the cost of a busier motor at rest.
    pub model_torque_noise_nm_rt_s: f64,
    /// The current sense's offset random walk, A/sqrt(s) (the filter estimates the
    /// offset).
    pub current_offset_walk_a_rt_s: f64,
    /// The standard deviation of the gyro's bias before the first sample, deg/s.
    pub initial_gyro_bias_deg_s: f64,
    /// The standard deviation of the current sense's offset before the first sample, A.
    pub initial_current_offset_a: f64,
    /// A gyro innovation beyond this many of its standard deviations is a push; an
    /// encoder's beyond it widens the angle's covariance by a count's.
    pub push_gate_sigma: f64,
    /// The standard deviation of a push's change of roll rate, deg/s: what the filter
    /// adds to the rates' covariance when it detects one.
    pub push_roll_rate_deg_s: f64,
    /// Arming waits until the standard deviations of the gyro bias's and the current
    /// offset's estimates have each come within this factor of their steady-state
    /// values (the filter's covariance has settled) or below the good-enough values
    /// that follow, and the averaged innovation is within twice its expected value.
    pub arm_settled_ratio: f64,
    /// A gyro bias's standard deviation that is good enough to arm whether or not it
    /// has settled, deg/s.
    pub arm_gyro_bias_std_deg_s: f64,
    /// A current offset's standard deviation that is good enough to arm whether or not
    /// it has settled, A.
    pub arm_current_offset_std_a: f64,
    /// The estimator's innovation fault: the normalized innovation squared, averaged
    /// over `innovation_window_s`, above this many times its expected value (the number
    /// of measurements) latches the safe state.
    pub innovation_limit: f64,
    /// Averaging time of the innovation check, s.
    pub innovation_window_s: f64,
    /// Samples in a row with every IMU reading bit-for-bit unchanged that mean a stuck
    /// IMU (a live MEMS sensor's noise never repeats exactly).
    pub imu_stuck_samples: u32,
}

impl Default for SensorsConfig {
    fn default() -> Self {
        Self {
            mode: SensorMode::Ideal,
            estimator: EstimatorKind::Kalman,
            imu_height_m: 0.5,
            gyro_noise_density_deg_s_rt_hz: 0.014,
            gyro_bias_walk_deg_s_rt_s: 0.01,
            gyro_range_deg_s: 2000.0,
            accel_noise_density_ug_rt_hz: 175.0,
            accel_range_g: 6.0,
            encoder_lines: 1024,
            current_measured: true,
            current_noise_a: 0.01,
            sample_rate_hz: 1000.0,
            model_roll_acc_noise_rad_s2_rt_hz: 0.0003,
            model_pendulum_acc_noise_rad_s2_rt_hz: 0.0003,
            model_torque_noise_nm_rt_s: 0.001,
            current_offset_walk_a_rt_s: 1e-4,
            initial_gyro_bias_deg_s: 1.0,
            initial_current_offset_a: 0.05,
            push_gate_sigma: 6.0,
            push_roll_rate_deg_s: 30.0,
            arm_settled_ratio: 1.5,
            arm_gyro_bias_std_deg_s: 0.02,
            arm_current_offset_std_a: 0.002,
            innovation_limit: 10.0,
            innovation_window_s: 0.5,
            imu_stuck_samples: 5,
        }
    }
}

/// How the gains are obtained: LQR weights, or an explicit gain row.
///
/// The default weights follow Bryson's rule, `Q_ii = 1 / x_i,max^2` and
/// `R = 1 / V_max^2`, from the largest deviations we accept while recovering from a
/// 10 deg/s push (see [`BRYSON_MAX_DEVIATIONS`]). These apply when the `[gains]`
/// section is absent; a `[gains]` section must give its own.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GainsConfig {
    /// Diagonal of the state weight `Q` for `[roll, roll_rate, pendulum_angle,
    /// pendulum_rate, motor_torque]` (SI units: rad, rad/s, rad, rad/s, N m).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub q_diag: Option<[f64; 5]>,
    /// Input weight `R` on the voltage (1/V^2).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub r: Option<f64>,
    /// An explicit gain row `K` (V per state unit); when given, `q_diag` and `r` must
    /// not be. The control law is `V = -K x`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub k: Option<[f64; 5]>,
}

/// The largest deviations the default weights are derived from (Bryson's rule):
/// roll 2 deg, roll rate 20 deg/s (twice the push), pendulum angle 30 deg, pendulum
/// rate 300 deg/s (the paper's peak is near 330 deg/s), motor torque 6 N m (the paper's
/// torque limit), and the voltage limit 30 V.
pub const BRYSON_MAX_DEVIATIONS: ([f64; 5], f64) = (
    [
        2.0 * DEG,
        20.0 * DEG,
        30.0 * DEG,
        300.0 * DEG,
        6.0, // N m
    ],
    30.0, // V
);

const DEG: f64 = std::f64::consts::PI / 180.0;

impl Default for GainsConfig {
    fn default() -> Self {
        let (maxima, voltage) = BRYSON_MAX_DEVIATIONS;
        let (q, r) = bryson_weights(&maxima, &[voltage])
            .expect("the built-in maxima are positive and finite");
        Self {
            q_diag: q.try_into().ok(),
            r: r.first().copied(),
            k: None,
        }
    }
}

/// Safety limits (see [`crate::step()`] for the state machine that applies them).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LimitsConfig {
    /// Largest |roll| before the controller gives up, deg.
    pub max_roll_deg: f64,
    /// Largest |pendulum angle| (the arm's mechanical stops), deg.
    pub max_pendulum_angle_deg: f64,
    /// Largest plausible |roll rate|; beyond is a sensor fault, deg/s.
    pub max_roll_rate_deg_s: f64,
    /// Largest plausible |pendulum rate|; beyond is a sensor fault, deg/s.
    pub max_pendulum_rate_deg_s: f64,
    /// Largest plausible |motor current|; beyond is a sensor fault, A.
    pub max_motor_current_a: f64,
    /// The oldest the newest sample may be, by its own `CLOCK_MONOTONIC` stamp against
    /// the tick's time (the driver and the daemon share the clock), ms; older is a
    /// stale-sensor fault, whatever the sequence number does.
    pub max_sample_age_ms: f64,
    /// Consecutive new samples with bit-identical values that are tolerated; one more
    /// is a frozen-sensor fault.
    pub frozen_ticks: u32,
    /// Consecutive ticks that overran their deadline before the safe state is entered.
    pub max_consecutive_overruns: u32,
    /// |roll| below which the bicycle counts as near upright: the engage envelope an
    /// arm request must be in, deg.
    pub upright_roll_deg: f64,
    /// |roll rate| below which the bicycle counts as held still, deg/s.
    pub upright_roll_rate_deg_s: f64,
}

impl Default for LimitsConfig {
    fn default() -> Self {
        Self {
            max_roll_deg: 15.0,
            max_pendulum_angle_deg: 90.0,
            max_roll_rate_deg_s: 500.0,
            max_pendulum_rate_deg_s: 3000.0,
            max_motor_current_a: 20.0,
            max_sample_age_ms: 50.0,
            frozen_ticks: 10,
            max_consecutive_overruns: 5,
            upright_roll_deg: 2.0,
            upright_roll_rate_deg_s: 20.0,
        }
    }
}

/// How a person arms the controller: `standstilld arm` (over the daemon's arm service)
/// and, when required, the arming switch on the bicycle reported by the driver
/// (`STATUS_ARM_SWITCH`). Nothing engages without an arm request.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ArmingConfig {
    /// Engage only while the driver reports the switch closed; a switch that opens
    /// while balancing is a fault that latches the safe state.
    pub require_driver_switch: bool,
}

impl Default for ArmingConfig {
    fn default() -> Self {
        Self {
            require_driver_switch: true,
        }
    }
}

impl Default for Config {
    fn default() -> Self {
        Self {
            preset: "small-bike-lateral".to_owned(),
            rate_hz: 100.0,
            controller: ControllerKind::Dlqr,
            gains: GainsConfig::default(),
            mpc: MpcConfig::default(),
            limits: LimitsConfig::default(),
            arming: ArmingConfig::default(),
            sensors: SensorsConfig::default(),
            daemon_ipc: Unread,
            daemon_log: Unread,
            daemon_realtime: Unread,
            daemon_sim: Unread,
        }
    }
}

/// A configuration together with the file it came from (for messages and relative
/// paths).
#[derive(Debug, Clone, PartialEq)]
pub struct LoadedConfig {
    /// The values.
    pub config: Config,
    /// The file, or `<built-in default>`.
    pub origin: String,
    /// The directory relative paths in the file are taken from.
    pub base_dir: PathBuf,
}

impl LoadedConfig {
    /// The configuration in `text`, named `origin` in errors, with relative paths taken
    /// from the working directory.
    ///
    /// # Errors
    /// As [`Config::from_toml_str`].
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ControllerError> {
        Ok(Self {
            config: Config::from_toml_str(text, origin)?,
            origin: origin.to_owned(),
            base_dir: PathBuf::from("."),
        })
    }

    /// The configuration in `text`, the contents of the file `path` (whose directory
    /// the relative paths in it are taken from).
    ///
    /// # Errors
    /// As [`Config::from_toml_str`].
    pub fn from_text(text: &str, path: &Path) -> Result<Self, ControllerError> {
        let origin = path.display().to_string();
        let config = Config::from_toml_str(text, &origin)?;
        let base_dir = path
            .parent()
            .map(Path::to_path_buf)
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or_else(|| PathBuf::from("."));
        Ok(Self {
            config,
            origin,
            base_dir,
        })
    }
}

impl Config {
    /// Reads, parses and validates `path`; `None` gives the built-in default.
    ///
    /// # Errors
    /// [`ControllerError::ConfigIo`], [`ControllerError::ConfigParse`] (naming the unknown or
    /// mistyped key and its line) or [`ControllerError::ConfigValue`] (naming the key).
    pub fn load(path: Option<&Path>) -> Result<LoadedConfig, ControllerError> {
        let Some(path) = path else {
            let config = Config::default();
            let origin = "<built-in default>".to_owned();
            config.validate(&origin)?;
            return Ok(LoadedConfig {
                config,
                origin,
                base_dir: PathBuf::from("."),
            });
        };
        let text = std::fs::read_to_string(path).map_err(|source| ControllerError::ConfigIo {
            path: path.display().to_string(),
            source,
        })?;
        LoadedConfig::from_text(&text, path)
    }

    /// Parses and validates TOML text; `origin` names the file in errors.
    ///
    /// # Errors
    /// As [`Config::load`].
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ControllerError> {
        let config: Config =
            toml::from_str(text).map_err(|source| ControllerError::ConfigParse {
                path: origin.to_owned(),
                source,
            })?;
        config.validate(origin)?;
        Ok(config)
    }

    /// Checks every value against its range and the sections against each other.
    ///
    /// # Errors
    /// [`ControllerError::ConfigValue`] naming the first offending key.
    pub fn validate(&self, origin: &str) -> Result<(), ControllerError> {
        let bad = |key: &str, reason: String| ControllerError::ConfigValue {
            path: origin.to_owned(),
            key: key.to_owned(),
            reason,
        };
        let in_range = |key: &str, v: f64, lo: f64, hi: f64| {
            if v.is_finite() && v >= lo && v <= hi {
                Ok(())
            } else {
                Err(bad(key, format!("{v} is outside [{lo}, {hi}]")))
            }
        };
        let positive = |key: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(bad(key, format!("{v} must be positive and finite")))
            }
        };
        if self.preset.trim().is_empty() {
            return Err(bad("preset", "must name a preset or a preset file".into()));
        }
        in_range("rate_hz", self.rate_hz, 1.0, 1000.0)?;

        let g = &self.gains;
        match (g.q_diag, g.r, g.k) {
            (Some(q), Some(r), None) => {
                for (i, qi) in q.iter().enumerate() {
                    if !(qi.is_finite() && *qi >= 0.0) {
                        return Err(bad(
                            "gains.q_diag",
                            format!("entry {i} is {qi}; Q must be positive semi-definite"),
                        ));
                    }
                }
                positive("gains.r", r)?;
            }
            (None, None, Some(k)) => {
                if let Some(i) = k.iter().position(|v| !v.is_finite()) {
                    return Err(bad("gains.k", format!("entry {i} is not finite")));
                }
            }
            (_, _, Some(_)) => {
                return Err(bad(
                    "gains.k",
                    "give either explicit gains `k` or the weights `q_diag` and `r`, not both"
                        .into(),
                ));
            }
            (Some(_), None, None) => {
                return Err(bad(
                    "gains.r",
                    "`q_diag` is given but `r` is missing".into(),
                ));
            }
            (None, Some(_), None) => {
                return Err(bad(
                    "gains.q_diag",
                    "`r` is given but `q_diag` is missing".into(),
                ));
            }
            (None, None, None) => {
                return Err(bad(
                    "gains",
                    "give either `k` or both `q_diag` and `r`".into(),
                ));
            }
        }

        let m = &self.mpc;
        if !(1..=1000).contains(&m.horizon) {
            return Err(bad(
                "mpc.horizon",
                format!("{} is outside [1, 1000]", m.horizon),
            ));
        }
        // Against the period only when the MPC runs: the default budget (3 ms) must not
        // make a DLQR configuration at 1 kHz invalid.
        let period_ms = 1e3 / self.rate_hz;
        in_range(
            "mpc.budget_ms",
            m.budget_ms,
            0.0,
            if self.controller == ControllerKind::Mpc {
                period_ms
            } else {
                f64::MAX
            },
        )?;
        if let Some(q) = m.q_diag
            && let Some(i) = q.iter().position(|qi| !(qi.is_finite() && *qi >= 0.0))
        {
            return Err(bad(
                "mpc.q_diag",
                format!("entry {i} is {}; Q must be positive semi-definite", q[i]),
            ));
        }
        if let Some(r) = m.r {
            positive("mpc.r", r)?;
        }
        if let Some(limit) = m.max_pendulum_angle_deg
            && !(limit.is_finite() && limit > 0.0 && limit <= self.limits.max_pendulum_angle_deg)
        {
            return Err(bad(
                "mpc.max_pendulum_angle_deg",
                format!(
                    "{limit} must be positive and at most limits.max_pendulum_angle_deg ({})",
                    self.limits.max_pendulum_angle_deg
                ),
            ));
        }
        if !(1..=1000).contains(&m.max_iterations) {
            return Err(bad(
                "mpc.max_iterations",
                format!("{} is outside [1, 1000]", m.max_iterations),
            ));
        }
        if self.controller == ControllerKind::Mpc && m.weights(&self.gains).is_none() {
            return Err(bad(
                if m.q_diag.is_none() { "mpc.q_diag" } else { "mpc.r" },
                "controller = \"mpc\" with explicit gains `k` needs the MPC's own weights `mpc.q_diag` and `mpc.r`".into(),
            ));
        }

        let l = &self.limits;
        in_range("limits.max_roll_deg", l.max_roll_deg, 0.1, 45.0)?;
        in_range(
            "limits.max_pendulum_angle_deg",
            l.max_pendulum_angle_deg,
            1.0,
            180.0,
        )?;
        positive("limits.max_roll_rate_deg_s", l.max_roll_rate_deg_s)?;
        positive("limits.max_pendulum_rate_deg_s", l.max_pendulum_rate_deg_s)?;
        positive("limits.max_motor_current_a", l.max_motor_current_a)?;
        in_range("limits.max_sample_age_ms", l.max_sample_age_ms, 1.0, 1000.0)?;
        if l.frozen_ticks < 2 || l.frozen_ticks > 10_000 {
            return Err(bad(
                "limits.frozen_ticks",
                format!("{} is outside [2, 10000]", l.frozen_ticks),
            ));
        }
        if l.max_consecutive_overruns == 0 {
            return Err(bad(
                "limits.max_consecutive_overruns",
                "must be at least 1".into(),
            ));
        }
        in_range(
            "limits.upright_roll_deg",
            l.upright_roll_deg,
            0.0,
            l.max_roll_deg,
        )?;
        positive("limits.upright_roll_rate_deg_s", l.upright_roll_rate_deg_s)?;

        let n = &self.sensors;
        in_range("sensors.imu_height_m", n.imu_height_m, 0.0, 3.0)?;
        in_range(
            "sensors.gyro_noise_density_deg_s_rt_hz",
            n.gyro_noise_density_deg_s_rt_hz,
            1e-6,
            10.0,
        )?;
        in_range(
            "sensors.gyro_bias_walk_deg_s_rt_s",
            n.gyro_bias_walk_deg_s_rt_s,
            1e-9,
            10.0,
        )?;
        in_range("sensors.gyro_range_deg_s", n.gyro_range_deg_s, 10.0, 1e5)?;
        in_range(
            "sensors.accel_noise_density_ug_rt_hz",
            n.accel_noise_density_ug_rt_hz,
            1e-3,
            1e5,
        )?;
        in_range("sensors.accel_range_g", n.accel_range_g, 1.5, 1000.0)?;
        if !(16..=1 << 24).contains(&n.encoder_lines) {
            return Err(bad(
                "sensors.encoder_lines",
                format!("{} is outside [16, 16777216]", n.encoder_lines),
            ));
        }
        in_range("sensors.current_noise_a", n.current_noise_a, 1e-6, 10.0)?;
        in_range(
            "sensors.sample_rate_hz",
            n.sample_rate_hz,
            self.rate_hz,
            1e5,
        )?;
        for (field, value, max) in [
            (
                "sensors.model_roll_acc_noise_rad_s2_rt_hz",
                n.model_roll_acc_noise_rad_s2_rt_hz,
                1e4,
            ),
            (
                "sensors.model_pendulum_acc_noise_rad_s2_rt_hz",
                n.model_pendulum_acc_noise_rad_s2_rt_hz,
                1e5,
            ),
            (
                "sensors.model_torque_noise_nm_rt_s",
                n.model_torque_noise_nm_rt_s,
                100.0,
            ),
            (
                "sensors.current_offset_walk_a_rt_s",
                n.current_offset_walk_a_rt_s,
                10.0,
            ),
            (
                "sensors.initial_gyro_bias_deg_s",
                n.initial_gyro_bias_deg_s,
                1e3,
            ),
            (
                "sensors.initial_current_offset_a",
                n.initial_current_offset_a,
                100.0,
            ),
            ("sensors.push_roll_rate_deg_s", n.push_roll_rate_deg_s, 1e4),
            (
                "sensors.arm_gyro_bias_std_deg_s",
                n.arm_gyro_bias_std_deg_s,
                100.0,
            ),
            (
                "sensors.arm_current_offset_std_a",
                n.arm_current_offset_std_a,
                10.0,
            ),
        ] {
            in_range(field, value, 1e-9, max)?;
        }
        in_range("sensors.push_gate_sigma", n.push_gate_sigma, 3.0, 1e3)?;
        in_range(
            "sensors.arm_settled_ratio",
            n.arm_settled_ratio,
            1.01,
            100.0,
        )?;
        in_range("sensors.innovation_limit", n.innovation_limit, 1.5, 1e6)?;
        in_range(
            "sensors.innovation_window_s",
            n.innovation_window_s,
            0.01,
            60.0,
        )?;
        if !(2..=10_000).contains(&n.imu_stuck_samples) {
            return Err(bad(
                "sensors.imu_stuck_samples",
                format!("{} is outside [2, 10000]", n.imu_stuck_samples),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err_text(text: &str) -> String {
        match Config::from_toml_str(text, "test.toml") {
            Ok(_) => panic!("accepted a bad config: {text}"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn an_empty_file_is_the_default() {
        let c = Config::from_toml_str("", "empty.toml").expect("empty config is valid");
        assert_eq!(c, Config::default());
    }

    #[test]
    fn the_shipped_example_is_the_default_but_on_raw_sensors() {
        // deploy/standstilld.toml spells out every default of the controller's sections,
        // except one deliberate choice for the bike: the daemon estimates from raw
        // sensors. (Its daemon sections are the daemon's to check.)
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../deploy/standstilld.toml");
        let loaded = Config::load(Some(Path::new(path))).expect("the example config loads");
        assert_eq!(loaded.config.sensors.mode, SensorMode::Raw);
        let mut expected = Config::default();
        expected.sensors.mode = SensorMode::Raw;
        assert_eq!(loaded.config, expected);
    }

    #[test]
    fn the_daemon_sections_are_accepted_unread_and_not_written_back() {
        let text = "[ipc]\nservice_prefix = \"x\"\n[log]\nanything = 1\n[realtime]\n[sim]\nstep_s = \"?\"\n";
        let c = Config::from_toml_str(text, "t.toml").expect("the daemon's sections pass");
        assert_eq!(c, Config::default());
        let back = toml::to_string(&c).expect("serializes");
        for section in DAEMON_SECTIONS {
            assert!(!back.contains(&format!("[{section}]")), "{back}");
        }
        // Anything else at the top level is still refused, with its name.
        let e = err_text("[simulator]\nstep_s = 0.001\n");
        assert!(e.contains("simulator"), "{e}");
    }

    #[test]
    fn the_paper_example_parses() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../deploy/standstilld-paper-weights.toml"
        );
        let loaded = Config::load(Some(Path::new(path))).expect("the paper config loads");
        let q = loaded.config.gains.q_diag.expect("weights given");
        assert_eq!(q[0], 5.9619e6);
        assert_eq!(loaded.config.gains.r, Some(2.2404));
    }

    #[test]
    fn the_default_weights_are_brysons_rule_of_the_stated_maxima() {
        let g = GainsConfig::default();
        let (q, r) = (g.q_diag.expect("default q"), g.r.expect("default r"));
        for (qi, xi) in q.iter().zip(BRYSON_MAX_DEVIATIONS.0) {
            assert!((qi * xi * xi - 1.0).abs() < 1e-12);
        }
        assert!((r * BRYSON_MAX_DEVIATIONS.1.powi(2) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn unknown_keys_are_named() {
        let e = err_text("rate_hz = 100.0\nrate_hertz = 5\n");
        assert!(e.contains("rate_hertz"), "{e}");
        assert!(e.contains("test.toml"), "{e}");
        let e = err_text("[limits]\nmax_rol_deg = 3.0\n");
        assert!(e.contains("max_rol_deg"), "{e}");
    }

    #[test]
    fn out_of_range_values_are_named() {
        let cases = [
            ("rate_hz = 5000.0", "rate_hz"),
            ("rate_hz = 0.0", "rate_hz"),
            (
                "[limits]\nmax_sample_age_ms = 0.0",
                "limits.max_sample_age_ms",
            ),
            ("[limits]\nmax_roll_deg = -1.0", "limits.max_roll_deg"),
            (
                "[gains]\nq_diag = [1.0, 1.0, -1.0, 1.0, 1.0]\nr = 1.0",
                "gains.q_diag",
            ),
            (
                "[gains]\nq_diag = [1.0, 1.0, 1.0, 1.0, 1.0]\nr = 0.0",
                "gains.r",
            ),
            (
                "[gains]\nq_diag = [1.0, 1.0, 1.0, 1.0, 1.0]\nr = 1.0\nk = [1.0, 1.0, 1.0, 1.0, 1.0]",
                "gains.k",
            ),
        ];
        for (text, key) in cases {
            let e = err_text(text);
            assert!(e.contains(&format!("`{key}`")), "{text}: {e}");
        }
    }

    #[test]
    fn the_controller_and_mpc_keys_parse_and_default() {
        let c = Config::default();
        assert_eq!(c.controller, ControllerKind::Dlqr);
        assert_eq!((c.mpc.horizon, c.mpc.budget_ms), (50, 3.0));
        // The MPC's weights default to the DLQR's.
        assert_eq!(
            c.mpc.weights(&c.gains),
            Some((c.gains.q_diag.expect("q"), c.gains.r.expect("r")))
        );
        let c = Config::from_toml_str(
            "controller = \"mpc\"\n[mpc]\nhorizon = 30\nbudget_ms = 1.5\nr = 0.5\nmax_pendulum_angle_deg = 60.0\n",
            "t.toml",
        )
        .expect("valid");
        assert_eq!(c.controller, ControllerKind::Mpc);
        assert_eq!(c.mpc.horizon, 30);
        assert_eq!(c.mpc.max_pendulum_angle_deg, Some(60.0));
        assert_eq!(c.mpc.weights(&c.gains).map(|w| w.1), Some(0.5));
        // Written back (the demo does), it reads back the same.
        let text = toml::to_string(&c).expect("serializes");
        assert_eq!(Config::from_toml_str(&text, "back.toml").expect("valid"), c);
        // An unknown controller names the key and the choices.
        let e = err_text("controller = \"pid\"");
        assert!(
            e.contains("controller") && e.contains("pid") && e.contains("mpc"),
            "{e}"
        );
        let cases = [
            ("[mpc]\nhorizon = 0", "mpc.horizon"),
            ("[mpc]\nhorizon = 5000", "mpc.horizon"),
            ("[mpc]\nbudget_ms = -1.0", "mpc.budget_ms"),
            // More than the 10 ms period at 100 Hz.
            (
                "controller = \"mpc\"\n[mpc]\nbudget_ms = 20.0",
                "mpc.budget_ms",
            ),
            (
                "controller = \"mpc\"\nrate_hz = 1000.0\n[mpc]\nbudget_ms = 3.0",
                "mpc.budget_ms",
            ),
            ("[mpc]\nr = 0.0", "mpc.r"),
            ("[mpc]\nq_diag = [1.0, 1.0, 1.0, -1.0, 1.0]", "mpc.q_diag"),
            (
                "[mpc]\nmax_pendulum_angle_deg = 120.0",
                "mpc.max_pendulum_angle_deg",
            ),
            ("[mpc]\nmax_iterations = 0", "mpc.max_iterations"),
            (
                "controller = \"mpc\"\n[gains]\nk = [1.0, 1.0, 1.0, 1.0, 1.0]",
                "mpc.q_diag",
            ),
        ];
        for (text, key) in cases {
            let e = err_text(text);
            assert!(e.contains(&format!("`{key}`")), "{text}: {e}");
        }
        let e = err_text("[mpc]\nhorizn = 5");
        assert!(e.contains("horizn"), "{e}");
        // The DLQR at 1 kHz with the MPC's default budget (3 ms, over the period) is
        // valid: the budget binds only the MPC.
        Config::from_toml_str("rate_hz = 1000.0", "t.toml").expect("valid at 1 kHz");
    }

    #[test]
    fn a_wrong_type_is_named() {
        let e = err_text("rate_hz = \"fast\"");
        assert!(e.contains("rate_hz"), "{e}");
    }
}
