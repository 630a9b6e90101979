//! The controller step: a pure function of (controller state, sample, tick) that
//! returns the next state, the motor command and the record to log.
//!
//! Nothing here reads a clock, touches IPC or allocates; the daemon's loop passes the
//! time in and does the I/O. That is what makes a recorded log replayable through
//! [`step`] with bit-identical commands.
//!
//! # The safety state machine
//!
//! ```text
//!            fresh valid sample, near upright          any fault condition
//!  Waiting ------------------------------------> Balancing ----------------> Safe(reason)
//!                                                    ^                          |
//!                                                    +--------------------------+
//!                                            every condition cleared and near upright
//! ```
//!
//! The fault conditions, checked every tick in this order (the first one found is the
//! reason): a stale sample (sequence number not advancing for more than
//! `stale_ticks` ticks), a driver fault flag, a non-finite value, an implausible rate
//! or current, roll beyond its limit, pendulum angle beyond its limit, a frozen sensor
//! (bit-identical values on more than `frozen_ticks` consecutive new samples), and more
//! than `max_consecutive_overruns` consecutive ticks that overran their deadline.
//! In `Waiting` and `Safe` the command is zero volts with mode off, starting with the
//! tick in which the condition is seen.

use serde::{Deserialize, Serialize};

use crate::config::LimitsConfig;
use crate::contract::{
    COMMAND_MODE_OFF, COMMAND_MODE_VOLTAGE, MotorCommand, STATUS_FAULT_MASK, SensorSample,
};
use standstill_log::ControllerRecord;

/// A sensor value, for naming the one that is bad.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SensorField {
    /// Roll angle.
    Roll,
    /// Roll rate.
    RollRate,
    /// Pendulum angle.
    PendulumAngle,
    /// Pendulum rate.
    PendulumRate,
    /// Motor current.
    MotorCurrent,
}

impl SensorField {
    /// The field's name in [`SensorSample`].
    pub fn name(self) -> &'static str {
        match self {
            Self::Roll => "roll_rad",
            Self::RollRate => "roll_rate_rad_s",
            Self::PendulumAngle => "pendulum_angle_rad",
            Self::PendulumRate => "pendulum_rate_rad_s",
            Self::MotorCurrent => "motor_current_a",
        }
    }
}

/// Why the controller is in its safe state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SafeReason {
    /// No new sample (sequence number not advancing) for `age_ticks` ticks.
    StaleSample {
        /// Ticks since the last new sample.
        age_ticks: u32,
    },
    /// The driver set a fault flag.
    DriverFault {
        /// The sample's status flags.
        status_flags: u32,
    },
    /// A value is NaN or infinite.
    NonFinite {
        /// Which one.
        field: SensorField,
    },
    /// A rate or the current is beyond what the hardware can produce: a sensor fault.
    OutOfRange {
        /// Which one.
        field: SensorField,
        /// Its value (SI units).
        value: f64,
    },
    /// |roll| beyond its limit: the bicycle is falling.
    RollLimit {
        /// The roll angle, rad.
        roll_rad: f64,
    },
    /// |pendulum angle| beyond its limit: the arm is at its stops.
    PendulumLimit {
        /// The pendulum angle, rad.
        pendulum_angle_rad: f64,
    },
    /// New samples whose values are bit-identical for `repeated_samples` samples.
    FrozenSensor {
        /// Consecutive repeats.
        repeated_samples: u32,
    },
    /// `consecutive` ticks in a row overran their deadline.
    Overruns {
        /// Consecutive overrun ticks.
        consecutive: u32,
    },
}

impl SafeReason {
    /// A short machine-readable name (`stale_sample`, `non_finite`, ...).
    pub fn kind(&self) -> &'static str {
        match self {
            Self::StaleSample { .. } => "stale_sample",
            Self::DriverFault { .. } => "driver_fault",
            Self::NonFinite { .. } => "non_finite",
            Self::OutOfRange { .. } => "out_of_range",
            Self::RollLimit { .. } => "roll_limit",
            Self::PendulumLimit { .. } => "pendulum_limit",
            Self::FrozenSensor { .. } => "frozen_sensor",
            Self::Overruns { .. } => "overruns",
        }
    }
}

