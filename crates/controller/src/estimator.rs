//! The state estimator of raw mode: from what a bike computer measures (a gyro and an
//! accelerometer on the frame, an encoder on the pendulum, maybe a current sense) to
//! the state `[roll, roll_rate, pendulum_angle, pendulum_rate, motor_torque]` the gain
//! needs. Pure and allocation-free like [`crate::step()`]: the [`crate::Controller`]'s
//! tick runs [`Estimator::update`] (that is, [`estimate`]) on every raw sample that
//! arrived since the previous tick ([`RawBatch`]), gives the step the [`SensorSample`]
//! it forms ([`Estimate::as_sample`]), and tells the estimator the voltage it
//! commanded ([`EstimatorState::commanded`]).
//!
//! # The filter
//!
//! An extended Kalman filter with its covariance, on the motor model, with seven
//! states: the plant's five, the gyro's bias and the current sense's offset (both
//! random walks). It runs at the driver's rate, sample by sample, by the samples' own
//! stamps:
//!
//! 1. **Predict** from the previous sample's stamp to this one's: the mean with the
//!    nonlinear model (RK4, each command's voltage from the command's stamp on), the
//!    covariance with the model's Jacobian at upright (`P = F P F' + Q dt`, `F =
//!    exp(A dt)` by scaling and squaring).
//! 2. **Detect a push.** The model has no pushes: a hand on the saddle changes the roll
//!    rate in an instant. A gyro innovation beyond `push_gate_sigma` standard
//!    deviations is taken to be one, and the rates' covariance gets the variance of a
//!    push (`push_roll_rate_deg_s`) before the update, so the filter follows it within
//!    a sample instead of trusting a model that no longer describes the bicycle. The
//!    model noise can therefore stay as small as the model is good, which is what
//!    makes the estimate (and so the motor) quiet at rest.
//! 3. **Update** with each measurement in turn (`y = [gyro_x, f_y, encoder angle,
//!    current]`; the current's row unused without a current sense), each with its
//!    scalar gain: the sum of the scalar normalized innovations squared is the joint
//!    one, `nis = v' S^-1 v`.
//!
//! After the tick's samples the mean is predicted on to the tick's own time (the
//! sensors' delay and the time the samples waited), so that the gain acts on the
//! bicycle as it is when the command goes out.
//!
//! The accelerometer, fixed on the frame at height `h` above the ground line, measures
//! the specific force of its point: `f_y = g sin(roll) - h roll_acc` (body frame; see
//! the contract's frames). The pendulum's reaction reaches it through `roll_acc`, which
//! the model gives as a function of the state and the voltage: the filter predicts it
//! with the nonlinear model.
//!
//! # Checks
//!
//! - The normalized innovation squared, averaged over `innovation_window_s`, has the
//!   number of measurements as its expected value; above `innovation_limit` times that,
//!   or with more than [`MAX_PUSHES_IN_WINDOW`] pushes within the window (a filter that
//!   needs a push every few samples does not describe the bicycle),
//!   [`EstimatorFault::Diverged`] latches the safe state, and the filter starts over
//!   from the next sample (it must converge again before an arm).
//! - A stuck IMU (every gyro and accelerometer value bit-for-bit the same for
//!   `imu_stuck_samples` new samples: a live MEMS sensor's noise never repeats), a
//!   saturated one (a reading at or beyond its full-scale range) and non-finite values
//!   are faults too.
//! - A sample stamped at or before the newest one used (duplicated, or out of order)
//!   is dropped and counted ([`Estimate::dropped_samples`]), never integrated twice.
//!
//! # Convergence
//!
//! The filter starts with the gyro's bias and the current's offset unknown
//! (`initial_gyro_bias_deg_s`, `initial_current_offset_a`). It has converged
//! ([`Estimate::converged`]) when the standard deviation of each has come within
//! `arm_settled_ratio` of its steady-state value or below a good-enough one
//! (`arm_gyro_bias_std_deg_s`, `arm_current_offset_std_a`; together the design's
//! [`EstimatorParams::arm_gyro_bias_std_rad_s`] and
//! [`EstimatorParams::arm_current_offset_std_a`]), and the averaged innovation is within
//! twice its expected value; until then the step refuses to arm.

use nalgebra::{SMatrix, SVector, Vector1};
use serde::{Deserialize, Serialize};
use standstill_dynamics::{LateralBike, Model, WithMotor, rk4_step};

use crate::config::EstimatorKind;
use crate::contract::{
    COMMAND_MODE_VOLTAGE, MotorCommand, RAW_CURRENT_MEASURED, RawSensorSample, SensorSample,
};

/// States of the Kalman filter: the plant's five, the gyro's bias, the current's
/// offset.
pub const ESTIMATED_STATES: usize = 7;
/// Measurements: gyro x, accelerometer y, encoder angle, motor current.
pub const MEASUREMENTS: usize = 4;
/// Index of the gyro's bias in the Kalman state.
pub const BIAS: usize = 5;
/// Index of the current sense's offset in the Kalman state.
pub const CURRENT_OFFSET: usize = 6;
/// Commands the estimator holds that are newer than its newest sample (one per tick;
/// more than this many ticks without a new sample and the oldest is taken to have
/// acted from the start of the interval, by when the step has gone safe on the
/// sample's age anyway).
pub const PENDING_COMMANDS: usize = 4;
/// The most raw samples one tick takes: at 1 kHz and 100 Hz a tick has 10, a late one
/// more; beyond this many the oldest are dropped (and counted).
pub const RAW_BATCH: usize = 32;
/// Pushes within `innovation_window_s` that mean the filter no longer describes the
/// bicycle.
pub const MAX_PUSHES_IN_WINDOW: usize = 4;
/// The averaged innovation, in multiples of its expected value, below which the filter
/// may count as converged.
pub const CONVERGED_NIS_RATIO: f64 = 2.0;

/// Indices of the measurements in `y` (and of the innovation).
pub mod measurement {
    /// The gyro's x axis (roll rate plus bias), rad/s.
    pub const GYRO: usize = 0;
    /// The accelerometer's y axis (specific force), m/s^2.
    pub const ACCEL: usize = 1;
    /// The encoder's angle, rad.
    pub const ENCODER: usize = 2;
    /// The motor current (torque over `k_t` plus the offset), A.
    pub const CURRENT: usize = 3;
}

