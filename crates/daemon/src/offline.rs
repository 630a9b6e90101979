//! The offline closed loop: the plant, the simulated sensors, the estimator and the
//! deployed step in one thread, without IPC or clocks, as fast as it computes and the
//! same every time. It is what the estimator's tests and the table of
//! `examples/estimator_table.rs` run; the daemon and the simulated driver run the same
//! pieces across two processes.
//!
//! Each tick (at `rate_hz`): the sensors sample the plant as it was `sim.sensor_delay_ms`
//! earlier; in raw mode the estimator turns that into a state (in ideal mode the state
//! is exact, delayed the same); [`step()`] computes the command; the plant is integrated
//! with RK4 at `sim.step_s`, the voltage held. The bicycle is held upright and still
//! for `hold_s` (as a person holds it before arming: the estimator meanwhile learns the
//! gyro's bias), then armed; when the controller engages it is released with the
//! kick, as the simulated driver does.
//!
//! With `controller = "mpc"` the MPC is solved in the same ticks as the daemon's loop
//! solves it ([`MpcController::solves_in`]). There is no real time here: every solve
//! counts as within its budget (a solve that fails still falls back to `-K x`), so an
//! offline run shows what the law does, not what the machine's timing does.
//! [`largest_recovered_kick`] bisects the largest push a configuration recovers from.

use nalgebra::{SVector, Vector1};
use standstill_control::{RecoverableLimit, RecoverySearch, search_recoverable};
use standstill_controller::config::{LoadedConfig, SensorMode};
use standstill_controller::contract::{
    COMMAND_MODE_VOLTAGE, STATUS_ARM_SWITCH, STATUS_SIMULATED, SensorSample,
};
use standstill_controller::estimator::{Estimate, EstimatorState, estimate};
use standstill_controller::estimator_design::{EstimatorDesign, design_estimator};
use standstill_controller::{
    ArmAction, ControllerState, Law, Mode, MpcController, Proposal, TickInput, gains, step,
};
use standstill_dynamics::{Model, rk4_step, state};

