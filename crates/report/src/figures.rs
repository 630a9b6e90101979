//! The report's figures: the state, the voltage and the current against time with the
//! limits drawn, the modes shaded and a marker per event; and the timing histograms.
//! Every run of the report is drawn on the same axes.

use standstill_log::{CHANNEL_COMMAND, CHANNEL_CONTROLLER, CHANNEL_SENSOR};

use crate::run::{Limits, Mode, Run};
use crate::svg::{self, Frame, LegendEntry, Range, Svg};
use crate::timing::{self, FIGURES, HISTOGRAMS};

/// One figure of the report.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// Its name, also its `data-figure` and its key in the Python `Report.figures`.
    pub name: String,
    /// What it shows.
    pub title: String,
    /// The figure, one `<svg>` element.
    pub svg: String,
}

/// Width and height of a time figure, px.
pub const TIME_SIZE: (f64, f64) = (1100.0, 210.0);
/// Width and height of a histogram, px.
pub const HISTOGRAM_SIZE: (f64, f64) = (540.0, 220.0);

/// A signal against time: which column, in what unit, with which limit.
struct Signal {
    name: &'static str,
    title: &'static str,
    unit: &'static str,
    channel: &'static str,
    field: &'static str,
    /// From the column's SI unit to the unit shown.
    scale: f64,
    limit: fn(&Limits) -> Option<f64>,
    /// What the limit is, for its label.
    limit_name: &'static str,
    /// Whether the limit always sets the scale (an operating limit), or only when it
    /// is near the data (a plausibility bound far outside would flatten the trace).
    limit_sets_scale: bool,
}

const DEG: f64 = 180.0 / std::f64::consts::PI;

/// The time figures, in page order.
const SIGNALS: [Signal; 6] = [
    Signal {
        name: "roll",
        title: "roll",
        unit: "deg",
        channel: CHANNEL_CONTROLLER,
        field: "roll_rad",
        scale: DEG,
        limit: |l| l.roll_rad,
        limit_name: "roll limit",
        limit_sets_scale: true,
    },
    Signal {
        name: "roll_rate",
        title: "roll rate",
        unit: "deg/s",
        channel: CHANNEL_CONTROLLER,
        field: "roll_rate_rad_s",
        scale: DEG,
        limit: |l| l.roll_rate_rad_s,
        limit_name: "plausible roll rate",
        limit_sets_scale: false,
    },
    Signal {
        name: "pendulum_angle",
        title: "pendulum angle",
        unit: "deg",
        channel: CHANNEL_CONTROLLER,
        field: "pendulum_angle_rad",
        scale: DEG,
        limit: |l| l.pendulum_angle_rad,
        limit_name: "pendulum stops",
        limit_sets_scale: true,
    },
    Signal {
        name: "pendulum_rate",
        title: "pendulum rate",
        unit: "deg/s",
        channel: CHANNEL_CONTROLLER,
        field: "pendulum_rate_rad_s",
        scale: DEG,
        limit: |l| l.pendulum_rate_rad_s,
        limit_name: "plausible pendulum rate",
        limit_sets_scale: false,
    },
    Signal {
        name: "voltage",
        title: "motor voltage (commanded)",
        unit: "V",
        channel: CHANNEL_COMMAND,
        field: "voltage_v",
        scale: 1.0,
        limit: |l| l.voltage_v,
        limit_name: "voltage limit",
        limit_sets_scale: true,
    },
    Signal {
        name: "current",
        title: "motor current (measured)",
        unit: "A",
        channel: CHANNEL_SENSOR,
        field: "motor_current_a",
        scale: 1.0,
        limit: |l| l.current_a,
        limit_name: "plausible current",
        limit_sets_scale: false,
    },
];

/// The names of the time figures, in page order.
pub fn time_figure_names() -> Vec<&'static str> {
    SIGNALS.iter().map(|s| s.name).collect()
}

