//! One log as the report sees it: its time axis, its columns, the controller's modes
//! as intervals, its events, its identity and limits, and what is missing from it.
//!
//! Time is the message fields' own `CLOCK_MONOTONIC` stamps, never the MCAP log time:
//! a tick's time is its `/timing` `deadline_ns`, an event's its `stamp_ns`, both
//! relative to the first tick's deadline. So two logs of different origins (a run and
//! its replay, a simulation beside a recording) share one axis: seconds since their
//! own first tick.

use serde_json::Value;
use standstill_controller::config::SensorMode;
use standstill_controller::events::{Event as LogEvent, ModeEvent, ShutdownEvent, StartupEvent};
use standstill_controller::{ArmAction, ControllerParams, ModeKind, RequestResult, SafeReasonKind};
use standstill_log::{
    CHANNEL_COMMAND, CHANNEL_CONTROLLER, CHANNEL_ESTIMATE, CHANNEL_EVENTS, CHANNEL_RAW,
    CHANNEL_SENSOR, CHANNEL_STATS, CHANNEL_TIMING, ChannelColumns, EventLevel, LogContents,
};

/// The controller's safety mode as `/controller` logs it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// Motor off, waiting for an arm request (0).
    Waiting,
    /// Armed and balancing (1).
    Balancing,
    /// The safe state, latched by a fault (2).
    Safe,
    /// A code this report does not know.
    Unknown,
}

impl Mode {
    fn of_code(code: u64) -> Mode {
        match code {
            0 => Mode::Waiting,
            1 => Mode::Balancing,
            2 => Mode::Safe,
            _ => Mode::Unknown,
        }
    }

    /// The name the daemon's events use.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Waiting => "waiting",
            Mode::Balancing => "balancing",
            Mode::Safe => "safe",
            Mode::Unknown => "unknown",
        }
    }
}

/// A stretch of ticks in one mode.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ModeSpan {
    /// The mode.
    pub mode: Mode,
    /// The time of its first tick, s.
    pub start_s: f64,
    /// The time of the first tick after it (or one period after the last tick), s.
    pub end_s: f64,
    /// Why the controller went safe (the `mode` event's reason), for a safe span.
    pub reason: Option<String>,
}

/// One `/events` message, ready for the table.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Event {
    /// Its anchor in the page, unique over the runs (`ev-<run>-<index>`).
    pub id: String,
    /// The run it belongs to (0 the log, 1 the comparison).
    pub run: usize,
    /// Seconds since the run's first tick (by its `stamp_ns`).
    pub t_s: f64,
    /// `startup`, `mode`, `fault`, `shutdown`, ...
    pub kind: String,
    /// What it says, in a line.
    pub summary: String,
    /// Whether it is a fault: a mode change to safe, or a `fault` event.
    pub fault: bool,
}

/// The limits the controller applied, from the start-up event, SI units.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Limits {
    /// |roll| at which it gives up, rad.
    pub roll_rad: Option<f64>,
    /// Largest plausible |roll rate|, rad/s.
    pub roll_rate_rad_s: Option<f64>,
    /// |pendulum angle| of the arm's stops, rad.
    pub pendulum_angle_rad: Option<f64>,
    /// Largest plausible |pendulum rate|, rad/s.
    pub pendulum_rate_rad_s: Option<f64>,
    /// The command's saturation, V.
    pub voltage_v: Option<f64>,
    /// Largest plausible |motor current|, A.
    pub current_a: Option<f64>,
}

/// A decoded log and what the report derives from it.
#[derive(Debug, Clone)]
pub struct Run {
    /// The file, as given.
    pub path: String,
    /// Its file name, for legends.
    pub label: String,
    /// The log.
    pub contents: LogContents,
    /// The time of each tick since the first, s (one entry per `/timing` message).
    pub t_s: Vec<f64>,
    /// The first tick's deadline, `CLOCK_MONOTONIC` ns: the origin of the time axis.
    pub origin_ns: Option<u64>,
    /// The tick period, s (from the start-up event, or the ticks' spacing).
    pub period_s: f64,
    /// The modes, in order.
    pub modes: Vec<ModeSpan>,
    /// The events, in file order.
    pub events: Vec<Event>,
    /// The start-up event (`None` when there is none, or it does not read).
    pub startup: Option<StartupEvent>,
    /// The shutdown event (`None` when there is none, or it does not read).
    pub shutdown: Option<ShutdownEvent>,
    /// The controller's exact parameters as the start-up event records them (read as
    /// a replay reads them), when it does.
    pub params: Option<ControllerParams>,
    /// Why there are none, when there are none.
    pub params_error: Option<String>,
    /// The limits drawn on the plots.
    pub limits: Limits,
    /// Whether the ticks' times are the commands' stamps, because `/timing` is absent.
    pub time_from_commands: bool,
    /// What is missing from the log, one sentence each.
    pub missing: Vec<String>,
}

