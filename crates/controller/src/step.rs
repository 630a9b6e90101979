//! The controller step: a pure function of (controller state, sample, tick) that
//! returns the next state, the motor command and the record to log.
//!
//! Nothing here reads a clock, touches IPC or allocates; the daemon's loop passes the
//! time in and does the I/O. That is what makes a recorded log replayable through
//! [`step`] with bit-identical commands.
//!
//! # The safety state machine
//!
//! Nothing moves that a person did not arm, and a fault stays until a person clears it:
//!
//! ```text
//!              arm: a sample, no fault condition,
//!              switch closed (if required), near upright       any fault condition,
//!  Waiting ----------------------------------------> Balancing ---------------------> Safe(reason)
//!  (disarmed) <-------------------------------------          switch opened            |
//!     ^                    disarm                                                      |
//!     +--------------------------------------- disarm ---------------------------------+
//! ```
//!
//! An arm request outside the engage envelope is refused with its reason
//! ([`RequestResult`]) and changes nothing; an arm in `Safe` is refused (disarm first).
//! The request and its result are logged every tick, so a replay feeds the same requests.
//!
//! The fault conditions, checked every tick in this order (the first one found is the
//! reason): a stale sample (its own stamp older than `max_sample_age_ms` at the tick's
//! time), a driver fault flag, an estimator fault (raw mode: diverged, IMU stuck,
//! saturated or non-finite), a non-finite value, an implausible rate
//! or current, roll beyond its limit, pendulum angle beyond its limit, a frozen sensor
//! (bit-identical values on more than `frozen_ticks` consecutive new samples while
//! balancing; at rest, disarmed, identical readings are normal, and so is an exact
//! simulation at its equilibrium), and more
//! than `max_consecutive_overruns` consecutive ticks that overran their deadline.
//! In `Waiting` and `Safe` the command is zero volts with mode off, starting with the
//! tick in which the condition is seen.

use serde::{Deserialize, Serialize};

use crate::contract::{
    COMMAND_MODE_OFF, COMMAND_MODE_VOLTAGE, MotorCommand, STATUS_ARM_SWITCH, STATUS_FAULT_MASK,
    STATUS_SIMULATED, SensorSample,
};
use crate::estimator::EstimatorFault;
use crate::law::{FallbackReason, Law, Proposal};
use crate::safety::{ArmAction, Mode, RequestResult, SafeReason, SafetyLimits, SensorField};
use standstill_log::ControllerRecord;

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
    /// How long a command stays valid after its tick, ns (the command's
    /// `valid_until_ns` is the tick's time plus this). (Absent in logs written before
    /// commands carried it: 0.)
    #[serde(default)]
    pub command_validity_ns: u64,
    /// Engage only while the driver reports the arming switch closed
    /// (`STATUS_ARM_SWITCH`), and go safe when it opens. (Absent in logs written
    /// before arming existed: no switch required.)
    #[serde(default)]
    pub require_arm_switch: bool,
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
    /// New samples whose sequence number was below the previous one, since the start.
    pub seq_regressions: u64,
    /// The fault condition the last tick saw, whatever the mode (so a disarmed
    /// controller can say why an arm would be refused, and the daemon when the sensor
    /// stream is healthy).
    pub condition: Option<SafeReason>,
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
            seq_regressions: 0,
            condition: None,
        }
    }
}