use crate::DaemonError;
use crate::raw_sensors::RawSensorSim;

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
            Mode::Safe(reason) => Some((t.t_s, reason.kind())),
            _ => None,
        })
    }

    /// Time from which |roll| stays within `band_rad`, s; `None` when it does not by
    /// the end.
    pub fn settling_time_within(&self, band_rad: f64) -> Option<f64> {
        match self.ticks.iter().rposition(|t| t.truth[0].abs() > band_rad) {
            None => self.ticks.first().map(|t| t.t_s),
            Some(last) => (last + 1 < self.ticks.len()).then(|| self.ticks[last + 1].t_s),
        }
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
    loaded: &LoadedConfig,
    options: &OfflineOptions,
) -> Result<OfflineRun, DaemonError> {
    let config = &loaded.config;
    let synthesis = gains::synthesize(loaded)?;
    let params = synthesis.controller_params(loaded);
    let model = gains::plant(&synthesis.preset, &loaded.origin)?;
    let kt = synthesis.torque_constant_nm_per_a();
    let raw_mode = options.mode.unwrap_or(config.sensors.mode) == SensorMode::Raw;
    let design = if raw_mode {
        Some(design_estimator(loaded, &synthesis)?)
    } else {
        None
    };
    let mut sensors = RawSensorSim::new(config, kt);
    let mut mpc = MpcController::from_config(loaded, &synthesis)?;

    let dt = synthesis.dt_s;
    let step_s = config.sim.step_s;
    let substeps = (dt / step_s).round().max(1.0) as usize;
    let step_s = dt / substeps as f64;
    let delay_steps = (config.sim.sensor_delay_ms * 1e-3 / step_s).round() as usize;
    let dt_ns = (dt * 1e9).round() as u64;
    let delay_ns = (config.sim.sensor_delay_ms * 1e6).round() as u64;
    let base_ns = 1_000_000_000u64;

    let mut x = SVector::<f64, 5>::zeros();
    let mut voltage = 0.0;
    // The plant's states (and derivatives) at the last integration steps, newest last,
    // for the sensors' delay.
    let mut history: std::collections::VecDeque<(SVector<f64, 5>, SVector<f64, 5>)> =
        std::collections::VecDeque::from([(x, model.f(&x, &Vector1::new(voltage)))]);
    let mut controller = ControllerState::new();
    let mut estimator = EstimatorState::default();
    let mut released_at: Option<u64> = None;
    let mut held_imu: Option<standstill_controller::contract::RawSensorSample> = None;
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
        let (x_seen, x_dot_seen) = history[history.len() - 1 - delay_steps.min(history.len() - 1)];
        let stamp_ns = now_ns - delay_ns.min(now_ns);

        let (sample, estimate_out, estimator_fault) = if let Some(design) = &design {
            let mut raw = sensors.measure(&x_seen, &x_dot_seen, stamp_ns, stamp_ns, flags);
            let fault = options
                .imu_fault
                .filter(|(at, _)| released_at.is_some() && t_s >= *at);
            match fault {
                Some((_, ImuFault::Stuck)) => {
                    let held = *held_imu.get_or_insert(raw);
                    raw.gyro_rad_s = held.gyro_rad_s;
                    raw.accel_m_s2 = held.accel_m_s2;
                }
                Some((_, ImuFault::Saturated)) => {
                    raw.gyro_rad_s[0] = config.sensors.gyro_range_deg_s.to_radians();
                }
                None => {}
            }
            let (next, out) = estimate(&design.params, &model, &estimator, &raw);
            estimator = next;
            (out.as_sample(&raw, kt), Some(out), out.fault)
        } else {
            let sample = SensorSample {
                seq: tick + 1,
                stamp_ns,
                roll_rad: x_seen[state::ROLL],
                roll_rate_rad_s: x_seen[state::ROLL_RATE],
                pendulum_angle_rad: x_seen[state::PENDULUM_ANGLE],
                pendulum_rate_rad_s: x_seen[state::PENDULUM_RATE],
                motor_current_a: x_seen[state::MOTOR_TORQUE] / kt,
                status_flags: flags,
                reserved: 0,
            };
            (sample, None, None)
        };
        let request = if tick == arm_tick {
            ArmAction::Arm
        } else {
            ArmAction::None
        };
        // No real time offline: the solve counts as taking no time against its budget.
        let proposal = match &mut mpc {
            Some(m) if MpcController::solves_in(controller.mode, request) => {
                Proposal::of_solve(m.solve(&sample), 0, m.budget_ns())
            }
            _ => Proposal::None,
        };
        let input = TickInput {
            tick,
            now_ns,
            missed_ticks: 0,
            request,
            estimator_fault,
            proposal,
        };
        let (next, command, record) = step(&controller, &sample, input, &params);
        controller = next;
        estimator.commanded(&command);
        voltage = if command.mode == COMMAND_MODE_VOLTAGE {
            command.voltage_v
        } else {
            0.0
        };
        if released_at.is_none() && controller.mode == Mode::Balancing {
            released_at = Some(tick);
            x[state::ROLL_RATE] = options.kick_deg_s.to_radians();
            if let Some(newest) = history.back_mut() {
                *newest = (x, model.f(&x, &Vector1::new(voltage)));
            }
        }
        if released_at.is_some() {
            ticks.push(OfflineTick {
                t_s,
                truth: std::array::from_fn(|i| x[i]),
                used: [
                    sample.roll_rad,
                    sample.roll_rate_rad_s,
                    sample.pendulum_angle_rad,
                    sample.pendulum_rate_rad_s,
                    sample.motor_current_a * kt,
                ],
                true_bias_rad_s: if design.is_some() {
                    sensors.gyro_bias_rad_s()
                } else {
                    0.0
                },
                estimate: estimate_out,
                voltage_v: voltage,
                mode: controller.mode,
                law: Law::from_code(record.law),
            });
        }
        if released_at.is_some_and(|r| tick - r >= total_ticks - 1) {
            break;
        }
        let u = Vector1::new(voltage);
        for _ in 0..substeps {
            x = rk4_step(&model, &x, &u, step_s);
            history.push_back((x, model.f(&x, &u)));
            if history.len() > delay_steps + 1 {
                history.pop_front();
            }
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
        estimator: design,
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
    loaded: &LoadedConfig,
    options: &OfflineOptions,
    search: &RecoverySearch,
) -> Result<RecoverableLimit, DaemonError> {
    search_recoverable(search, |kick_deg_s| {
        let probe = OfflineOptions {
            kick_deg_s,
            ..options.clone()
        };
        Ok(run_offline(loaded, &probe)?.recovered())
    })
}
