//! The offline closed loop: the plant, the simulated sensors, the estimator and the
//! deployed step in one thread, without IPC or clocks, as fast as it computes and the
//! same every time. It is what the estimator's tests and the table of
//! `examples/estimator_table.rs` run; the daemon and the simulated driver run the same
//! pieces across two processes.
//!
//! Each tick (at `rate_hz`): the [`sensor_chain`](crate::sensor_chain) the simulated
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

use nalgebra::{SVector, Vector1};
use standstill_control::metrics::settling_time;
use standstill_control::recovery::{RecoverableLimit, RecoverySearch, search_recoverable};
use standstill_controller::config::SensorMode;
use standstill_controller::contract::{COMMAND_MODE_VOLTAGE, STATUS_ARM_SWITCH, STATUS_SIMULATED};
use standstill_controller::estimator::Estimate;
use standstill_controller::estimator_design::EstimatorDesign;
use standstill_controller::{ArmAction, Controller, Law, Mode, NoClock, TickTime, gains};
use standstill_dynamics::{Model, rk4_step, state};

use crate::DaemonError;
use crate::config::DaemonConfig;
use crate::sensor_chain::{SensorChain, SensorFaults};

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

/// A whole offline run.
#[derive(Debug, Clone, PartialEq)]
pub struct OfflineRun {
    /// Every tick, from the release.
    pub ticks: Vec<OfflineTick>,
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
    let model = gains::plant(&design.synthesis.preset, &loaded.origin)?;
    let kt = design.synthesis.torque_constant_nm_per_a();
    let dt = design.synthesis.dt_s;
    let substeps = (dt / config.sim.step_s).round().max(1.0) as usize;
    let step_s = dt / substeps as f64;
    let mut sensors = SensorChain::new(config, mode, step_s, kt);
    let dt_ns = (dt * 1e9).round() as u64;
    let base_ns = 1_000_000_000u64;

    let mut x = SVector::<f64, 5>::zeros();
    let mut released_at: Option<u64> = None;
    let mut ticks = Vec::new();
    let mut fell = false;
    let total_ticks = (options.duration_s / dt).round() as u64 + 1;
    let max_ticks = (options.hold_s / dt).round() as u64 + total_ticks + 20;
    let mut bias_stepped = false;
    let arm_tick = (options.hold_s / dt).round() as u64;
    // The driver's flags: simulated, and the arming switch as the simulator sets it.
    let flags = STATUS_SIMULATED
        | if config.sim.arm_switch {
            STATUS_ARM_SWITCH
        } else {
            0
        };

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
        // The newest sample the driver would have published by the tick.
        let measurement = sensors.measure(now_ns, flags, faults).measurement();
        let request = if tick == arm_tick {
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
            x[state::ROLL_RATE] = options.kick_deg_s.to_radians();
            sensors.overwrite_newest(x, model.f(&x, &Vector1::new(voltage)));
        }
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
        let u = Vector1::new(voltage);
        for _ in 0..substeps {
            x = rk4_step(&model, &x, &u, step_s);
            sensors.record(x, model.f(&x, &u));
        }
        if x[state::ROLL].abs() >= ON_THE_GROUND_RAD {
            fell = true;
            break;
        }
        if released_at.is_none() && tick > arm_tick + 10 {
            // The arm was refused: nothing to run.
            break;
        }
    }
    Ok(OfflineRun {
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
