//! The offline closed loop: the plant, the simulated sensors, the estimator and the
//! deployed step in one thread, without IPC or clocks, as fast as it computes and the
//! same every time. It is what the estimator's tests and the table of
//! `examples/estimator_table.rs` run; the daemon and the simulated driver run the same
//! pieces across two processes.
//!
//! Each tick (at `rate_hz`): the `sensor_chain` the simulated
//! driver uses samples the plant as it was `sim.sensor_delay_ms` earlier (the sample
//! the driver would have published last before the tick); the [`Controller`] the
//! daemon's loop runs makes the command of it (in raw mode through its estimator); the
//! plant is integrated with RK4 at `sim.step_s`, the voltage held. The bicycle is held upright and still
//! for `hold_s` (as a person holds it before arming: the estimator meanwhile learns the
//! gyro's bias), then armed; when the controller engages it is released with the
//! kick, as the simulated driver does.
//!
//! With `controller = "mpc"` the controller solves the MPC in the same ticks as in the
//! daemon's loop. There is no real time here ([`NoClock`]): every solve counts as
//! within its budget (a solve that fails still falls back to `-K x`), so an
//! offline run shows what the law does, not what the machine's timing does.
//! [`largest_recovered_kick`] bisects the largest push a configuration recovers from.

use standstill_control::metrics::{CommandSpread, command_spread, settling_time};
use standstill_control::recovery::{RecoverableLimit, RecoverySearch, search_recoverable};
use standstill_controller::config::SensorMode;
use standstill_controller::contract::{COMMAND_MODE_VOLTAGE, STATUS_ARM_SWITCH, STATUS_SIMULATED};
use standstill_controller::estimator::Estimate;
use standstill_controller::estimator_design::EstimatorDesign;
use standstill_controller::{ArmAction, Controller, Law, Mode, NoClock, TickTime};
use standstill_dynamics::state;

use crate::DaemonError;
use crate::config::DaemonConfig;
use crate::sensor_chain::{PublishedSamples, SensorChain, SensorFaults};
use crate::sim_plant::SimPlant;

/// Roll at which the bicycle lies on the ground and the run ends.
const ON_THE_GROUND_RAD: f64 = 80.0 * std::f64::consts::PI / 180.0;

/// A fault of the simulated IMU, from a time on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ImuFault {
    /// Every IMU reading repeats the last one.
    Stuck,
    /// The gyro reads its full-scale range.
    Saturated,
}

/// What to run.
#[derive(Debug, Clone, PartialEq)]
pub struct OfflineOptions {
    /// Seconds after the release.
    pub duration_s: f64,
    /// Seconds the bicycle is held still before the arm request.
    pub hold_s: f64,
    /// The push at the release: initial roll rate, deg/s.
    pub kick_deg_s: f64,
    /// `Some` overrides the configuration's `sensors.mode`.
    pub mode: Option<SensorMode>,
    /// A step of the gyro's bias: (time after the release, s; size, deg/s).
    pub bias_step: Option<(f64, f64)>,
    /// An IMU fault from a time after the release, s.
    pub imu_fault: Option<(f64, ImuFault)>,
    /// Arm at the first tick the controller allows from `hold_s` on (an arm request
    /// every tick until one is accepted), rather than once at `hold_s`.
    pub arm_when_allowed: bool,
}

impl Default for OfflineOptions {
    fn default() -> Self {
        Self {
            duration_s: 5.0,
            hold_s: 3.0,
            kick_deg_s: 10.0,
            mode: None,
            bias_step: None,
            imu_fault: None,
            arm_when_allowed: false,
        }
    }
}

/// One tick of an offline run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OfflineTick {
    /// Time after the release, s.
    pub t_s: f64,
    /// The plant's state at the tick.
    pub truth: [f64; 5],
    /// The state the step used (the estimate in raw mode, the delayed exact state in
    /// ideal mode).
    pub used: [f64; 5],
    /// The gyro's true bias on the roll axis, rad/s (0 in ideal mode).
    pub true_bias_rad_s: f64,
    /// The estimator's output (raw mode).
    pub estimate: Option<Estimate>,
    /// The commanded voltage (0 when the motor is off), V.
    pub voltage_v: f64,
    /// The safety mode after the tick.
    pub mode: Mode,
    /// The law that set the voltage (the DLQR, the MPC, or the DLQR as its fallback).
    pub law: Law,
}

