//! The state estimator of raw mode: from what a bike computer measures (a gyro and an
//! accelerometer on the frame, an encoder on the pendulum, maybe a current sense) to
//! the state `[roll, roll_rate, pendulum_angle, pendulum_rate, motor_torque]` the gain
//! needs. Pure and allocation-free like [`crate::step()`]: the [`crate::Controller`]'s
//! tick runs [`Estimator::update`] (that is, [`estimate`]) on each tick's newest
//! [`RawSensorSample`], gives the step the [`SensorSample`] it forms
//! ([`Estimate::as_sample`]), and tells the estimator the voltage it commanded
//! ([`EstimatorState::commanded`]).
//!
//! # What the accelerometer feels
//!
//! Fixed on the frame at height `h` above the ground line, it measures the specific
//! force of its point, which moves on a circle about that line:
//! `f_y = g sin(roll) - h roll_acc` and `f_z = g cos(roll) - h roll_rate^2` (body frame;
//! see the contract's frames). The pendulum's reaction reaches it through `roll_acc`,
//! which the model gives as a linear function of the state: so the Kalman filter uses
//! `f_y` as a linear measurement, while the complementary filter's `atan2(f_y, f_z)`
//! carries `h roll_acc / g` as an error.
//!
//! # The two estimators
//!
//! - [`EstimatorKind::Kalman`]: a constant-gain extended Kalman filter. Its gain is the
//!   steady-state Kalman gain of the discrete linear model at upright, augmented with
//!   the gyro's bias (a random walk): state `z = [x; bias]`, measurements `y = [gyro_x,
//!   f_y, encoder angle, current]` (the current's row unused when it is not measured, so
//!   the model supplies it); the design is
//!   [`crate::estimator_design::design_estimator`]. On each new sample it predicts
//!   with the nonlinear model over the time since the previous one, by the samples'
//!   own stamps (RK4, each command's voltage from the command's stamp on, so the
//!   previous tick's up to this tick's command), and compares the
//!   measurements with their nonlinear prediction (`g sin(roll) - h f(x, u)_roll_acc`
//!   for the accelerometer), then updates with the gain `M = P C' (C P C' + R)^-1`.
//!   A linear prediction would not do: in a hard recovery the pendulum swings at
//!   several rad/s, its centrifugal reaction is far from the linearization, and the
//!   innovations grow by orders of magnitude. Its normalized innovation squared
//!   `nis = v' S^-1 v` (`S = C P C' + R`), averaged over `innovation_window_s`, has the
//!   number of measurements as its expected value; above `innovation_limit` times that,
//!   the filter no longer describes the bicycle and [`EstimatorFault::Diverged`] latches
//!   the safe state.
//! - [`EstimatorKind::Complementary`]: roll from the gyro integrated and pulled towards
//!   the accelerometer's `atan2(f_y, f_z)` with time constant `tau` (proportional gain
//!   `1/tau`, and an integral gain `1/(4 tau^2)` that estimates the gyro's bias:
//!   critically damped), the pendulum rate from the encoder's difference over the
//!   period, the current measured or predicted by the model. The accelerometer's
//!   `h roll_acc / g` enters it as an error correlated with the control, which is why
//!   its time constant must be long (2 s by default: below about 1.5 s, at
//!   `imu_height_m = 0.5`, the whole loop is unstable, as the design's check shows). It has no statistical innovation, so no divergence
//!   check; the IMU checks below apply to both.
//!
//! Both detect a stuck IMU (every gyro and accelerometer value bit-for-bit the same for
//! `imu_stuck_samples` new samples: a live MEMS sensor's noise never repeats), a
//! saturated one (a reading at or beyond its full-scale range) and non-finite values.

use nalgebra::{SMatrix, SVector, Vector1};
use serde::{Deserialize, Serialize};
use standstill_dynamics::{LateralBike, Model, WithMotor, rk4_step};

use crate::config::EstimatorKind;
use crate::contract::{
    COMMAND_MODE_VOLTAGE, MotorCommand, RAW_CURRENT_MEASURED, RawSensorSample, SensorSample,
};

/// States of the Kalman filter: the plant's five and the gyro's bias.
pub const ESTIMATED_STATES: usize = 6;
/// Measurements: gyro x, accelerometer y, encoder angle, motor current.
pub const MEASUREMENTS: usize = 4;
/// Index of the gyro's bias in the Kalman state.
pub const BIAS: usize = 5;
/// Commands the estimator holds that are newer than its newest sample (one per tick;
/// more than this many ticks without a new sample and the oldest is taken to have
/// acted from the start of the interval, by when the step has gone safe on the
/// sample's age anyway).
pub const PENDING_COMMANDS: usize = 4;
/// Indices of the measurements in `y` (and of the innovation).
pub mod measurement {
    /// The gyro's x axis (roll rate plus bias), rad/s.
    pub const GYRO: usize = 0;
    /// The accelerometer's y axis (specific force), m/s^2.
    pub const ACCEL: usize = 1;
    /// The encoder's angle, rad.
    pub const ENCODER: usize = 2;
    /// The motor current, A.
    pub const CURRENT: usize = 3;
}

