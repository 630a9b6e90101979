//! The safety state machine's vocabulary: its modes, the reasons it goes safe, what a
//! person asks of it and what became of the request, and the limits it applies. The
//! machine itself is [`crate::step()`]; each enum's wire codes and names are one table
//! ([`crate::codes`]).

use serde::{Deserialize, Serialize};

use crate::codes::wire_table;
use crate::config::LimitsConfig;
use crate::estimator::EstimatorFault;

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
    /// The field's name in [`crate::contract::SensorSample`].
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
    /// The newest sample is older than the limit, by its own stamp.
    StaleSample {
        /// Its age at the tick's time, ns.
        age_ns: u64,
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
    /// The arming switch on the bicycle opened while balancing (with
    /// `arming.require_driver_switch`).
    ArmSwitchOpen,
    /// `consecutive` ticks in a row overran their deadline.
    Overruns {
        /// Consecutive overrun ticks.
        consecutive: u32,
    },
    /// Raw mode: the estimator cannot be trusted (it diverged, or the IMU is stuck,
    /// saturated or gives non-finite values).
    Estimator {
        /// Why.
        fault: EstimatorFault,
    },
}

/// The kind of a [`SafeReason`], without its values: what the status service publishes
/// as its `reason` code and the log's `mode` events name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SafeReasonKind {
    /// [`SafeReason::StaleSample`].
    StaleSample,
    /// [`SafeReason::DriverFault`].
    DriverFault,
    /// [`SafeReason::NonFinite`].
    NonFinite,
    /// [`SafeReason::OutOfRange`].
    OutOfRange,
    /// [`SafeReason::RollLimit`].
    RollLimit,
    /// [`SafeReason::PendulumLimit`].
    PendulumLimit,
    /// [`SafeReason::FrozenSensor`].
    FrozenSensor,
    /// [`SafeReason::Overruns`].
    Overruns,
    /// [`SafeReason::ArmSwitchOpen`].
    ArmSwitchOpen,
    /// [`SafeReason::Estimator`] with [`EstimatorFault::Diverged`].
    EstimatorDiverged,
    /// [`SafeReason::Estimator`] with [`EstimatorFault::ImuStuck`].
    ImuStuck,
    /// [`SafeReason::Estimator`] with [`EstimatorFault::ImuSaturated`].
    ImuSaturated,
    /// [`SafeReason::Estimator`] with [`EstimatorFault::NonFinite`].
    RawNonFinite,
}

// The status service's `reason` (0 means "not safe" and is no kind).
wire_table! {
    SafeReasonKind {
        StaleSample = 1, "stale_sample";
        DriverFault = 2, "driver_fault";
        NonFinite = 3, "non_finite";
        OutOfRange = 4, "out_of_range";
        RollLimit = 5, "roll_limit";
        PendulumLimit = 6, "pendulum_limit";
        FrozenSensor = 7, "frozen_sensor";
        Overruns = 8, "overruns";
        ArmSwitchOpen = 9, "arm_switch_open";
        EstimatorDiverged = 10, "estimator_diverged";
        ImuStuck = 11, "imu_stuck";
        ImuSaturated = 12, "imu_saturated";
        RawNonFinite = 13, "raw_non_finite";
    }
}

impl SafeReason {
    /// Its kind.
    pub const fn kind(&self) -> SafeReasonKind {
        match self {
            Self::StaleSample { .. } => SafeReasonKind::StaleSample,
            Self::DriverFault { .. } => SafeReasonKind::DriverFault,
            Self::NonFinite { .. } => SafeReasonKind::NonFinite,
            Self::OutOfRange { .. } => SafeReasonKind::OutOfRange,
            Self::RollLimit { .. } => SafeReasonKind::RollLimit,
            Self::PendulumLimit { .. } => SafeReasonKind::PendulumLimit,
            Self::FrozenSensor { .. } => SafeReasonKind::FrozenSensor,
            Self::Overruns { .. } => SafeReasonKind::Overruns,
            Self::ArmSwitchOpen => SafeReasonKind::ArmSwitchOpen,
            Self::Estimator { fault } => match fault {
                EstimatorFault::Diverged => SafeReasonKind::EstimatorDiverged,
                EstimatorFault::ImuStuck => SafeReasonKind::ImuStuck,
                EstimatorFault::ImuSaturated => SafeReasonKind::ImuSaturated,
                EstimatorFault::NonFinite => SafeReasonKind::RawNonFinite,
            },
        }
    }

    /// The number the status service publishes (its kind's code; 0 means "not safe").
    pub const fn code(&self) -> u32 {
        self.kind().code()
    }
}