/// The per-tick channels every log of the daemon has.
const PER_TICK: [&str; 4] = [
    CHANNEL_SENSOR,
    CHANNEL_COMMAND,
    CHANNEL_CONTROLLER,
    CHANNEL_TIMING,
];

impl Run {
    /// The report's view of `contents`, read from `path`; `index` is its place among
    /// the runs of the report (it prefixes the events' anchors).
    pub fn new(path: &str, contents: LogContents, index: usize) -> Run {
        let label = std::path::Path::new(path)
            .file_name()
            .map_or_else(|| path.to_owned(), |n| n.to_string_lossy().into_owned());
        let startup = StartupEvent::of(&contents);
        let shutdown = ShutdownEvent::of(&contents);
        // A tick's time is its deadline; without `/timing`, its command's publication
        // stamp (the same clock, a few microseconds later).
        let deadlines = integers(&contents, CHANNEL_TIMING, "deadline_ns");
        let time_from_commands = deadlines.is_empty();
        let stamps = if time_from_commands {
            integers(&contents, CHANNEL_COMMAND, "stamp_ns")
        } else {
            deadlines
        };
        let origin_ns = stamps.first().copied();
        let logged_period_s = startup
            .as_ref()
            .and_then(|s| s.period_ns)
            .map(|ns| ns as f64 * 1e-9);
        let period_s = logged_period_s
            .or_else(|| match stamps {
                [a, b, ..] if b > a => Some((b - a) as f64 * 1e-9),
                _ => None,
            })
            .unwrap_or(0.01);
        let t_s = stamps
            .iter()
            .map(|&d| seconds_between(origin_ns.unwrap_or(d), d))
            .collect();
        let (params, params_error) = match standstill_controller::logged_params(&contents) {
            Ok(params) => (Some(params), None),
            Err(e) => (None, Some(e.to_string())),
        };
        let mut run = Run {
            path: path.to_owned(),
            label,
            limits: limits_of(params.as_ref(), startup.as_ref()),
            params,
            params_error,
            time_from_commands,
            startup,
            shutdown,
            t_s,
            origin_ns,
            period_s,
            modes: Vec::new(),
            events: Vec::new(),
            missing: Vec::new(),
            contents,
        };
        run.events = run.events_of(index);
        run.modes = run.modes_of();
        run.missing = run.missing_of();
        run
    }

    /// A float column, or an empty slice when the channel or field is absent.
    pub fn floats(&self, channel: &str, field: &str) -> &[f64] {
        self.contents
            .channels
            .get(channel)
            .and_then(|c| c.fields.get(field))
            .map_or(&[], Vec::as_slice)
    }

    /// An integer column, or an empty slice when absent.
    pub fn integers(&self, channel: &str, field: &str) -> &[u64] {
        integers(&self.contents, channel, field)
    }

    /// Seconds since the first tick of a `CLOCK_MONOTONIC` stamp.
    pub fn time_of(&self, stamp_ns: u64) -> f64 {
        self.origin_ns
            .map_or(f64::NAN, |origin| seconds_between(origin, stamp_ns))
    }

    /// The time of the last tick, s (0 with no tick).
    pub fn duration_s(&self) -> f64 {
        self.t_s.last().copied().unwrap_or(0.0)
    }