/// Why the estimate cannot be trusted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum EstimatorFault {
    /// The Kalman filter's averaged normalized innovation exceeded its limit.
    Diverged,
    /// The IMU's readings repeated bit for bit.
    ImuStuck,
    /// An IMU reading at or beyond its full-scale range.
    ImuSaturated,
    /// A raw value is NaN or infinite, or the encoder's resolution is 0.
    NonFinite,
}

// The code the log's `/estimate` channel carries (0 means none) and the name the log's
// events and the operator's messages use.
crate::codes::wire_table! {
    EstimatorFault {
        Diverged = 1, "estimator_diverged";
        ImuStuck = 2, "imu_stuck";
        ImuSaturated = 3, "imu_saturated";
        NonFinite = 4, "raw_non_finite";
    }
}

/// Everything the estimator needs, fixed at start-up (and logged, so that a replay
/// runs the same estimator). Matrices are row-major.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EstimatorParams {
    /// Which estimator runs.
    pub kind: EstimatorKind,
    /// The loop's period, s.
    pub dt_s: f64,
    /// RK4 steps per period of the prediction.
    pub prediction_substeps: u32,
    /// Height of the IMU above the ground line, m.
    pub imu_height_m: f64,
    /// Gravity, m/s^2.
    pub gravity_m_s2: f64,
    /// Motor torque constant, N m/A.
    pub torque_constant_nm_per_a: f64,
    /// The augmented discrete model at upright, `z+ = A z + B u`, that the gain was
    /// designed on (the filter itself predicts with the nonlinear model).
    pub a: [[f64; ESTIMATED_STATES]; ESTIMATED_STATES],
    /// Its input column.
    pub b: [f64; ESTIMATED_STATES],
    /// The linearized measurement model `y = C z + D u`.
    pub c: [[f64; ESTIMATED_STATES]; MEASUREMENTS],
    /// Its feed-through.
    pub d: [f64; MEASUREMENTS],
    /// The Kalman filter's measurement-update gain `M` (zero column for an unused
    /// measurement).
    pub gain: [[f64; MEASUREMENTS]; ESTIMATED_STATES],
    /// `S^-1`, the inverse covariance of the innovation (zero rows and columns for an
    /// unused measurement).
    pub innovation_information: [[f64; MEASUREMENTS]; MEASUREMENTS],
    /// The current is measured (else the model supplies it).
    pub current_measured: bool,
    /// The complementary filter's time constant, s.
    pub complementary_time_constant_s: f64,
    /// The divergence limit, in multiples of the expected innovation.
    pub innovation_limit: f64,
    /// Averaging time of the innovation check, s.
    pub innovation_window_s: f64,
    /// Repeats of the IMU's readings that mean it is stuck.
    pub imu_stuck_samples: u32,
    /// Gyro full-scale range, rad/s.
    pub gyro_range_rad_s: f64,
    /// Accelerometer full-scale range, m/s^2.
    pub accel_range_m_s2: f64,
}

impl EstimatorParams {
    /// Measurements in use (3 without a current sense, 4 with one).
    pub fn measurements_used(&self) -> usize {
        if self.current_measured {
            MEASUREMENTS
        } else {
            MEASUREMENTS - 1
        }
    }
}

/// The estimator's memory between ticks.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EstimatorState {
    /// The estimate `[roll, roll_rate, pendulum_angle, pendulum_rate, motor_torque,
    /// gyro_bias]`.
    pub z: [f64; ESTIMATED_STATES],
    /// The voltage in effect at the newest sample's stamp, V: the prediction to the
    /// next sample starts with it.
    pub voltage_v: f64,
    /// The commands given after that stamp, oldest first, as `(stamp_ns, voltage_v)`:
    /// each acts from its stamp on. The first [`pending_commands`](Self::pending_commands)
    /// entries are in use.
    pub pending: [(u64, f64); PENDING_COMMANDS],
    /// How many entries of [`pending`](Self::pending) are in use.
    pub pending_commands: usize,
    /// The averaged normalized innovation squared.
    pub nis_average: f64,
    /// Sequence number of the newest raw sample used (0 before the first).
    pub last_seq: u64,
    /// The IMU's readings of the newest sample, as bits (for the stuck check).
    pub last_imu_bits: [u64; 6],
    /// New samples in a row with the same IMU readings.
    pub stuck_samples: u32,
    /// The encoder angle and stamp of the newest sample (for the complementary
    /// filter's rate).
    pub last_encoder: (f64, u64),
}

