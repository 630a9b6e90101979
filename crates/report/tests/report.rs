//! The report of synthetic logs whose content is known in closed form: a 1 Hz sine of
//! roll, waiting for 0.5 s, balancing until t = 3 s, then safe for a roll limit. The
//! oracle is the formula, read back out of the SVG through each figure's own axis
//! transform (the `data-*` attributes the page's script uses too).

use std::f64::consts::PI;
use std::path::PathBuf;

use serde_json::json;
use standstill_controller::{ControllerParams, SafetyLimits};
use standstill_log::{
    EventLevel, LogError, LogWriter, Percentiles, StatsRecord, TickRecord, WriterOptions, read_log,
    read_log_bytes,
};
use standstill_report::{Report, ReportError, report, write_report};

/// The first tick's deadline, ns: far from zero, so that stamps are not times.
const BASE_NS: u64 = 7_000_000_000_000;
const PERIOD_NS: u64 = 10_000_000;
const TICKS: u64 = 400;
/// The tick that goes safe (t = 3 s) and the one that arms (t = 0.5 s).
const SAFE_TICK: u64 = 300;
const ARM_TICK: u64 = 50;
/// The page's figures against time, by name.
const TIME_FIGURES: [&str; 6] = [
    "roll",
    "roll_rate",
    "pendulum_angle",
    "pendulum_rate",
    "voltage",
    "current",
];
const ROLL_AMPLITUDE_RAD: f64 = 0.1;
const ROLL_LIMIT_RAD: f64 = 15.0 * PI / 180.0;
const VOLTAGE_LIMIT_V: f64 = 24.0;

fn roll_rad(i: u64) -> f64 {
    ROLL_AMPLITUDE_RAD * (2.0 * PI * i as f64 / 100.0).sin()
}

fn voltage_v(i: u64) -> f64 {
    20.0 * (2.0 * PI * i as f64 / 50.0).cos()
}

/// The controller the start-up event records, in the daemon's own serialization.
fn params() -> ControllerParams {
    ControllerParams {
        gains: [-1.0, -2.0, 3.0, 4.0, 5.0],
        torque_constant_nm_per_a: 0.05,
        voltage_limit_v: VOLTAGE_LIMIT_V,
        limits: SafetyLimits {
            max_roll_rad: ROLL_LIMIT_RAD,
            max_pendulum_angle_rad: PI / 2.0,
            max_roll_rate_rad_s: 500.0_f64.to_radians(),
            max_pendulum_rate_rad_s: 3000.0_f64.to_radians(),
            max_motor_current_a: 20.0,
            max_sample_age_ns: 50_000_000,
            frozen_ticks: 10,
            max_consecutive_overruns: 5,
            upright_roll_rad: 2.0_f64.to_radians(),
            upright_roll_rate_rad_s: 20.0_f64.to_radians(),
        },
        command_validity_ns: 30_000_000,
        require_arm_switch: false,
    }
}

/// Ticks that handled an arm request, with its result code: one refused (outside
/// the engage envelope), one accepted.
const REQUESTS: [(u64, u32); 2] = [(20, 4), (ARM_TICK, 1)];

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("standstill-report-{}-{name}", std::process::id()));
    std::fs::remove_dir_all(&dir).ok();
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