/// Why the estimate cannot be trusted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum EstimatorFault {
    /// The Kalman filter's averaged normalized innovation exceeded its limit, or it
    /// needed too many pushes.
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

/// The raw samples that arrived for one tick, oldest first, in a fixed-size buffer (no
/// allocation). When more than [`RAW_BATCH`] arrive the oldest are dropped and counted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RawBatch {
    samples: [RawSensorSample; RAW_BATCH],
    len: usize,
    overflowed: u32,
}

impl Default for RawBatch {
    fn default() -> Self {
        Self {
            samples: [RawSensorSample::default(); RAW_BATCH],
            len: 0,
            overflowed: 0,
        }
    }
}

impl RawBatch {
    /// A batch of one sample.
    pub fn of(sample: RawSensorSample) -> Self {
        let mut batch = Self::default();
        batch.push(sample);
        batch
    }

    /// Appends a sample; a full batch drops its oldest.
    pub fn push(&mut self, sample: RawSensorSample) {
        if self.len == RAW_BATCH {
            self.samples.copy_within(1.., 0);
            self.len -= 1;
            self.overflowed = self.overflowed.saturating_add(1);
        }
        self.samples[self.len] = sample;
        self.len += 1;
    }

    /// The samples, oldest first.
    pub fn samples(&self) -> &[RawSensorSample] {
        &self.samples[..self.len]
    }

    /// The newest sample.
    pub fn newest(&self) -> Option<&RawSensorSample> {
        self.samples().last()
    }

    /// No sample.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Samples dropped because the batch was full.
    pub fn overflowed(&self) -> u32 {
        self.overflowed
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
    /// The driver's nominal sample period, s (the noise per sample is for it).
    pub sample_period_s: f64,
    /// The longest RK4 step of the prediction, s.
    pub max_prediction_step_s: f64,
    /// Height of the IMU above the ground line, m.
    pub imu_height_m: f64,
    /// Gravity, m/s^2.
    pub gravity_m_s2: f64,
    /// Motor torque constant, N m/A.
    pub torque_constant_nm_per_a: f64,
    /// The augmented continuous model at upright, `z' = A z + B u` (its Jacobian: the
    /// covariance's prediction; the mean's is nonlinear).
    pub a: [[f64; ESTIMATED_STATES]; ESTIMATED_STATES],
    /// Its input column.
    pub b: [f64; ESTIMATED_STATES],
    /// The linearized measurement model `y = C z + D u`.
    pub c: [[f64; ESTIMATED_STATES]; MEASUREMENTS],
    /// Its feed-through.
    pub d: [f64; MEASUREMENTS],
    /// The variance of one sample's noise of each measurement.
    pub noise_variance: [f64; MEASUREMENTS],
    /// The process noise's intensity on each state, per second (`Q dt` over an
    /// interval `dt`).
    pub process_noise: [f64; ESTIMATED_STATES],
    /// The standard deviation of each state at the first sample.
    pub initial_std: [f64; ESTIMATED_STATES],
    /// A gyro innovation beyond this many standard deviations is a push.
    pub push_gate_sigma: f64,
    /// The standard deviation of a push's roll rate, rad/s (added to the covariance).
    pub push_roll_rate_rad_s: f64,
    /// The current is measured (else the model supplies it).
    pub current_measured: bool,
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
    /// Converged: the gyro bias's standard deviation below this, rad/s.
    pub arm_gyro_bias_std_rad_s: f64,
    /// Converged: the current offset's standard deviation below this, A (ignored
    /// without a current sense).
    pub arm_current_offset_std_a: f64,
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

/// The estimator's memory between samples.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EstimatorState {
    /// The estimate at the newest sample's stamp: `[roll, roll_rate, pendulum_angle,
    /// pendulum_rate, motor_torque, gyro_bias, current_offset]`.
    pub z: [f64; ESTIMATED_STATES],
    /// Its covariance.
    pub p: [[f64; ESTIMATED_STATES]; ESTIMATED_STATES],
    /// The voltage in effect at the newest sample's stamp, V: the prediction to the
    /// next sample starts with it.
    pub voltage_v: f64,
    /// The commands given after that stamp, oldest first, as `(stamp_ns, voltage_v)`:
    /// each acts from its stamp on. The first [`pending_commands`](Self::pending_commands)
    /// entries are in use.
    pub pending: [(u64, f64); PENDING_COMMANDS],
    /// How many entries of `pending` are in use.
    pub pending_commands: usize,
    /// The averaged normalized innovation squared.
    pub nis_average: f64,
    /// Sequence number of the newest raw sample used (0 before the first).
    pub last_seq: u64,
    /// Stamp of the newest raw sample used, ns.
    pub last_stamp_ns: u64,
    /// The encoder's count at the newest sample used.
    pub last_count: i64,
    /// Samples whose estimate the encoder's interval had to pull back (the encoder's
    /// measurement `Outside` its count).
    pub encoder_clips: u64,
    /// Samples whose encoder disagreed beyond the push gate, so that the angle's and
    /// the pendulum rate's covariance were widened by a count's.
    pub encoder_resets: u64,
    /// The IMU's readings of the newest sample, as bits (for the stuck check).
    pub last_imu_bits: [u64; 6],
    /// New samples in a row with the same IMU readings.
    pub stuck_samples: u32,
    /// Samples dropped: duplicated, out of order, or beyond a tick's batch.
    pub dropped_samples: u64,
    /// Pushes detected since the start.
    pub pushes: u64,
    /// The stamps of the newest pushes, newest last (0: none).
    pub push_stamps_ns: [u64; MAX_PUSHES_IN_WINDOW],
    /// Times the filter started over after it diverged.
    pub restarts: u64,
}

impl EstimatorState {
    /// Forgets the estimate: the next sample starts the filter again as the first one
    /// did (its counts of dropped samples and pushes stay).
    fn restart(&mut self) {
        // The IMU's stuck count is the sensor's, not the estimate's: it goes on.
        self.last_seq = 0;
        self.push_stamps_ns = [0; MAX_PUSHES_IN_WINDOW];
        self.restarts = self.restarts.saturating_add(1);
    }