/// What the motor was told at rest (the demo's summary computes the same, from a log).
pub type CommandAtRest = CommandSpread;

/// A whole offline run.
#[derive(Debug, Clone, PartialEq)]
pub struct OfflineRun {
    /// Every tick, from the release.
    pub ticks: Vec<OfflineTick>,
    /// The time from the first tick to the release (the arm accepted), s.
    pub armed_after_s: f64,
    /// The estimator's design (raw mode).
    pub estimator: Option<EstimatorDesign>,
    /// The bicycle fell (|roll| reached 80 deg).
    pub fell: bool,
}

/// The band of "balanced" and "recovered" on a run's last second, deg RMS of roll, for
/// the offline loop and the demo alike. The roll of a balanced bicycle on raw sensors
/// wanders with the noise: at the datasheet noise the live demo's last-second RMS
/// ranged over 0.05-0.48 deg in 30 runs (the wander has a correlation time of about a
/// second, so one second of it is a small sample), and at three times the noise it is
/// about 0.5 deg at rest; a band of 0.5 deg judged the noise, not the recovery.
pub const BALANCED_RMS_ROLL_DEG: f64 = 1.0;

impl OfflineRun {
    /// Recovered: the bicycle did not fall, the controller never went to its safe
    /// state, and over the last second the RMS roll is below
    /// [`BALANCED_RMS_ROLL_DEG`].
    pub fn recovered(&self) -> bool {
        let end = self.ticks.last().map_or(0.0, |t| t.t_s);
        !self.fell
            && !self.ticks.is_empty()
            && self.ticks.iter().all(|t| !matches!(t.mode, Mode::Safe(_)))
            && self.rms_from(end - 1.0, |t| t.truth[0]) < BALANCED_RMS_ROLL_DEG.to_radians()
    }

    /// The voltage's statistics over the ticks from `from_s` on.
    pub fn command_at_rest(&self, from_s: f64) -> CommandAtRest {
        let v: Vec<f64> = self
            .ticks
            .iter()
            .filter(|t| t.t_s >= from_s)
            .map(|t| t.voltage_v)
            .collect();
        command_spread(&v)
    }

    /// The first safe state's reason kind, if any.
    pub fn safe_reason(&self) -> Option<(f64, &'static str)> {
        self.ticks.iter().find_map(|t| match t.mode {
            Mode::Safe(reason) => Some((t.t_s, reason.kind().name())),
            _ => None,
        })
    }

    /// Time from which |roll| stays within `band_rad`, s; `None` when it does not by
    /// the end.
    pub fn settling_time_within(&self, band_rad: f64) -> Option<f64> {
        let t: Vec<f64> = self.ticks.iter().map(|t| t.t_s).collect();
        let roll: Vec<f64> = self.ticks.iter().map(|t| t.truth[0]).collect();
        settling_time(&t, &roll, band_rad)
    }

    /// The largest value of `f` over the run.
    pub fn peak(&self, f: impl Fn(&OfflineTick) -> f64) -> f64 {
        self.ticks.iter().map(f).fold(0.0, f64::max)
    }

    /// RMS of `f` over the ticks from `from_s` on.
    pub fn rms_from(&self, from_s: f64, f: impl Fn(&OfflineTick) -> f64) -> f64 {
        let values: Vec<f64> = self
            .ticks
            .iter()
            .filter(|t| t.t_s >= from_s)
            .map(f)
            .collect();
        if values.is_empty() {
            return 0.0;
        }
        (values.iter().map(|v| v * v).sum::<f64>() / values.len() as f64).sqrt()
    }

