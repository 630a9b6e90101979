//! The daemon's configuration: one TOML file (example: `deploy/standstilld.toml`).
//!
//! The whole file's schema lives here, beside the controller it configures, so that
//! every reader of a configuration (the daemon, `standstilld check`, the wheel's
//! `replay`) parses it the same way and rejects the same mistakes. The sections that
//! only the daemon acts on (`ipc`, `log`, `realtime`, `sim`) are plain data here.
//!
//! Every section has defaults, so an empty file is the default configuration; every
//! key that is given is checked. Unknown keys are rejected by the parser (the message
//! names the key and the line), values out of range by [`Config::validate`] (the
//! message names the dotted key and the bound). `check` and `run` both go through
//! [`Config::load`], so they report the same errors.

use serde::{Deserialize, Serialize};
use standstill_control::bryson_weights;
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
    /// Shared-memory service names.
    pub ipc: IpcConfig,
    /// The MCAP log.
    pub log: LogConfig,
    /// Real-time settings of the control thread.
    pub realtime: RealtimeConfig,
    /// What the driver measures, and how the daemon estimates the state from it.
    pub sensors: SensorsConfig,
    /// The simulated motor driver (`standstilld sim`).
    pub sim: SimConfig,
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

/// The daemon's state estimator in raw mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EstimatorKind {
    /// A steady-state Kalman filter on the linear model with a gyro-bias state.
    Kalman,
    /// Roll from a complementary filter of gyro and accelerometer, the pendulum rate
    /// from the encoder's difference, the current measured or from the motor model.
    Complementary,
}

impl EstimatorKind {
    /// `kalman` or `complementary`, as the configuration spells it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Kalman => "kalman",
            Self::Complementary => "complementary",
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
    /// The estimator of raw mode: `kalman` or `complementary`.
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
    /// Time constant of the complementary filter's crossover, s (long: the
    /// accelerometer also feels the roll acceleration the pendulum causes, and a short
    /// one feeds that back into the loop; the design checks the whole loop).
    pub complementary_time_constant_s: f64,
    /// The Kalman filter's trust in the model: RMS of the unmodelled roll
    /// acceleration (wind, a hand, model error), rad/s^2.
    pub model_roll_acc_noise_rad_s2: f64,
    /// The same for the pendulum's acceleration (friction, cogging), rad/s^2.
    pub model_pendulum_acc_noise_rad_s2: f64,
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
            complementary_time_constant_s: 2.0,
            model_roll_acc_noise_rad_s2: 1.0,
            model_pendulum_acc_noise_rad_s2: 5.0,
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

/// Shared-memory service names.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IpcConfig {
    /// Prefix of the iceoryx2 service names (`<prefix>/sensor`, `<prefix>/command`).
    pub service_prefix: String,
}

impl Default for IpcConfig {
    fn default() -> Self {
        Self {
            service_prefix: "standstill".to_owned(),
        }
    }
}

/// The MCAP log.
///
/// Two modes. By default (`path` absent) `run` writes into the directory `dir`, one new
/// file per run named by its wall-clock start in UTC
/// (`standstilld-20261216T221530Z-<pid>.mcap`), rotated to a new file when it exceeds
/// `max_file_bytes` or spans `max_age_s`, and the oldest `standstilld-*.mcap` files
/// of `dir` are deleted while the directory holds more than `retention_bytes`. When
/// `path` is given (`run --log PATH`, the demo, the tests), `run` writes that one file
/// and nothing else: no rotation, no retention, `dir` is not used. Either way a log is
/// never overwritten: an existing `path` is refused at start-up.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LogConfig {
    /// One explicit log file (relative to the working directory); when given, `dir`
    /// and the rotation keys do not apply. It must not exist.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub path: Option<PathBuf>,
    /// The directory of the rotated logs (relative to the working directory; created
    /// when missing).
    pub dir: PathBuf,
    /// Rotate to a new file once the current one holds more than this, bytes.
    pub max_file_bytes: u64,
    /// Rotate to a new file once the current one spans this much log time, s.
    pub max_age_s: f64,
    /// After opening a file, delete the oldest `standstilld-*.mcap` files of `dir`
    /// until they total at most this, bytes (the file being written is never deleted);
    /// 0 keeps everything.
    pub retention_bytes: u64,
    /// `chunk`: `fdatasync` every closed chunk (about once a second); `never`: only at
    /// the end of a file.
    pub fsync: standstill_log::FsyncPolicy,
    /// Capacity of the queue from the loop to the logger thread, records.
    pub queue_capacity: usize,
    /// Draw the bicycle on `/scene` (`foxglove.SceneUpdate`, at most 100 Hz) for
    /// Foxglove's 3D panel; `false` leaves the channel out, for a smaller log
    /// (`BENCHMARKS.md` has the sizes).
    pub scene: bool,
}

/// Smallest `log.max_file_bytes`: a few chunks, so that a file is more than its start-up
/// event.
pub const MIN_LOG_FILE_BYTES: u64 = 64 * 1024;

