//! `standstilld replay`: a log's samples through a controller, checked against the
//! logged commands, and optionally written as a new log.
//!
//! Without a configuration the controller is the one the log records (its start-up
//! event), and every command must come out bit for bit as logged: anything else means
//! the step is not what ran, and the command exits non-zero. With `--config` the gains
//! are synthesized from that file, as `run` would, and the report says how much the
//! commands differ. `--out` writes the replay as a log of its own (the logged samples
//! and timing, the replayed commands and controller records, and the controller in its
//! start-up event, beside the source's time of day, host, preset and rate, so that its
//! report says when the ride was), which replays bit for bit in turn. The replay is open
//! loop: the recorded bicycle does not react to another controller's commands.

use std::path::{Path, PathBuf};

use serde::Serialize;
use standstill_controller::config::Config;
use standstill_controller::events::{ShutdownEvent, StartupEvent, write_event};
use standstill_controller::records::{command_record, sensor_record};
use standstill_controller::{
    ControllerParams, ReplayedTick, gains, logged_params, replay, replay_ticks,
};
use standstill_log::{
    CHANNEL_TIMING, LogContents, LogSummary, LogWriter, TickRecord, TimingRecord, WriterOptions,
    read_log,
};

use crate::DaemonError;
use crate::rt;

/// What to replay.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReplayOptions {
    /// The log.
    pub log: PathBuf,
    /// Another controller's configuration; `None` replays the log's own.
    pub config: Option<PathBuf>,
    /// Where to write the replay as a log.
    pub out: Option<PathBuf>,
}

/// The first tick whose command differs from the logged one.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Mismatch {
    /// Its index in the log.
    pub index: usize,
    /// Its tick number.
    pub tick: u64,
    /// The logged voltage, V.
    pub logged_voltage_v: f64,
    /// The replayed voltage, V.
    pub replayed_voltage_v: f64,
}

/// The outcome of a replay.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReplayReport {
    /// The log replayed.
    pub log: String,
    /// `log` (its own controller) or the configuration file.
    pub controller: String,
    /// Whether the log was whole (a truncated one replays up to its last whole chunk).
    pub log_complete: bool,
    /// Ticks replayed.
    pub ticks: usize,
    /// Ticks whose command differs from the logged one (voltage bit for bit, or mode).
    pub mismatches: usize,
    /// The first of them.
    pub first_mismatch: Option<Mismatch>,
    /// The largest |replayed - logged| voltage, V.
    pub max_voltage_difference_v: f64,
    /// The log written with `--out`, and how many messages it holds.
    pub written: Option<(String, u64)>,
}

impl ReplayReport {
    /// Whether the replay confirms the log: its own controller, no mismatch.
    pub fn confirms_the_log(&self) -> bool {
        self.controller == "log" && self.mismatches == 0
    }

    /// The report as text, one fact a line.
    pub fn to_text(&self) -> String {
        let mut out = format!(
            "standstilld replay: {} through the controller of {}\n  ticks           {}{}\n  mismatches      {}\n",
            self.log,
            if self.controller == "log" {
                "the log".to_owned()
            } else {
                self.controller.clone()
            },
            self.ticks,
            if self.log_complete {
                ""
            } else {
                " (the log is truncated)"
            },
            self.mismatches
        );
        if let Some(m) = &self.first_mismatch {
            out.push_str(&format!(
                "  first mismatch  tick {} (index {}): logged {} V, replayed {} V\n",
                m.tick, m.index, m.logged_voltage_v, m.replayed_voltage_v
            ));
        }
        out.push_str(&format!(
            "  max |dV|        {:.6} V\n",
            self.max_voltage_difference_v
        ));
        if let Some((path, messages)) = &self.written {
            out.push_str(&format!("  written         {path} ({messages} messages)\n"));
        }
        out.push_str(&format!(
            "  result          {}\n",
            match (self.controller == "log", self.mismatches) {
                (true, 0) => "CONFIRMED: the logged commands, bit for bit",
                (true, _) => "MISMATCH: the log's own controller does not reproduce it",
                (false, 0) => "the other controller commands the same",
                (false, _) => "the other controller commands differently",
            }
        ));
        out
    }
}