/// Writes the synthetic run to `path`; `sign` flips the roll (a second, different run).
fn write_log(path: &std::path::Path, sign: f64, options: &WriterOptions) {
    let mut w = LogWriter::create(path, options).expect("create");
    w.write_event(
        BASE_NS - 2_000_000,
        "startup",
        EventLevel::Info,
        &json!({
            "host": "testbike",
            "version": "9.9.9",
            "pid": 42,
            "sensor_mode": "ideal",
            "period_ns": PERIOD_NS,
            "config_file": "bike.toml",
            "config": {"rate_hz": 100.0, "limits": {"max_roll_deg": 15.0}},
            "synthesis": {"preset": "small-bike-lateral"},
            "controller": serde_json::to_value(params()).expect("params"),
            "wall_clock_start": {"utc": "2026-01-02T03:04:05.000000000Z", "unix_ns": 1, "monotonic_ns": 2},
        }),
    )
    .expect("startup");
    for i in 0..TICKS {
        let deadline = BASE_NS + i * PERIOD_NS;
        if i == ARM_TICK {
            w.write_event(
                deadline,
                "mode",
                EventLevel::Info,
                &json!({"tick": i, "from": "waiting", "to": "balancing", "reason_kind": null, "reason": null}),
            )
            .expect("mode");
        }
        if i == SAFE_TICK {
            w.write_event(
                deadline,
                "mode",
                EventLevel::Info,
                &json!({"tick": i, "from": "balancing", "to": "safe", "reason_kind": "roll_limit",
                        "reason": "roll 16.0 deg beyond the limit of 15.0 deg"}),
            )
            .expect("mode");
        }
        let mut r = TickRecord::default();
        r.timing.tick = i;
        r.timing.deadline_ns = deadline;
        // 10..19 us, each value 40 times over the run.
        r.timing.wake_latency_ns = 10_000 + (i % 10) * 1_000;
        r.timing.controller_ns = 5_000;
        r.timing.sample_age_ns = 1_000_000;
        r.timing.missed_ticks = match i {
            123 => 1,
            200 => 2,
            _ => 0,
        };
        r.timing.dropped_records = i / 57;
        r.controller.tick = i;
        if let Some((_, result)) = REQUESTS.iter().find(|(tick, _)| *tick == i) {
            r.controller.request = 1;
            r.controller.request_result = *result;
        }
        r.controller.state[0] = sign * roll_rad(i);
        r.controller.mode = if i < ARM_TICK {
            0
        } else if i < SAFE_TICK {
            1
        } else {
            2
        };
        r.sensor.seq = i;
        r.sensor.stamp_ns = deadline - 500_000;
        r.sensor.roll_rad = r.controller.state[0];
        r.command.seq = i;
        r.command.stamp_ns = deadline + 40_000;
        r.command.voltage_v = if i < SAFE_TICK { voltage_v(i) } else { 0.0 };
        w.write_tick(&r).expect("tick");
        if i % 100 == 99 {
            let p = Percentiles {
                count: 100,
                p50_ns: 15_000,
                p99_ns: 19_000 + i,
                p999_ns: 19_000,
                max_ns: 19_000 + 2 * i,
            };
            w.write_stats(&StatsRecord {
                window_start_ns: deadline - 99 * PERIOD_NS,
                window_end_ns: deadline,
                ticks: 100,
                wake_latency: p,
                ipc: p,
                controller: p,
                sample_age: p,
                ..StatsRecord::default()
            })
            .expect("stats");
        }
    }
    w.write_event(
        BASE_NS + TICKS * PERIOD_NS,
        "shutdown",
        EventLevel::Info,
        &json!({"ticks": TICKS, "final_mode": "safe"}),
    )
    .expect("shutdown");
    w.finish().expect("finish");
}

fn synthetic(name: &str) -> PathBuf {
    let dir = scratch(name);
    let path = dir.join("run.mcap");
    write_log(&path, 1.0, &WriterOptions::default());
    path
}

/// The `<svg>` element of figure `name`.
fn figure<'a>(html: &'a str, name: &str) -> &'a str {
    let at = html
        .find(&format!("data-figure=\"{name}\""))
        .unwrap_or_else(|| panic!("no figure {name}"));
    let start = html[..at].rfind("<svg").expect("svg start");
    let end = at + html[at..].find("</svg>").expect("svg end");
    &html[start..end]
}

/// The numeric attribute `name` of the element starting at `tag`.
fn attr(tag: &str, name: &str) -> f64 {
    let key = format!(" {name}=\"");
    let at = tag
        .find(&key)
        .unwrap_or_else(|| panic!("no {name} in {tag:.200}"))
        + key.len();
    let value = &tag[at..at + tag[at..].find('"').expect("closing quote")];
    value
        .parse()
        .unwrap_or_else(|_| panic!("{name}={value} is not a number"))
}

/// Every element `<{element} ...` of `svg` whose opening tag contains `marker`.
fn elements<'a>(svg: &'a str, element: &str, marker: &str) -> Vec<&'a str> {
    svg.match_indices(&format!("<{element} "))
        .map(|(at, _)| &svg[at..at + svg[at..].find('>').expect("tag end")])
        .filter(|tag| tag.contains(marker))
        .collect()
}