    /// Records the voltage the tick commanded (0 when the motor is off), acting from
    /// the command's stamp: the time it was formed and published, its tick's time plus
    /// the time the controller took. The next sample is usually stamped after it, so
    /// the prediction to that sample holds the previous voltage up to the stamp and
    /// this one after it.
    ///
    /// (Holding the new voltage over the whole interval was wrong by a sensor delay
    /// every tick, and by a whole period when a tick ran late: with the command
    /// alternating by 15 V from tick to tick on the sensors' noise, that alone once
    /// drove the averaged innovation past its limit and dropped the bicycle. Letting it
    /// act from the tick's time would be wrong by the controller's time on a driver
    /// that applies a command when it arrives: about 1 ms with the MPC.)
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
    let start_ns = state.last_stamp_ns;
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
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// The estimated state at the tick's time `[roll, roll_rate, pendulum_angle,
    /// pendulum_rate, motor_torque]` (predicted on from the newest sample).
    pub state: [f64; 5],
    /// The estimated gyro bias, rad/s.
    pub gyro_bias_rad_s: f64,
    /// The estimated current offset, A.
    pub current_offset_a: f64,
    /// The standard deviation of each estimated state at the newest sample (the square
    /// roots of the covariance's diagonal).
    pub std: [f64; ESTIMATED_STATES],
    /// The newest sample's innovation `y - h(z-)`; zeros for a tick without a sample.
    pub innovation: [f64; MEASUREMENTS],
    /// Each sample's innovations of this tick, normalized by their standard deviation
    /// (oldest first; the first [`samples`](Self::samples) rows are in use).
    pub normalized_innovations: [[f64; MEASUREMENTS]; RAW_BATCH],
    /// The normalized innovation squared, averaged over this tick's samples (0 for a
    /// tick without one).
    pub nis: f64,
    /// Its running average over `innovation_window_s`.
    pub nis_average: f64,
    /// Samples this tick used.
    pub samples: u32,
    /// Samples dropped since the start (duplicated, out of order, beyond a batch).
    pub dropped_samples: u64,
    /// Pushes detected since the start.
    pub pushes: u64,
    /// Samples since the start whose estimate the encoder's interval pulled back.
    pub encoder_clips: u64,
    /// The bias and offset are known well enough to arm (see the module docs).
    pub converged: bool,
    /// A fault that makes the estimate unusable.
    pub fault: Option<EstimatorFault>,
}

impl Default for Estimate {
    fn default() -> Self {
        Self {
            state: [0.0; 5],
            gyro_bias_rad_s: 0.0,
            current_offset_a: 0.0,
            std: [0.0; ESTIMATED_STATES],
            innovation: [0.0; MEASUREMENTS],
            normalized_innovations: [[0.0; MEASUREMENTS]; RAW_BATCH],
            nis: 0.0,
            nis_average: 0.0,
            samples: 0,
            dropped_samples: 0,
            pushes: 0,
            encoder_clips: 0,
            converged: false,
            fault: None,
        }
    }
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

    /// The gyro bias's standard deviation, rad/s.
    pub fn gyro_bias_std_rad_s(&self) -> f64 {
        self.std[BIAS]
    }

    /// The current offset's standard deviation, A.
    pub fn current_offset_std_a(&self) -> f64 {
        self.std[CURRENT_OFFSET]
    }