/// The logged timing of every tick, to carry over into a replay's log.
fn logged_timing(log: &LogContents, ticks: usize) -> Result<Vec<TimingRecord>, DaemonError> {
    let missing = |field: &str| {
        DaemonError::Controller(standstill_controller::ControllerError::Replay {
            what: "the log's timing".into(),
            reason: format!("channel {CHANNEL_TIMING} has no field {field}"),
        })
    };
    let timing = log
        .channels
        .get(CHANNEL_TIMING)
        .ok_or_else(|| missing("(no channel)"))?;
    let column = |field: &'static str| {
        timing
            .integers
            .get(field)
            .map(Vec::as_slice)
            .ok_or_else(|| missing(field))
    };
    let (tick, deadline, wake, compute, missed, dropped) = (
        column("tick")?,
        column("deadline_ns")?,
        column("wake_latency_ns")?,
        column("compute_ns")?,
        column("missed_ticks")?,
        column("dropped_records")?,
    );
    // The recorded run's timing split (zeros in logs older than the split: the reader
    // fills absent protobuf fields with 0).
    let (ipc, controller, sample_age, mpc, latency) = (
        column("ipc_ns")?,
        column("controller_ns")?,
        column("sample_age_ns")?,
        column("mpc_ns")?,
        column("command_latency_ns")?,
    );
    Ok((0..ticks.min(timing.len()))
        .map(|i| TimingRecord {
            tick: tick[i],
            deadline_ns: deadline[i],
            wake_latency_ns: wake[i],
            compute_ns: compute[i],
            missed_ticks: u32::try_from(missed[i]).unwrap_or(u32::MAX),
            dropped_records: dropped[i],
            ipc_ns: ipc[i],
            controller_ns: controller[i],
            sample_age_ns: sample_age[i],
            mpc_ns: mpc[i],
            command_latency_ns: latency[i],
        })
        .collect())
}

/// Writes the replayed ticks of `log` as a log at `path`, with `log`'s clock anchor and
/// the fields of its start-up event that describe the ride (its time of day, host,
/// bicycle and rate), not the controller.
fn write_replay(
    path: &Path,
    source: &ReplayOptions,
    controller: &str,
    params: &ControllerParams,
    ticks: &[ReplayedTick],
    timing: &[TimingRecord],
    log: &LogContents,
) -> Result<LogSummary, DaemonError> {
    // The source's clock anchor, so that the replayed ticks sit at the same time of
    // day as the logged ones in Foxglove, side by side.
    let options = WriterOptions {
        clock: log.clock,
        ..WriterOptions::default()
    };
    let mut writer = LogWriter::create(path, &options)?;
    let ride = StartupEvent::of(log).unwrap_or_default();
    let startup = StartupEvent {
        replay_of: Some(source.log.display().to_string()),
        config_file: Some(controller.to_owned()),
        controller: Some(*params),
        pid: Some(std::process::id()),
        version: Some(env!("CARGO_PKG_VERSION").to_owned()),
        wall_clock_start: ride.wall_clock_start,
        host: ride.host,
        preset: ride.preset,
        period_ns: ride.period_ns,
        ..StartupEvent::default()
    };
    write_event(&mut writer, rt::monotonic_ns(), &startup)?;
    for (t, timing) in ticks.iter().zip(timing) {
        writer.write_tick(&TickRecord {
            sensor: sensor_record(&t.sample),
            command: command_record(&t.command),
            controller: t.record,
            timing: *timing,
            raw: None,
            estimate: None,
        })?;
    }
    let shutdown = ShutdownEvent {
        ticks: Some(ticks.len() as u64),
        replay: Some(true),
        ..ShutdownEvent::default()
    };
    write_event(&mut writer, rt::monotonic_ns(), &shutdown)?;
    Ok(writer.finish()?)
}

/// Runs the replay.
///
/// # Errors
/// A log that cannot be read or lacks what a replay needs (its controller, when no
/// configuration is given), a bad configuration, a log that cannot be written.
pub fn replay_log(options: &ReplayOptions) -> Result<ReplayReport, DaemonError> {
    let log = read_log(&options.log)?;
    let (params, controller) = match &options.config {
        None => (logged_params(&log)?, "log".to_owned()),
        Some(path) => {
            let loaded = Config::load(Some(path))?;
            let params = gains::synthesize(&loaded)?.controller_params(&loaded);
            (params, loaded.origin)
        }
    };
    let compared = replay(&log, &params)?;
    let first_mismatch = compared.first_mismatch.map(|index| Mismatch {
        index,
        tick: compared.tick[index],
        logged_voltage_v: compared.logged_voltage_v[index],
        replayed_voltage_v: compared.voltage_v[index],
    });
    let max_voltage_difference_v = compared
        .voltage_v
        .iter()
        .zip(&compared.logged_voltage_v)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    let written = match &options.out {
        None => None,
        Some(path) => {
            let ticks = replay_ticks(&log, &params)?;
            let timing = logged_timing(&log, ticks.len())?;
            let summary = write_replay(path, options, &controller, &params, &ticks, &timing, &log)?;
            Some((path.display().to_string(), summary.messages.values().sum()))
        }
    };
    Ok(ReplayReport {
        log: options.log.display().to_string(),
        controller,
        log_complete: log.recovery.complete,
        ticks: compared.tick.len(),
        mismatches: compared.mismatches,
        first_mismatch,
        max_voltage_difference_v,
        written,
    })
}