    /// The roll estimate's error (used minus true roll), rad, from `from_s` on: (RMS,
    /// largest magnitude).
    pub fn roll_error_from(&self, from_s: f64) -> (f64, f64) {
        let rms = self.rms_from(from_s, |t| t.used[0] - t.truth[0]);
        let max = self
            .ticks
            .iter()
            .filter(|t| t.t_s >= from_s)
            .map(|t| (t.used[0] - t.truth[0]).abs())
            .fold(0.0, f64::max);
        (rms, max)
    }
}

/// `config` with its sensors `factor` times as noisy, the estimator told so: the
/// densities of the gyro's and the accelerometer's noise, the gyro bias's walk and the
/// current's noise in `[sensors]` (which the simulator draws from too; the encoder's
/// quantization stays).
pub fn with_noise_scaled(config: &DaemonConfig, factor: f64) -> DaemonConfig {
    let mut scaled = config.clone();
    let sensors = &mut scaled.controller.config.sensors;
    sensors.gyro_noise_density_deg_s_rt_hz *= factor;
    sensors.accel_noise_density_ug_rt_hz *= factor;
    sensors.gyro_bias_walk_deg_s_rt_s *= factor;
    sensors.current_noise_a *= factor;
    scaled
}

/// The filter's consistency over a run (raw mode): the normalized innovation squared
/// of every sample, against the chi-square distribution its model gives it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Consistency {
    /// Samples.
    pub samples: usize,
    /// The mean normalized innovation squared per sample.
    pub mean_nis: f64,
    /// The mean number of measurements per sample (its degrees of freedom: the
    /// gyro, the accelerometer and the current every sample, the encoder at its
    /// edges).
    pub mean_dof: f64,
    /// The 95 % band of `mean_nis` if the filter is consistent: the 2.5 % and 97.5 %
    /// quantiles of a chi-square variable with every sample's degrees of freedom
    /// together, over the number of samples.
    pub band: (f64, f64),
    /// Each measurement's lag-1 autocorrelation of its normalized innovation, from one
    /// of its innovations to the next (in the order of the estimator's
    /// `measurement`).
    pub lag1: [f64; 4],
}

impl Consistency {
    /// The mean lies inside its band.
    pub fn in_band(&self) -> bool {
        (self.band.0..=self.band.1).contains(&self.mean_nis)
    }

    /// The largest magnitude of a lag-1 autocorrelation.
    pub fn worst_lag1(&self) -> f64 {
        self.lag1.iter().map(|r| r.abs()).fold(0.0, f64::max)
    }
}

/// The filter's consistency over the ticks of `run` from `from_s` on (`None` in ideal
/// mode or without two samples).
pub fn consistency(run: &OfflineRun, from_s: f64) -> Option<Consistency> {
    let series: Vec<[f64; 4]> = run
        .ticks
        .iter()
        .filter(|t| t.t_s >= from_s)
        .filter_map(|t| t.estimate)
        .flat_map(|e| e.normalized_innovations().to_vec())
        .collect();
    if series.len() < 2 {
        return None;
    }
    let measured = |n: &f64| n.is_finite();
    let dof: usize = series
        .iter()
        .map(|n| n.iter().filter(|v| measured(v)).count())
        .sum();
    let nis: f64 = series
        .iter()
        .flat_map(|n| n.iter().filter(|v| measured(v)))
        .map(|v| v * v)
        .sum();
    let count = series.len() as f64;
    let lag1 = std::array::from_fn(|i| {
        let x: Vec<f64> = series.iter().map(|n| n[i]).filter(measured).collect();
        if x.len() < 2 {
            0.0
        } else {
            lag1_autocorrelation(&x)
        }
    });
    Some(Consistency {
        samples: series.len(),
        mean_nis: nis / count,
        mean_dof: dof as f64 / count,
        band: (
            chi_square_quantile(0.025, dof as f64) / count,
            chi_square_quantile(0.975, dof as f64) / count,
        ),
        lag1,
    })
}