impl EstimatorState {
    /// Records the voltage the tick commanded (0 when the motor is off), acting from
    /// the command's stamp: the next sample is usually stamped after it, so the
    /// prediction to that sample holds the previous voltage up to the stamp and this
    /// one after it. (Holding the new voltage over the whole interval was wrong by a
    /// sensor delay every tick, and by a whole period when a tick ran late: with the
    /// command alternating by 15 V from tick to tick on the sensors' noise, that alone
    /// once drove the averaged innovation past its limit and dropped the bicycle.)
    pub fn commanded(&mut self, command: &MotorCommand) {
        let voltage_v = if command.mode == COMMAND_MODE_VOLTAGE {
            command.voltage_v
        } else {
            0.0
        };
        if self.pending_commands == PENDING_COMMANDS {
            self.voltage_v = self.pending[0].1;
            self.pending.copy_within(1.., 0);
            self.pending_commands -= 1;
        }
        self.pending[self.pending_commands] = (command.stamp_ns, voltage_v);
        self.pending_commands += 1;
    }

    /// The commands in use, oldest first.
    fn pending(&self) -> &[(u64, f64)] {
        &self.pending[..self.pending_commands]
    }

    /// The voltage in effect at `stamp_ns`: the commands up to it are folded into
    /// [`voltage_v`](Self::voltage_v), the newer ones stay pending.
    fn settle_at(&mut self, stamp_ns: u64) {
        let done = self
            .pending()
            .iter()
            .take_while(|(stamp, _)| *stamp <= stamp_ns)
            .count();
        if let Some(&(_, voltage_v)) = self.pending().get(done.wrapping_sub(1)) {
            self.voltage_v = voltage_v;
        }
        self.pending.copy_within(done..self.pending_commands, 0);
        self.pending_commands -= done;
    }

    /// Folds every pending command in: the newest one acts from now on.
    fn settle_all(&mut self) {
        self.settle_at(u64::MAX);
    }
}

/// The voltages over one prediction interval, as the commands put them.
#[derive(Debug, Clone, Copy, PartialEq)]
struct InputSchedule {
    /// `(duration_s, voltage_v)` in time order; the first `len` are in use.
    pieces: [(f64, f64); PENDING_COMMANDS + 1],
    len: usize,
}

impl InputSchedule {
    /// The pieces in use.
    fn pieces(&self) -> &[(f64, f64)] {
        &self.pieces[..self.len]
    }

    /// The voltage at the end of the interval.
    fn end_voltage_v(&self) -> f64 {
        self.pieces[self.len - 1].1
    }
}

/// The voltages from the newest sample's stamp over the next `elapsed_s`: each pending
/// command from its stamp on. With `timed` false (the stamps do not place the interval:
/// a first sample, a stamp gone back, a long gap) the newest command holds throughout.
fn input_schedule(state: &EstimatorState, elapsed_s: f64, timed: bool) -> InputSchedule {
    let mut schedule = InputSchedule {
        pieces: [(0.0, 0.0); PENDING_COMMANDS + 1],
        len: 0,
    };
    if !timed {
        let newest = state.pending().last().map_or(state.voltage_v, |c| c.1);
        schedule.pieces[0] = (elapsed_s, newest);
        schedule.len = 1;
        return schedule;
    }
    let start_ns = state.last_encoder.1;
    let mut voltage_v = state.voltage_v;
    let mut from_s = 0.0;
    for &(stamp_ns, next_v) in state.pending() {
        let at_s = (stamp_ns.saturating_sub(start_ns) as f64 * 1e-9).min(elapsed_s);
        if at_s >= elapsed_s {
            break;
        }
        if at_s > from_s {
            schedule.pieces[schedule.len] = (at_s - from_s, voltage_v);
            schedule.len += 1;
            from_s = at_s;
        }
        voltage_v = next_v;
    }
    schedule.pieces[schedule.len] = (elapsed_s - from_s, voltage_v);
    schedule.len += 1;
    schedule
}

/// What the estimator gives a tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Estimate {
    /// The estimated state `[roll, roll_rate, pendulum_angle, pendulum_rate,
    /// motor_torque]`.
    pub state: [f64; 5],
    /// The estimated gyro bias, rad/s.
    pub gyro_bias_rad_s: f64,
    /// The innovation `y - C z- - D u` (Kalman), or for the complementary filter the
    /// accelerometer roll minus the estimate in its first entry; zeros for a tick
    /// without a new sample.
    pub innovation: [f64; MEASUREMENTS],
    /// Normalized innovation squared of this tick (Kalman; 0 otherwise).
    pub nis: f64,
    /// Its running average.
    pub nis_average: f64,
    /// A fault that makes the estimate unusable.
    pub fault: Option<EstimatorFault>,
}

