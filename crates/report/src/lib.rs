//! # standstill-report
//!
//! The report of a `standstilld` log: one self-contained HTML page to look at after a
//! ride, before reading anything. `standstilld report LOG.mcap` writes it and
//! `standstill.report(log)` returns it in a notebook; both call [`report`], so the page
//! and its figures are the same wherever they are made.
//!
//! The page shows
//!
//! - the run's identity (wall clock, host, version, preset, configuration, gains,
//!   duration, sensor mode), from the start-up event;
//! - roll, roll rate, pendulum angle and rate, the commanded voltage and the measured
//!   current against time, with the limits the controller applied drawn and its mode
//!   (waiting, balancing, safe and why) shaded;
//! - every event and fault in a table (and every arm or disarm request, accepted or
//!   refused, from `/controller`), each row linked to a marker at its time in every
//!   plot;
//! - the loop's timing: histograms of wake latency, controller time and sample age with
//!   p50, p99 and max, missed deadlines, dropped records and the `/stats` windows;
//! - what is missing: a truncated log, absent channels, no startup or shutdown event.
//!
//! With a second log ([`report`]'s `compare`) both runs are drawn on the same axes.
//! Times are the message fields' own stamps relative to each run's first tick, never
//! the MCAP log time (see [`run`]). The modules: [`run`] (a log as the report sees
//! it), [`identity`], [`timing`], [`figures`], [`svg`] (plot primitives) and [`page`].
#![forbid(unsafe_code)]

mod error;
pub mod figures;
pub mod identity;
pub mod page;
pub mod run;
pub mod svg;
pub mod timing;

use std::path::{Path, PathBuf};

pub use error::ReportError;
pub use figures::Figure;
pub use run::{Event, Limits, Mode, ModeSpan, Run};
use standstill_log::LogContents;
pub use timing::Timing;

/// A rendered report.
#[derive(Debug, Clone)]
pub struct Report {
    /// The page: one self-contained HTML document.
    pub html: String,
    /// Its figures in page order (the time figures, then the timing histograms).
    pub figures: Vec<Figure>,
    /// Every run's events, in each run's file order.
    pub events: Vec<Event>,
    /// Every run's timing.
    pub timing: Vec<Timing>,
    /// What is missing from the logs, one sentence each (prefixed with the file name
    /// when there are two logs).
    pub missing: Vec<String>,
    /// Every run's identity rows `(what, value)`.
    pub identity: Vec<Vec<(String, String)>>,
}

impl Report {
    /// The report of decoded logs, each with the name it was read from: the first is
    /// the run, a second one is drawn beside it.
    pub fn of_logs(logs: Vec<(String, LogContents)>) -> Report {
        let runs: Vec<Run> = logs
            .into_iter()
            .enumerate()
            .map(|(index, (path, contents))| Run::new(&path, contents, index))
            .collect();
        Report::of_runs(&runs)
    }

    /// The report of runs already derived.
    pub fn of_runs(runs: &[Run]) -> Report {
        let time_figures = figures::time_figures(runs);
        let histograms = figures::histograms(runs);
        let events: Vec<Event> = runs.iter().flat_map(|r| r.events.clone()).collect();
        let timing: Vec<Timing> = runs
            .iter()
            .enumerate()
            .map(|(i, r)| Timing::of(r, i))
            .collect();
        let missing: Vec<String> = runs
            .iter()
            .flat_map(|r| {
                r.missing.iter().map(move |m| {
                    if runs.len() > 1 {
                        format!("{}: {m}", r.label)
                    } else {
                        m.clone()
                    }
                })
            })
            .collect();
        let html = page::render(&page::Parts {
            runs,
            time_figures: &time_figures,
            histograms: &histograms,
            events: &events,
            timing: &timing,
            missing: &missing,
        });
        Report {
            html,
            figures: time_figures.into_iter().chain(histograms).collect(),
            events,
            timing,
            missing,
            identity: runs.iter().map(identity::identity).collect(),
        }
    }

    /// Writes the page to `path` (replacing a report already there: a report is made
    /// again from its log at will, unlike the log itself).
    ///
    /// # Errors
    ///
    /// [`ReportError::Write`] when the file cannot be written.
    pub fn save(&self, path: &Path) -> Result<(), ReportError> {
        std::fs::write(path, &self.html).map_err(|source| ReportError::Write {
            path: path.display().to_string(),
            source,
        })
    }
}

/// Reads `log` (and `compare`, to draw beside it) and renders the report.
///
/// A truncated log reads up to its last whole chunk and its page says what is missing.
///
/// # Errors
///
/// [`ReportError::Log`] when a file cannot be read or is not an MCAP log of this
/// schema; the message names the file.
///
/// # Example
///
/// ```
/// use standstill_log::{LogWriter, TickRecord, WriterOptions};
///
/// # fn main() -> Result<(), Box<dyn std::error::Error>> {
/// # let dir = std::env::temp_dir().join(format!("standstill-report-doc-{}", std::process::id()));
/// # std::fs::create_dir_all(&dir)?;
/// # let path = dir.join("run.mcap");
/// # std::fs::remove_file(&path).ok();
/// let mut writer = LogWriter::create(&path, &WriterOptions::default())?;
/// for tick in 0..100_u64 {
///     let mut record = TickRecord::default();
///     record.timing.tick = tick;
///     record.timing.deadline_ns = 1_000_000_000 + tick * 10_000_000;
///     record.controller.state[0] = 0.01 * tick as f64;
///     writer.write_tick(&record)?;
/// }
/// writer.finish()?;
///
/// let page = standstill_report::report(&path, None)?;
/// assert!(page.html.starts_with("<!DOCTYPE html>"));
/// assert_eq!(page.figures[0].name, "roll");
/// // No start-up event, no shutdown event: the page says so.
/// assert!(page.missing.iter().any(|m| m.starts_with("no startup event")));
/// # std::fs::remove_dir_all(&dir).ok();
/// # Ok(())
/// # }
/// ```
pub fn report(log: &Path, compare: Option<&Path>) -> Result<Report, ReportError> {
    let mut logs = vec![(log.display().to_string(), standstill_log::read_log(log)?)];
    if let Some(other) = compare {
        logs.push((
            other.display().to_string(),
            standstill_log::read_log(other)?,
        ));
    }
    Ok(Report::of_logs(logs))
}

/// The default place of a log's page: the log's path with `.html` for its extension.
pub fn default_output(log: &Path) -> PathBuf {
    log.with_extension("html")
}

/// What `standstilld report` does: renders the report of `log` (beside `compare`) and
/// writes it to `out`, or to [`default_output`] of the log. Returns the report and
/// where it went.
///
/// # Errors
///
/// As [`report`]; [`ReportError::WouldOverwrite`] when `out` is one of the logs (a
/// log is never overwritten); [`ReportError::Write`] when the page cannot be written.
pub fn write_report(
    log: &Path,
    compare: Option<&Path>,
    out: Option<&Path>,
) -> Result<(Report, PathBuf), ReportError> {
    let out = out.map_or_else(|| default_output(log), Path::to_path_buf);
    // Compared as the files they name, so that `./run.mcap` and `run.mcap` are one.
    let same_file = |a: &Path, b: &Path| match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => a == b,
    };
    if let Some(input) = std::iter::once(log)
        .chain(compare)
        .find(|input| same_file(input, &out))
    {
        return Err(ReportError::WouldOverwrite {
            path: input.display().to_string(),
        });
    }
    let report = report(log, compare)?;
    report.save(&out)?;
    Ok((report, out))
}