    /// The tick's normalized innovations in use.
    pub fn normalized_innovations(&self) -> &[[f64; MEASUREMENTS]] {
        &self.normalized_innovations[..self.samples as usize]
    }
}

/// The encoder's angle of a raw sample, rad.
pub fn encoder_angle_rad(raw: &RawSensorSample) -> f64 {
    raw.encoder_count as f64 * std::f64::consts::TAU / f64::from(raw.encoder_counts_per_rev)
}

/// What one sample did.
#[derive(Debug, Clone, Copy, PartialEq)]
enum SampleOutcome {
    /// No sample (sequence number 0).
    Seen,
    /// Stamped at or before the newest sample used: dropped.
    Dropped,
    /// The first sample: the estimate starts from it.
    Started,
    /// A fault: the estimate stays where it was.
    Fault(EstimatorFault),
    /// Predicted to and updated with it.
    Updated {
        innovation: [f64; MEASUREMENTS],
        normalized: [f64; MEASUREMENTS],
        nis: f64,
    },
}

/// One tick of the estimator on the samples that arrived since the previous one, with
/// `model` the plant the gain was designed for and `now_ns` the tick's time (the
/// estimate is predicted on to it). Each sample is used in turn (see the module docs);
/// a tick without one predicts on from the newest.
pub fn estimate<M: Model<5, 1> + ?Sized>(
    params: &EstimatorParams,
    model: &M,
    state: &EstimatorState,
    batch: &RawBatch,
    now_ns: u64,
) -> (EstimatorState, Estimate) {
    let mut next = *state;
    let mut out = Estimate::default();
    next.dropped_samples = next
        .dropped_samples
        .saturating_add(u64::from(batch.overflowed()));
    let mut nis_sum = 0.0;
    for raw in batch.samples() {
        match update_sample(params, model, &mut next, raw) {
            SampleOutcome::Seen | SampleOutcome::Started => {}
            SampleOutcome::Dropped => next.dropped_samples = next.dropped_samples.saturating_add(1),
            SampleOutcome::Fault(fault) => out.fault = out.fault.or(Some(fault)),
            SampleOutcome::Updated {
                innovation,
                normalized,
                nis,
            } => {
                out.innovation = innovation;
                out.normalized_innovations[out.samples as usize] = normalized;
                out.samples += 1;
                nis_sum += nis;
                if diverged(params, &next) {
                    out.fault = out.fault.or(Some(EstimatorFault::Diverged));
                    // The step latches the safe state on the fault; the filter starts
                    // over from the next sample, and must converge again before an
                    // arm. (A covariance as small as a converged filter's never lets
                    // the estimate back from a gross error: a bicycle stood up again
                    // after a fall would stay "diverged" for good.)
                    next.restart();
                }
            }
        }
    }
    if out.samples > 0 {
        out.nis = nis_sum / f64::from(out.samples);
    }
    out.state = extrapolate(params, model, &next, now_ns);
    out.gyro_bias_rad_s = next.z[BIAS];
    out.current_offset_a = next.z[CURRENT_OFFSET];
    out.std = std::array::from_fn(|i| next.p[i][i].max(0.0).sqrt());
    out.nis_average = next.nis_average;
    out.dropped_samples = next.dropped_samples;
    out.pushes = next.pushes;
    out.encoder_clips = next.encoder_clips;
    out.converged = next.last_seq != 0 && converged(params, &out);
    (next, out)
}

/// Whether the averaged innovation or the pushes say the filter no longer describes
/// the bicycle.
fn diverged(params: &EstimatorParams, state: &EstimatorState) -> bool {
    let expected = params.measurements_used() as f64;
    let window_ns = (params.innovation_window_s * 1e9) as u64;
    let oldest_push = state.push_stamps_ns[0];
    state.nis_average > params.innovation_limit * expected
        || (oldest_push != 0 && state.last_stamp_ns.saturating_sub(oldest_push) < window_ns)
}

/// The convergence test of the module docs.
fn converged(params: &EstimatorParams, out: &Estimate) -> bool {
    let offset_known =
        !params.current_measured || out.current_offset_std_a() <= params.arm_current_offset_std_a;
    out.gyro_bias_std_rad_s() <= params.arm_gyro_bias_std_rad_s
        && offset_known
        && out.nis_average <= CONVERGED_NIS_RATIO * params.measurements_used() as f64
}

/// One raw sample: the checks, then predict and update (or start).
fn update_sample<M: Model<5, 1> + ?Sized>(
    params: &EstimatorParams,
    model: &M,
    state: &mut EstimatorState,
    raw: &RawSensorSample,
) -> SampleOutcome {
    if raw.seq == 0 {
        return SampleOutcome::Seen;
    }
    let first = state.last_seq == 0;
    if !first && raw.stamp_ns <= state.last_stamp_ns {
        return SampleOutcome::Dropped;
    }
    let before = *state;
    if let Some(fault) = imu_fault(params, &before, raw, state) {
        // The estimate stays where the last good sample put it (the step goes safe on
        // the fault or on the sample's age); the next is predicted to from there.
        return SampleOutcome::Fault(fault);
    }
    if first {
        state.z = initial_state(params, raw);
        state.p = diagonal(&params.initial_std.map(|s| s * s));
        state.nis_average = params.measurements_used() as f64;
        state.last_seq = raw.seq;
        state.last_stamp_ns = raw.stamp_ns;
        state.last_count = raw.encoder_count;
        state.settle_all();
        return SampleOutcome::Started;
    }
    let (elapsed, timed) = elapsed_s(params, &before, raw);
    let schedule = input_schedule(&before, elapsed, timed);
    let prior_z = predict(params, model, &before.z, &schedule);
    let mut p = to_matrix(&before.p);
    let f = transition(params, elapsed);
    p = f * p * f.transpose();
    for i in 0..ESTIMATED_STATES {
        p[(i, i)] += params.process_noise[i] * elapsed;
    }
    let update = measurement_update(
        params,
        model,
        prior_z,
        p,
        raw,
        schedule.end_voltage_v(),
        elapsed,
        state,
    );
    let alpha = (elapsed / params.innovation_window_s).min(1.0);
    state.nis_average += alpha * (update.2 - state.nis_average);
    state.last_seq = raw.seq;
    state.last_stamp_ns = raw.stamp_ns;
    state.last_count = raw.encoder_count;
    if timed {
        state.settle_at(raw.stamp_ns);
    } else {
        state.settle_all();
    }
    SampleOutcome::Updated {
        innovation: update.0,
        normalized: update.1,
        nis: update.2,
    }
}

/// The measurement update at a sample, one measurement at a time, with the push
/// detection on the gyro and the encoder's edges ([`encoder_measurement`]): writes the
/// posterior into `state` and gives the innovation, the normalized innovation (NaN for
/// a measurement this sample did not have) and the normalized innovation squared.
#[allow(clippy::too_many_arguments)]
fn measurement_update<M: Model<5, 1> + ?Sized>(
    params: &EstimatorParams,
    model: &M,
    prior_z: [f64; ESTIMATED_STATES],
    prior_p: SMatrix<f64, ESTIMATED_STATES, ESTIMATED_STATES>,
    raw: &RawSensorSample,
    voltage_v: f64,
    elapsed_s: f64,
    state: &mut EstimatorState,
) -> ([f64; MEASUREMENTS], [f64; MEASUREMENTS], f64) {
    let y = measurements(params, raw);
    let mut z = SVector::<f64, ESTIMATED_STATES>::from(prior_z);
    let mut p = prior_p;
    let mut innovation = [0.0; MEASUREMENTS];
    let mut normalized = [f64::NAN; MEASUREMENTS];
    let mut nis = 0.0;
    for i in 0..params.measurements_used() {
        let h = SVector::<f64, ESTIMATED_STATES>::from(params.c[i]);
        let (v, noise_variance, statistical) = if i == measurement::ENCODER {
            match encoder_measurement(raw, state.last_count, z[2], z[3], elapsed_s) {
                EncoderMeasurement::Edge {
                    angle_rad,
                    variance,
                } => (angle_rad - z[2], variance, true),
                EncoderMeasurement::Outside {
                    centre_rad,
                    variance,
                } => {
                    state.encoder_clips = state.encoder_clips.saturating_add(1);
                    (centre_rad - z[2], variance, false)
                }
                EncoderMeasurement::Inside => continue,
            }
        } else {
            let predicted = predicted_measurement(params, model, &z, voltage_v, i);
            (y[i] - predicted, params.noise_variance[i], true)
        };
        let mut ph = p * h;
        let mut s = h.dot(&ph) + noise_variance;
        if statistical && v * v > params.push_gate_sigma.powi(2) * s {
            // Beyond the gate the filter is surer than it has reason to be: widen the
            // states the measurement says moved, and count it.
            let widening = match i {
                measurement::GYRO => {
                    // A push: the rates may have changed by anything like a push's size.
                    state.pushes = state.pushes.saturating_add(1);
                    state.push_stamps_ns.copy_within(1.., 0);
                    state.push_stamps_ns[MAX_PUSHES_IN_WINDOW - 1] = raw.stamp_ns;
                    let push = params.push_roll_rate_rad_s.powi(2);
                    Some([(1, push), (3, push)])
                }
                measurement::ENCODER => {
                    // Its model noise is small, for a quiet motor at rest, and an edge is
                    // trusted to 0.01 counts: the angle may be off by a count, and the
                    // rate by a count over the interval. (Without it, after the simulated
                    // driver stalled for 3-5 ms in the MPC's 200 deg/s swing, the
                    // encoder's innovation stayed at about a count for the whole swing,
                    // the gyro bias wandered by 0.003 rad/s, and the averaged innovation
                    // reached 8-13.)
                    state.encoder_resets = state.encoder_resets.saturating_add(1);
                    let q = std::f64::consts::TAU / f64::from(raw.encoder_counts_per_rev);
                    let dt = elapsed_s.max(params.sample_period_s);
                    Some([(2, q * q), (3, (q / dt).powi(2))])
                }
                _ => None,
            };
            if let Some(widening) = widening {
                for (j, variance) in widening {
                    p[(j, j)] += variance;
                }
                ph = p * h;
                s = h.dot(&ph) + noise_variance;
            }
        }
        let k = ph / s;
        z += k * v;
        p -= k * ph.transpose();
        innovation[i] = v;
        if statistical {
            normalized[i] = v / s.sqrt();
            nis += v * v / s;
        }
    }
    // Keep the covariance symmetric against rounding.
    let p = (p + p.transpose()) * 0.5;
    state.z = std::array::from_fn(|i| z[i]);
    state.p = std::array::from_fn(|i| std::array::from_fn(|j| p[(i, j)]));
    (innovation, normalized, nis)
}

/// The standard deviation of where a quadrature encoder's edge lies, in counts: the
/// lines of a real disc are not spaced perfectly (the simulated one's are).
const ENCODER_EDGE_STD_COUNTS: f64 = 0.01;

/// What one sample's encoder count says about the pendulum's angle.
#[derive(Debug, Clone, Copy, PartialEq)]
enum EncoderMeasurement {
    /// The count changed: the angle crossed an edge since the previous sample. With
    /// one count of change, the angle now is the edge plus half the travel at the
    /// rate over the interval, give or take a uniform spread over it; with more, the
    /// count's centre with the quantization's variance (the motion makes it white).
    Edge { angle_rad: f64, variance: f64 },
    /// The count did not change and the estimate lies in its interval: nothing new.
    Inside,
    /// The count did not change but the estimate left its interval: the count's
    /// centre, with the variance of a uniform spread over the count, pulls it back
    /// (not a statistical innovation: it is taken only when the estimate is outside).
    Outside { centre_rad: f64, variance: f64 },
}

/// The encoder's measurement at a sample, against the estimate's angle and rate.
///
/// Treating the count's quantization as white noise is wrong at rest: the pendulum
/// then moves by less than a count between samples, so the quantization error is a
/// slow sawtooth, and a filter that averages it as white noise is sure of an angle
/// that is wrong by up to half a count, with innovations correlated from sample to
/// sample (lag-1 autocorrelation 0.85-0.9 measured). An edge, instead, places the
/// angle precisely at the instant it is crossed.
fn encoder_measurement(
    raw: &RawSensorSample,
    last_count: i64,
    angle_rad: f64,
    rate_rad_s: f64,
    elapsed_s: f64,
) -> EncoderMeasurement {
    let q = std::f64::consts::TAU / f64::from(raw.encoder_counts_per_rev);
    let count = raw.encoder_count;
    match count - last_count {
        0 => {
            let centre = count as f64 * q;
            if (angle_rad - centre).abs() > 0.5 * q {
                // Somewhere in the count, as far as it knows: the count's centre with
                // the variance of a uniform spread over it. (Pinning the estimate to
                // the edge instead, with an edge's small variance, claimed knowledge
                // the count does not give, and through the covariance moved the roll
                // by up to 0.07 deg in a tick.)
                EncoderMeasurement::Outside {
                    centre_rad: centre,
                    variance: q * q / 12.0,
                }
            } else {
                EncoderMeasurement::Inside
            }
        }
        step @ (-1 | 1) => {
            // Crossed at an instant uniform over the interval, moving at about the rate
            // (its sign as the step's: a rate the other way cannot have crossed): the
            // angle now is past the edge by a uniform part of the travel. (Writing the
            // edge as the angle less the rate times half the interval, with the rate's
            // own variance in the spread, measured worse: lag-1 autocorrelations of
            // 0.17 against 0.09.)
            let travel = (rate_rad_s * elapsed_s).abs().min(q);
            EncoderMeasurement::Edge {
                angle_rad: (count as f64 - 0.5 * step as f64) * q + step as f64 * 0.5 * travel,
                variance: travel * travel / 12.0 + (ENCODER_EDGE_STD_COUNTS * q).powi(2),
            }
        }
        _ => EncoderMeasurement::Edge {
            angle_rad: count as f64 * q,
            variance: q * q / 12.0,
        },
    }
}

/// The mean predicted from the newest sample on to `now_ns` with the commands given
/// since: what the step acts on.
fn extrapolate<M: Model<5, 1> + ?Sized>(
    params: &EstimatorParams,
    model: &M,
    state: &EstimatorState,
    now_ns: u64,
) -> [f64; 5] {
    let ahead_s = now_ns.saturating_sub(state.last_stamp_ns) as f64 * 1e-9;
    if state.last_seq == 0 || ahead_s <= 0.0 || ahead_s > 10.0 * params.dt_s {
        return std::array::from_fn(|i| state.z[i]);
    }
    let schedule = input_schedule(state, ahead_s, true);
    let z = predict(params, model, &state.z, &schedule);
    std::array::from_fn(|i| z[i])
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
    // Against the previous good sample's readings, across a restart of the filter too.
    let seen_one = state.last_seq != 0 || state.last_stamp_ns != 0;
    next.stuck_samples = if seen_one && bits == state.last_imu_bits {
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
/// encoder, the torque from the current when measured, no bias, no offset.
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
        0.0,
    ]
}

/// The time from the newest sample used to this one, by the samples' own stamps. A
/// stamp more than ten loop periods on (a driver restarting) counts one sample period
/// and is not timed: the stamps do not place the commands in the interval.
fn elapsed_s(
    params: &EstimatorParams,
    state: &EstimatorState,
    raw: &RawSensorSample,
) -> (f64, bool) {
    let elapsed = raw.stamp_ns.saturating_sub(state.last_stamp_ns) as f64 * 1e-9;
    if !(elapsed > 0.0 && elapsed <= 10.0 * params.dt_s) {
        (params.sample_period_s, false)
    } else {
        (elapsed, true)
    }
}

/// The model's prediction of the mean from `z` over the schedule's pieces, each
/// voltage held over its piece (bias and offset carried over), in RK4 steps of at most
/// `max_prediction_step_s`.
fn predict<M: Model<5, 1> + ?Sized>(
    params: &EstimatorParams,
    model: &M,
    z: &[f64; ESTIMATED_STATES],
    schedule: &InputSchedule,
) -> [f64; ESTIMATED_STATES] {
    let mut x = SVector::<f64, 5>::from_fn(|i, _| z[i]);
    let longest = params.max_prediction_step_s;
    for &(duration_s, voltage_v) in schedule.pieces() {
        let u = Vector1::new(voltage_v);
        let substeps = (duration_s / longest).ceil().max(1.0);
        let h = duration_s / substeps;
        for _ in 0..substeps as u32 {
            x = rk4_step(model, &x, &u, h);
        }
    }
    [x[0], x[1], x[2], x[3], x[4], z[BIAS], z[CURRENT_OFFSET]]
}

/// `exp(A dt)` of the augmented linear model, by scaling and squaring a fourth-order
/// Taylor series (`|A dt / 2^s| <= 1/4`: the truncation is below 1e-5 of the result).
fn transition(
    params: &EstimatorParams,
    dt: f64,
) -> SMatrix<f64, ESTIMATED_STATES, ESTIMATED_STATES> {
    let a = to_matrix(&params.a);
    let norm = a.abs().row_sum().max() * dt;
    let squarings = if norm > 0.25 {
        (norm / 0.25).log2().ceil() as u32
    } else {
        0
    };
    let x = a * (dt / f64::from(1u32 << squarings.min(30)));
    let identity = SMatrix::<f64, ESTIMATED_STATES, ESTIMATED_STATES>::identity();
    let x2 = x * x;
    let mut f = identity + x + x2 * 0.5 + x2 * x * (1.0 / 6.0) + x2 * x2 * (1.0 / 24.0);
    for _ in 0..squarings.min(30) {
        f = f * f;
    }
    f
}

/// The prediction of measurement `i` at `z` with voltage `u`: the nonlinear
/// accelerometer model, the others linear.
fn predicted_measurement<M: Model<5, 1> + ?Sized>(
    params: &EstimatorParams,
    model: &M,
    z: &SVector<f64, ESTIMATED_STATES>,
    u: f64,
    i: usize,
) -> f64 {
    match i {
        measurement::GYRO => z[1] + z[BIAS],
        measurement::ACCEL => {
            let x = SVector::<f64, 5>::from_fn(|j, _| z[j]);
            let roll_acc = model.f(&x, &Vector1::new(u))[1];
            params.gravity_m_s2 * z[0].sin() - params.imu_height_m * roll_acc
        }
        measurement::ENCODER => z[2],
        _ => z[4] / params.torque_constant_nm_per_a + z[CURRENT_OFFSET],
    }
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

fn to_matrix(
    rows: &[[f64; ESTIMATED_STATES]; ESTIMATED_STATES],
) -> SMatrix<f64, ESTIMATED_STATES, ESTIMATED_STATES> {
    SMatrix::from_fn(|i, j| rows[i][j])
}

fn diagonal(values: &[f64; ESTIMATED_STATES]) -> [[f64; ESTIMATED_STATES]; ESTIMATED_STATES] {
    std::array::from_fn(|i| std::array::from_fn(|j| if i == j { values[i] } else { 0.0 }))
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

    /// One tick on the samples since the previous one, at the tick's time `now_ns`
    /// (see [`estimate`]).
    pub fn update(&mut self, batch: &RawBatch, now_ns: u64) -> Estimate {
        let (next, out) = estimate(&self.params, &self.model, &self.state, batch, now_ns);
        self.state = next;
        out
    }

    /// Records the command the tick gave ([`EstimatorState::commanded`]).
    pub fn commanded(&mut self, command: &MotorCommand) {
        self.state.commanded(command);
    }

    /// Its parameters.
    pub fn params(&self) -> &EstimatorParams {
        &self.params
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

    fn run(
        params: &EstimatorParams,
        model: &impl Model<5, 1>,
        state: &EstimatorState,
        samples: &[RawSensorSample],
    ) -> (EstimatorState, Estimate) {
        let mut batch = RawBatch::default();
        for s in samples {
            batch.push(*s);
        }
        let now_ns = samples.last().map_or(0, |s| s.stamp_ns);
        estimate(params, model, state, &batch, now_ns)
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
    fn duplicated_and_out_of_order_samples_are_dropped_and_counted() {
        let (params, model) = raw_design();
        let (first, out) = run(&params, &model, &EstimatorState::default(), &[upright(1)]);
        assert_eq!(
            (first.last_seq, out.samples, out.dropped_samples),
            (1, 0, 0)
        );
        // The same sample again, and one stamped before it under a new sequence number:
        // neither is used, both are counted, the estimate is where it was.
        let older = RawSensorSample {
            seq: 7,
            stamp_ns: 500_000,
            ..upright(1)
        };
        let (again, out) = run(&params, &model, &first, &[upright(1), older]);
        assert_eq!(out.samples, 0);
        assert_eq!(out.dropped_samples, 2);
        assert_eq!(again.z, first.z);
        assert_eq!(again.p, first.p);
        assert_eq!(again.last_seq, 1);
        // In one batch, a duplicate between two new samples is dropped and the two are
        // used in order.
        let (next, out) = run(
            &params,
            &model,
            &again,
            &[upright(2), upright(2), upright(3)],
        );
        assert_eq!((out.samples, out.dropped_samples), (2, 3));
        assert_eq!(next.last_seq, 3);
        // A batch beyond its capacity keeps the newest and counts the rest.
        let mut batch = RawBatch::default();
        for seq in 0..(RAW_BATCH as u64 + 3) {
            batch.push(upright(10 + seq));
        }
        assert_eq!(batch.samples().len(), RAW_BATCH);
        assert_eq!(batch.overflowed(), 3);
        assert_eq!(batch.samples()[0].seq, 13);
        let (_, out) = estimate(&params, &model, &next, &batch, 0);
        assert_eq!(out.dropped_samples, 3 + 3);
    }

    #[test]
    fn repeated_imu_readings_are_a_stuck_imu() {
        let (params, model) = raw_design();
        let (mut state, _) = run(&params, &model, &EstimatorState::default(), &[upright(1)]);
        let mut faults = Vec::new();
        for seq in 2..2 + u64::from(params.imu_stuck_samples) {
            let raw = RawSensorSample {
                gyro_rad_s: upright(1).gyro_rad_s,
                ..upright(seq)
            };
            let (next, out) = run(&params, &model, &state, &[raw]);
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
    /// bias, no offset, an encoder fine enough not to matter).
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
            // The y axis is no measurement of the filter's: a dither on it keeps a
            // bicycle at rest from looking like a stuck IMU.
            gyro_rad_s: [x[1], 1e-12 * seq as f64, 0.0],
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
    fn each_command_acts_from_when_it_was_formed_and_the_estimate_reaches_the_tick() {
        // The oracle: a bicycle integrated finely with each voltage from its command's
        // stamp, the time it was formed (the tick's time plus a compute time of
        // 0.1-1.3 ms, as the MPC's solve takes), measured exactly every millisecond,
        // 1.8 ms old when a tick takes it. It stands still for 3 s (0 V: the filter
        // learns that the gyro has no bias), then the commands alternate by 20 V, and
        // tick 312 runs 9 ms late (the case that once tripped the divergence check).
        // Whatever the tick's timing, the filter's prediction of those measurements is
        // then exact up to RK4's error: no innovation to speak of. The estimate each
        // tick gives is predicted to the tick's time: it matches the truth then.
        let (params, model) = raw_design();
        assert!(params.current_measured);
        let period_ns = (params.dt_s * 1e9).round() as u64;
        let delay_ns = 1_800_000;
        let moving_from = 300u64;
        let wake_ns = |k: u64| 1_000_000_000 + k * period_ns + if k == 312 { 9_000_000 } else { 0 };
        let compute_ns = |k: u64| 100_000 + (k * 373_000) % 1_200_000;
        /// What happens at an event's time.
        #[derive(Clone, Copy, PartialEq)]
        enum Event {
            /// The driver measures.
            Sample,
            /// Tick `k` wakes, estimates and commands.
            Tick(u64),
            /// Tick `k`'s voltage reaches the motor.
            Acts(f64),
        }
        let voltage_of = |k: u64| match k {
            k if k < moving_from => 0.0,
            k if k % 2 == 0 => 10.0,
            _ => -10.0,
        };
        let mut events = Vec::new();
        for k in 0..moving_from + 30 {
            events.push((wake_ns(k), Event::Tick(k)));
            events.push((wake_ns(k) + compute_ns(k), Event::Acts(voltage_of(k))));
        }
        let mut t = wake_ns(0) - period_ns;
        while t < wake_ns(moving_from + 29) {
            events.push((t, Event::Sample));
            t += 1_000_000;
        }
        // A sample at a tick's time is measured before the tick takes its batch.
        events.sort_by_key(|e| (e.0, e.1 != Event::Sample));
        let mut x = SVector::<f64, 5>::zeros();
        let mut u = 0.0;
        let mut t_ns = events[0].0;
        let mut state = EstimatorState::default();
        let mut seq = 0;
        let mut worst = [0.0f64; MEASUREMENTS];
        let mut arrived: Vec<RawSensorSample> = Vec::new();
        let mut worst_tick_error = 0.0f64;
        let mut worst_unpredicted = 0.0f64;
        for (at_ns, event) in events {
            let span = (at_ns - t_ns) as f64 * 1e-9;
            let steps = (span / 1e-5).ceil().max(1.0);
            for _ in 0..steps as u32 {
                x = rk4_step(&model, &x, &Vector1::new(u), span / steps);
            }
            t_ns = at_ns;
            match event {
                Event::Sample => {
                    seq += 1;
                    arrived.push(exact_sample(&params, &model, &x, u, seq, at_ns));
                }
                Event::Acts(voltage_v) => u = voltage_v,
                Event::Tick(k) => {
                    // The tick takes the samples at least the delay old.
                    let (ready, later): (Vec<_>, Vec<_>) =
                        arrived.iter().partition(|s| s.stamp_ns + delay_ns <= at_ns);
                    arrived = later;
                    let mut batch = RawBatch::default();
                    for s in &ready {
                        batch.push(*s);
                    }
                    let (next, out) = estimate(&params, &model, &state, &batch, at_ns);
                    assert_eq!(out.fault, None, "tick at {at_ns}");
                    assert_eq!(out.pushes, 0);
                    if at_ns >= wake_ns(moving_from) {
                        for (w, n) in worst.iter_mut().zip(out.innovation) {
                            *w = w.max(n.abs());
                        }
                        worst_tick_error = worst_tick_error.max((out.state[1] - x[1]).abs());
                        // The estimate at the newest sample, not predicted on.
                        worst_unpredicted = worst_unpredicted.max((next.z[1] - x[1]).abs());
                    }
                    state = next;
                    // Stamped when it was formed, as the controller stamps it.
                    state.commanded(&MotorCommand {
                        stamp_ns: at_ns + compute_ns(k),
                        voltage_v: voltage_of(k),
                        mode: COMMAND_MODE_VOLTAGE,
                        ..MotorCommand::default()
                    });
                }
            }
        }
        // Against each measurement's noise: below 1 % of it (RK4's truncation at the
        // filter's steps, which the filter's small process noise lets add up a little
        // before the measurements correct it, leaves 0.3 % on the gyro; the voltage held
        // over the whole interval, as once, left 20 % on the gyro and several times the
        // noise on the others).
        for (i, w) in worst.iter().enumerate() {
            let sigma = params.noise_variance[i].sqrt();
            assert!(
                *w < 1e-2 * sigma,
                "measurement {i}: {w} against sigma {sigma}"
            );
        }
        // The roll rate at the tick, from samples 1.8 ms or more old, within 1 % of the
        // gyro's noise of one sample; without the prediction to the tick it is off by
        // the roll acceleration times the delay, many times more.
        let sigma = params.noise_variance[0].sqrt();
        assert!(worst_tick_error < 1e-2 * sigma, "{worst_tick_error}");
        assert!(
            worst_unpredicted > 10.0 * worst_tick_error,
            "{worst_unpredicted} against {worst_tick_error}"
        );
    }

    #[test]
    fn a_still_bicycle_converges_within_two_seconds_and_not_at_once() {
        let (params, model) = raw_design();
        let mut state = EstimatorState::default();
        let mut converged_at = None;
        for k in 1..=3000u64 {
            let raw = RawSensorSample {
                seq: k,
                stamp_ns: 1_000_000 * k,
                imu_stamp_ns: 1_000_000 * k,
                // Never bit-identical (the stuck check), but no real noise.
                gyro_rad_s: [1e-9 * (k % 7) as f64, 0.0, 0.0],
                accel_m_s2: [0.0, 0.0, 9.81],
                encoder_counts_per_rev: 4096,
                raw_flags: RAW_CURRENT_MEASURED,
                ..RawSensorSample::default()
            };
            let (next, out) = run(&params, &model, &state, &[raw]);
            state = next;
            if out.converged && converged_at.is_none() {
                converged_at = Some(k);
            }
            if k == 100 {
                assert!(!out.converged, "converged after 0.1 s");
                assert!(out.gyro_bias_std_rad_s() > params.arm_gyro_bias_std_rad_s);
            }
        }
        let at = converged_at.expect("converged within 3 s") as f64 * 1e-3;
        assert!(at < 2.0, "converged after {at} s");
    }

    #[test]
    fn a_push_is_followed_within_a_few_samples() {
        // The exact measurements of a bicycle whose roll rate jumps by 10 deg/s: the
        // filter, whose model has no pushes, detects it and follows.
        let (params, model) = raw_design();
        let mut state = EstimatorState::default();
        let mut x = SVector::<f64, 5>::zeros();
        let mut errors = Vec::new();
        for k in 1..=600u64 {
            if k == 500 {
                x[1] = 10f64.to_radians();
            }
            let raw = exact_sample(&params, &model, &x, 0.0, k, 1_000_000 * k);
            let (next, out) = run(&params, &model, &state, &[raw]);
            assert_eq!(out.fault, None, "sample {k}");
            state = next;
            if k >= 500 {
                errors.push((out.state[1] - x[1]).abs());
            }
            x = rk4_step(&model, &x, &Vector1::new(0.0), 1e-3);
        }
        assert!(state.pushes >= 1);
        // Within 5 samples the rate is within 1 % of the push.
        assert!(
            errors[5..].iter().all(|e| *e < 0.01 * 10f64.to_radians()),
            "{:?}",
            &errors[..10]
        );
    }

    #[test]
    fn an_encoder_beyond_the_gate_is_followed_within_a_few_samples() {
        // A still bicycle for 3 s (the filter grows sure of the angle: never beyond the
        // gate at rest), then its pendulum angle jumps by 4 counts, which the model
        // cannot explain: the encoder's innovation is far beyond the gate, the angle's
        // covariance widens, and the estimate follows the encoder within a few samples.
        let (params, model) = raw_design();
        let q = std::f64::consts::TAU / 4096.0;
        let mut state = EstimatorState::default();
        let mut x = SVector::<f64, 5>::zeros();
        let mut errors = Vec::new();
        for k in 1..=3100u64 {
            if k == 3000 {
                assert_eq!(state.encoder_resets, 0, "at rest");
                x[2] = 4.0 * q;
            }
            let mut raw = exact_sample(&params, &model, &x, 0.0, k, 1_000_000 * k);
            raw.encoder_counts_per_rev = 4096;
            raw.encoder_count = standstill_dynamics::sensors::encoder_count(x[2], 4096);
            let (next, out) = run(&params, &model, &state, &[raw]);
            assert_eq!(out.fault, None, "sample {k}");
            state = next;
            if k >= 3000 {
                errors.push((out.state[2] - x[2]).abs() / q);
            }
            x = rk4_step(&model, &x, &Vector1::new(0.0), 1e-3);
        }
        assert!(state.encoder_resets >= 1);
        // From the 5th sample after the jump on, within half a count.
        assert!(errors[5..].iter().all(|e| *e < 0.5), "{:?}", &errors[..12]);
    }

    #[test]
    fn a_diverged_filter_starts_over_and_converges_again() {
        // A still bicycle, then an accelerometer that reads a 20 deg lean the gyro never
        // saw (nothing the model explains): diverged, and the filter starts over; back
        // on consistent readings it converges again without another fault.
        let (params, model) = raw_design();
        let still = |k: u64, lean: f64| RawSensorSample {
            seq: k,
            stamp_ns: 1_000_000 * k,
            imu_stamp_ns: 1_000_000 * k,
            gyro_rad_s: [1e-9 * (k % 7) as f64, 0.0, 0.0],
            accel_m_s2: [0.0, 9.81 * lean.sin(), 9.81 * lean.cos()],
            encoder_counts_per_rev: 4096,
            raw_flags: RAW_CURRENT_MEASURED,
            ..RawSensorSample::default()
        };
        let mut state = EstimatorState::default();
        let mut faults = Vec::new();
        let mut converged_after_restart = None;
        for k in 1..=6000u64 {
            let lean = if (2000..2200).contains(&k) {
                20f64.to_radians()
            } else {
                0.0
            };
            let (next, out) = run(&params, &model, &state, &[still(k, lean)]);
            state = next;
            if let Some(fault) = out.fault {
                faults.push((k, fault));
            }
            if k > 2200 && out.converged && converged_after_restart.is_none() {
                converged_after_restart = Some(k);
            }
        }
        assert!(
            faults
                .iter()
                .all(|(k, f)| *f == EstimatorFault::Diverged && (2000..2300).contains(k)),
            "{faults:?}"
        );
        assert!(!faults.is_empty());
        assert!(state.restarts >= 1);
        let at = converged_after_restart.expect("converged again");
        assert!(
            (at - 2200) as f64 * 1e-3 < 3.0,
            "converged again at sample {at}"
        );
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
        state.last_stamp_ns = 45;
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

    #[test]
    fn the_transition_matches_the_matrix_exponential() {
        let (params, _) = raw_design();
        for dt in [1e-3, 1e-2, 0.05] {
            let f = transition(&params, dt);
            let a = nalgebra::DMatrix::from_fn(ESTIMATED_STATES, ESTIMATED_STATES, |i, j| {
                params.a[i][j] * dt
            });
            let e = standstill_dynamics::expm(&a).expect("expm");
            let err = (0..ESTIMATED_STATES)
                .flat_map(|i| (0..ESTIMATED_STATES).map(move |j| (i, j)))
                .map(|(i, j)| (f[(i, j)] - e[(i, j)]).abs())
                .fold(0.0, f64::max);
            // The covariance's prediction needs far less than this.
            assert!(err < 1e-7 * e.amax().max(1.0), "dt {dt}: {err}");
        }
    }
}