impl Estimate {
    /// The sample the step gets: the raw sample's sequence number and flags, with the
    /// estimated state, stamped with the older of its two stamps (so that the step's
    /// staleness check judges the older measurement; a driver that leaves
    /// `imu_stamp_ns` at 0 is judged by `stamp_ns`).
    pub fn as_sample(&self, raw: &RawSensorSample, torque_constant_nm_per_a: f64) -> SensorSample {
        let stamp_ns = match raw.imu_stamp_ns {
            0 => raw.stamp_ns,
            imu => raw.stamp_ns.min(imu),
        };
        SensorSample {
            seq: raw.seq,
            stamp_ns,
            roll_rad: self.state[0],
            roll_rate_rad_s: self.state[1],
            pendulum_angle_rad: self.state[2],
            pendulum_rate_rad_s: self.state[3],
            motor_current_a: self.state[4] / torque_constant_nm_per_a,
            status_flags: raw.status_flags,
            reserved: 0,
        }
    }
}

/// The encoder's angle of a raw sample, rad.
pub fn encoder_angle_rad(raw: &RawSensorSample) -> f64 {
    raw.encoder_count as f64 * std::f64::consts::TAU / f64::from(raw.encoder_counts_per_rev)
}

/// One tick of the estimator on the newest raw sample, with `model` the plant the gain
/// was designed for. A sample seen before (same sequence number), none yet (`seq` 0)
/// or a faulty one leaves the estimate where it was.
pub fn estimate<M: Model<5, 1> + ?Sized>(
    params: &EstimatorParams,
    model: &M,
    state: &EstimatorState,
    raw: &RawSensorSample,
) -> (EstimatorState, Estimate) {
    let mut next = *state;
    let fresh = raw.seq != 0 && raw.seq != state.last_seq;
    let mut innovation = [0.0; MEASUREMENTS];
    let mut nis = 0.0;
    let mut fault = None;

    if fresh {
        fault = imu_fault(params, state, raw, &mut next);
    }
    let first = state.last_seq == 0;
    let (elapsed, timed) = elapsed_s(params, state, raw);
    let schedule = input_schedule(state, elapsed, timed);
    match (fresh, fault) {
        (true, None) if first => next.z = initial_state(params, raw),
        (true, None) => match params.kind {
            EstimatorKind::Kalman => {
                let (z, v, n) = kalman_update(params, model, state, raw, &schedule);
                next.z = z;
                innovation = v;
                nis = n;
                let alpha = (elapsed / params.innovation_window_s).min(1.0);
                next.nis_average = state.nis_average + alpha * (nis - state.nis_average);
                let expected = params.measurements_used() as f64;
                if next.nis_average > params.innovation_limit * expected {
                    fault = Some(EstimatorFault::Diverged);
                }
            }
            EstimatorKind::Complementary => {
                let (z, e) = complementary_update(params, model, state, raw, &schedule, elapsed);
                next.z = z;
                innovation[0] = e;
            }
        },
        // Nothing new, or a faulty sample: the estimate stays where the last good
        // sample put it (the step goes safe on the fault or on the sample's age), and
        // the next sample is predicted to from there.
        _ => {}
    }
    if fresh {
        next.last_seq = raw.seq;
        next.last_encoder = (encoder_angle_rad(raw), raw.stamp_ns);
        // The next prediction starts at this sample's stamp, with the voltage then.
        if timed {
            next.settle_at(raw.stamp_ns);
        } else {
            next.settle_all();
        }
        if first && fault.is_none() {
            // Start the innovation average at its expected value.
            next.nis_average = params.measurements_used() as f64;
        }
    }
    let estimate = Estimate {
        state: std::array::from_fn(|i| next.z[i]),
        gyro_bias_rad_s: next.z[BIAS],
        innovation,
        nis,
        nis_average: next.nis_average,
        fault,
    };
    (next, estimate)
}