impl std::fmt::Display for SafeReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::StaleSample { age_ticks } => {
                write!(f, "stale sample: no new sample for {age_ticks} ticks")
            }
            Self::DriverFault { status_flags } => {
                write!(f, "driver fault flags {status_flags:#x}")
            }
            Self::NonFinite { field } => write!(f, "non-finite {}", field.name()),
            Self::OutOfRange { field, value } => {
                write!(f, "implausible {} = {value}", field.name())
            }
            Self::RollLimit { roll_rad } => {
                write!(f, "roll {:.2} deg beyond its limit", roll_rad.to_degrees())
            }
            Self::PendulumLimit { pendulum_angle_rad } => write!(
                f,
                "pendulum angle {:.2} deg beyond its limit",
                pendulum_angle_rad.to_degrees()
            ),
            Self::FrozenSensor { repeated_samples } => write!(
                f,
                "frozen sensor: {repeated_samples} new samples with identical values"
            ),
            Self::Overruns { consecutive } => {
                write!(f, "{consecutive} consecutive ticks overran their deadline")
            }
        }
    }
}

/// The safety mode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mode {
    /// No usable sample yet, or the bicycle not yet near upright: motor off.
    Waiting,
    /// Balancing: `V = -K x`.
    Balancing,
    /// Safe state: motor off, for the reason given.
    Safe(SafeReason),
}

impl Mode {
    /// The number logged in `ControllerRecord::mode` (0 waiting, 1 balancing, 2 safe).
    pub fn code(&self) -> u32 {
        match self {
            Self::Waiting => 0,
            Self::Balancing => 1,
            Self::Safe(_) => 2,
        }
    }

    /// `waiting`, `balancing` or `safe`.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Waiting => "waiting",
            Self::Balancing => "balancing",
            Self::Safe(_) => "safe",
        }
    }
}

/// The limits the safety state machine applies, in SI units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SafetyLimits {
    /// Largest |roll|, rad.
    pub max_roll_rad: f64,
    /// Largest |pendulum angle|, rad.
    pub max_pendulum_angle_rad: f64,
    /// Largest plausible |roll rate|, rad/s.
    pub max_roll_rate_rad_s: f64,
    /// Largest plausible |pendulum rate|, rad/s.
    pub max_pendulum_rate_rad_s: f64,
    /// Largest plausible |motor current|, A.
    pub max_motor_current_a: f64,
    /// Ticks without a new sample tolerated.
    pub stale_ticks: u32,
    /// Consecutive bit-identical new samples tolerated.
    pub frozen_ticks: u32,
    /// Consecutive overrun ticks before the safe state.
    pub max_consecutive_overruns: u32,
    /// |roll| below which the bicycle is near upright, rad.
    pub upright_roll_rad: f64,
    /// |roll rate| below which it is held still, rad/s.
    pub upright_roll_rate_rad_s: f64,
}

impl SafetyLimits {
    /// The limits of a configuration (degrees converted to radians).
    pub fn from_config(limits: &LimitsConfig) -> Self {
        Self {
            max_roll_rad: limits.max_roll_deg.to_radians(),
            max_pendulum_angle_rad: limits.max_pendulum_angle_deg.to_radians(),
            max_roll_rate_rad_s: limits.max_roll_rate_deg_s.to_radians(),
            max_pendulum_rate_rad_s: limits.max_pendulum_rate_deg_s.to_radians(),
            max_motor_current_a: limits.max_motor_current_a,
            stale_ticks: limits.stale_ticks,
            frozen_ticks: limits.frozen_ticks,
            max_consecutive_overruns: limits.max_consecutive_overruns,
            upright_roll_rad: limits.upright_roll_deg.to_radians(),
            upright_roll_rate_rad_s: limits.upright_roll_rate_deg_s.to_radians(),
        }
    }
}

/// Everything [`step`] needs besides the state and the sample; fixed at start-up.
///
/// The daemon writes these to its log's start-up event (as `controller`), so that
/// [`crate::replay()`] runs a log through the very controller that produced it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerParams {
    /// The gain row `K`, V per unit of `[roll, roll_rate, pendulum_angle,
    /// pendulum_rate, motor_torque]`.
    pub gains: [f64; 5],
    /// Motor torque constant `k_t`, N m/A: the torque state is `k_t * current`.
    pub torque_constant_nm_per_a: f64,
    /// The command saturates at +-this, V.
    pub voltage_limit_v: f64,
    /// The safety limits.
    pub limits: SafetyLimits,
}