/// A figure's transform, read from its own attributes: pixel to data.
struct Axes {
    x: (f64, f64),
    y: (f64, f64),
    left: f64,
    right: f64,
    top: f64,
    bottom: f64,
}

impl Axes {
    fn of(svg: &str) -> Axes {
        let root = &svg[..svg.find('>').expect("root tag")];
        Axes {
            x: (attr(root, "data-x-min"), attr(root, "data-x-max")),
            y: (attr(root, "data-y-min"), attr(root, "data-y-max")),
            left: attr(root, "data-left"),
            right: attr(root, "data-right"),
            top: attr(root, "data-top"),
            bottom: attr(root, "data-bottom"),
        }
    }
    fn t(&self, px: f64) -> f64 {
        self.x.0 + (px - self.left) / (self.right - self.left) * (self.x.1 - self.x.0)
    }
    fn v(&self, py: f64) -> f64 {
        self.y.0 + (self.bottom - py) / (self.bottom - self.top) * (self.y.1 - self.y.0)
    }
    /// The data size of the 0.005 px rounding of a printed coordinate.
    fn t_tol(&self) -> f64 {
        0.006 * (self.x.1 - self.x.0) / (self.right - self.left)
    }
    fn v_tol(&self) -> f64 {
        0.006 * (self.y.1 - self.y.0) / (self.bottom - self.top)
    }
}

fn points(polyline: &str) -> Vec<(f64, f64)> {
    let at = polyline.find("points=\"").expect("points") + 8;
    polyline[at..at + polyline[at..].find('"').expect("end")]
        .split_whitespace()
        .map(|p| {
            let (x, y) = p.split_once(',').expect("x,y");
            (x.parse().expect("x"), y.parse().expect("y"))
        })
        .collect()
}

#[test]
fn the_roll_trace_maps_back_to_the_sine_through_the_axis_transform() {
    let r = report(&synthetic("sine"), None).expect("report");
    let svg = figure(&r.html, "roll");
    let axes = Axes::of(svg);
    let lines = elements(svg, "polyline", "run-0");
    assert_eq!(lines.len(), 1, "one unbroken trace");
    let drawn = points(lines[0]);
    assert_eq!(
        drawn.len() as u64,
        TICKS,
        "every tick drawn (no decimation at 400)"
    );
    for (i, &(px, py)) in drawn.iter().enumerate() {
        let t = axes.t(px);
        let v = axes.v(py);
        let want_t = i as f64 * PERIOD_NS as f64 * 1e-9;
        let want_v = roll_rad(i as u64).to_degrees();
        assert!(
            (t - want_t).abs() <= axes.t_tol(),
            "tick {i}: t {t} vs {want_t}"
        );
        assert!(
            (v - want_v).abs() <= axes.v_tol(),
            "tick {i}: roll {v} vs {want_v} deg"
        );
    }
    // The voltage figure: the command, and zero after the safe state.
    let svg = figure(&r.html, "voltage");
    let axes = Axes::of(svg);
    let drawn = points(elements(svg, "polyline", "run-0")[0]);
    for (i, &(_, py)) in drawn.iter().enumerate() {
        let want = if (i as u64) < SAFE_TICK {
            voltage_v(i as u64)
        } else {
            0.0
        };
        assert!((axes.v(py) - want).abs() <= axes.v_tol(), "tick {i}");
    }
}

#[test]
fn the_limits_are_drawn_where_the_startup_event_puts_them() {
    let r = report(&synthetic("limits"), None).expect("report");
    for (name, limit) in [
        ("roll", ROLL_LIMIT_RAD.to_degrees()),
        ("pendulum_angle", 90.0),
        ("voltage", VOLTAGE_LIMIT_V),
    ] {
        let svg = figure(&r.html, name);
        let axes = Axes::of(svg);
        let lines = elements(svg, "line", "class=\"limit\"");
        let mut drawn: Vec<f64> = lines.iter().map(|l| axes.v(attr(l, "y1"))).collect();
        drawn.sort_by(f64::total_cmp);
        assert_eq!(drawn.len(), 2, "{name}: +-limit");
        assert!(
            (drawn[0] + limit).abs() <= axes.v_tol(),
            "{name}: {drawn:?}"
        );
        assert!(
            (drawn[1] - limit).abs() <= axes.v_tol(),
            "{name}: {drawn:?}"
        );
    }
    // A plausibility bound far beyond the data is named, not drawn.
    let svg = figure(&r.html, "roll_rate");
    assert!(elements(svg, "line", "class=\"limit\"").is_empty());
    assert!(svg.contains("plausible roll rate \u{b1}500 deg/s, off the scale"));
}