/// The IMU checks of a new sample (and the bookkeeping of the stuck check).
fn imu_fault(
    params: &EstimatorParams,
    state: &EstimatorState,
    raw: &RawSensorSample,
    next: &mut EstimatorState,
) -> Option<EstimatorFault> {
    let imu = [
        raw.gyro_rad_s[0],
        raw.gyro_rad_s[1],
        raw.gyro_rad_s[2],
        raw.accel_m_s2[0],
        raw.accel_m_s2[1],
        raw.accel_m_s2[2],
    ];
    let current_bad = raw.raw_flags & RAW_CURRENT_MEASURED != 0 && !raw.motor_current_a.is_finite();
    if imu.iter().any(|v| !v.is_finite()) || current_bad || raw.encoder_counts_per_rev == 0 {
        return Some(EstimatorFault::NonFinite);
    }
    let bits = imu.map(f64::to_bits);
    next.stuck_samples = if state.last_seq != 0 && bits == state.last_imu_bits {
        state.stuck_samples + 1
    } else {
        0
    };
    next.last_imu_bits = bits;
    if next.stuck_samples + 1 >= params.imu_stuck_samples {
        return Some(EstimatorFault::ImuStuck);
    }
    let saturated = raw
        .gyro_rad_s
        .iter()
        .any(|w| w.abs() >= params.gyro_range_rad_s)
        || raw
            .accel_m_s2
            .iter()
            .any(|a| a.abs() >= params.accel_range_m_s2);
    saturated.then_some(EstimatorFault::ImuSaturated)
}

/// The state of the first sample: roll from the accelerometer's direction (the bicycle
/// is near rest when the daemon starts), its rate from the gyro, the pendulum from the
/// encoder, the torque from the current when measured, no bias.
fn initial_state(params: &EstimatorParams, raw: &RawSensorSample) -> [f64; ESTIMATED_STATES] {
    let torque = if params.current_measured && raw.raw_flags & RAW_CURRENT_MEASURED != 0 {
        params.torque_constant_nm_per_a * raw.motor_current_a
    } else {
        0.0
    };
    [
        raw.accel_m_s2[1].atan2(raw.accel_m_s2[2]),
        raw.gyro_rad_s[0],
        encoder_angle_rad(raw),
        0.0,
        torque,
        0.0,
    ]
}

/// The time from the last sample the estimate is of to this one, by the samples' own
/// stamps: the loop takes the newest of the driver's samples, and under load the
/// spacing of those it takes varies by milliseconds, which in a hard recovery is
/// several standard deviations of the gyro's noise. A first sample, a stamp that goes
/// back or one more than ten periods on (a driver restarting) count one period, and
/// are not timed: the stamps do not place the commands in the interval.
fn elapsed_s(
    params: &EstimatorParams,
    state: &EstimatorState,
    raw: &RawSensorSample,
) -> (f64, bool) {
    let (_, last_stamp_ns) = state.last_encoder;
    let elapsed = raw.stamp_ns.saturating_sub(last_stamp_ns) as f64 * 1e-9;
    if last_stamp_ns == 0 || !(elapsed > 0.0 && elapsed <= 10.0 * params.dt_s) {
        (params.dt_s, false)
    } else {
        (elapsed, true)
    }
}

/// The model's prediction from the last estimate over the schedule's pieces, each
/// voltage held over its piece (the bias carried over), in RK4 steps of at most
/// `dt / prediction_substeps`.
fn predict<M: Model<5, 1> + ?Sized>(
    params: &EstimatorParams,
    model: &M,
    state: &EstimatorState,
    schedule: &InputSchedule,
) -> [f64; ESTIMATED_STATES] {
    let mut x = SVector::<f64, 5>::from_fn(|i, _| state.z[i]);
    let longest = params.dt_s / f64::from(params.prediction_substeps.max(1));
    for &(duration_s, voltage_v) in schedule.pieces() {
        let u = Vector1::new(voltage_v);
        let substeps = (duration_s / longest).ceil().max(1.0);
        let h = duration_s / substeps;
        for _ in 0..substeps as u32 {
            x = rk4_step(model, &x, &u, h);
        }
    }
    [x[0], x[1], x[2], x[3], x[4], state.z[BIAS]]
}

/// The measurements' prediction at `z` with voltage `u`: the nonlinear accelerometer
/// model, the others as the linear rows say.
fn predicted_measurements<M: Model<5, 1> + ?Sized>(
    params: &EstimatorParams,
    model: &M,
    z: &[f64; ESTIMATED_STATES],
    u: f64,
) -> [f64; MEASUREMENTS] {
    let x = SVector::<f64, 5>::from_fn(|i, _| z[i]);
    let roll_acc = model.f(&x, &Vector1::new(u))[1];
    let current = if params.current_measured {
        z[4] / params.torque_constant_nm_per_a
    } else {
        0.0
    };
    [
        z[1] + z[BIAS],
        params.gravity_m_s2 * z[0].sin() - params.imu_height_m * roll_acc,
        z[2],
        current,
    ]
}

/// The measurements of a raw sample, in the order of [`measurement`] (the current 0
/// when it is not used).
fn measurements(params: &EstimatorParams, raw: &RawSensorSample) -> [f64; MEASUREMENTS] {
    let current = if params.current_measured && raw.raw_flags & RAW_CURRENT_MEASURED != 0 {
        raw.motor_current_a
    } else {
        0.0
    };
    [
        raw.gyro_rad_s[0],
        raw.accel_m_s2[1],
        encoder_angle_rad(raw),
        current,
    ]
}