/// The controller's memory between ticks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerState {
    /// The safety mode.
    pub mode: Mode,
    /// Sequence number of the newest sample seen; `None` before the first.
    pub last_seq: Option<u64>,
    /// Values of the newest sample, as bits (so that NaN compares), for the
    /// frozen-sensor check.
    pub last_values_bits: [u64; 5],
    /// Ticks since the newest sample was new.
    pub sample_age_ticks: u32,
    /// Consecutive new samples whose values repeated the previous sample's.
    pub repeated_samples: u32,
    /// Consecutive ticks that overran their deadline.
    pub consecutive_overruns: u32,
}

impl Default for ControllerState {
    fn default() -> Self {
        Self::new()
    }
}

impl ControllerState {
    /// The state at start-up: waiting, no sample seen.
    pub const fn new() -> Self {
        Self {
            mode: Mode::Waiting,
            last_seq: None,
            last_values_bits: [0; 5],
            sample_age_ticks: 0,
            repeated_samples: 0,
            consecutive_overruns: 0,
        }
    }
}

/// What the loop tells the step about the tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TickInput {
    /// Tick number (advances over skipped ticks too).
    pub tick: u64,
    /// The tick's time, `CLOCK_MONOTONIC`, ns (the command's stamp).
    pub now_ns: u64,
    /// Ticks skipped before this one because the loop overran (0 normally).
    pub missed_ticks: u32,
}

/// The state vector the controller forms from a sample:
/// `[roll, roll_rate, pendulum_angle, pendulum_rate, k_t * current]`.
pub fn state_vector(sample: &SensorSample, torque_constant_nm_per_a: f64) -> [f64; 5] {
    [
        sample.roll_rad,
        sample.roll_rate_rad_s,
        sample.pendulum_angle_rad,
        sample.pendulum_rate_rad_s,
        torque_constant_nm_per_a * sample.motor_current_a,
    ]
}

fn values_bits(sample: &SensorSample) -> [u64; 5] {
    [
        sample.roll_rad.to_bits(),
        sample.roll_rate_rad_s.to_bits(),
        sample.pendulum_angle_rad.to_bits(),
        sample.pendulum_rate_rad_s.to_bits(),
        sample.motor_current_a.to_bits(),
    ]
}

/// The first fault condition of the sample and the counters, if any.
fn fault_condition(
    sample: &SensorSample,
    state: &ControllerState,
    limits: &SafetyLimits,
) -> Option<SafeReason> {
    if state.sample_age_ticks > limits.stale_ticks {
        return Some(SafeReason::StaleSample {
            age_ticks: state.sample_age_ticks,
        });
    }
    if sample.status_flags & STATUS_FAULT_MASK != 0 {
        return Some(SafeReason::DriverFault {
            status_flags: sample.status_flags,
        });
    }
    let fields = [
        (SensorField::Roll, sample.roll_rad, f64::INFINITY),
        (
            SensorField::RollRate,
            sample.roll_rate_rad_s,
            limits.max_roll_rate_rad_s,
        ),
        (
            SensorField::PendulumAngle,
            sample.pendulum_angle_rad,
            f64::INFINITY,
        ),
        (
            SensorField::PendulumRate,
            sample.pendulum_rate_rad_s,
            limits.max_pendulum_rate_rad_s,
        ),
        (
            SensorField::MotorCurrent,
            sample.motor_current_a,
            limits.max_motor_current_a,
        ),
    ];
    for (field, value, _) in fields {
        if !value.is_finite() {
            return Some(SafeReason::NonFinite { field });
        }
    }
    for (field, value, bound) in fields {
        if value.abs() > bound {
            return Some(SafeReason::OutOfRange { field, value });
        }
    }
    if sample.roll_rad.abs() > limits.max_roll_rad {
        return Some(SafeReason::RollLimit {
            roll_rad: sample.roll_rad,
        });
    }
    if sample.pendulum_angle_rad.abs() > limits.max_pendulum_angle_rad {
        return Some(SafeReason::PendulumLimit {
            pendulum_angle_rad: sample.pendulum_angle_rad,
        });
    }
    if state.repeated_samples > limits.frozen_ticks {
        return Some(SafeReason::FrozenSensor {
            repeated_samples: state.repeated_samples,
        });
    }
    if state.consecutive_overruns > limits.max_consecutive_overruns {
        return Some(SafeReason::Overruns {
            consecutive: state.consecutive_overruns,
        });
    }
    None
}