    /// The `/controller` modes as spans: a span ends where the next begins; a safe
    /// span takes its reason from the `mode` event of its first tick.
    fn modes_of(&self) -> Vec<ModeSpan> {
        let codes = self.integers(CHANNEL_CONTROLLER, "mode");
        let ticks = self.integers(CHANNEL_CONTROLLER, "tick");
        let n = codes.len().min(self.t_s.len());
        let mut spans: Vec<ModeSpan> = Vec::new();
        for (i, (&code, &t)) in codes.iter().zip(&self.t_s).enumerate() {
            let mode = Mode::of_code(code);
            if spans.last().is_some_and(|s| s.mode == mode) {
                continue;
            }
            if let Some(last) = spans.last_mut() {
                last.end_s = t;
            }
            let reason = (mode == Mode::Safe)
                .then(|| self.safe_reason(ticks.get(i).copied()))
                .flatten();
            spans.push(ModeSpan {
                mode,
                start_s: t,
                end_s: t,
                reason,
            });
        }
        if let (Some(last), Some(&end)) = (spans.last_mut(), self.t_s[..n].last()) {
            last.end_s = end + self.period_s;
        }
        spans
    }

    /// The reason of the `mode` event that went safe in `tick` (or, when no event
    /// names that tick, the last one before it).
    fn safe_reason(&self, tick: Option<u64>) -> Option<String> {
        let changes: Vec<ModeEvent> = ModeEvent::all(&self.contents)
            .into_iter()
            .map(|(_, e)| e)
            .filter(|e| e.to == ModeKind::Safe)
            .collect();
        let exact = changes.iter().find(|e| Some(e.tick) == tick);
        let before = changes
            .iter()
            .rev()
            .find(|e| tick.is_some_and(|t| e.tick <= t));
        exact.or(before).map(reason_text)
    }

    /// The `/events` messages in time order, with the operator's arm and disarm
    /// requests: the `request` and `refusal` events, or in a log written before they
    /// existed, the ticks of `/controller` that handled one.
    fn events_of(&self, run: usize) -> Vec<Event> {
        let logged_requests = self
            .contents
            .events
            .iter()
            .any(|e| e.kind == "request" || e.kind == "refusal");
        let mut events = if logged_requests {
            Vec::new()
        } else {
            self.requests(run)
        };
        events.extend(self.contents.events.iter().enumerate().map(|(i, e)| {
            let event = LogEvent::decode(&e.kind, &e.json).ok();
            let (kind, summary) = match &event {
                Some(LogEvent::Request(r)) => (
                    action_word(r.action).to_owned(),
                    request_summary(r.action, Some(r.tick), r.result),
                ),
                Some(event) => (e.kind.clone(), summary_of(event)),
                None => (e.kind.clone(), shortened(&e.json)),
            };
            Event {
                id: format!("ev-{run}-{i}"),
                run,
                t_s: self.time_of(e.stamp_ns),
                kind,
                summary,
                fault: event.is_some_and(|e| {
                    e.level() == EventLevel::Error
                        || matches!(&e, LogEvent::Mode(m) if m.to == ModeKind::Safe)
                }),
            }
        }));
        // Stable: a request stays before the mode change it caused in the same tick;
        // an event without a time goes last.
        let key = |e: &Event| if e.t_s.is_nan() { f64::INFINITY } else { e.t_s };
        events.sort_by(|a, b| key(a).total_cmp(&key(b)));
        events
    }

    /// One event per tick that handled an arm or disarm request.
    fn requests(&self, run: usize) -> Vec<Event> {
        let requests = self.integers(CHANNEL_CONTROLLER, "request");
        let results = self.integers(CHANNEL_CONTROLLER, "request_result");
        let ticks = self.integers(CHANNEL_CONTROLLER, "tick");
        requests
            .iter()
            .zip(results)
            .enumerate()
            .filter(|(_, (request, _))| **request != 0)
            .map(|(i, (&request, &result))| {
                let action =
                    ArmAction::from_code(u32::try_from(request).unwrap_or(0)).unwrap_or_default();
                let result = RequestResult::from_code(u32::try_from(result).unwrap_or(0))
                    .unwrap_or_default();
                let tick = ticks.get(i).copied();
                Event {
                    id: format!("ev-{run}-t{}", tick.unwrap_or(i as u64)),
                    run,
                    t_s: self.t_s.get(i).copied().unwrap_or(f64::NAN),
                    kind: action_word(action).to_owned(),
                    summary: request_summary(action, tick, result),
                    fault: false,
                }
            })
            .collect()
    }