impl std::fmt::Display for SafeReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::StaleSample { age_ns } => write!(
                f,
                "stale sample: the newest is {:.1} ms old",
                *age_ns as f64 / 1e6
            ),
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
            Self::ArmSwitchOpen => write!(f, "the arming switch opened while balancing"),
            Self::Estimator { fault } => match fault {
                EstimatorFault::Diverged => {
                    write!(
                        f,
                        "the estimator diverged: its innovation is beyond its limit"
                    )
                }
                EstimatorFault::ImuStuck => write!(f, "the IMU is stuck: its readings repeat"),
                EstimatorFault::ImuSaturated => {
                    write!(f, "the IMU is saturated: a reading at its full-scale range")
                }
                EstimatorFault::NonFinite => write!(f, "a raw sensor value is not finite"),
            },
        }
    }
}

/// The safety mode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mode {
    /// Disarmed, waiting for a person to arm: motor off. The start state, and where a
    /// disarm leads from any mode.
    Waiting,
    /// Balancing: `V = -K x`, or the MPC's proposal (see [`crate::Law`]).
    Balancing,
    /// Safe state: motor off, for the reason given. Latched: only a disarm leaves it
    /// (to `Waiting`), and only a new arm engages again.
    Safe(SafeReason),
}

/// A [`Mode`] without its reason: what the log's `/controller` channel and the status
/// service carry as `mode`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModeKind {
    /// [`Mode::Waiting`].
    Waiting,
    /// [`Mode::Balancing`].
    Balancing,
    /// [`Mode::Safe`].
    Safe,
}

wire_table! {
    ModeKind {
        Waiting = 0, "waiting";
        Balancing = 1, "balancing";
        Safe = 2, "safe";
    }
}

impl Mode {
    /// Its kind.
    pub const fn kind(&self) -> ModeKind {
        match self {
            Self::Waiting => ModeKind::Waiting,
            Self::Balancing => ModeKind::Balancing,
            Self::Safe(_) => ModeKind::Safe,
        }
    }

    /// The number logged in `ControllerRecord::mode` (its kind's code).
    pub const fn code(&self) -> u32 {
        self.kind().code()
    }

    /// `waiting`, `balancing` or `safe`.
    pub const fn name(&self) -> &'static str {
        self.kind().name()
    }

    /// The reason of the safe state (`None` in the other modes).
    pub const fn safe_reason(&self) -> Option<SafeReason> {
        match self {
            Self::Safe(reason) => Some(*reason),
            _ => None,
        }
    }
}

/// What a person asks of the controller in a tick (from `standstilld arm` /
/// `disarm`, over the daemon's arm service).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ArmAction {
    /// Nothing asked.
    #[default]
    None,
    /// Engage.
    Arm,
    /// Disengage, and clear a latched safe state.
    Disarm,
}

// `ControllerRecord::request`; the contract's `ARM_ACTION_*` (checked by a test).
wire_table! {
    ArmAction {
        None = 0, "none";
        Arm = 1, "arm";
        Disarm = 2, "disarm";
    }
}

/// What became of an arm or disarm request.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RequestResult {
    /// No request in this tick.
    #[default]
    None,
    /// Done: armed (balancing) or disarmed (motor off).
    Accepted,
    /// Arm refused: no sample has arrived from the driver.
    RefusedNoSample,
    /// Arm refused: a fault condition is present (the status names it).
    RefusedFault,
    /// Arm refused: the bicycle is outside the engage envelope (not near upright, or
    /// rolling too fast).
    RefusedOutsideEnvelope,
    /// Arm refused: the arming switch on the bicycle is open.
    RefusedSwitchOpen,
    /// Arm refused: a fault is latched; disarm first.
    RefusedLatched,
    /// Arm refused: the estimator has not converged (raw mode; the status gives its
    /// bias's and offset's standard deviations).
    RefusedNotConverged,
}

// `ControllerRecord::request_result` and the status service's `last_request_result`.
wire_table! {
    RequestResult {
        None = 0, "none";
        Accepted = 1, "accepted";
        RefusedNoSample = 2, "refused_no_sample";
        RefusedFault = 3, "refused_fault";
        RefusedOutsideEnvelope = 4, "refused_outside_envelope";
        RefusedSwitchOpen = 5, "refused_switch_open";
        RefusedLatched = 6, "refused_latched";
        RefusedNotConverged = 7, "refused_not_converged";
    }
}

impl RequestResult {
    /// Whether the request was refused.
    pub fn is_refusal(self) -> bool {
        !matches!(self, Self::None | Self::Accepted)
    }