/// Predict and update: the new estimate, the innovation and its normalized square.
fn kalman_update<M: Model<5, 1> + ?Sized>(
    params: &EstimatorParams,
    model: &M,
    state: &EstimatorState,
    raw: &RawSensorSample,
    schedule: &InputSchedule,
) -> ([f64; ESTIMATED_STATES], [f64; MEASUREMENTS], f64) {
    let prior_z = predict(params, model, state, schedule);
    let prior = SVector::<f64, ESTIMATED_STATES>::from(prior_z);
    let y = SVector::<f64, MEASUREMENTS>::from(measurements(params, raw));
    let predicted = SVector::<f64, MEASUREMENTS>::from(predicted_measurements(
        params,
        model,
        &prior_z,
        schedule.end_voltage_v(),
    ));
    // Without a current sense both the measurement and its prediction are 0.
    let v = y - predicted;
    let m = SMatrix::<f64, ESTIMATED_STATES, MEASUREMENTS>::from_fn(|i, j| params.gain[i][j]);
    let s_inv = SMatrix::<f64, MEASUREMENTS, MEASUREMENTS>::from_fn(|i, j| {
        params.innovation_information[i][j]
    });
    let posterior = prior + m * v;
    let nis = v.dot(&(s_inv * v));
    (
        std::array::from_fn(|i| posterior[i]),
        std::array::from_fn(|i| v[i]),
        nis,
    )
}

/// The complementary filter's update: the new estimate and the accelerometer's roll
/// minus the gyro's prediction.
fn complementary_update<M: Model<5, 1> + ?Sized>(
    params: &EstimatorParams,
    model: &M,
    state: &EstimatorState,
    raw: &RawSensorSample,
    schedule: &InputSchedule,
    elapsed_s: f64,
) -> ([f64; ESTIMATED_STATES], f64) {
    let dt = elapsed_s;
    let tau = params.complementary_time_constant_s;
    let (kp, ki) = (1.0 / tau, 1.0 / (4.0 * tau * tau));
    let [roll, _, _, pendulum_rate, _, bias] = state.z;
    let rate = raw.gyro_rad_s[0] - bias;
    let accel_roll = raw.accel_m_s2[1].atan2(raw.accel_m_s2[2]);
    let error = accel_roll - (roll + rate * dt);
    let roll = roll + rate * dt + kp * dt * error;
    let bias = bias - ki * dt * error;

    let angle = encoder_angle_rad(raw);
    let (last_angle, last_stamp) = state.last_encoder;
    let elapsed = raw.stamp_ns.saturating_sub(last_stamp) as f64 * 1e-9;
    // The plain difference: any low-pass on it adds a lag that, with the gain's large
    // pendulum-rate entry, destabilizes the loop (the design's whole-loop check shows
    // it: a first-order filter of two periods gives a spectral radius above 1).
    let pendulum_rate = if elapsed > 0.0 {
        (angle - last_angle) / elapsed
    } else {
        pendulum_rate
    };
    let torque = if params.current_measured && raw.raw_flags & RAW_CURRENT_MEASURED != 0 {
        params.torque_constant_nm_per_a * raw.motor_current_a
    } else {
        // The motor's part of the model, from the last estimate and voltage.
        predict(params, model, state, schedule)[4]
    };
    (
        [
            roll,
            raw.gyro_rad_s[0] - bias,
            angle,
            pendulum_rate,
            torque,
            bias,
        ],
        error,
    )
}

/// The estimator the controller runs in raw mode: its parameters, the plant the gain
/// was designed for, and its memory between ticks, so that a tick is one call
/// ([`Estimator::update`]) and the command it led to another ([`Estimator::commanded`]).
#[derive(Debug, Clone)]
pub struct Estimator {
    params: EstimatorParams,
    model: WithMotor<LateralBike>,
    state: EstimatorState,
}

impl Estimator {
    /// An estimator at its start state.
    pub fn new(params: EstimatorParams, model: WithMotor<LateralBike>) -> Self {
        Self {
            params,
            model,
            state: EstimatorState::default(),
        }
    }

    /// One tick on the newest raw sample (see [`estimate`]).
    pub fn update(&mut self, raw: &RawSensorSample) -> Estimate {
        let (next, out) = estimate(&self.params, &self.model, &self.state, raw);
        self.state = next;
        out
    }

    /// Records the command the tick gave ([`EstimatorState::commanded`]).
    pub fn commanded(&mut self, command: &MotorCommand) {
        self.state.commanded(command);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Config, LoadedConfig, SensorMode};
    use crate::estimator_design::design_estimator;
    use crate::gains;

