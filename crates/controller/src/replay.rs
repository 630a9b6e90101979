//! Replaying a log: its samples through the [`Controller`], tick by tick, as the
//! daemon's loop fed them.
//!
//! A log holds, per tick, the sample the loop used (`/sensor`), the tick's number and
//! skipped deadlines (`/timing`), and the command with the tick's time as its stamp
//! (`/command`), the arm request handled in it (`/controller`, `request`), and with
//! `controller = "mpc"` the MPC's proposal (`/controller`, `proposal` and
//! `proposed_voltage_v`: fed as logged, never solved again). That is
//! every input of the pure [`crate::step()`], so the same parameters
//! reproduce the logged commands bit for bit; other parameters show what another
//! controller would have commanded on the same data (open loop: the recorded bicycle
//! does not react to the new commands).
//!
//! The parameters of the controller that wrote a log are in its start-up event, under
//! `controller` ([`logged_params`]).

use standstill_log::{
    CHANNEL_COMMAND, CHANNEL_CONTROLLER, CHANNEL_ESTIMATE, CHANNEL_SENSOR, CHANNEL_TIMING,
    ChannelColumns, ControllerRecord, LogContents, SensorRecord,
};

use crate::ControllerError;
use crate::contract::{MotorCommand, SensorSample};
use crate::controller::{Controller, LoggedTick, Measurement, NoClock, TickTime};
use crate::estimator::EstimatorFault;
use crate::events::startup_of;
use crate::law::Proposal;
use crate::records::sample_of_record;
use crate::safety::ArmAction;
use crate::step::{ControllerParams, TickInput};

/// The replay of a log: per tick, what the controller commands, beside what the log
/// says was commanded.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Replay {
    /// The tick numbers.
    pub tick: Vec<u64>,
    /// The commanded voltage, V (saturated).
    pub voltage_v: Vec<f64>,
    /// The voltage before saturation, V (0 when not balancing).
    pub voltage_unsaturated_v: Vec<f64>,
    /// The command mode (`COMMAND_MODE_OFF` or `COMMAND_MODE_VOLTAGE`).
    pub command_mode: Vec<u32>,
    /// The controller's safety mode ([`crate::ModeKind`]: 0 waiting, 1 balancing,
    /// 2 safe).
    pub mode: Vec<u32>,
    /// The logged voltage, V.
    pub logged_voltage_v: Vec<f64>,
    /// The logged command mode.
    pub logged_command_mode: Vec<u32>,
    /// Ticks whose command differs from the logged one: another voltage (compared bit
    /// for bit) or another mode.
    pub mismatches: usize,
    /// The index of the first such tick.
    pub first_mismatch: Option<usize>,
}

/// The parameters of the controller that wrote `log`, from its start-up event.
///
/// # Errors
/// [`ControllerError::Replay`] when the log has no start-up event or it holds no
/// `controller` parameters (logs written before they were recorded).
pub fn logged_params(log: &LogContents) -> Result<ControllerParams, ControllerError> {
    let missing = |reason: String| ControllerError::Replay {
        what: "the log's controller".into(),
        reason,
    };
    startup_of(log).map_err(missing)?.controller.ok_or_else(|| {
        missing(
            "its start-up event records no `controller` parameters; give a configuration".into(),
        )
    })
}

/// One channel of the log, or the error naming it.
fn channel<'a>(log: &'a LogContents, name: &str) -> Result<&'a ChannelColumns, ControllerError> {
    log.channels
        .get(name)
        .ok_or_else(|| ControllerError::Replay {
            what: "the log".into(),
            reason: format!("it has no channel {name}"),
        })
}

/// A float column, or the error naming it.
pub(crate) fn floats<'a>(
    c: &'a ChannelColumns,
    channel: &str,
    field: &str,
) -> Result<&'a [f64], ControllerError> {
    c.fields
        .get(field)
        .map(Vec::as_slice)
        .ok_or_else(|| ControllerError::Replay {
            what: "the log".into(),
            reason: format!("channel {channel} has no field {field}"),
        })
}

