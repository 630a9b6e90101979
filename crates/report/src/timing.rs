//! The loop's timing of a run: exact percentiles of the per-tick `/timing` figures,
//! missed deadlines and dropped records, and a summary of the once-a-second `/stats`
//! windows where the log has them.

use serde::Serialize;
use standstill_log::{CHANNEL_STATS, CHANNEL_TIMING};

use crate::run::Run;

/// The per-tick timing figures the report shows: `(column of /timing, name, title)`.
/// The first three get a histogram each.
pub const FIGURES: [(&str, &str, &str); 5] = [
    ("wake_latency_ns", "wake_latency", "wake latency"),
    ("controller_ns", "controller_time", "controller time"),
    ("sample_age_ns", "sample_age", "sample age"),
    (
        "compute_ns",
        "compute_time",
        "compute time (wake to command sent)",
    ),
    ("ipc_ns", "ipc_time", "time in IPC"),
];

/// How many of [`FIGURES`] get a histogram.
pub const HISTOGRAMS: usize = 3;

/// One timing figure over every tick of a run, µs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Distribution {
    /// Its name (`wake_latency`, ...).
    pub name: String,
    /// What it is.
    pub title: String,
    /// Ticks counted.
    pub count: usize,
    /// Median (nearest rank), µs.
    pub p50_us: f64,
    /// 99th percentile (nearest rank), µs.
    pub p99_us: f64,
    /// Largest, µs.
    pub max_us: f64,
}

/// The `/stats` windows of a run, summarized.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StatsSummary {
    /// Windows logged (one a second).
    pub windows: usize,
    /// Ticks the windows count.
    pub ticks: u64,
    /// Deadlines skipped in them.
    pub missed_ticks: u64,
    /// Heap allocations of the loop's thread outside the IPC library's send.
    pub loop_allocations: u64,
    /// Heap allocations inside the IPC library's send.
    pub send_allocations: u64,
    /// Per figure (`wake_latency`, `ipc`, `controller`, `sample_age`): the worst
    /// window's p99 and the largest value, µs.
    pub worst: Vec<(String, f64, f64)>,
}

/// A run's timing.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Timing {
    /// The run (0 the log, 1 the comparison).
    pub run: usize,
    /// Its file name.
    pub label: String,
    /// Ticks in `/timing`.
    pub ticks: usize,
    /// Deadlines skipped after overruns (the sum of `missed_ticks`).
    pub missed_deadlines: u64,
    /// Records the logger queue dropped: the shutdown event's count, else the last
    /// tick's.
    pub dropped_records: u64,
    /// The figures, in the order of [`FIGURES`].
    pub distributions: Vec<Distribution>,
    /// The `/stats` windows, when the log has any.
    pub stats: Option<StatsSummary>,
}

/// The values of figure `column` in µs.
pub fn values_us(run: &Run, column: &str) -> Vec<f64> {
    run.integers(CHANNEL_TIMING, column)
        .iter()
        .map(|&ns| ns as f64 * 1e-3)
        .collect()
}

/// The nearest-rank `p` quantile of sorted values (`p` in (0, 1]).
pub fn nearest_rank(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let rank = (p * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

impl Timing {
    /// The timing of `run`, the `index`th of the report.
    pub fn of(run: &Run, index: usize) -> Timing {
        let distributions = FIGURES
            .iter()
            .map(|(column, name, title)| {
                let mut values = values_us(run, column);
                values.sort_by(f64::total_cmp);
                Distribution {
                    name: (*name).to_owned(),
                    title: (*title).to_owned(),
                    count: values.len(),
                    p50_us: nearest_rank(&values, 0.50),
                    p99_us: nearest_rank(&values, 0.99),
                    max_us: values.last().copied().unwrap_or(f64::NAN),
                }
            })
            .collect();
        let dropped_in_ticks = run
            .integers(CHANNEL_TIMING, "dropped_records")
            .last()
            .copied()
            .unwrap_or(0);
        Timing {
            run: index,
            label: run.label.clone(),
            ticks: run.integers(CHANNEL_TIMING, "tick").len(),
            missed_deadlines: run.integers(CHANNEL_TIMING, "missed_ticks").iter().sum(),
            dropped_records: run
                .shutdown
                .as_ref()
                .and_then(|s| s.dropped_records)
                .unwrap_or(dropped_in_ticks),
            distributions,
            stats: stats_summary(run),
        }
    }
}

fn stats_summary(run: &Run) -> Option<StatsSummary> {
    let column = |name: &str| run.integers(CHANNEL_STATS, name);
    let windows = column("ticks").len();
    if windows == 0 {
        return None;
    }
    let worst = ["wake_latency", "ipc", "controller", "sample_age"]
        .into_iter()
        .map(|figure| {
            let largest = |field: &str| {
                column(&format!("{figure}_{field}"))
                    .iter()
                    .copied()
                    .max()
                    .unwrap_or(0) as f64
                    * 1e-3
            };
            (figure.to_owned(), largest("p99_ns"), largest("max_ns"))
        })
        .collect();
    Some(StatsSummary {
        windows,
        ticks: column("ticks").iter().sum(),
        missed_ticks: column("missed_ticks").iter().sum(),
        loop_allocations: column("loop_allocations").iter().sum(),
        send_allocations: column("send_allocations").iter().sum(),
        worst,
    })
}

#[cfg(test)]
mod tests {
    use super::nearest_rank;

    #[test]
    fn nearest_rank_percentiles() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(nearest_rank(&v, 0.5), 50.0);
        assert_eq!(nearest_rank(&v, 0.99), 99.0);
        assert_eq!(nearest_rank(&v, 1.0), 100.0);
        assert_eq!(nearest_rank(&[7.0], 0.5), 7.0);
        assert!(nearest_rank(&[], 0.5).is_nan());
    }
}