    /// A sentence for the operator.
    pub fn describe(self) -> &'static str {
        match self {
            Self::None => "no request",
            Self::Accepted => "accepted",
            Self::RefusedNoSample => "refused: no sample from the motor driver yet",
            Self::RefusedFault => "refused: a fault condition is present",
            Self::RefusedOutsideEnvelope => {
                "refused: the bicycle is outside the engage envelope (hold it upright and still)"
            }
            Self::RefusedSwitchOpen => "refused: the arming switch on the bicycle is open",
            Self::RefusedLatched => "refused: a fault is latched; disarm first",
            Self::RefusedNotConverged => {
                "refused: the estimator has not converged (hold the bicycle still a moment)"
            }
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
    /// The oldest the newest sample may be, ns.
    pub max_sample_age_ns: u64,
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
            max_sample_age_ns: (limits.max_sample_age_ms * 1e6).round() as u64,
            frozen_ticks: limits.frozen_ticks,
            max_consecutive_overruns: limits.max_consecutive_overruns,
            upright_roll_rad: limits.upright_roll_deg.to_radians(),
            upright_roll_rate_rad_s: limits.upright_roll_rate_deg_s.to_radians(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The serde name of a value (how the log's events spell it).
    fn serde_name<T: Serialize>(value: T) -> String {
        serde_json::to_value(value)
            .ok()
            .and_then(|v| v.as_str().map(str::to_owned))
            .unwrap_or_default()
    }

    #[test]
    fn every_row_of_every_table_reads_back_and_is_spelled_as_serde_spells_it() {
        fn check<T: Copy + PartialEq + std::fmt::Debug + Serialize>(
            all: &[T],
            code: fn(T) -> u32,
            from_code: fn(u32) -> Option<T>,
            name: fn(T) -> &'static str,
        ) {
            let codes: std::collections::BTreeSet<u32> = all.iter().map(|&v| code(v)).collect();
            assert_eq!(codes.len(), all.len(), "codes are distinct: {all:?}");
            let names: std::collections::BTreeSet<&str> = all.iter().map(|&v| name(v)).collect();
            assert_eq!(names.len(), all.len(), "names are distinct: {all:?}");
            for &v in all {
                assert_eq!(from_code(code(v)), Some(v));
                assert_eq!(serde_name(v), name(v), "{v:?}");
            }
            assert_eq!(from_code(u32::MAX), None);
        }
        check(
            SafeReasonKind::ALL,
            SafeReasonKind::code,
            SafeReasonKind::from_code,
            SafeReasonKind::name,
        );
        check(
            ModeKind::ALL,
            ModeKind::code,
            ModeKind::from_code,
            ModeKind::name,
        );
        check(
            ArmAction::ALL,
            ArmAction::code,
            ArmAction::from_code,
            ArmAction::name,
        );
        check(
            RequestResult::ALL,
            RequestResult::code,
            RequestResult::from_code,
            RequestResult::name,
        );
        // 0 is "not safe", no kind.
        assert_eq!(SafeReasonKind::from_code(0), None);
    }

    #[test]
    fn the_arm_actions_are_the_contracts() {
        assert_eq!(ArmAction::Arm.code(), crate::contract::ARM_ACTION_ARM);
        assert_eq!(ArmAction::Disarm.code(), crate::contract::ARM_ACTION_DISARM);
    }

    #[test]
    fn every_reason_has_its_own_kind_and_the_estimators_faults_follow_the_others() {
        let reasons = [
            SafeReason::StaleSample { age_ns: 1 },
            SafeReason::DriverFault { status_flags: 1 },
            SafeReason::NonFinite {
                field: SensorField::Roll,
            },
            SafeReason::OutOfRange {
                field: SensorField::Roll,
                value: 1.0,
            },
            SafeReason::RollLimit { roll_rad: 1.0 },
            SafeReason::PendulumLimit {
                pendulum_angle_rad: 1.0,
            },
            SafeReason::FrozenSensor {
                repeated_samples: 1,
            },
            SafeReason::Overruns { consecutive: 1 },
            SafeReason::ArmSwitchOpen,
        ];
        let faults = EstimatorFault::ALL
            .iter()
            .map(|&fault| SafeReason::Estimator { fault });
        let kinds: Vec<SafeReasonKind> = reasons
            .into_iter()
            .chain(faults)
            .map(|r| r.kind())
            .collect();
        assert_eq!(kinds, SafeReasonKind::ALL);
        // The estimator's faults keep their own names as reasons.
        for &fault in EstimatorFault::ALL {
            assert_eq!(SafeReason::Estimator { fault }.kind().name(), fault.name());
        }
    }
}
