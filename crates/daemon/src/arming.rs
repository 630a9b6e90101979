//! The operator's side of arming: `standstilld arm`, `disarm` and `status`.
//!
//! Each is one question on the daemon's operators' socket (`crate::operator`): the
//! daemon's operator thread checks who asks, hands an arm or disarm to the loop, which
//! handles one per tick, and answers with the result and the [`DaemonStatus`] of the
//! tick that handled it; a status question gets the newest status.

use std::time::Duration;

use serde::Serialize;
use standstill_controller::contract::{DaemonStatus, STATUS_ARM_SWITCH};
use standstill_controller::{Mode, RequestResult, SafeReasonKind};

use crate::DaemonError;
use crate::config::IpcConfig;
use crate::operator::{self, Ask};

/// What the operator asks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    /// Engage the controller.
    Arm,
    /// Stop the motor and clear a latched fault.
    Disarm,
}

/// The daemon's status as a tool shows it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StatusReport {
    /// The tick of the status.
    pub tick: u64,
    /// `waiting` (disarmed), `balancing` or `safe`.
    pub mode: &'static str,
    /// The safe state's reason, or the fault condition present; `None` for none.
    pub reason: Option<&'static str>,
    /// Transitions into the safe state since the daemon started.
    pub faults: u64,
    /// Ticks in the safe state since the daemon started.
    pub safe_ticks: u64,
    /// Deadlines skipped since the daemon started.
    pub missed_ticks: u64,
    /// Samples whose sequence number went back since the daemon started.
    pub seq_regressions: u64,
    /// Tick records the logger queue dropped since the daemon started.
    pub dropped_records: u64,
    /// Errors writing the log (a full disk, an unwritable directory).
    pub log_errors: u64,
    /// Records, events and stats lost to those errors.
    pub log_lost: u64,
    /// Whether the driver reports the arming switch closed.
    pub arm_switch_closed: bool,
    /// The driver's status flags.
    pub driver_flags: u32,
    /// Raw mode: whether the estimator has converged (`true` in ideal mode).
    pub estimator_converged: bool,
    /// Raw mode: the gyro bias estimate's standard deviation, deg/s.
    pub gyro_bias_std_deg_s: f64,
    /// Raw mode: the current offset estimate's standard deviation, mA.
    pub current_offset_std_ma: f64,
    /// Raw mode: raw samples dropped (duplicated, out of order, more than a tick
    /// takes) since the daemon started.
    pub dropped_samples: u64,
}

impl StatusReport {
    /// The report of a status sample.
    pub fn of(status: &DaemonStatus) -> Self {
        Self {
            tick: status.tick,
            mode: mode_name(status.mode),
            reason: SafeReasonKind::from_code(status.reason).map(SafeReasonKind::name),
            faults: status.faults,
            safe_ticks: status.safe_ticks,
            missed_ticks: status.missed_ticks,
            seq_regressions: status.seq_regressions,
            dropped_records: status.dropped_records,
            log_errors: status.log_errors,
            log_lost: status.log_lost,
            arm_switch_closed: status.driver_flags & STATUS_ARM_SWITCH != 0,
            driver_flags: status.driver_flags,
            estimator_converged: status.estimator_converged != 0,
            gyro_bias_std_deg_s: status.gyro_bias_std_rad_s.to_degrees(),
            current_offset_std_ma: 1e3 * status.current_offset_std_a,
            dropped_samples: status.dropped_samples,
        }
    }

    /// One line per fact.
    pub fn to_text(&self) -> String {
        format!(
            "mode            {}{}\nreason          {}\nfaults          {} ({} ticks safe)\nmissed ticks    {}\nseq regressions {}\nlog             {}\narming switch   {}\nestimator       {}\ntick            {}\n",
            self.mode,
            if self.mode == "waiting" {
                " (disarmed)"
            } else {
                ""
            },
            self.reason.unwrap_or("none"),
            self.faults,
            self.safe_ticks,
            self.missed_ticks,
            self.seq_regressions,
            if self.log_errors == 0 && self.dropped_records == 0 {
                "ok".to_string()
            } else {
                format!(
                    "{} write errors, {} records lost to them, {} dropped by a full queue",
                    self.log_errors, self.log_lost, self.dropped_records
                )
            },
            if self.arm_switch_closed {
                "closed"
            } else {
                "open"
            },
            self.estimator_text(),
            self.tick
        )
    }