/// What the loop tells the step about the tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TickInput {
    /// Tick number (advances over skipped ticks too).
    pub tick: u64,
    /// The tick's time, `CLOCK_MONOTONIC`, ns (the command's stamp).
    pub now_ns: u64,
    /// Ticks skipped before this one because the loop overran (0 normally).
    pub missed_ticks: u32,
    /// An operator's arm or disarm request that arrived for this tick.
    pub request: ArmAction,
    /// Raw mode: the estimator's fault in this tick, if any (`None` in ideal mode).
    pub estimator_fault: Option<EstimatorFault>,
    /// Raw mode: the estimator has not converged yet (its bias or offset not known
    /// well enough), so an arm is refused (`false` in ideal mode).
    pub estimator_not_converged: bool,
    /// `controller = "mpc"`: the MPC's proposal for this tick (`Proposal::None` for
    /// the DLQR law). Used only while balancing, and only when it is a finite voltage;
    /// otherwise the DLQR law acts.
    pub proposal: Proposal,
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
    tick: &TickInput,
    limits: &SafetyLimits,
) -> Option<SafeReason> {
    let now_ns = tick.now_ns;
    // Age by the sample's own stamp: a driver that keeps publishing old measurements
    // (a stuck acquisition behind a live sequence counter) is caught as well as one
    // that stops. A stamp from the future (it cannot be, on one clock) counts as fresh.
    let age_ns = now_ns.saturating_sub(sample.stamp_ns);
    if age_ns > limits.max_sample_age_ns {
        return Some(SafeReason::StaleSample { age_ns });
    }
    if sample.status_flags & STATUS_FAULT_MASK != 0 {
        return Some(SafeReason::DriverFault {
            status_flags: sample.status_flags,
        });
    }
    if let Some(fault) = tick.estimator_fault {
        return Some(SafeReason::Estimator { fault });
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
/// # use standstill_controller::{ArmAction, ControllerParams, ControllerState, Mode, SafetyLimits, TickInput, step};
/// # use standstill_controller::contract::SensorSample;
/// # use standstill_controller::config::LimitsConfig;
/// let params = ControllerParams {
///     gains: [-100.0, -10.0, 1.0, 0.1, 0.5],
///     torque_constant_nm_per_a: 5.5,
///     voltage_limit_v: 30.0,
///     limits: SafetyLimits::from_config(&LimitsConfig::default()),
///     require_arm_switch: false,
///     command_validity_ns: 20_000_000,
/// };
/// let sample = SensorSample { seq: 1, roll_rad: 0.01, ..Default::default() };
/// // A person arms in this tick (see the state machine above).
/// let tick = TickInput { request: ArmAction::Arm, ..Default::default() };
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
        // Repeats count only while balancing: the motor is driven and a live gyro is
        // noisy, so a sensor that repeats itself bit for bit then is stuck. Disarmed or
        // safe, a bicycle held still with a quantized encoder reads the same values
        // again and again, and that is no fault.
        //
        // One exception: an exact simulation (the driver flags itself simulated) of a
        // bicycle at its equilibrium (every value exactly 0: upright, still, the
        // pendulum centred, no current) stays there bit for bit, because the gain
        // commands exactly 0 V to it. That is no frozen sensor; a real driver's values
        // are never exactly 0, and any other state of the simulation changes.
        let exact_equilibrium =
            sample.status_flags & STATUS_SIMULATED != 0 && bits.iter().all(|&b| b == 0);
        next.repeated_samples = if state.mode == Mode::Balancing
            && state.last_seq.is_some()
            && bits == state.last_values_bits
            && !exact_equilibrium
        {
            state.repeated_samples.saturating_add(1)
        } else {
            0
        };
        // A sequence number below the last one: the driver restarted, or a second
        // publisher (refused by the transport, but a driver may reset its counter).
        // Counted and logged; a jump forward is normal (the loop keeps the newest of
        // several samples). The sample itself is judged like any other.
        if state.last_seq.is_some_and(|last| sample.seq < last) {
            next.seq_regressions = state.seq_regressions.saturating_add(1);
        }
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
        fault_condition(sample, &next, &tick, limits)
    } else {
        None
    };
    let switch_closed = !params.require_arm_switch || sample.status_flags & STATUS_ARM_SWITCH != 0;
    let (mode, request_result) = match (state.mode, tick.request) {
        // A disarm is always obeyed, and clears a latched fault.
        (_, ArmAction::Disarm) => (Mode::Waiting, RequestResult::Accepted),
        (Mode::Waiting, ArmAction::Arm) => {
            let refusal = if !have_sample {
                Some(RequestResult::RefusedNoSample)
            } else if condition.is_some() {
                Some(RequestResult::RefusedFault)
            } else if !switch_closed {
                Some(RequestResult::RefusedSwitchOpen)
            } else if !near_upright(sample, limits) {
                Some(RequestResult::RefusedOutsideEnvelope)
            } else if tick.estimator_not_converged {
                Some(RequestResult::RefusedNotConverged)
            } else {
                None
            };
            match refusal {
                Some(refused) => (Mode::Waiting, refused),
                None => (Mode::Balancing, RequestResult::Accepted),
            }
        }
        // Nothing engages by itself.
        (Mode::Waiting, ArmAction::None) => (Mode::Waiting, RequestResult::None),
        (Mode::Balancing, request) => {
            let fault = condition.or((!switch_closed).then_some(SafeReason::ArmSwitchOpen));
            match (fault, request) {
                (Some(reason), ArmAction::Arm) => (Mode::Safe(reason), RequestResult::RefusedFault),
                (Some(reason), _) => (Mode::Safe(reason), RequestResult::None),
                (None, ArmAction::Arm) => (Mode::Balancing, RequestResult::Accepted),
                (None, _) => (Mode::Balancing, RequestResult::None),
            }
        }
        // Latched. Keep the reason while the same kind of condition persists (its
        // values change every tick); a new kind of condition is a new reason.
        (Mode::Safe(old), request) => {
            let reason = match condition {
                Some(reason) if reason.kind() != old.kind() => reason,
                _ => old,
            };
            let result = if request == ArmAction::Arm {
                RequestResult::RefusedLatched
            } else {
                RequestResult::None
            };
            (Mode::Safe(reason), result)
        }
    };
    next.mode = mode;
    next.condition = condition;

    let x = state_vector(sample, params.torque_constant_nm_per_a);
    let (voltage_unsaturated_v, voltage_v, mode, law) = if next.mode == Mode::Balancing {
        let dlqr = -(params.gains[0] * x[0]
            + params.gains[1] * x[1]
            + params.gains[2] * x[2]
            + params.gains[3] * x[3]
            + params.gains[4] * x[4]);
        // The MPC's voltage when it has a finite one in time; the DLQR law otherwise.
        let (v, law) = match tick.proposal {
            Proposal::None => (dlqr, Law::Dlqr),
            Proposal::Voltage(v) if v.is_finite() => (v, Law::Mpc),
            Proposal::Voltage(_) => (dlqr, Law::Fallback(FallbackReason::NonFinite)),
            Proposal::NotSolved => (dlqr, Law::Fallback(FallbackReason::NotSolved)),
            Proposal::OverBudget { .. } => (dlqr, Law::Fallback(FallbackReason::OverBudget)),
        };
        let limit = params.voltage_limit_v;
        (v, v.clamp(-limit, limit), COMMAND_MODE_VOLTAGE, law)
    } else {
        (0.0, 0.0, COMMAND_MODE_OFF, Law::Off)
    };
    let command = MotorCommand {
        seq: tick.tick,
        stamp_ns: tick.now_ns,
        valid_until_ns: tick.now_ns.saturating_add(params.command_validity_ns),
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
        request: tick.request.code(),
        request_result: request_result.code(),
        seq_regressions: next.seq_regressions,
        law: law.code(),
        proposal: tick.proposal.code(),
        proposed_voltage_v: tick.proposal.voltage_v(),
    };
    (next, command, record)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::LimitsConfig;
    use crate::contract::{STATUS_SENSOR_FAULT, STATUS_SIMULATED};

    fn params() -> ControllerParams {
        ControllerParams {
            gains: [-200.0, -20.0, 2.0, 0.5, 1.0],
            torque_constant_nm_per_a: 5.5,
            voltage_limit_v: 30.0,
            limits: SafetyLimits::from_config(&LimitsConfig::default()),
            require_arm_switch: false,
            command_validity_ns: 20_000_000,
        }
    }

    /// A tick input that arms.
    fn arm(tick: u64) -> TickInput {
        TickInput {
            tick,
            now_ns: tick * 10_000_000,
            missed_ticks: 0,
            request: ArmAction::Arm,
            estimator_fault: None,
            estimator_not_converged: false,
            proposal: Proposal::None,
        }
    }

    /// A plausible sample near upright whose values change with `seq`.
    fn sample(seq: u64) -> SensorSample {
        SensorSample {
            seq,
            // Measured at the time of the tick that uses it (tick = seq - 1, 10 ms each).
            stamp_ns: seq.saturating_sub(1) * 10_000_000,
            roll_rad: 1e-3 * (seq as f64).sin(),
            roll_rate_rad_s: 1e-2 * (seq as f64).cos(),
            pendulum_angle_rad: 0.01,
            pendulum_rate_rad_s: -0.02,
            motor_current_a: 0.1,
            status_flags: STATUS_SIMULATED,
            reserved: 0,
        }
    }

    type Tick = (ControllerState, MotorCommand, ControllerRecord);

    /// Runs `samples` from the start state with `requests[i]` in tick `i` (none past the
    /// end); returns the states, commands and records.
    fn run_requests(
        samples: &[SensorSample],
        requests: &[ArmAction],
        p: &ControllerParams,
    ) -> Vec<Tick> {
        let mut state = ControllerState::new();
        let mut out = Vec::new();
        for (i, s) in samples.iter().enumerate() {
            let tick = TickInput {
                tick: i as u64,
                now_ns: i as u64 * 10_000_000,
                missed_ticks: 0,
                request: requests.get(i).copied().unwrap_or_default(),
                estimator_fault: None,
                estimator_not_converged: false,
                proposal: Proposal::None,
            };
            let r = step(&state, s, tick, p);
            state = r.0;
            out.push(r);
        }
        out
    }

    /// Runs `samples` from the start state, armed by a person in the first tick.
    fn run(samples: &[SensorSample]) -> Vec<Tick> {
        let p = params();
        let mut state = ControllerState::new();
        let mut out = Vec::new();
        for (i, s) in samples.iter().enumerate() {
            let tick = TickInput {
                request: if i == 0 {
                    ArmAction::Arm
                } else {
                    ArmAction::None
                },
                ..arm(i as u64)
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
        assert_eq!(
            RequestResult::from_code(out[0].2.request_result).unwrap_or_default(),
            RequestResult::RefusedNoSample
        );
        for (s, c, r) in out {
            assert_eq!(s.mode, Mode::Waiting);
            assert_eq!((c.voltage_v, c.mode), (0.0, COMMAND_MODE_OFF));
            assert_eq!(r.mode, 0);
        }
    }

    #[test]
    fn nothing_engages_without_an_arm_request() {
        // A healthy, upright bicycle for 2 s: the motor stays off.
        let samples: Vec<_> = (1..=200).map(sample).collect();
        for (s, c, r) in run_requests(&samples, &[], &params()) {
            assert_eq!(s.mode, Mode::Waiting);
            assert_eq!((c.voltage_v, c.mode), (0.0, COMMAND_MODE_OFF));
            assert_eq!((r.request, r.request_result), (0, 0));
        }
    }

    #[test]
    fn an_arm_outside_the_envelope_is_refused_then_one_inside_balances_with_minus_k_x() {
        let mut tilted = sample(1);
        tilted.roll_rad = 5f64.to_radians(); // beyond upright_roll_deg = 2
        let mut fast = sample(2);
        fast.roll_rate_rad_s = 30f64.to_radians(); // beyond upright_roll_rate_deg_s = 20
        let requests = [
            ArmAction::Arm,
            ArmAction::Arm,
            ArmAction::None,
            ArmAction::Arm,
        ];
        let out = run_requests(&[tilted, fast, sample(3), sample(4)], &requests, &params());
        for (i, (s, c, r)) in out[..3].iter().enumerate() {
            assert_eq!(s.mode, Mode::Waiting, "tick {i}");
            assert_eq!(c.mode, COMMAND_MODE_OFF, "tick {i}");
            let expected = if i < 2 {
                RequestResult::RefusedOutsideEnvelope
            } else {
                RequestResult::None // back inside, but nobody asked: still off
            };
            assert_eq!(
                RequestResult::from_code(r.request_result).unwrap_or_default(),
                expected,
                "tick {i}"
            );
        }
        assert_eq!(out[3].0.mode, Mode::Balancing);
        assert_eq!(
            RequestResult::from_code(out[3].2.request_result).unwrap_or_default(),
            RequestResult::Accepted
        );
        let out = [out[2], out[3]];
        let s = sample(4);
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
        let (_, c, r) = step(&ControllerState::new(), &s, arm(0), &p);
        assert!(r.voltage_unsaturated_v > 30.0);
        assert_eq!(c.voltage_v, 30.0);
        let s2 = SensorSample {
            seq: 2,
            roll_rad: -0.03,
            roll_rate_rad_s: -0.3,
            ..s
        };
        let (_, c, _) = step(&ControllerState::new(), &s2, arm(0), &p);
        assert_eq!(c.voltage_v, -30.0);
    }

    #[test]
    fn stale_samples_go_safe_in_the_tick_the_age_exceeds_the_limit() {
        // Sample 5 (stamped at tick 4) is repeated from tick 5 on: its age at tick i is
        // (i - 4) * 10 ms; the first tick whose age exceeds the limit goes safe.
        let limit_ns = params().limits.max_sample_age_ns;
        let first_stale = 4 + (limit_ns / 10_000_000 + 1) as usize;
        let mut samples: Vec<_> = (1..=5).map(sample).collect();
        samples.extend(std::iter::repeat_n(sample(5), first_stale + 1 - 5));
        let out = run(&samples);
        for (s, c, _) in &out[5..first_stale] {
            assert_eq!(s.mode, Mode::Balancing);
            assert_eq!(c.mode, COMMAND_MODE_VOLTAGE);
        }
        let (s, c, r) = out[first_stale];
        let age_ns = (first_stale as u64 - 4) * 10_000_000;
        assert!(age_ns > limit_ns && age_ns - 10_000_000 <= limit_ns);
        assert_eq!(s.mode, Mode::Safe(SafeReason::StaleSample { age_ns }));
        assert_eq!((c.voltage_v, c.mode), (0.0, COMMAND_MODE_OFF));
        assert_eq!(r.mode, 2);
        assert_eq!(r.sample_age_ticks, first_stale as u32 - 4);
    }

    #[test]
    fn an_old_measurement_behind_a_live_sequence_number_is_stale() {
        // New sequence numbers, but the driver's measurement time stopped: stale too.
        let mut samples: Vec<_> = (1..=5).map(sample).collect();
        samples.extend((6..=20).map(|seq| SensorSample {
            stamp_ns: sample(5).stamp_ns,
            ..sample(seq)
        }));
        let out = run(&samples);
        assert!(matches!(
            out.last().map(|t| t.0.mode),
            Some(Mode::Safe(SafeReason::StaleSample { .. }))
        ));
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
                stamp_ns: sample(seq).stamp_ns,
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
                    request: if seq == 1 {
                        ArmAction::Arm
                    } else {
                        ArmAction::None
                    },
                    estimator_fault: None,
                    estimator_not_converged: false,
                    proposal: Proposal::None,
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
    fn a_fault_latches_until_a_disarm_and_a_new_arm() {
        let mut nan = sample(6);
        nan.roll_rad = f64::NAN;
        let mut samples: Vec<_> = (1..=5).map(sample).collect();
        samples.extend([nan]);
        samples.extend((7..=12).map(sample));
        use ArmAction::{Arm, Disarm, None as No};
        //              1    2   3   4   5   nan 7   8    9   10      11   12
        let requests = [Arm, No, No, No, No, No, No, Arm, No, Disarm, No, Arm];
        let out = run_requests(&samples, &requests, &params());
        let safe = |m: &Mode| matches!(m, Mode::Safe(SafeReason::NonFinite { .. }));
        assert!(safe(&out[5].0.mode));
        // The condition cleared and the bicycle upright: still safe, motor off.
        for (s, c, _) in &out[6..9] {
            assert!(safe(&s.mode));
            assert_eq!(c.mode, COMMAND_MODE_OFF);
        }
        // An arm while latched is refused.
        assert_eq!(
            RequestResult::from_code(out[7].2.request_result).unwrap_or_default(),
            RequestResult::RefusedLatched
        );
        // A disarm clears it, to waiting (still off), and only a new arm engages.
        assert_eq!(out[9].0.mode, Mode::Waiting);
        assert_eq!(out[10].0.mode, Mode::Waiting);
        assert_eq!(out[10].1.mode, COMMAND_MODE_OFF);
        assert_eq!(out[11].0.mode, Mode::Balancing);
        assert_eq!(out[11].1.mode, COMMAND_MODE_VOLTAGE);
    }

    #[test]
    fn a_disarm_while_balancing_stops_the_motor_in_its_tick() {
        use ArmAction::{Arm, Disarm, None as No};
        let samples: Vec<_> = (1..=4).map(sample).collect();
        let out = run_requests(&samples, &[Arm, No, Disarm, No], &params());
        assert_eq!(out[1].0.mode, Mode::Balancing);
        assert_eq!(out[2].0.mode, Mode::Waiting);
        assert_eq!((out[2].1.voltage_v, out[2].1.mode), (0.0, COMMAND_MODE_OFF));
        assert_eq!(out[2].2.request, crate::contract::ARM_ACTION_DISARM);
        assert_eq!(out[3].0.mode, Mode::Waiting);
    }

    #[test]
    fn the_arming_switch_gates_engaging_and_its_opening_latches() {
        use crate::contract::STATUS_ARM_SWITCH;
        use ArmAction::{Arm, None as No};
        let p = ControllerParams {
            require_arm_switch: true,
            ..params()
        };
        let closed = |seq| {
            let mut s = sample(seq);
            s.status_flags |= STATUS_ARM_SWITCH;
            s
        };
        // Open: refused. Closed: engages. Opened while balancing: safe, latched.
        let samples = [sample(1), closed(2), closed(3), sample(4), closed(5)];
        let out = run_requests(&samples, &[Arm, Arm, No, No, Arm], &p);
        assert_eq!(
            RequestResult::from_code(out[0].2.request_result).unwrap_or_default(),
            RequestResult::RefusedSwitchOpen
        );
        assert_eq!(out[0].0.mode, Mode::Waiting);
        assert_eq!(out[2].0.mode, Mode::Balancing);
        assert_eq!(out[3].0.mode, Mode::Safe(SafeReason::ArmSwitchOpen));
        assert_eq!(out[3].1.mode, COMMAND_MODE_OFF);
        assert_eq!(out[4].0.mode, Mode::Safe(SafeReason::ArmSwitchOpen));
        // Not required: the flag does not matter.
        let out = run_requests(&[sample(1)], &[Arm], &params());
        assert_eq!(out[0].0.mode, Mode::Balancing);
    }

    #[test]
    fn an_arm_with_a_fault_present_is_refused() {
        let mut bad = sample(1);
        bad.status_flags |= STATUS_SENSOR_FAULT;
        let out = run_requests(&[bad], &[ArmAction::Arm], &params());
        assert_eq!(out[0].0.mode, Mode::Waiting);
        assert_eq!(
            RequestResult::from_code(out[0].2.request_result).unwrap_or_default(),
            RequestResult::RefusedFault
        );
    }

    #[test]
    fn identical_samples_at_rest_are_not_a_frozen_sensor() {
        // A bicycle held still, disarmed: a quantized encoder and a resting frame give
        // the same values on every new sample. Arming then is accepted.
        let frozen = params().limits.frozen_ticks as u64;
        let at_rest = |seq| SensorSample {
            seq,
            stamp_ns: sample(seq).stamp_ns,
            ..sample(1)
        };
        let samples: Vec<_> = (1..=3 * frozen).map(at_rest).collect();
        let mut requests = vec![ArmAction::None; samples.len()];
        requests[samples.len() - 1] = ArmAction::Arm;
        let out = run_requests(&samples, &requests, &params());
        assert!(out.iter().all(|(s, _, _)| s.condition.is_none()));
        assert_eq!(out[samples.len() - 1].0.mode, Mode::Balancing);
    }

    #[test]
    fn an_exact_simulation_at_its_equilibrium_is_not_a_frozen_sensor_but_zeros_from_hardware_are() {
        // Balancing on samples that are exactly 0, bit for bit: from the simulator
        // (its flag set) that is the bicycle at rest; from a driver of real hardware it
        // is a stuck sensor, and the tolerated repeats run out.
        let frozen = params().limits.frozen_ticks as u64;
        let zeros = |seq, flags| SensorSample {
            seq,
            stamp_ns: sample(seq).stamp_ns,
            status_flags: flags,
            ..SensorSample::default()
        };
        for (flags, goes_safe) in [(STATUS_SIMULATED, false), (0, true)] {
            let samples: Vec<_> = (1..=3 * frozen).map(|s| zeros(s, flags)).collect();
            let mut requests = vec![ArmAction::None; samples.len()];
            requests[0] = ArmAction::Arm;
            let out = run_requests(&samples, &requests, &params());
            let last = out.last().expect("ticks").0.mode;
            assert_eq!(
                matches!(last, Mode::Safe(_)),
                goes_safe,
                "flags {flags}: {last:?}"
            );
        }
    }

    #[test]
    fn a_sequence_number_that_goes_back_is_counted_and_logged() {
        let samples = [
            sample(1),
            sample(2),
            sample(3),
            sample(1),
            sample(2),
            sample(7),
        ];
        let out = run(&samples);
        let counts: Vec<u64> = out.iter().map(|t| t.2.seq_regressions).collect();
        // Back from 3 to 1 counts; 1 -> 2 and the jump 2 -> 7 do not.
        assert_eq!(counts, [0, 0, 0, 1, 1, 1]);
        assert!(out.iter().all(|t| t.0.mode == Mode::Balancing));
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
        // A fresh sample does not clear it: the fault is latched.
        let last = out.last().map(|r| r.0).unwrap_or_default();
        let (s, _, r) = step(&last, &sample(30), TickInput::default(), &params());
        assert!(matches!(s.mode, Mode::Safe(SafeReason::StaleSample { .. })));
        assert_eq!(r.sample_age_ticks, 0);
    }

    #[test]
    fn the_command_carries_the_tick_and_its_time() {
        let tick = TickInput {
            tick: 42,
            now_ns: 123_456,
            missed_ticks: 0,
            request: ArmAction::None,
            estimator_fault: None,
            estimator_not_converged: false,
            proposal: Proposal::None,
        };
        let (_, c, r) = step(&ControllerState::new(), &sample(1), tick, &params());
        assert_eq!(
            (c.seq, c.stamp_ns, c.reserved, r.tick),
            (42, 123_456, 0, 42)
        );
        assert_eq!(c.valid_until_ns, 123_456 + params().command_validity_ns);
    }

    /// Arms in tick 0 with `sample(1)`, then runs `sample(2)` with `proposal`.
    fn balancing_with(proposal: Proposal) -> (ControllerState, MotorCommand, ControllerRecord) {
        let p = params();
        let (state, _, _) = step(&ControllerState::new(), &sample(1), arm(0), &p);
        assert_eq!(state.mode, Mode::Balancing);
        let tick = TickInput {
            request: ArmAction::None,
            proposal,
            ..arm(1)
        };
        step(&state, &sample(2), tick, &p)
    }

    #[test]
    fn a_finite_proposal_acts_while_balancing_and_anything_else_falls_back_to_minus_k_x() {
        let (_, dlqr, r) = balancing_with(Proposal::None);
        assert_eq!(Law::of_logged(u64::from(r.law)), Law::Dlqr);
        assert_eq!((r.proposal, r.proposed_voltage_v), (0, 0.0));
        // The MPC's voltage acts, saturated like the DLQR's.
        let (s, c, r) = balancing_with(Proposal::Voltage(12.5));
        assert_eq!(s.mode, Mode::Balancing);
        assert_eq!((c.voltage_v, c.mode), (12.5, COMMAND_MODE_VOLTAGE));
        assert_eq!(Law::of_logged(u64::from(r.law)), Law::Mpc);
        assert_eq!((r.proposal, r.proposed_voltage_v), (1, 12.5));
        assert_eq!(r.voltage_unsaturated_v, 12.5);
        let (_, c, _) = balancing_with(Proposal::Voltage(45.0));
        assert_eq!(c.voltage_v, 30.0);
        // A missing, failed, late or non-finite proposal: the DLQR law, bit for bit,
        // with the reason recorded.
        let cases = [
            (Proposal::NotSolved, FallbackReason::NotSolved),
            (
                Proposal::OverBudget { voltage_v: 3.0 },
                FallbackReason::OverBudget,
            ),
            (Proposal::Voltage(f64::NAN), FallbackReason::NonFinite),
            (Proposal::Voltage(f64::INFINITY), FallbackReason::NonFinite),
            (
                Proposal::Voltage(f64::NEG_INFINITY),
                FallbackReason::NonFinite,
            ),
        ];
        for (proposal, reason) in cases {
            let (s, c, r) = balancing_with(proposal);
            assert_eq!(s.mode, Mode::Balancing, "{proposal:?}");
            assert_eq!(
                c.voltage_v.to_bits(),
                dlqr.voltage_v.to_bits(),
                "{proposal:?}"
            );
            assert_eq!(
                Law::of_logged(u64::from(r.law)),
                Law::Fallback(reason),
                "{proposal:?}"
            );
            assert_eq!(r.proposal, proposal.code());
            // What was proposed is logged as it was, so that a replay feeds it again.
            let back = Proposal::from_logged(r.proposal, r.proposed_voltage_v);
            assert_eq!(back.code(), proposal.code());
            assert_eq!(back.voltage_v().to_bits(), proposal.voltage_v().to_bits());
        }
    }

    #[test]
    fn the_safe_and_waiting_states_ignore_any_proposal() {
        let p = params();
        let mut nan = sample(2);
        nan.roll_rad = f64::NAN;
        let (state, _, _) = step(&ControllerState::new(), &sample(1), arm(0), &p);
        for proposal in [
            Proposal::Voltage(20.0),
            Proposal::Voltage(f64::NAN),
            Proposal::NotSolved,
            Proposal::OverBudget { voltage_v: 5.0 },
        ] {
            // Safe in the tick the fault is seen, and latched after it: 0 V, off.
            let tick = TickInput {
                request: ArmAction::None,
                proposal,
                ..arm(1)
            };
            let (safe, c, r) = step(&state, &nan, tick, &p);
            assert!(matches!(safe.mode, Mode::Safe(_)), "{proposal:?}");
            assert_eq!((c.voltage_v, c.mode), (0.0, COMMAND_MODE_OFF));
            assert_eq!(
                (Law::of_logged(u64::from(r.law)), r.voltage_unsaturated_v),
                (Law::Off, 0.0)
            );
            let (still, c, r) = step(&safe, &sample(3), TickInput { proposal, ..tick }, &p);
            assert!(matches!(still.mode, Mode::Safe(_)));
            assert_eq!((c.voltage_v, c.mode), (0.0, COMMAND_MODE_OFF));
            assert_eq!(r.law, Law::Off.code());
            // Waiting (never armed): off too.
            let tick = TickInput {
                request: ArmAction::None,
                proposal,
                ..arm(0)
            };
            let (waiting, c, _) = step(&ControllerState::new(), &sample(1), tick, &p);
            assert_eq!(waiting.mode, Mode::Waiting);
            assert_eq!((c.voltage_v, c.mode), (0.0, COMMAND_MODE_OFF));
        }
    }

    #[test]
    fn a_solve_over_its_budget_is_not_used() {
        assert_eq!(
            Proposal::of_solve(Some(4.0), 100, 100),
            Proposal::Voltage(4.0)
        );
        assert_eq!(
            Proposal::of_solve(Some(4.0), 101, 100),
            Proposal::OverBudget { voltage_v: 4.0 }
        );
        // A budget of 0: every solve (which takes time) is late.
        assert_eq!(
            Proposal::of_solve(Some(-1.0), 1, 0),
            Proposal::OverBudget { voltage_v: -1.0 }
        );
        assert_eq!(Proposal::of_solve(None, 0, 100), Proposal::NotSolved);
        let (_, c, r) = balancing_with(Proposal::of_solve(Some(4.0), 5_000_000, 3_000_000));
        let (_, dlqr, _) = balancing_with(Proposal::None);
        assert_eq!(c.voltage_v.to_bits(), dlqr.voltage_v.to_bits());
        assert_eq!(r.law, Law::Fallback(FallbackReason::OverBudget).code());
        for code in 0..=5 {
            assert_eq!(Law::from_code(code).map(Law::code), Some(code));
        }
    }
}