/// The `p` quantile of a chi-square distribution with `k` degrees of freedom, by
/// Wilson and Hilferty's cube-root normal approximation (relative error below 1e-3
/// from `k` = 10 on; the bands here have thousands).
pub fn chi_square_quantile(p: f64, k: f64) -> f64 {
    let z = standard_normal_quantile(p);
    let c = 2.0 / (9.0 * k);
    k * (1.0 - c + z * c.sqrt()).powi(3)
}

/// The standard normal distribution's `p` quantile, by Acklam's rational
/// approximation (relative error below 1.2e-9).
fn standard_normal_quantile(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    if p < 0.02425 {
        tail((-2.0 * p.ln()).sqrt())
    } else if p > 1.0 - 0.02425 {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    }
}

/// The lag-1 autocorrelation of a series (its mean removed).
pub fn lag1_autocorrelation(x: &[f64]) -> f64 {
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    let d: Vec<f64> = x.iter().map(|v| v - mean).collect();
    let variance: f64 = d.iter().map(|v| v * v).sum();
    if variance == 0.0 {
        return 0.0;
    }
    d.windows(2).map(|w| w[0] * w[1]).sum::<f64>() / variance
}

/// Runs the loop of `loaded` offline.
///
/// # Errors
/// A configuration whose gains or estimator cannot be designed.
pub fn run_offline(
    config: &DaemonConfig,
    options: &OfflineOptions,
) -> Result<OfflineRun, DaemonError> {
    let loaded = &config.controller;
    let mode = options.mode.unwrap_or(loaded.config.sensors.mode);
    let (mut controller, design) = Controller::with_sensor_mode(loaded, mode)?;
    // The bicycle: the preset's model, or what `[sim.plant]` makes of it.
    let mut plant = SimPlant::new(&design.synthesis.preset, &config.sim.plant, &loaded.origin)?;
    // The controller's torque constant, for what it used; the sensors measure the
    // plant's own current.
    let kt = design.synthesis.torque_constant_nm_per_a();
    let dt = design.synthesis.dt_s;
    let substeps = (dt / config.sim.step_s).round().max(1.0) as usize;
    let step_s = dt / substeps as f64;
    let step_ns = (step_s * 1e9).round() as u64;
    let mut sensors = SensorChain::new(config, mode, step_s, plant.torque_constant_nm_per_a());
    let dt_ns = (dt * 1e9).round() as u64;
    let base_ns = 1_000_000_000u64;

    let mut released_at: Option<u64> = None;
    let mut ticks = Vec::new();
    let mut fell = false;
    let total_ticks = (options.duration_s / dt).round() as u64 + 1;
    // Arming when allowed may wait for the estimator: up to 10 s more.
    let wait_ticks = if options.arm_when_allowed {
        (10.0 / dt).round() as u64
    } else {
        0
    };
    let max_ticks = (options.hold_s / dt).round() as u64 + total_ticks + 20 + wait_ticks;
    let mut bias_stepped = false;
    let arm_tick = (options.hold_s / dt).round() as u64;
    // The driver's flags: simulated, and the arming switch as the simulator sets it.
    let flags = STATUS_SIMULATED
        | if config.sim.arm_switch {
            STATUS_ARM_SWITCH
        } else {
            0
        };
    // The driver publishes every `publish_every` integration steps, as the simulated
    // driver does; each tick is given what was published since the previous one.
    let publish_every = ((1.0 / config.sim.sensor_rate_hz) / step_s)
        .round()
        .max(1.0) as u64;
    let mut step_index = 0u64;
    let mut published = PublishedSamples::default();
    published.push(sensors.measure(base_ns, flags, SensorFaults::default()));

    for tick in 0..max_ticks {
        let now_ns = base_ns + tick * dt_ns;
        let t_s = released_at.map_or(0.0, |r| (tick - r) as f64 * dt);
        if let Some((at, size)) = options.bias_step
            && !bias_stepped
            && released_at.is_some()
            && t_s >= at
        {
            sensors.noise_mut().step_gyro_bias(size.to_radians());
            bias_stepped = true;
        }
        let fault = options
            .imu_fault
            .filter(|(at, _)| released_at.is_some() && t_s >= *at)
            .map(|(_, fault)| fault);
        let faults = SensorFaults {
            frozen: fault == Some(ImuFault::Stuck),
            gyro_saturated: fault == Some(ImuFault::Saturated),
            ..SensorFaults::default()
        };
        // The samples the driver published since the previous tick.
        let measurement = published.take();
        let request = if tick == arm_tick
            || (options.arm_when_allowed && tick > arm_tick && released_at.is_none())
        {
            ArmAction::Arm
        } else {
            ArmAction::None
        };
        let time = TickTime {
            tick,
            now_ns,
            missed_ticks: 0,
        };
        let out = controller.tick(measurement, request, time, &NoClock);
        let voltage = if out.command.mode == COMMAND_MODE_VOLTAGE {
            out.command.voltage_v
        } else {
            0.0
        };
        if released_at.is_none() && out.state.mode == Mode::Balancing {
            released_at = Some(tick);
            plant.push(options.kick_deg_s.to_radians());
            let (x, x_dot) = plant.sensed();
            sensors.overwrite_newest(x, x_dot);
        }
        let x = plant.state();
        if released_at.is_some() {
            let used = &out.sample;
            ticks.push(OfflineTick {
                t_s,
                truth: std::array::from_fn(|i| x[i]),
                used: [
                    used.roll_rad,
                    used.roll_rate_rad_s,
                    used.pendulum_angle_rad,
                    used.pendulum_rate_rad_s,
                    used.motor_current_a * kt,
                ],
                true_bias_rad_s: sensors.gyro_bias_rad_s(),
                estimate: out.estimate,
                voltage_v: voltage,
                mode: out.state.mode,
                law: Law::of_logged(u64::from(out.record.law)),
            });
        }
        if released_at.is_some_and(|r| tick - r >= total_ticks - 1) {
            break;
        }
        // The voltage from this tick on, held until the next (the plant's actuation
        // delay and sign act on it).
        plant.schedule(now_ns, voltage);
        for substep in 1..=substeps {
            let start_ns = now_ns + (substep as u64 - 1) * step_ns;
            plant.step(start_ns, step_ns, step_s);
            let (x, x_dot) = plant.sensed();
            sensors.record(x, x_dot);
            step_index += 1;
            if step_index % publish_every == 0 {
                let at_ns = now_ns + (substep as f64 * step_s * 1e9).round() as u64;
                published.push(sensors.measure(at_ns, flags, faults));
            }
        }
        if plant.state()[state::ROLL].abs() >= ON_THE_GROUND_RAD {
            fell = true;
            break;
        }
        if released_at.is_none() && !options.arm_when_allowed && tick > arm_tick + 10 {
            // The arm was refused: nothing to run.
            break;
        }
    }
    Ok(OfflineRun {
        armed_after_s: released_at.map_or(f64::NAN, |r| r as f64 * dt),
        ticks,
        estimator: design.estimator,
        fell,
    })
}

/// The largest push (initial roll rate, deg/s) from which the offline loop of `loaded`
/// recovers ([`OfflineRun::recovered`]: not fallen, never safe, the last second's RMS
/// roll in the balanced band), by the control crate's bracketing and bisection
/// ([`search_recoverable`]) with magnitudes in deg/s; `options.kick_deg_s` is replaced
/// by each probe. The deployed step's safety machine is in the loop, so a push whose
/// recovery swings the pendulum past `limits.max_pendulum_angle_deg` (or the roll past
/// `limits.max_roll_deg`) fails.
///
/// # Errors
/// A configuration that cannot be designed, or search settings the control crate
/// refuses.
pub fn largest_recovered_kick(
    config: &DaemonConfig,
    options: &OfflineOptions,
    search: &RecoverySearch,
) -> Result<RecoverableLimit, DaemonError> {
    search_recoverable(search, |kick_deg_s| {
        let probe = OfflineOptions {
            kick_deg_s,
            ..options.clone()
        };
        Ok(run_offline(config, &probe)?.recovered())
    })
}