#[test]
fn the_modes_are_shaded_from_the_right_ticks_and_the_safe_reason_is_shown() {
    let r = report(&synthetic("modes"), None).expect("report");
    for name in TIME_FIGURES {
        let svg = figure(&r.html, name);
        let axes = Axes::of(svg);
        // The bands (with their times), not the legend's swatches.
        let spans: Vec<(String, f64, f64)> = elements(svg, "rect", "data-t0=")
            .iter()
            .map(|tag| {
                let class = tag.split("mode mode-").nth(1).expect("class");
                let mode = class[..class.find('"').expect("end")].to_owned();
                let x = attr(tag, "x");
                (mode, axes.t(x), axes.t(x + attr(tag, "width")))
            })
            .collect();
        let names: Vec<&str> = spans.iter().map(|s| s.0.as_str()).collect();
        assert_eq!(names, ["waiting", "balancing", "safe"], "{name}");
        let tol = axes.t_tol() * 2.0;
        assert!(
            (spans[0].1 - 0.0).abs() <= tol && (spans[0].2 - 0.5).abs() <= tol,
            "{spans:?}"
        );
        assert!((spans[1].2 - 3.0).abs() <= tol, "{spans:?}");
        assert!(
            (spans[2].1 - 3.0).abs() <= tol,
            "safe from t = 3 s: {spans:?}"
        );
        assert!(
            (spans[2].2 - 4.0).abs() <= tol,
            "to the end of the last tick: {spans:?}"
        );
    }
    // The reason is written into the safe span, which starts at t = 3 s.
    let svg = figure(&r.html, "roll");
    let axes = Axes::of(svg);
    let label = elements(svg, "text", "class=\"mode-label\"");
    assert_eq!(label.len(), 1);
    assert!((axes.t(attr(label[0], "x") - 4.0) - 3.0).abs() <= axes.t_tol());
    assert!(svg.contains(">safe: roll_limit</text>"));
    let safe = elements(&r.html, "rect", "mode-safe")[0];
    let at = r.html.find(safe).expect("the tag");
    let tooltip = &r.html[at..at + r.html[at..].find("</rect>").expect("end")];
    assert!(tooltip.contains("roll_limit: roll 16.0 deg beyond the limit of 15.0 deg"));
}

#[test]
fn every_event_has_a_row_and_a_marker_at_its_time_in_every_time_figure() {
    let r = report(&synthetic("events"), None).expect("report");
    let kinds: Vec<&str> = r.events.iter().map(|e| e.kind.as_str()).collect();
    assert_eq!(kinds, ["startup", "arm", "arm", "mode", "mode", "shutdown"]);
    let faults: Vec<bool> = r.events.iter().map(|e| e.fault).collect();
    assert_eq!(faults, [false, false, false, false, true, false]);
    let want_t = [-0.002, 0.2, 0.5, 0.5, 3.0, 4.0];
    assert!(
        r.events[1]
            .summary
            .contains("in tick 20: refused: the bicycle is outside")
    );
    assert!(r.events[2].summary.ends_with("in tick 50: accepted"));
    for (event, want) in r.events.iter().zip(want_t) {
        assert!((event.t_s - want).abs() < 1e-12, "{event:?}");
        let row = elements(&r.html, "tr", &format!("id=\"{}\"", event.id));
        assert_eq!(row.len(), 1, "{}: one row", event.id);
        assert!((attr(row[0], "data-t") - want).abs() < 1e-12);
        assert_eq!(row[0].contains("class=\"fault\""), event.fault);
        for name in TIME_FIGURES {
            let svg = figure(&r.html, name);
            let axes = Axes::of(svg);
            let markers = elements(svg, "line", &format!("data-event=\"{}\"", event.id));
            assert_eq!(markers.len(), 1, "{name}: {}", event.id);
            assert!(
                (axes.t(attr(markers[0], "x1")) - want).abs() <= axes.t_tol(),
                "{name}"
            );
        }
    }
    assert!(
        r.html
            .contains("roll_limit: roll 16.0 deg beyond the limit of 15.0 deg")
    );
}