/// An integer column, or the error naming it.
pub(crate) fn ints<'a>(
    c: &'a ChannelColumns,
    channel: &str,
    field: &str,
) -> Result<&'a [u64], ControllerError> {
    c.integers
        .get(field)
        .map(Vec::as_slice)
        .ok_or_else(|| ControllerError::Replay {
            what: "the log".into(),
            reason: format!("channel {channel} has no field {field}"),
        })
}

/// The inputs of every logged tick: the sample the loop used and the tick. A truncated
/// log's channels may end a tick apart; the ticks that all of them hold are returned.
///
/// # Errors
/// [`ControllerError::Replay`] naming a missing channel or field.
pub fn logged_inputs(log: &LogContents) -> Result<Vec<(SensorSample, TickInput)>, ControllerError> {
    let sensor = channel(log, CHANNEL_SENSOR)?;
    let timing = channel(log, CHANNEL_TIMING)?;
    let command = channel(log, CHANNEL_COMMAND)?;
    let s = |f| floats(sensor, CHANNEL_SENSOR, f);
    let (roll, roll_rate) = (s("roll_rad")?, s("roll_rate_rad_s")?);
    let (angle, rate, current) = (
        s("pendulum_angle_rad")?,
        s("pendulum_rate_rad_s")?,
        s("motor_current_a")?,
    );
    let (seq, stamp, flags) = (
        ints(sensor, CHANNEL_SENSOR, "seq")?,
        ints(sensor, CHANNEL_SENSOR, "stamp_ns")?,
        ints(sensor, CHANNEL_SENSOR, "status_flags")?,
    );
    let tick = ints(timing, CHANNEL_TIMING, "tick")?;
    let missed = ints(timing, CHANNEL_TIMING, "missed_ticks")?;
    // The tick's time: its command's stamp less the time the tick took to form it (0
    // in logs from before that was recorded, whose commands were stamped at the
    // tick's time).
    let stamped = ints(command, CHANNEL_COMMAND, "stamp_ns")?;
    let latency = ints(timing, CHANNEL_TIMING, "command_latency_ns")?;
    // The arm requests the loop handled; a log written before arming existed has none.
    let requests = log
        .channels
        .get(CHANNEL_CONTROLLER)
        .and_then(|c| c.integers.get("request"));
    // Raw mode: the estimator's fault of each tick (the samples on /sensor are already
    // the estimates the step used, so the replay needs no estimator of its own).
    let estimator_faults = log
        .channels
        .get(CHANNEL_ESTIMATE)
        .filter(|c| !c.is_empty())
        .and_then(|c| c.integers.get("fault"));
    // And whether it had converged (an arm before it had was refused); a log written
    // before the column existed has none, and its arms were not held back.
    let estimator_converged = log
        .channels
        .get(CHANNEL_ESTIMATE)
        .filter(|c| !c.is_empty())
        .and_then(|c| c.integers.get("converged"));
    // The MPC's proposals (controller = "mpc"); a DLQR log's are all 0 (none), and a
    // log written before proposals existed has none either.
    let controller = log.channels.get(CHANNEL_CONTROLLER);
    let proposals = controller.and_then(|c| c.integers.get("proposal"));
    let proposed_voltages = controller.and_then(|c| c.fields.get("proposed_voltage_v"));
    let mut n = sensor.len().min(timing.len()).min(command.len());
    if let Some(faults) = estimator_faults {
        n = n.min(faults.len());
    }
    Ok((0..n)
        .map(|i| {
            let record = SensorRecord {
                seq: seq[i],
                stamp_ns: stamp[i],
                roll_rad: roll[i],
                roll_rate_rad_s: roll_rate[i],
                pendulum_angle_rad: angle[i],
                pendulum_rate_rad_s: rate[i],
                motor_current_a: current[i],
                // The log widens the 32-bit flags; a wider value cannot have been logged.
                status_flags: u32::try_from(flags[i]).unwrap_or(u32::MAX),
            };
            let input = TickInput {
                tick: tick[i],
                now_ns: stamped[i].saturating_sub(latency[i]),
                missed_ticks: u32::try_from(missed[i]).unwrap_or(u32::MAX),
                request: requests
                    .and_then(|r| r.get(i))
                    .and_then(|&code| ArmAction::from_code(u32::try_from(code).ok()?))
                    .unwrap_or_default(),
                estimator_fault: estimator_faults
                    .and_then(|f| f.get(i))
                    .and_then(|&code| EstimatorFault::from_code(u32::try_from(code).ok()?)),
                estimator_not_converged: estimator_converged
                    .and_then(|c| c.get(i))
                    .is_some_and(|&converged| converged == 0),
                proposal: proposals
                    .and_then(|p| p.get(i))
                    .map_or(Proposal::None, |&code| {
                        Proposal::from_logged(
                            u32::try_from(code).unwrap_or(0),
                            proposed_voltages
                                .and_then(|v| v.get(i))
                                .copied()
                                .unwrap_or(0.0),
                        )
                    }),
            };
            (sample_of_record(&record), input)
        })
        .collect())
}