/// The outcome of `standstilld replay --reestimate`: the log's raw samples through the
/// estimator again.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReestimateReport {
    /// The log re-estimated.
    pub log: String,
    /// `log` (the estimator its start-up event records) or the configuration file.
    pub estimator: String,
    /// Whether that estimator is the log's own (always with `log`).
    pub same_estimator: bool,
    /// Whether the log holds every raw sample the estimator was given.
    pub every_sample_logged: bool,
    /// Ticks re-estimated.
    pub ticks: usize,
    /// Ticks whose estimate differs from the logged one (bit for bit).
    pub mismatches: usize,
    /// The index of the first of them.
    pub first_mismatch: Option<usize>,
    /// The largest |re-estimated - logged| roll, rad.
    pub max_roll_difference_rad: f64,
}

impl ReestimateReport {
    /// Whether the re-estimate confirms the log: its own estimator on every sample it
    /// was given, and no mismatch.
    pub fn confirms_the_log(&self) -> bool {
        self.same_estimator && self.every_sample_logged && self.mismatches == 0
    }

    /// The report as text, one fact a line.
    pub fn to_text(&self) -> String {
        let verdict = match (
            self.same_estimator,
            self.every_sample_logged,
            self.mismatches,
        ) {
            (false, _, 0) => "the configuration's estimator (not the log's) estimates the same",
            (false, _, _) => "the configuration's estimator (not the log's) estimates differently",
            (true, false, _) => {
                "the log lacks raw samples the estimator was given (its queue dropped some): no bit-for-bit check"
            }
            (true, true, 0) => "CONFIRMED: the logged estimates, bit for bit",
            (true, true, _) => "MISMATCH: the log's own estimator does not reproduce it",
        };
        format!(
            "standstilld replay --reestimate: {} through the estimator of {}\n  ticks           {}\n  mismatches      {}{}\n  max |d roll|    {:.3e} rad\n  result          {verdict}\n",
            self.log,
            if self.estimator == "log" {
                "the log"
            } else {
                &self.estimator
            },
            self.ticks,
            self.mismatches,
            self.first_mismatch
                .map_or(String::new(), |i| format!(" (the first at index {i})")),
            self.max_roll_difference_rad,
        )
    }
}

/// Runs the estimator of the log (or of `config`, designed as `run` would, on raw
/// sensors) again over the log's raw samples ([`standstill_controller::reestimate`]).
///
/// # Errors
/// An unreadable log or configuration, a log without raw samples or estimator (ideal
/// mode, or older than `/raw_samples`), an estimator that cannot be designed.
pub fn reestimate_log(
    log_path: &Path,
    config: Option<&Path>,
) -> Result<ReestimateReport, DaemonError> {
    let log = read_log(log_path)?;
    let (logged, logged_model) = standstill_controller::logged_estimator(&log)?;
    let (params, model, estimator) = match config {
        None => (logged.clone(), logged_model, "log".to_owned()),
        Some(path) => standstill_controller::configured_estimator(path)?,
    };
    let run = standstill_controller::reestimate(&log, &params, &model)?;
    let max_roll_difference_rad = run
        .state
        .iter()
        .zip(&run.logged_state)
        .map(|(a, b)| (a[0] - b[0]).abs())
        .fold(0.0, f64::max);
    Ok(ReestimateReport {
        log: log_path.display().to_string(),
        estimator,
        same_estimator: params == logged,
        every_sample_logged: run.complete,
        ticks: run.stamp_ns.len(),
        mismatches: run.mismatches,
        first_mismatch: run.first_mismatch,
        max_roll_difference_rad,
    })
}