#[test]
fn the_identity_comes_from_the_startup_event() {
    let r = report(&synthetic("identity"), None).expect("report");
    let rows = &r.identity[0];
    let value = |what: &str| {
        rows.iter()
            .find(|(w, _)| w == what)
            .map(|(_, v)| v.as_str())
            .unwrap_or_else(|| panic!("no row {what}"))
    };
    assert_eq!(value("when"), "2026-01-02T03:04:05.000000000Z");
    assert_eq!(value("host"), "testbike");
    assert_eq!(value("version"), "9.9.9");
    assert_eq!(value("preset"), "small-bike-lateral");
    assert_eq!(value("sensor mode"), "ideal");
    assert_eq!(value("rate"), "100.0 Hz");
    assert_eq!(value("duration"), "3.99 s, 400 ticks");
    assert_eq!(
        value("gains"),
        "K = [-1.0000, -2.0000, 3.0000, 4.0000, 5.0000]"
    );
    assert_eq!(value("final mode"), "safe");
    assert!(r.html.contains("<dd>testbike</dd>"));
    assert!(r.missing.is_empty(), "{:?}", r.missing);
}

#[test]
fn the_timing_percentiles_are_exact_and_the_histograms_count_every_tick() {
    let r = report(&synthetic("timing"), None).expect("report");
    let t = &r.timing[0];
    assert_eq!(t.ticks, TICKS as usize);
    assert_eq!(t.missed_deadlines, 3);
    assert_eq!(t.dropped_records, (TICKS - 1) / 57);
    let wake = &t.distributions[0];
    assert_eq!(wake.name, "wake_latency");
    // 10..19 us, 40 ticks each: the 200th smallest is 14 us, the 396th 19 us.
    assert_eq!((wake.p50_us, wake.p99_us, wake.max_us), (14.0, 19.0, 19.0));
    let stats = t.stats.as_ref().expect("/stats");
    assert_eq!(stats.windows, 4);
    // The worst window is the last (tick 399): p99 19 us + 399 ns, max 19 us + 798 ns.
    let (which, p99, max) = &stats.worst[0];
    assert_eq!(which, "wake_latency");
    assert!(
        (p99 - 19.399).abs() < 1e-9 && (max - 19.798).abs() < 1e-9,
        "{p99} {max}"
    );
    for name in ["wake_latency", "controller_time", "sample_age"] {
        let svg = figure(&r.html, name);
        let total: f64 = elements(svg, "rect", "data-count=")
            .iter()
            .map(|b| attr(b, "data-count"))
            .sum();
        assert_eq!(total, TICKS as f64, "{name}");
    }
    // The figures, by name, in page order.
    let names: Vec<&str> = r.figures.iter().map(|f| f.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "roll",
            "roll_rate",
            "pendulum_angle",
            "pendulum_rate",
            "voltage",
            "current",
            "wake_latency",
            "controller_time",
            "sample_age"
        ]
    );
}

#[test]
fn a_truncated_log_gives_a_page_that_says_what_is_missing() {
    let dir = scratch("truncated");
    let path = dir.join("run.mcap");
    let options = WriterOptions {
        chunk_size_bytes: 4096,
        ..WriterOptions::default()
    };
    write_log(&path, 1.0, &options);
    let bytes = std::fs::read(&path).expect("read");
    let cut = &bytes[..bytes.len() / 2];
    let contents = read_log_bytes(cut, "cut.mcap").expect("a prefix reads");
    assert!(!contents.recovery.complete);
    let ticks = contents.channels["/timing"].len();
    assert!(ticks > 0 && (ticks as u64) < TICKS, "{ticks}");
    let r = Report::of_logs(vec![("cut.mcap".into(), contents)]);
    let last_t = (ticks - 1) as f64 * 0.01;
    let truncated = r
        .missing
        .iter()
        .find(|m| m.starts_with("truncated"))
        .expect("says it is truncated");
    assert!(
        truncated.contains(&format!("t = {last_t:.3} s")),
        "{truncated}"
    );
    assert!(
        r.missing.iter().any(|m| m.starts_with("no shutdown event")),
        "{:?}",
        r.missing
    );
    assert!(
        r.html
            .contains("<section id=\"missing\" class=\"missing\">")
    );
    assert!(r.html.contains("no shutdown event"));
    // What survived is drawn: the roll trace is the prefix.
    let svg = figure(&r.html, "roll");
    let drawn = points(elements(svg, "polyline", "run-0")[0]);
    assert_eq!(drawn.len(), ticks.min(r.timing[0].ticks));

    // Cut inside the magic: nothing survived, and the page still says what is missing.
    let nothing = read_log_bytes(&bytes[..4], "empty.mcap").expect("a prefix of the magic");
    let r = Report::of_logs(vec![("empty.mcap".into(), nothing)]);
    assert!(
        r.missing[0].starts_with("truncated: no tick survived"),
        "{:?}",
        r.missing
    );
    assert!(
        r.missing
            .iter()
            .any(|m| m == "no tick: there is no time axis")
    );
    assert_eq!(r.figures.len(), 9);
    assert!(r.events.is_empty() && r.html.contains("data-ready"));
}