/// One replayed tick: its inputs from the log and what the controller made of them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReplayedTick {
    /// The sample the loop used.
    pub sample: SensorSample,
    /// The tick as the loop ran it.
    pub input: TickInput,
    /// The command the tick returns.
    pub command: MotorCommand,
    /// The controller record the tick returns.
    pub record: ControllerRecord,
}

/// Feeds the logged samples through the controller with `params`, from the start state: one
/// [`ReplayedTick`] per logged tick (what a new log of the replay is written from).
///
/// # Errors
/// As [`logged_inputs`].
pub fn replay_ticks(
    log: &LogContents,
    params: &ControllerParams,
) -> Result<Vec<ReplayedTick>, ControllerError> {
    let mut controller = Controller::for_replay(*params);
    let latency = ints(
        channel(log, CHANNEL_TIMING)?,
        CHANNEL_TIMING,
        "command_latency_ns",
    )?;
    Ok(logged_inputs(log)?
        .into_iter()
        .zip(latency)
        .map(|((sample, input), &latency_ns)| {
            let logged = LoggedTick {
                sample,
                estimator_fault: input.estimator_fault,
                estimator_not_converged: input.estimator_not_converged,
                proposal: input.proposal,
            };
            let time = TickTime {
                tick: input.tick,
                now_ns: input.now_ns,
                missed_ticks: input.missed_ticks,
            };
            let mut out =
                controller.tick(Measurement::Logged(logged), input.request, time, &NoClock);
            // Stamped as the loop stamped it: the replay takes no time of its own.
            out.command.stamp_ns = input.now_ns.saturating_add(latency_ns);
            ReplayedTick {
                sample,
                input,
                command: out.command,
                record: out.record,
            }
        })
        .collect())
}

/// Feeds the logged samples through the controller with `params`, from the start state, and
/// compares the commands with the logged ones.
///
/// # Example
/// ```no_run
/// # use standstill_controller::{logged_params, replay};
/// let log = standstill_log::read_log("standstill-demo.mcap".as_ref())?;
/// let run = replay(&log, &logged_params(&log)?)?;
/// assert_eq!(run.mismatches, 0); // the controller that wrote it, bit for bit
/// # Ok::<(), standstill_controller::ControllerError>(())
/// ```
///
/// # Errors
/// As [`logged_inputs`].
pub fn replay(log: &LogContents, params: &ControllerParams) -> Result<Replay, ControllerError> {
    let ticks = replay_ticks(log, params)?;
    let command = channel(log, CHANNEL_COMMAND)?;
    let logged_voltage = floats(command, CHANNEL_COMMAND, "voltage_v")?;
    let logged_mode = ints(command, CHANNEL_COMMAND, "mode")?;
    let mut out = Replay::default();
    for (i, t) in ticks.iter().enumerate() {
        let logged_v = logged_voltage[i];
        let logged_m = u32::try_from(logged_mode[i]).unwrap_or(u32::MAX);
        if t.command.voltage_v.to_bits() != logged_v.to_bits() || t.command.mode != logged_m {
            out.mismatches += 1;
            out.first_mismatch.get_or_insert(i);
        }
        out.tick.push(t.input.tick);
        out.voltage_v.push(t.command.voltage_v);
        out.voltage_unsaturated_v
            .push(t.record.voltage_unsaturated_v);
        out.command_mode.push(t.command.mode);
        out.mode.push(t.record.mode);
        out.logged_voltage_v.push(logged_v);
        out.logged_command_mode.push(logged_m);
    }
    Ok(out)
}