    /// What a reader of the page should know is not there.
    fn missing_of(&self) -> Vec<String> {
        let mut missing = Vec::new();
        let recovery = &self.contents.recovery;
        if !recovery.complete {
            let at = match self.t_s.last() {
                Some(t) => format!("its last whole tick is at t = {t:.3} s"),
                None => "no tick survived".to_owned(),
            };
            missing.push(format!("truncated: {at}; {recovery}"));
        }
        let startup = self.startup.as_ref();
        let raw = startup.and_then(|s| s.sensor_mode) == Some(SensorMode::Raw);
        let mut expected: Vec<&str> = PER_TICK.to_vec();
        expected.push(CHANNEL_STATS);
        if raw {
            expected.extend([CHANNEL_RAW, CHANNEL_ESTIMATE]);
        }
        for channel in expected {
            match self.contents.channels.get(channel) {
                None => missing.push(format!("channel {channel} is absent")),
                // `/stats` is written once a second: a shorter run has none.
                Some(c)
                    if c.is_empty() && (channel != CHANNEL_STATS || self.duration_s() >= 1.0) =>
                {
                    missing.push(format!("channel {channel} has no message"));
                }
                Some(_) => {}
            }
        }
        if self.contents.events.is_empty() {
            missing.push(format!("channel {CHANNEL_EVENTS} has no event"));
        }
        if startup.is_none() {
            missing.push(
                "no startup event: identity, configuration, gains and limits unknown".to_owned(),
            );
        } else if startup.is_some_and(|s| s.wall_clock_start.is_none()) {
            missing.push("the startup event has no wall_clock_start: when is unknown".to_owned());
        }
        if let (true, Some(error)) = (startup.is_some(), &self.params_error) {
            missing.push(format!(
                "no controller parameters ({error}): the limits are the configuration's, if any"
            ));
        }
        if self.shutdown.is_none() {
            missing.push(
                "no shutdown event: the run did not stop cleanly (or the log was cut)".to_owned(),
            );
        }
        let lengths: Vec<(String, usize)> = PER_TICK
            .iter()
            .filter_map(|c| {
                self.contents
                    .channels
                    .get(*c)
                    .map(|cols| (c.to_string(), cols.len()))
            })
            .collect();
        let shortest = lengths.iter().map(|l| l.1).min();
        let longest = lengths.iter().map(|l| l.1).max();
        if longest > shortest {
            missing.push(format!(
                "the per-tick channels differ in length ({}): each plot ends with its channel",
                lengths
                    .iter()
                    .map(|(c, n)| format!("{c} {n}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
        }
        match (self.origin_ns, self.time_from_commands) {
            (None, _) => missing.push("no tick: there is no time axis".to_owned()),
            (Some(_), true) => missing.push(
                "no /timing tick: the time axis is the commands' stamps, and there is no timing"
                    .to_owned(),
            ),
            (Some(_), false) => {}
        }
        missing
    }
}

fn integers<'a>(contents: &'a LogContents, channel: &str, field: &str) -> &'a [u64] {
    contents
        .channels
        .get(channel)
        .and_then(|c: &ChannelColumns| c.integers.get(field))
        .map_or(&[], Vec::as_slice)
}

/// `(stamp - origin)` in seconds, signed, exact in the integers.
fn seconds_between(origin_ns: u64, stamp_ns: u64) -> f64 {
    if stamp_ns >= origin_ns {
        (stamp_ns - origin_ns) as f64 * 1e-9
    } else {
        -((origin_ns - stamp_ns) as f64 * 1e-9)
    }
}

/// The limits the controller applied: its exact parameters (SI) as a replay reads
/// them, else the configuration's (degrees) in the start-up event, else none.
fn limits_of(params: Option<&ControllerParams>, startup: Option<&StartupEvent>) -> Limits {
    if let Some(p) = params {
        return Limits {
            roll_rad: Some(p.limits.max_roll_rad),
            roll_rate_rad_s: Some(p.limits.max_roll_rate_rad_s),
            pendulum_angle_rad: Some(p.limits.max_pendulum_angle_rad),
            pendulum_rate_rad_s: Some(p.limits.max_pendulum_rate_rad_s),
            voltage_v: Some(p.voltage_limit_v),
            current_a: Some(p.limits.max_motor_current_a),
        };
    }
    let Some(config) = startup.and_then(StartupEvent::limits) else {
        return Limits::default();
    };
    Limits {
        roll_rad: Some(config.max_roll_deg.to_radians()),
        roll_rate_rad_s: Some(config.max_roll_rate_deg_s.to_radians()),
        pendulum_angle_rad: Some(config.max_pendulum_angle_deg.to_radians()),
        pendulum_rate_rad_s: Some(config.max_pendulum_rate_deg_s.to_radians()),
        // The saturation is the preset motor's, which the configuration does not hold.
        voltage_v: None,
        current_a: Some(config.max_motor_current_a),
    }
}

/// A safe transition's reason: its kind and the daemon's sentence.
fn reason_text(event: &ModeEvent) -> String {
    match (
        event.reason_kind.map(SafeReasonKind::name),
        event.reason.as_deref(),
    ) {
        (Some(kind), Some(text)) => format!("{kind}: {text}"),
        (Some(kind), None) => kind.to_owned(),
        (None, Some(text)) => text.to_owned(),
        (None, None) => "no reason recorded".to_owned(),
    }
}

/// The events table's word for a request.
fn action_word(action: ArmAction) -> &'static str {
    match action {
        ArmAction::Arm => "arm",
        ArmAction::Disarm => "disarm",
        ArmAction::None => "request",
    }
}

/// One line for a request: what was asked, in which tick, what became of it.
fn request_summary(action: ArmAction, tick: Option<u64>, result: RequestResult) -> String {
    format!(
        "{} request{}: {}",
        action_word(action),
        tick.map_or(String::new(), |t| format!(" in tick {t}")),
        result.describe()
    )
}

/// An event's JSON, shortened, for an event this report has no words for.
fn shortened(json: &str) -> String {
    let mut text: String = json.chars().take(160).collect();
    if json.chars().count() > 160 {
        text.push_str("...");
    }
    text
}

/// `name value` for each field that is there.
fn parts(fields: &[(&str, Option<String>)]) -> Vec<String> {
    fields
        .iter()
        .filter_map(|(name, v)| v.as_ref().map(|v| format!("{name} {v}")))
        .collect()
}

/// One line for the events table.
fn summary_of(event: &LogEvent) -> String {
    match event {
        LogEvent::Mode(e) => {
            let tick = format!(" in tick {}", e.tick);
            if e.to == ModeKind::Safe {
                format!("{} -> safe{tick}: {}", e.from.name(), reason_text(e))
            } else {
                format!("{} -> {}{tick}", e.from.name(), e.to.name())
            }
        }
        LogEvent::Startup(e) => {
            let mut parts = parts(&[
                ("replay of", e.replay_of.clone()),
                ("host", e.host.clone()),
                ("version", e.version.clone()),
                ("pid", e.pid.map(|p| p.to_string())),
            ]);
            if let Some(file) = &e.log_file {
                parts.push(format!("log file #{}", file.index));
            }
            if parts.is_empty() {
                "started".to_owned()
            } else {
                parts.join(", ")
            }
        }
        LogEvent::Shutdown(e) => {
            let parts = parts(&[
                ("ticks", e.ticks.map(|v| v.to_string())),
                ("missed ticks", e.missed_ticks.map(|v| v.to_string())),
                ("dropped records", e.dropped_records.map(|v| v.to_string())),
                ("final mode", e.final_mode.map(|m| m.name().to_owned())),
                ("reason", e.reason.clone()),
            ]);
            if parts.is_empty() {
                "stopped".to_owned()
            } else {
                parts.join(", ")
            }
        }
        LogEvent::Request(r) => request_summary(r.action, Some(r.tick), r.result),
        LogEvent::Fault(f) => format!("{} injected at t = {} s ({})", f.kind, f.at_s, f.bicycle),
        LogEvent::Other { detail, .. } => shortened(&detail.to_string()),
    }
}

/// A JSON scalar as text (strings without quotes); `None` for null, arrays, objects.
pub fn scalar(value: &Value) -> Option<String> {
    match value {
        Value::String(s) => Some(s.clone()),
        Value::Number(n) => Some(n.to_string()),
        Value::Bool(b) => Some(b.to_string()),
        _ => None,
    }
}