impl Default for LogConfig {
    fn default() -> Self {
        Self {
            path: None,
            dir: PathBuf::from("logs"),
            // About 20 min at 100 Hz in raw mode with the scene (~570 bytes per tick,
            // BENCHMARKS.md), about 27 min without it (~410 bytes per tick).
            max_file_bytes: 64 * 1024 * 1024,
            max_age_s: 3600.0,
            retention_bytes: 4 * 1024 * 1024 * 1024,
            fsync: standstill_log::FsyncPolicy::Chunk,
            queue_capacity: 8192,
            scene: true,
        }
    }
}

/// Whether the real-time settings are a condition of running.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RealtimeMode {
    /// Every setting asked for (`mlockall`, `SCHED_FIFO`, CPU pinning) must succeed, or
    /// `run` exits with the reason before it commands anything: the choice for a bike.
    Required,
    /// A setting that fails is reported once, and the loop runs without it: the choice
    /// for a development machine without the privileges.
    #[default]
    BestEffort,
}

/// Real-time settings of the control thread.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RealtimeConfig {
    /// `required` or `best-effort` (see [`RealtimeMode`]).
    pub mode: RealtimeMode,
    /// `SCHED_FIFO` priority (1 to 99); 0 keeps the normal scheduler.
    pub priority: u32,
    /// CPU to pin the control thread to; none leaves it free.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cpu: Option<usize>,
    /// Lock all memory (`mlockall`) so that the loop never page-faults.
    pub mlock: bool,
}

impl Default for RealtimeConfig {
    fn default() -> Self {
        Self {
            mode: RealtimeMode::BestEffort,
            priority: 80,
            cpu: None,
            mlock: true,
        }
    }
}