fn near_upright(sample: &SensorSample, limits: &SafetyLimits) -> bool {
    sample.roll_rad.abs() < limits.upright_roll_rad
        && sample.roll_rate_rad_s.abs() < limits.upright_roll_rate_rad_s
}

/// One controller tick.
///
/// `sample` is the newest sample the loop has (the same one again when nothing new
/// arrived; sequence number 0 means none has arrived yet). Returns the next state, the
/// command to publish and the controller record to log.
///
/// # Example
/// ```
/// # use standstill_controller::step::*;
/// # use standstill_controller::contract::SensorSample;
/// # use standstill_controller::config::LimitsConfig;
/// let params = ControllerParams {
///     gains: [-100.0, -10.0, 1.0, 0.1, 0.5],
///     torque_constant_nm_per_a: 5.5,
///     voltage_limit_v: 30.0,
///     limits: SafetyLimits::from_config(&LimitsConfig::default()),
/// };
/// let sample = SensorSample { seq: 1, roll_rad: 0.01, ..Default::default() };
/// let tick = TickInput { tick: 0, now_ns: 0, missed_ticks: 0 };
/// let (state, command, _) = step(&ControllerState::new(), &sample, tick, &params);
/// assert_eq!(state.mode, Mode::Balancing);
/// assert!((command.voltage_v - 1.0).abs() < 1e-12); // -K x = 100 * 0.01
/// ```
pub fn step(
    state: &ControllerState,
    sample: &SensorSample,
    tick: TickInput,
    params: &ControllerParams,
) -> (ControllerState, MotorCommand, ControllerRecord) {
    let limits = &params.limits;
    let mut next = *state;

    // Freshness: a sample is new when its sequence number differs from the last one.
    let have_sample = sample.seq != 0;
    let fresh = have_sample && state.last_seq != Some(sample.seq);
    if fresh {
        let bits = values_bits(sample);
        next.repeated_samples = if state.last_seq.is_some() && bits == state.last_values_bits {
            state.repeated_samples.saturating_add(1)
        } else {
            0
        };
        next.last_values_bits = bits;
        next.last_seq = Some(sample.seq);
        next.sample_age_ticks = 0;
    } else if state.last_seq.is_some() {
        next.sample_age_ticks = state.sample_age_ticks.saturating_add(1);
    }
    next.consecutive_overruns = if tick.missed_ticks > 0 {
        state.consecutive_overruns.saturating_add(1)
    } else {
        0
    };

    let condition = if have_sample {
        fault_condition(sample, &next, limits)
    } else {
        None
    };
    next.mode = match (state.mode, condition) {
        (Mode::Waiting, None) if have_sample && near_upright(sample, limits) => Mode::Balancing,
        (Mode::Waiting, _) => Mode::Waiting,
        (Mode::Balancing, Some(reason)) => Mode::Safe(reason),
        (Mode::Balancing, None) => Mode::Balancing,
        (Mode::Safe(_), None) if near_upright(sample, limits) => Mode::Balancing,
        // Stay safe. Keep the reason while the same kind of condition persists (its
        // values change every tick, a new kind of condition is a new reason).
        (Mode::Safe(reason), None) => Mode::Safe(reason),
        (Mode::Safe(old), Some(reason)) if old.kind() == reason.kind() => Mode::Safe(old),
        (Mode::Safe(_), Some(reason)) => Mode::Safe(reason),
    };

    let x = state_vector(sample, params.torque_constant_nm_per_a);
    let (voltage_unsaturated_v, voltage_v, mode) = if next.mode == Mode::Balancing {
        let v = -(params.gains[0] * x[0]
            + params.gains[1] * x[1]
            + params.gains[2] * x[2]
            + params.gains[3] * x[3]
            + params.gains[4] * x[4]);
        let limit = params.voltage_limit_v;
        (v, v.clamp(-limit, limit), COMMAND_MODE_VOLTAGE)
    } else {
        (0.0, 0.0, COMMAND_MODE_OFF)
    };
    let command = MotorCommand {
        seq: tick.tick,
        stamp_ns: tick.now_ns,
        voltage_v,
        mode,
        reserved: 0,
    };
    let record = ControllerRecord {
        tick: tick.tick,
        state: x,
        voltage_unsaturated_v,
        mode: next.mode.code(),
        sample_age_ticks: next.sample_age_ticks,
    };
    (next, command, record)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contract::{STATUS_SENSOR_FAULT, STATUS_SIMULATED};

    fn params() -> ControllerParams {
        ControllerParams {
            gains: [-200.0, -20.0, 2.0, 0.5, 1.0],
            torque_constant_nm_per_a: 5.5,
            voltage_limit_v: 30.0,
            limits: SafetyLimits::from_config(&LimitsConfig::default()),
        }
    }

    /// A plausible sample near upright whose values change with `seq`.
    fn sample(seq: u64) -> SensorSample {
        SensorSample {
            seq,
            stamp_ns: seq * 1_000_000,
            roll_rad: 1e-3 * (seq as f64).sin(),
            roll_rate_rad_s: 1e-2 * (seq as f64).cos(),
            pendulum_angle_rad: 0.01,
            pendulum_rate_rad_s: -0.02,
            motor_current_a: 0.1,
            status_flags: STATUS_SIMULATED,
            reserved: 0,
        }
    }

    /// Runs `samples` from the start state; returns the states and commands.
    fn run(samples: &[SensorSample]) -> Vec<(ControllerState, MotorCommand, ControllerRecord)> {
        let p = params();
        let mut state = ControllerState::new();
        let mut out = Vec::new();
        for (i, s) in samples.iter().enumerate() {
            let tick = TickInput {
                tick: i as u64,
                now_ns: i as u64 * 10_000_000,
                missed_ticks: 0,
            };
            let r = step(&state, s, tick, &p);
            state = r.0;
            out.push(r);
        }
        out
    }

    fn balancing_then(bad: SensorSample) -> (ControllerState, MotorCommand) {
        let mut samples: Vec<_> = (1..=5).map(sample).collect();
        samples.push(bad);
        let out = run(&samples);
        assert_eq!(out[4].0.mode, Mode::Balancing);
        let (s, c, _) = out[5];
        (s, c)
    }

    #[test]
    fn waits_without_samples() {
        let out = run(&[SensorSample::default(); 10]);
        for (s, c, r) in out {
            assert_eq!(s.mode, Mode::Waiting);
            assert_eq!((c.voltage_v, c.mode), (0.0, COMMAND_MODE_OFF));
            assert_eq!(r.mode, 0);
        }
    }

    #[test]
    fn waits_until_near_upright_then_balances_with_minus_k_x() {
        let mut tilted = sample(1);
        tilted.roll_rad = 5f64.to_radians(); // beyond upright_roll_deg = 2
        let out = run(&[tilted, sample(2)]);
        assert_eq!(out[0].0.mode, Mode::Waiting);
        assert_eq!(out[1].0.mode, Mode::Balancing);
        let s = sample(2);
        let p = params();
        let x = state_vector(&s, p.torque_constant_nm_per_a);
        // Independent evaluation of -K x in a different order of summation is not
        // bit-identical, so compare to a tolerance.
        let expected: f64 = -x.iter().zip(p.gains).map(|(a, b)| a * b).rev().sum::<f64>();
        assert!((out[1].1.voltage_v - expected).abs() < 1e-12);
        assert_eq!(out[1].1.mode, COMMAND_MODE_VOLTAGE);
        assert_eq!(out[1].2.state[4], 5.5 * 0.1);
    }

    #[test]
    fn saturates_at_the_voltage_limit() {
        let mut s = sample(1);
        s.roll_rad = 0.03;
        s.roll_rate_rad_s = 0.3; // -K x = 200*0.03 + 20*0.3 + ... > 0 and large
        let p = ControllerParams {
            gains: [-2000.0, -200.0, 0.0, 0.0, 0.0],
            ..params()
        };
        let (_, c, r) = step(&ControllerState::new(), &s, TickInput::default(), &p);
        assert!(r.voltage_unsaturated_v > 30.0);
        assert_eq!(c.voltage_v, 30.0);
        let s2 = SensorSample {
            seq: 2,
            roll_rad: -0.03,
            roll_rate_rad_s: -0.3,
            ..s
        };
        let (_, c, _) = step(&ControllerState::new(), &s2, TickInput::default(), &p);
        assert_eq!(c.voltage_v, -30.0);
    }

    #[test]
    fn stale_samples_go_safe_in_the_tick_the_age_exceeds_the_limit() {
        let stale_limit = params().limits.stale_ticks as usize;
        let mut samples: Vec<_> = (1..=5).map(sample).collect();
        samples.extend(std::iter::repeat_n(sample(5), stale_limit + 1));
        let out = run(&samples);
        // The last fresh sample is index 4; ages 1..=limit are tolerated.
        for (s, c, _) in &out[5..5 + stale_limit] {
            assert_eq!(s.mode, Mode::Balancing);
            assert_eq!(c.mode, COMMAND_MODE_VOLTAGE);
        }
        let (s, c, r) = out[5 + stale_limit];
        assert_eq!(
            s.mode,
            Mode::Safe(SafeReason::StaleSample {
                age_ticks: stale_limit as u32 + 1
            })
        );
        assert_eq!((c.voltage_v, c.mode), (0.0, COMMAND_MODE_OFF));
        assert_eq!(r.mode, 2);
        assert_eq!(r.sample_age_ticks, stale_limit as u32 + 1);
    }

    #[test]
    fn a_nan_goes_safe_in_the_same_tick_naming_the_field() {
        let mut bad = sample(6);
        bad.pendulum_rate_rad_s = f64::NAN;
        let (s, c) = balancing_then(bad);
        assert_eq!(
            s.mode,
            Mode::Safe(SafeReason::NonFinite {
                field: SensorField::PendulumRate
            })
        );
        assert_eq!(c.voltage_v, 0.0);
        let mut bad = sample(6);
        bad.motor_current_a = f64::INFINITY;
        let (s, _) = balancing_then(bad);
        assert_eq!(
            s.mode,
            Mode::Safe(SafeReason::NonFinite {
                field: SensorField::MotorCurrent
            })
        );
    }

    #[test]
    fn implausible_values_go_safe() {
        let mut bad = sample(6);
        bad.roll_rate_rad_s = 600f64.to_radians();
        let (s, _) = balancing_then(bad);
        assert!(matches!(
            s.mode,
            Mode::Safe(SafeReason::OutOfRange {
                field: SensorField::RollRate,
                ..
            })
        ));
        let mut bad = sample(6);
        bad.motor_current_a = -25.0;
        let (s, _) = balancing_then(bad);
        assert!(matches!(
            s.mode,
            Mode::Safe(SafeReason::OutOfRange {
                field: SensorField::MotorCurrent,
                value
            }) if value == -25.0
        ));
    }

    #[test]
    fn roll_and_pendulum_limits_go_safe() {
        let mut bad = sample(6);
        bad.roll_rad = -16f64.to_radians();
        let (s, c) = balancing_then(bad);
        assert_eq!(
            s.mode,
            Mode::Safe(SafeReason::RollLimit {
                roll_rad: bad.roll_rad
            })
        );
        assert_eq!(c.mode, COMMAND_MODE_OFF);
        let mut bad = sample(6);
        bad.pendulum_angle_rad = 91f64.to_radians();
        let (s, _) = balancing_then(bad);
        assert!(matches!(
            s.mode,
            Mode::Safe(SafeReason::PendulumLimit { .. })
        ));
        // Just inside both limits is fine.
        let mut ok = sample(6);
        ok.roll_rad = 14.9f64.to_radians();
        ok.pendulum_angle_rad = -89.9f64.to_radians();
        let (s, _) = balancing_then(ok);
        assert_eq!(s.mode, Mode::Balancing);
    }

    #[test]
    fn a_persisting_condition_keeps_its_first_reason() {
        let mut samples: Vec<_> = (1..=5).map(sample).collect();
        for (i, roll_deg) in [16.0, 17.0, 18.0].iter().enumerate() {
            let mut s = sample(6 + i as u64);
            s.roll_rad = f64::to_radians(*roll_deg);
            samples.push(s);
        }
        let mut nan = sample(9);
        nan.roll_rad = f64::NAN;
        samples.push(nan);
        let out = run(&samples);
        let first = Mode::Safe(SafeReason::RollLimit {
            roll_rad: 16f64.to_radians(),
        });
        // The mode (and so the logged transition) does not change while the roll stays
        // beyond its limit; a different condition replaces the reason.
        assert_eq!([out[5].0.mode, out[6].0.mode, out[7].0.mode], [first; 3]);
        assert!(matches!(
            out[8].0.mode,
            Mode::Safe(SafeReason::NonFinite { .. })
        ));
    }

    #[test]
    fn a_driver_fault_flag_goes_safe() {
        let mut bad = sample(6);
        bad.status_flags |= STATUS_SENSOR_FAULT;
        let (s, _) = balancing_then(bad);
        assert!(matches!(s.mode, Mode::Safe(SafeReason::DriverFault { .. })));
    }

    #[test]
    fn a_frozen_sensor_goes_safe_after_the_tolerated_repeats() {
        let frozen = params().limits.frozen_ticks as usize;
        let mut samples: Vec<_> = (1..=5).map(sample).collect();
        // New sequence numbers, values of sample 5 repeated.
        for seq in 6..=(6 + frozen as u64) {
            samples.push(SensorSample {
                seq,
                stamp_ns: seq * 1_000_000,
                ..sample(5)
            });
        }
        let out = run(&samples);
        for (s, _, _) in &out[..5 + frozen] {
            assert_eq!(s.mode, Mode::Balancing);
        }
        assert_eq!(
            out[5 + frozen].0.mode,
            Mode::Safe(SafeReason::FrozenSensor {
                repeated_samples: frozen as u32 + 1
            })
        );
        assert_eq!(out[5 + frozen].1.voltage_v, 0.0);
    }

    #[test]
    fn repeated_overruns_go_safe_and_a_single_one_does_not() {
        let p = params();
        let limit = p.limits.max_consecutive_overruns;
        let mut state = ControllerState::new();
        let mut seq = 1;
        let mut tick = |state: &mut ControllerState, missed: u32| {
            let r = step(
                state,
                &sample(seq),
                TickInput {
                    tick: seq,
                    now_ns: seq,
                    missed_ticks: missed,
                },
                &p,
            );
            seq += 1;
            *state = r.0;
            r.0.mode
        };
        assert_eq!(tick(&mut state, 0), Mode::Balancing);
        for _ in 0..3 {
            assert_eq!(tick(&mut state, 1), Mode::Balancing);
            assert_eq!(tick(&mut state, 0), Mode::Balancing);
        }
        for _ in 0..limit {
            assert_eq!(tick(&mut state, 2), Mode::Balancing);
        }
        assert_eq!(
            tick(&mut state, 1),
            Mode::Safe(SafeReason::Overruns {
                consecutive: limit + 1
            })
        );
    }

    #[test]
    fn leaving_safe_needs_the_condition_cleared_and_upright() {
        let mut nan = sample(6);
        nan.roll_rad = f64::NAN;
        let mut tilted = sample(7);
        tilted.roll_rad = 5f64.to_radians();
        let mut samples: Vec<_> = (1..=5).map(sample).collect();
        samples.extend([nan, tilted, sample(8)]);
        let out = run(&samples);
        assert!(matches!(
            out[5].0.mode,
            Mode::Safe(SafeReason::NonFinite { .. })
        ));
        // Cleared, but not near upright: stays safe with the old reason, motor off.
        assert!(matches!(
            out[6].0.mode,
            Mode::Safe(SafeReason::NonFinite { .. })
        ));
        assert_eq!(out[6].1.mode, COMMAND_MODE_OFF);
        // Cleared and upright: balancing again.
        assert_eq!(out[7].0.mode, Mode::Balancing);
        assert_eq!(out[7].1.mode, COMMAND_MODE_VOLTAGE);
    }

    #[test]
    fn stays_safe_while_stale_even_when_upright() {
        let mut samples: Vec<_> = (1..=5).map(sample).collect();
        samples.extend(std::iter::repeat_n(sample(5), 20));
        let out = run(&samples);
        assert!(
            out[10..]
                .iter()
                .all(|(s, _, _)| matches!(s.mode, Mode::Safe(SafeReason::StaleSample { .. })))
        );
        // A fresh sample clears it.
        let last = out.last().map(|r| r.0).unwrap_or_default();
        let (s, _, r) = step(&last, &sample(30), TickInput::default(), &params());
        assert_eq!(s.mode, Mode::Balancing);
        assert_eq!(r.sample_age_ticks, 0);
    }

    #[test]
    fn the_command_carries_the_tick_and_its_time() {
        let tick = TickInput {
            tick: 42,
            now_ns: 123_456,
            missed_ticks: 0,
        };
        let (_, c, r) = step(&ControllerState::new(), &sample(1), tick, &params());
        assert_eq!(
            (c.seq, c.stamp_ns, c.reserved, r.tick),
            (42, 123_456, 0, 42)
        );
    }
}