#[test]
fn a_log_without_a_startup_event_or_stats_says_so() {
    let dir = scratch("bare");
    let path = dir.join("bare.mcap");
    let mut w = LogWriter::create(&path, &WriterOptions::default()).expect("create");
    for i in 0..300 {
        let mut r = TickRecord::default();
        r.timing.tick = i;
        r.timing.deadline_ns = BASE_NS + i * PERIOD_NS;
        w.write_tick(&r).expect("tick");
    }
    w.finish().expect("finish");
    let r = report(&path, None).expect("report");
    for want in [
        "channel /stats has no message",
        "channel /events has no event",
        "no startup event",
        "no shutdown event",
    ] {
        assert!(
            r.missing.iter().any(|m| m.starts_with(want)),
            "{want}: {:?}",
            r.missing
        );
    }
    assert!(
        r.identity[0]
            .iter()
            .any(|(w, v)| w == "host" && v == "not recorded")
    );
    assert!(r.html.contains("data-ready"), "the script is there");
}

#[test]
fn a_file_that_is_not_mcap_is_an_error_naming_it() {
    let dir = scratch("foreign");
    let path = dir.join("notes.mcap");
    std::fs::write(&path, "these are not the bytes of a log\n").expect("write");
    let error = report(&path, None).expect_err("not a log");
    assert!(
        matches!(error, ReportError::Log(LogError::Format { .. })),
        "{error:?}"
    );
    let message = error.to_string();
    assert!(message.contains(&path.display().to_string()) && message.contains("not an MCAP file"));
    let absent = dir.join("absent.mcap");
    let error = report(&absent, None).expect_err("no file");
    assert!(
        matches!(error, ReportError::Log(LogError::Io { .. })),
        "{error:?}"
    );
    assert!(error.to_string().contains("absent.mcap"));
    // A good log beside a bad comparison fails on the comparison.
    let good = synthetic("foreign-good");
    let error = report(&good, Some(&path)).expect_err("bad comparison");
    assert!(error.to_string().contains("notes.mcap"));
}

#[test]
fn two_runs_share_the_axes_with_a_legend() {
    let dir = scratch("compare");
    let (a, b) = (dir.join("recorded.mcap"), dir.join("simulated.mcap"));
    write_log(&a, 1.0, &WriterOptions::default());
    write_log(&b, -1.0, &WriterOptions::default());
    let r = report(&a, Some(&b)).expect("report");
    let svg = figure(&r.html, "roll");
    let axes = Axes::of(svg);
    for (run, sign) in [(0, 1.0), (1, -1.0)] {
        let drawn = points(elements(svg, "polyline", &format!("run-{run}\""))[0]);
        assert_eq!(drawn.len() as u64, TICKS);
        for (i, &(_, py)) in drawn.iter().enumerate() {
            let want = sign * roll_rad(i as u64).to_degrees();
            assert!(
                (axes.v(py) - want).abs() <= axes.v_tol(),
                "run {run} tick {i}"
            );
        }
    }
    let legend = &svg[svg.find("class=\"legend\"").expect("a legend")..];
    assert!(legend.contains(">recorded.mcap<") && legend.contains("simulated.mcap (modes"));
    assert_eq!(r.events.len(), 12);
    assert_eq!(r.events.iter().filter(|e| e.run == 1).count(), 6);
    assert_eq!(r.timing.len(), 2);
    // Both runs' events are rows, with their own anchors.
    assert!(r.html.contains("id=\"ev-1-2\""));
    // The identity table has a column per run.
    assert!(
        r.html
            .contains("<th>recorded.mcap</th><th>simulated.mcap</th>")
    );
}