    fn raw_design() -> (
        EstimatorParams,
        standstill_dynamics::WithMotor<standstill_dynamics::LateralBike>,
    ) {
        let mut config = Config::default();
        config.sensors.mode = SensorMode::Raw;
        let loaded = LoadedConfig {
            config,
            origin: "test".into(),
            base_dir: ".".into(),
        };
        let synthesis = gains::synthesize(&loaded).expect("gains");
        let design = design_estimator(&loaded, &synthesis).expect("estimator");
        let model = gains::plant(&synthesis.preset, "test").expect("plant");
        (design.params, model)
    }

    fn upright(seq: u64) -> RawSensorSample {
        RawSensorSample {
            seq,
            stamp_ns: 1_000_000 * seq,
            imu_stamp_ns: 1_000_000 * seq - 50_000,
            gyro_rad_s: [1e-4 * seq as f64, 0.0, 0.0],
            accel_m_s2: [0.0, 0.0, 9.81],
            encoder_counts_per_rev: 4096,
            ..RawSensorSample::default()
        }
    }

    #[test]
    fn the_sample_is_stamped_by_its_older_measurement() {
        let e = Estimate::default();
        let raw = upright(3);
        assert_eq!(e.as_sample(&raw, 5.5).stamp_ns, raw.imu_stamp_ns);
        let no_imu_stamp = RawSensorSample {
            imu_stamp_ns: 0,
            ..raw
        };
        assert_eq!(e.as_sample(&no_imu_stamp, 5.5).stamp_ns, raw.stamp_ns);
        assert_eq!(e.as_sample(&raw, 5.5).seq, 3);
    }

    #[test]
    fn a_sample_seen_before_changes_nothing_and_counts_no_repeat() {
        let (params, model) = raw_design();
        let (first, _) = estimate(&params, &model, &EstimatorState::default(), &upright(1));
        assert_eq!(first.last_seq, 1);
        // The same sample again: no update (no innovation), the estimate where it was,
        // the IMU's repeat not counted.
        let (again, out) = estimate(&params, &model, &first, &upright(1));
        assert_eq!(out.innovation, [0.0; MEASUREMENTS]);
        assert_eq!(again.z, first.z);
        assert_eq!(again.stuck_samples, 0);
        assert_eq!(again.last_seq, 1);
        // New samples with identical IMU readings are counted, and the limit is a fault.
        let mut state = again;
        let mut faults = Vec::new();
        for seq in 2..2 + u64::from(params.imu_stuck_samples) {
            let raw = RawSensorSample {
                gyro_rad_s: upright(1).gyro_rad_s,
                ..upright(seq)
            };
            let (next, out) = estimate(&params, &model, &state, &raw);
            state = next;
            faults.push(out.fault);
        }
        let stuck_at = faults
            .iter()
            .position(|f| *f == Some(EstimatorFault::ImuStuck));
        // The first new sample is the first repeat: `imu_stuck_samples` identical
        // readings in a row after `imu_stuck_samples - 1` repeats.
        assert_eq!(
            stuck_at,
            Some(params.imu_stuck_samples as usize - 2),
            "{faults:?}"
        );
    }

    /// The bicycle's exact measurements at state `x` under voltage `u` (no noise, no
    /// bias, an encoder fine enough not to matter).
    fn exact_sample(
        params: &EstimatorParams,
        model: &impl Model<5, 1>,
        x: &SVector<f64, 5>,
        u: f64,
        seq: u64,
        stamp_ns: u64,
    ) -> RawSensorSample {
        let counts_per_rev: u32 = 1 << 30;
        let roll_acc = model.f(x, &Vector1::new(u))[1];
        let g = params.gravity_m_s2;
        let h = params.imu_height_m;
        RawSensorSample {
            seq,
            stamp_ns,
            imu_stamp_ns: stamp_ns,
            gyro_rad_s: [x[1], 0.0, 0.0],
            accel_m_s2: [
                0.0,
                g * x[0].sin() - h * roll_acc,
                g * x[0].cos() - h * x[1] * x[1],
            ],
            motor_current_a: x[4] / params.torque_constant_nm_per_a,
            encoder_count: (x[2] * f64::from(counts_per_rev) / std::f64::consts::TAU).round()
                as i64,
            encoder_counts_per_rev: counts_per_rev,
            raw_flags: RAW_CURRENT_MEASURED,
            ..RawSensorSample::default()
        }
    }