    /// The estimator's line: converged or not, with its bias's and offset's standard
    /// deviations and the samples it dropped.
    fn estimator_text(&self) -> String {
        format!(
            "{} (gyro bias sigma {:.3} deg/s, current offset sigma {:.2} mA, {} samples dropped)",
            if self.estimator_converged {
                "converged"
            } else {
                "not converged"
            },
            self.gyro_bias_std_deg_s,
            self.current_offset_std_ma,
            self.dropped_samples
        )
    }
}

/// The name of a status's mode code (`Mode::code`: 0 waiting, 1 balancing, 2 safe).
fn mode_name(code: u32) -> &'static str {
    match code {
        1 => Mode::Balancing.name(),
        2 => "safe",
        _ => Mode::Waiting.name(),
    }
}

/// The newest status of the daemon of `ipc`, waiting up to `timeout`.
///
/// # Errors
/// [`DaemonError::PermissionDenied`] for a user outside the operators,
/// [`DaemonError::NoDaemon`] when no answer arrives in time.
pub fn status(ipc: &IpcConfig, timeout: Duration) -> Result<DaemonStatus, DaemonError> {
    let answer = operator::ask(
        &ipc.operator_socket(),
        &ipc.operators_group,
        Ask::Status,
        timeout,
    )?;
    answer
        .status
        .ok_or_else(|| DaemonError::OperatorRefused("an answer without a status".into()))
}

/// Asks the daemon of `ipc` to arm or disarm, and waits up to `timeout` for its
/// answer: the result and the status of the tick that handled the request.
///
/// # Errors
/// As [`status`].
pub fn request(
    ipc: &IpcConfig,
    action: Action,
    timeout: Duration,
) -> Result<(RequestResult, DaemonStatus), DaemonError> {
    let ask = match action {
        Action::Arm => Ask::Arm,
        Action::Disarm => Ask::Disarm,
    };
    let answer = operator::ask(&ipc.operator_socket(), &ipc.operators_group, ask, timeout)?;
    match (answer.result, answer.status) {
        (Some(code), Some(status)) => {
            Ok((RequestResult::from_code(code).unwrap_or_default(), status))
        }
        _ => Err(DaemonError::OperatorRefused(
            "an answer without a result and its status".into(),
        )),
    }
}

/// A sentence for the result of `action`, with the fault condition the status names
/// when an arm was refused for one.
pub fn describe(action: Action, result: RequestResult, status: &DaemonStatus) -> String {
    let verb = match action {
        Action::Arm => "arm",
        Action::Disarm => "disarm",
    };
    let mut text = format!("{verb}: {}", result.describe());
    if result == RequestResult::RefusedFault
        && let Some(kind) = SafeReasonKind::from_code(status.reason).map(SafeReasonKind::name)
    {
        text.push_str(&format!(" ({kind})"));
    }
    if result == RequestResult::RefusedLatched
        && let Some(kind) = SafeReasonKind::from_code(status.reason).map(SafeReasonKind::name)
    {
        text.push_str(&format!(" (latched: {kind})"));
    }
    if result == RequestResult::RefusedNotConverged {
        text = format!(
            "{verb}: refused: estimator not converged: gyro bias sigma {:.3} deg/s, current offset sigma {:.2} mA (hold the bicycle still a moment)",
            status.gyro_bias_std_rad_s.to_degrees(),
            1e3 * status.current_offset_std_a
        );
    }
    if result == RequestResult::Accepted {
        text.push_str(&format!("; now {}", mode_name(status.mode)));
    }
    text
}