/// The simulated motor driver.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    /// Integration step of the plant (RK4, input held over the step), s.
    pub step_s: f64,
    /// Rate at which the simulator publishes sensor samples, Hz (at most 1/step_s).
    pub sensor_rate_hz: f64,
    /// The simulator zeroes the motor when no command has arrived for this long, s.
    pub dead_man_s: f64,
    /// Roll rate of the push the bicycle gets when it is let go, deg/s.
    pub initial_roll_rate_deg_s: f64,
    /// The simulated arming switch is closed (`STATUS_ARM_SWITCH` set), except during
    /// a `switch@T:D` fault.
    pub arm_switch: bool,
    /// Raw mode: the gyro's bias at the start, deg/s (a BMI088 is within +-1 deg/s);
    /// it then drifts as `sensors.gyro_bias_walk_deg_s_rt_s` says.
    pub gyro_bias_deg_s: f64,
    /// Raw mode: every noise figure of `[sensors]` multiplied by this (1 = the
    /// datasheet's; the benchmarks also run 3).
    pub noise_scale: f64,
    /// Raw mode: offset of the current sense, A.
    pub current_offset_a: f64,
    /// Raw mode: how old the measurements are when the sample is published, ms.
    pub sensor_delay_ms: f64,
    /// Raw mode: the IMU's sampling instant varies uniformly by up to this, us.
    pub sensor_jitter_us: f64,
    /// Seed of the noise (the same seed, the same noise).
    pub seed: u64,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            step_s: 0.001,
            sensor_rate_hz: 1000.0,
            dead_man_s: 0.05,
            initial_roll_rate_deg_s: 10.0,
            arm_switch: true,
            gyro_bias_deg_s: 0.5,
            noise_scale: 1.0,
            current_offset_a: 0.02,
            sensor_delay_ms: 1.0,
            sensor_jitter_us: 50.0,
            seed: 1,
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
            ipc: IpcConfig::default(),
            log: LogConfig::default(),
            realtime: RealtimeConfig::default(),
            sensors: SensorsConfig::default(),
            sim: SimConfig::default(),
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
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ControllerError::ConfigIo {
            path: origin.clone(),
            source,
        })?;
        let config = Self::from_toml_str(&text, &origin)?;
        let base_dir = path
            .parent()
            .map(Path::to_path_buf)
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or_else(|| PathBuf::from("."));
        Ok(LoadedConfig {
            config,
            origin,
            base_dir,
        })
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

        let prefix = &self.ipc.service_prefix;
        if prefix.is_empty()
            || prefix.len() > 200
            || !prefix
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "/_-.".contains(c))
        {
            return Err(bad(
                "ipc.service_prefix",
                format!("`{prefix}` must be 1-200 characters of [A-Za-z0-9/_.-]"),
            ));
        }
        let log = &self.log;
        if log.path.as_ref().is_some_and(|p| p.as_os_str().is_empty()) {
            return Err(bad("log.path", "must not be empty".into()));
        }
        if log.dir.as_os_str().is_empty() {
            return Err(bad("log.dir", "must not be empty".into()));
        }
        if log.max_file_bytes < MIN_LOG_FILE_BYTES {
            return Err(bad(
                "log.max_file_bytes",
                format!(
                    "{} is below the minimum {MIN_LOG_FILE_BYTES}",
                    log.max_file_bytes
                ),
            ));
        }
        in_range("log.max_age_s", log.max_age_s, 1.0, 1e7)?;
        if log.retention_bytes != 0 && log.retention_bytes < log.max_file_bytes {
            return Err(bad(
                "log.retention_bytes",
                format!(
                    "{} is below log.max_file_bytes ({}); give at least that, or 0 to keep everything",
                    log.retention_bytes, log.max_file_bytes
                ),
            ));
        }
        if !(16..=1 << 22).contains(&self.log.queue_capacity) {
            return Err(bad(
                "log.queue_capacity",
                format!("{} is outside [16, 4194304]", self.log.queue_capacity),
            ));
        }
        if self.realtime.priority > 99 {
            return Err(bad(
                "realtime.priority",
                format!("{} is outside [0, 99]", self.realtime.priority),
            ));
        }
        if let Some(cpu) = self.realtime.cpu
            && cpu >= 1024
        {
            return Err(bad("realtime.cpu", format!("{cpu} is not a CPU number")));
        }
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
            "sensors.complementary_time_constant_s",
            n.complementary_time_constant_s,
            0.01,
            100.0,
        )?;
        in_range(
            "sensors.model_roll_acc_noise_rad_s2",
            n.model_roll_acc_noise_rad_s2,
            1e-6,
            1e4,
        )?;
        in_range(
            "sensors.model_pendulum_acc_noise_rad_s2",
            n.model_pendulum_acc_noise_rad_s2,
            1e-6,
            1e5,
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
        let s = &self.sim;
        in_range("sim.step_s", s.step_s, 1e-5, 0.01)?;
        in_range("sim.sensor_rate_hz", s.sensor_rate_hz, 1.0, 1.0 / s.step_s)?;
        in_range("sim.dead_man_s", s.dead_man_s, 0.001, 10.0)?;
        in_range(
            "sim.initial_roll_rate_deg_s",
            s.initial_roll_rate_deg_s,
            -500.0,
            500.0,
        )?;
        in_range("sim.gyro_bias_deg_s", s.gyro_bias_deg_s, -100.0, 100.0)?;
        in_range("sim.noise_scale", s.noise_scale, 0.0, 100.0)?;
        in_range("sim.current_offset_a", s.current_offset_a, -10.0, 10.0)?;
        in_range("sim.sensor_delay_ms", s.sensor_delay_ms, 0.0, 100.0)?;
        in_range("sim.sensor_jitter_us", s.sensor_jitter_us, 0.0, 10_000.0)?;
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
    fn the_shipped_example_is_the_default_but_requires_real_time_and_raw_sensors() {
        // deploy/standstilld.toml spells out every default, so that the file documents
        // what an empty configuration means, except two deliberate choices for the
        // bike: real time is required there, and the daemon estimates from raw sensors.
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../deploy/standstilld.toml");
        let loaded = Config::load(Some(Path::new(path))).expect("the example config loads");
        assert_eq!(loaded.config.realtime.mode, RealtimeMode::Required);
        assert_eq!(loaded.config.sensors.mode, SensorMode::Raw);
        let mut expected = Config::default();
        expected.realtime.mode = RealtimeMode::Required;
        expected.sensors.mode = SensorMode::Raw;
        assert_eq!(loaded.config, expected);
        let e = err_text("[realtime]\nmode = \"sometimes\"");
        assert!(e.contains("sometimes") && e.contains("best-effort"), "{e}");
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
            ("[ipc]\nservice_prefix = \"a b\"", "ipc.service_prefix"),
            ("[realtime]\npriority = 120", "realtime.priority"),
            ("[sim]\nsensor_rate_hz = 5000.0", "sim.sensor_rate_hz"),
            ("[log]\npath = \"\"", "log.path"),
            ("[log]\ndir = \"\"", "log.dir"),
            ("[log]\nmax_file_bytes = 1000", "log.max_file_bytes"),
            ("[log]\nmax_age_s = 0.0", "log.max_age_s"),
            (
                "[log]\nmax_file_bytes = 1000000\nretention_bytes = 999999",
                "log.retention_bytes",
            ),
        ];
        for (text, key) in cases {
            let e = err_text(text);
            assert!(e.contains(&format!("`{key}`")), "{text}: {e}");
        }
    }

    #[test]
    fn the_log_keys_parse() {
        let c = Config::from_toml_str(
            "[log]\npath = \"one.mcap\"\nfsync = \"never\"\nretention_bytes = 0\n",
            "t.toml",
        )
        .expect("valid");
        assert_eq!(c.log.path.as_deref(), Some(Path::new("one.mcap")));
        assert_eq!(c.log.fsync, standstill_log::FsyncPolicy::Never);
        assert_eq!(c.log.retention_bytes, 0);
        let e = err_text("[log]\nfsync = \"always\"");
        assert!(e.contains("always") && e.contains("chunk"), "{e}");
        // A configuration written back (the demo does) reads back the same.
        let text = toml::to_string(&c).expect("serializes");
        assert_eq!(Config::from_toml_str(&text, "back.toml").expect("valid"), c);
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