#[test]
fn the_page_is_self_contained_and_saves() {
    let log = synthetic("saved");
    let r = report(&log, None).expect("report");
    // Nothing to fetch: the only URL is the SVG namespace, a name rather than a fetch.
    let without_namespace = r.html.replace("xmlns=\"http://www.w3.org/2000/svg\"", "");
    let without_namespace = without_namespace.replace("'http://www.w3.org/2000/svg'", "");
    for fetch in ["http://", "https://", " src=", "<link", "@import", "url("] {
        assert!(!without_namespace.contains(fetch), "{fetch}");
    }
    let out = standstill_report::default_output(&log);
    assert_eq!(out, log.with_extension("html"));
    r.save(&out).expect("save");
    assert_eq!(std::fs::read_to_string(&out).expect("read"), r.html);
    // The same log gives the same page: nothing in it depends on when it was made.
    assert_eq!(report(&log, None).expect("again").html, r.html);
    // Every /events message is an event of the report, and so is every request.
    assert_eq!(
        read_log(&log).expect("read").events.len() + REQUESTS.len(),
        r.events.len()
    );
}

#[test]
fn without_timing_or_controller_parameters_the_page_falls_back_and_says_so() {
    let log = synthetic("fallbacks");
    let mut contents = read_log(&log).expect("read");
    contents.channels.remove("/timing");
    let startup = contents
        .events
        .iter_mut()
        .find(|e| e.kind == "startup")
        .expect("startup");
    let mut detail: serde_json::Value = serde_json::from_str(&startup.json).expect("json");
    detail.as_object_mut().expect("object").remove("controller");
    startup.json = detail.to_string();
    let r = Report::of_logs(vec![("fallbacks.mcap".into(), contents)]);
    for want in [
        "channel /timing is absent",
        "no /timing tick: the time axis is the commands' stamps",
        "no controller parameters (",
    ] {
        assert!(
            r.missing.iter().any(|m| m.starts_with(want)),
            "{want}: {:?}",
            r.missing
        );
    }
    // The commands' stamps are 40 us after the deadlines here: the same axis from the
    // first one, and the configuration's roll limit.
    let svg = figure(&r.html, "roll");
    let axes = Axes::of(svg);
    let drawn = points(elements(svg, "polyline", "run-0")[0]);
    assert_eq!(drawn.len() as u64, TICKS);
    let limits: Vec<f64> = elements(svg, "line", "class=\"limit\"")
        .iter()
        .map(|l| axes.v(attr(l, "y1")))
        .collect();
    assert!(
        limits.iter().any(|v| (v - 15.0).abs() <= axes.v_tol()),
        "{limits:?}"
    );
    // The voltage limit is the preset motor's: not in the configuration, not drawn.
    assert!(elements(figure(&r.html, "voltage"), "line", "class=\"limit\"").is_empty());
    assert!(
        r.identity[0]
            .iter()
            .any(|(w, v)| w == "gains" && v == "not recorded")
    );
}

#[test]
fn the_command_writes_beside_the_log_and_never_over_a_log() {
    let log = synthetic("write");
    let (r, out) = write_report(&log, None, None).expect("written");
    assert_eq!(out, log.with_extension("html"));
    assert_eq!(std::fs::read_to_string(&out).expect("read"), r.html);
    let before = std::fs::read(&log).expect("read");
    for target in [
        log.clone(),
        log.parent().expect("dir").join(".").join("run.mcap"),
    ] {
        let error = write_report(&log, None, Some(&target)).expect_err("over the log");
        assert!(
            matches!(error, ReportError::WouldOverwrite { .. }),
            "{error:?}"
        );
    }
    let other = synthetic("write-other");
    let error = write_report(&log, Some(&other), Some(&other)).expect_err("over the other");
    assert!(error.to_string().contains("would overwrite"), "{error}");
    assert_eq!(
        std::fs::read(&log).expect("read"),
        before,
        "the log is untouched"
    );
}