    #[test]
    fn each_command_acts_from_its_stamp_even_on_a_late_tick() {
        // The oracle: a bicycle integrated finely with each voltage from its command's
        // stamp, measured exactly 1.8 ms before each tick. Whatever the tick's timing,
        // the filter's prediction of those measurements is then exact up to RK4's error:
        // no innovation. The commands alternate by 20 V, as on the sensors' noise, and
        // tick 12 runs 9 ms late (the case that once tripped the divergence check).
        let (params, model) = raw_design();
        assert!(params.current_measured);
        let period_ns = (params.dt_s * 1e9).round() as u64;
        let delay_ns = 1_800_000;
        let wake_ns = |k: u64| 1_000_000_000 + k * period_ns + if k == 12 { 9_000_000 } else { 0 };
        // Events in time order: (time, Some(voltage) for a command, None for a sample).
        let mut events = Vec::new();
        for k in 0..30u64 {
            events.push((wake_ns(k) - delay_ns, None));
            events.push((wake_ns(k), Some(if k % 2 == 0 { 10.0 } else { -10.0 })));
        }
        events.sort_by_key(|e| e.0);
        let mut x = SVector::<f64, 5>::zeros();
        let mut u = 0.0;
        let mut t_ns = events[0].0;
        let mut state = EstimatorState::default();
        let mut seq = 0;
        let mut worst = [0.0f64; MEASUREMENTS];
        for (at_ns, command) in events {
            // The truth up to the event, in steps of at most 10 us.
            let span = (at_ns - t_ns) as f64 * 1e-9;
            let steps = (span / 1e-5).ceil().max(1.0);
            for _ in 0..steps as u32 {
                x = rk4_step(&model, &x, &Vector1::new(u), span / steps);
            }
            t_ns = at_ns;
            match command {
                None => {
                    seq += 1;
                    let raw = exact_sample(&params, &model, &x, u, seq, at_ns);
                    let (next, out) = estimate(&params, &model, &state, &raw);
                    assert_eq!(out.fault, None, "sample {seq}");
                    for (w, v) in worst.iter_mut().zip(out.innovation) {
                        *w = w.max(v.abs());
                    }
                    state = next;
                }
                Some(voltage_v) => {
                    u = voltage_v;
                    state.commanded(&MotorCommand {
                        stamp_ns: at_ns,
                        voltage_v,
                        mode: COMMAND_MODE_VOLTAGE,
                        ..MotorCommand::default()
                    });
                }
            }
        }
        // Against the innovation's own standard deviation: below 1e-4 of it (RK4 at the
        // filter's substeps leaves a few 1e-6; the voltage held over the whole interval,
        // as before, left 0.2 sigma on the gyro and 2.4 to 3.6 on the others).
        let s = SMatrix::<f64, MEASUREMENTS, MEASUREMENTS>::from_fn(|i, j| {
            params.innovation_information[i][j]
        })
        .try_inverse()
        .expect("S");
        for (i, w) in worst.iter().enumerate() {
            let sigma = s[(i, i)].sqrt();
            assert!(
                *w < 1e-4 * sigma,
                "measurement {i}: {w} against sigma {sigma}"
            );
        }
        // A command the estimator has not yet passed stays pending (the next sample is
        // before it), and none is lost.
        assert_eq!(state.pending_commands, 1);
        assert_eq!(state.pending[0].1, -10.0);
    }

    #[test]
    fn commands_beyond_the_pending_capacity_fold_into_the_oldest_voltage() {
        let mut state = EstimatorState::default();
        for k in 0..(PENDING_COMMANDS as u64 + 2) {
            state.commanded(&MotorCommand {
                stamp_ns: 10 * (k + 1),
                voltage_v: k as f64,
                mode: COMMAND_MODE_VOLTAGE,
                ..MotorCommand::default()
            });
        }
        assert_eq!(state.pending_commands, PENDING_COMMANDS);
        // The two oldest (0 V, 1 V) were folded in: 1 V acts from the start.
        assert_eq!(state.voltage_v, 1.0);
        assert_eq!(state.pending[0], (30, 2.0));
        // Settling at a time between stamps keeps the newer ones.
        state.settle_at(45);
        assert_eq!(state.voltage_v, 3.0);
        assert_eq!(state.pending(), &[(50, 4.0), (60, 5.0)]);
        // The schedule over the next 20 ns from a sample stamped 45: 3 V for 5 ns,
        // 4 V for 10, 5 V for 5.
        state.last_encoder.1 = 45;
        let schedule = input_schedule(&state, 20e-9, true);
        let pieces: Vec<(f64, f64)> = schedule.pieces().to_vec();
        assert_eq!(pieces.len(), 3);
        for ((d, v), (want_d, want_v)) in
            pieces.iter().zip([(5e-9, 3.0), (10e-9, 4.0), (5e-9, 5.0)])
        {
            assert!((d - want_d).abs() < 1e-18 && *v == want_v, "{pieces:?}");
        }
        // An off command acts as 0 V.
        state.commanded(&MotorCommand::default());
        state.settle_all();
        assert_eq!((state.voltage_v, state.pending_commands), (0.0, 0));
    }
}