/// The attributes a run's trace is drawn with: the log solid, the comparison dashed in
/// another colour.
pub fn run_attrs(run: usize) -> String {
    format!(r#"class="series run-{run}" data-run="{run}""#)
}

/// A figure's mode shading: the log's across the plot, the comparison's as a strip
/// along the bottom, so that both stay readable.
fn mode_rows(run: usize, runs: usize) -> (f64, f64) {
    match (run, runs) {
        (0, _) => (0.0, 1.0),
        _ => (0.93, 1.0),
    }
}

/// The data range of time shown: every run's ticks, and the events near them (an event
/// long before or after the ticks, such as a replay's own start-up, would squeeze the
/// run into a corner; it gets a marker at the edge instead).
pub fn time_range(runs: &[Run]) -> Range {
    let ticks = Range::covering(
        runs.iter().flat_map(|r| {
            [
                r.t_s.first().copied().unwrap_or(f64::NAN),
                r.t_s.last().map_or(f64::NAN, |t| t + r.period_s),
            ]
        }),
        0.0,
    )
    .unwrap_or(Range { min: 0.0, max: 1.0 });
    let margin = 0.05 * (ticks.max - ticks.min);
    let near = runs
        .iter()
        .flat_map(|r| r.events.iter().map(|e| e.t_s))
        .filter(|t| *t >= ticks.min - margin && *t <= ticks.max + margin);
    Range::covering(near, 0.0).map_or(ticks, |events| ticks.union(events))
}

/// The time figures of the runs.
pub fn time_figures(runs: &[Run]) -> Vec<Figure> {
    let x = time_range(runs);
    SIGNALS.iter().map(|s| time_figure(s, runs, x)).collect()
}

fn time_figure(signal: &Signal, runs: &[Run], x: Range) -> Figure {
    let traces: Vec<Vec<(f64, f64)>> = runs
        .iter()
        .map(|run| {
            let values = run.floats(signal.channel, signal.field);
            run.t_s
                .iter()
                .zip(values)
                .map(|(&t, &v)| (t, v * signal.scale))
                .collect()
        })
        .collect();
    let data = Range::covering(traces.iter().flatten().map(|p| p.1), 0.08);
    // Each run's limit (they may differ: another configuration), in the unit shown.
    let limits: Vec<Option<f64>> = runs
        .iter()
        .map(|r| (signal.limit)(&r.limits).map(|l| l * signal.scale))
        .collect();
    let largest_limit = limits.iter().flatten().copied().fold(0.0_f64, f64::max);
    let data_extent = data.map_or(0.0, |d| d.min.abs().max(d.max.abs()));
    let limit_shown = largest_limit > 0.0
        && (signal.limit_sets_scale || data.is_none() || largest_limit <= 2.0 * data_extent);
    let mut y = data.unwrap_or(Range {
        min: -1.0,
        max: 1.0,
    });
    if limit_shown {
        y = y.union(Range {
            min: -1.08 * largest_limit,
            max: 1.08 * largest_limit,
        });
    }
    let mut title = format!("{} [{}]", signal.title, signal.unit);
    if largest_limit > 0.0 && !limit_shown {
        title.push_str(&format!(
            " - {} \u{b1}{} {}, off the scale",
            signal.limit_name,
            svg::tick_label(largest_limit, 1.0),
            signal.unit
        ));
    }
    let frame = Frame::new(TIME_SIZE.0, TIME_SIZE.1, x, y);
    let mut fig = Svg::open(frame, signal.name, &title);
    for (index, run) in runs.iter().enumerate() {
        for span in &run.modes {
            let tooltip = match &span.reason {
                Some(reason) => format!("{}: {} ({reason})", run.label, span.mode.name()),
                None => format!("{}: {}", run.label, span.mode.name()),
            };
            fig.band(
                span.start_s,
                span.end_s,
                mode_rows(index, runs.len()),
                &format!(
                    r#"class="mode mode-{}" data-run="{index}" data-t0="{}" data-t1="{}""#,
                    span.mode.name(),
                    span.start_s,
                    span.end_s
                ),
                &tooltip,
            );
        }
    }
    // Why each of the log's safe spans is safe, written into it where it is wide enough
    // (the tooltip has the whole sentence).
    if let Some(run) = runs.first() {
        for span in run.modes.iter().filter(|s| s.mode == Mode::Safe) {
            let kind = span
                .reason
                .as_deref()
                .and_then(|r| r.split(':').next())
                .unwrap_or("no reason recorded");
            let label = format!("safe: {kind}");
            let width = frame.px_clamped(span.end_s) - frame.px_clamped(span.start_s);
            if width >= 6.5 * label.chars().count() as f64 + 8.0 {
                fig.raw(&format!(
                    r#"<text class="mode-label" x="{:.2}" y="{:.2}">{}</text>"#,
                    frame.px_clamped(span.start_s) + 4.0,
                    frame.top + 13.0,
                    svg::escape(&label)
                ));
            }
        }
    }
    let x_ticks = svg::ticks(x, 10);
    let spacing = match x_ticks.as_slice() {
        [a, b, ..] => b - a,
        _ => 1.0,
    };
    fig.axes(&x_ticks, &|v| svg::tick_label(v, spacing), signal.unit);
    fig.x_label("s since the first tick");
    if limit_shown {
        let mut drawn: Vec<f64> = Vec::new();
        for (index, limit) in limits.iter().enumerate() {
            let Some(limit) = *limit else { continue };
            // The same limit in both runs is drawn once.
            if drawn
                .iter()
                .any(|d| (d - limit).abs() <= 1e-9 * limit.abs())
            {
                continue;
            }
            drawn.push(limit);
            let label = format!(
                "{} \u{b1}{} {}",
                signal.limit_name,
                svg::tick_label(limit, 0.1),
                signal.unit
            );
            for sign in [1.0, -1.0] {
                fig.hline(
                    sign * limit,
                    &format!(
                        r#"class="limit" data-run="{index}" data-limit="{}""#,
                        sign * limit
                    ),
                    if sign > 0.0 { &label } else { "" },
                );
            }
        }
    }
    let columns = (frame.right - frame.left) as usize;
    for (index, trace) in traces.iter().enumerate() {
        fig.polyline(&svg::decimate(trace, &frame, columns), &run_attrs(index));
    }
    for run in runs {
        for event in &run.events {
            let outside = !(event.t_s >= x.min && event.t_s <= x.max);
            let class = format!(
                "event-marker run-{}{}{}",
                event.run,
                if event.fault { " fault" } else { "" },
                if outside { " outside" } else { "" }
            );
            fig.vline(
                event.t_s,
                &format!(
                    r#"class="{class}" data-event="{}" data-t="{}""#,
                    event.id, event.t_s
                ),
                &format!(
                    "{} {} at {:.3} s: {}",
                    run.label, event.kind, event.t_s, event.summary
                ),
            );
        }
    }
    fig.legend(&legend(runs));
    Figure {
        name: signal.name.to_owned(),
        title,
        svg: fig.close(),
    }
}

/// The legend of a time figure: each run's trace (when there are two) and the modes.
fn legend(runs: &[Run]) -> Vec<LegendEntry> {
    let mut entries = Vec::new();
    if runs.len() > 1 {
        for (index, run) in runs.iter().enumerate() {
            let name = shortened(&run.label, 28);
            let label = if index == 0 {
                name
            } else {
                format!("{name} (modes: bottom strip)")
            };
            entries.push(LegendEntry {
                label,
                attrs: run_attrs(index),
                swatch: false,
            });
        }
    }
    for mode in [Mode::Waiting, Mode::Balancing, Mode::Safe] {
        if runs.iter().any(|r| r.modes.iter().any(|s| s.mode == mode)) {
            entries.push(LegendEntry {
                label: mode.name().to_owned(),
                attrs: format!(r#"class="mode mode-{}""#, mode.name()),
                swatch: true,
            });
        }
    }
    entries
}

/// `text`, cut to `chars` characters with an ellipsis, so that a long file name does
/// not run a legend into the title.
fn shortened(text: &str, chars: usize) -> String {
    if text.chars().count() <= chars {
        return text.to_owned();
    }
    let mut cut: String = text.chars().take(chars.saturating_sub(1)).collect();
    cut.push('\u{2026}');
    cut
}

/// Bins of a histogram on a log axis, in log10(µs).
const BINS: usize = 40;
/// Values at or below this many µs fall into the first bin (a log axis has no zero).
const FLOOR_US: f64 = 0.1;

/// The timing histograms of the runs, with each run's p50, p99 and max marked.
pub fn histograms(runs: &[Run]) -> Vec<Figure> {
    FIGURES[..HISTOGRAMS]
        .iter()
        .map(|(column, name, title)| histogram(runs, column, name, title))
        .collect()
}

fn histogram(runs: &[Run], column: &str, name: &str, title: &str) -> Figure {
    let values: Vec<Vec<f64>> = runs
        .iter()
        .map(|r| {
            let mut v = timing::values_us(r, column);
            v.sort_by(f64::total_cmp);
            v
        })
        .collect();
    let log = |us: f64| us.max(FLOOR_US).log10();
    let x = Range::covering(values.iter().flatten().map(|&v| log(v)), 0.0)
        .map(|r| Range {
            min: r.min.floor(),
            max: r.max.ceil().max(r.min.floor() + 1.0),
        })
        .unwrap_or(Range { min: 0.0, max: 3.0 });
    let width = (x.max - x.min) / BINS as f64;
    let counts: Vec<Vec<u64>> = values
        .iter()
        .map(|v| {
            let mut bins = vec![0_u64; BINS];
            for &us in v {
                let bin = ((log(us) - x.min) / width).floor();
                bins[(bin.max(0.0) as usize).min(BINS - 1)] += 1;
            }
            bins
        })
        .collect();
    let tallest = counts.iter().flatten().copied().max().unwrap_or(0).max(1) as f64;
    let y = Range {
        min: 0.0,
        max: 1.1 * tallest,
    };
    let frame = Frame::new(HISTOGRAM_SIZE.0, HISTOGRAM_SIZE.1, x, y);
    let full_title = format!("{title} [\u{b5}s, log scale]");
    let mut fig = Svg::open(frame, name, &full_title);
    let decades: Vec<f64> = ((x.min as i64)..=(x.max as i64))
        .map(|d| d as f64)
        .collect();
    fig.axes(
        &decades,
        &|d| svg::tick_label(10f64.powf(d), 10f64.powf(d.min(0.0))),
        "ticks",
    );
    fig.x_label("\u{b5}s");
    for (index, bins) in counts.iter().enumerate() {
        for (bin, &count) in bins.iter().enumerate() {
            if count == 0 {
                continue;
            }
            let x0 = x.min + bin as f64 * width;
            fig.bar(
                x0,
                x0 + width,
                count as f64,
                &format!(r#"class="bar run-{index}" data-run="{index}" data-count="{count}""#),
                &format!(
                    "{}: {count} ticks in {:.1}-{:.1} \u{b5}s",
                    runs[index].label,
                    10f64.powf(x0),
                    10f64.powf(x0 + width)
                ),
            );
        }
    }
    let mut entries = Vec::new();
    for (index, sorted) in values.iter().enumerate() {
        if sorted.is_empty() {
            continue;
        }
        let marks = [
            ("p50", timing::nearest_rank(sorted, 0.5)),
            ("p99", timing::nearest_rank(sorted, 0.99)),
            ("max", sorted[sorted.len() - 1]),
        ];
        for (what, us) in marks {
            fig.vline(
                log(us),
                &format!(
                    r#"class="percentile run-{index} {what}" data-run="{index}" data-us="{us}""#
                ),
                &format!("{} {what} {us:.1} \u{b5}s", runs[index].label),
            );
        }
        let prefix = if runs.len() > 1 {
            format!("{}: ", shortened(&runs[index].label, 16))
        } else {
            String::new()
        };
        entries.push(LegendEntry {
            label: format!(
                "{prefix}p50 {:.1}, p99 {:.1}, max {:.1}",
                marks[0].1, marks[1].1, marks[2].1
            ),
            attrs: format!(r#"class="bar run-{index}""#),
            swatch: true,
        });
    }
    fig.legend(&entries);
    Figure {
        name: name.to_owned(),
        title: full_title,
        svg: fig.close(),
    }
}
