//! The log's events as types: the daemon's start-up, each change of the safety mode,
//! each arm or disarm request and what became of it (a `request`, or a `refusal`), an
//! injected fault, and the shutdown. Each is written through one function
//! ([`write_event`], which gives its kind, its level and its detail) and read back into
//! the same type ([`Event::decode`], [`StartupEvent::of`], ...) by the report, the
//! replay, the demo and the live view, so that a renamed field is a compile error
//! rather than a blank cell.
//!
//! On disk an event is unchanged: `{"stamp_ns", "kind", "detail"}` on `/events` (and a
//! line on `/log`), the detail the type's JSON. Every field of the start-up and
//! shutdown events is optional on reading, so that a log written before a field
//! existed still reads; the fields a newer writer adds that this reader does not know
//! are kept in `other`. The configuration, the synthesis, the preset, the MPC's set-up
//! and the estimator's design are documents of their own types, kept as JSON here.

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};
use standstill_log::{EventLevel, LogContents, LogError, LogWriter, Percentiles, StatsRecord};

use crate::config::{ControllerKind, EstimatorKind, LimitsConfig, SensorMode};
use crate::safety::{ArmAction, Mode, ModeKind, RequestResult, SafeReasonKind};
use crate::step::ControllerParams;

/// An event the log holds: its kind (the `/events` message's `kind`) and its level
/// (the `/log` line's).
pub trait LogEvent: Serialize {
    /// What happened (`startup`, `mode`, ...).
    fn kind(&self) -> &'static str;

    /// How much it matters to a person reading the log.
    fn level(&self) -> EventLevel {
        EventLevel::Info
    }
}

/// Writes `event` at `stamp_ns`: the one way the project writes an event.
///
/// # Errors
/// [`LogError::Format`] when the event cannot be turned into JSON, [`LogError::Mcap`]
/// when writing fails.
pub fn write_event<E: LogEvent>(
    writer: &mut LogWriter,
    stamp_ns: u64,
    event: &E,
) -> Result<(), LogError> {
    let detail = serde_json::to_value(event).map_err(|e| LogError::Format {
        path: writer.path().display().to_string(),
        reason: format!("event {:?} cannot be serialized as JSON: {e}", event.kind()),
    })?;
    writer.write_event(stamp_ns, event.kind(), event.level(), &detail)
}

/// A reading of both clocks at one instant.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct ClockReading {
    /// The wall-clock time, RFC 3339 in UTC.
    pub utc: String,
    /// The wall-clock time, ns since the Unix epoch.
    pub unix_ns: u64,
    /// `CLOCK_MONOTONIC` at the same instant, ns.
    pub monotonic_ns: u64,
    /// The tick at that instant (`first_tick` only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tick: Option<u64>,
}

/// What the daemon's real-time set-up achieved.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct RealtimeReport {
    /// The loop runs under `SCHED_FIFO`.
    pub sched_fifo: bool,
    /// The process's memory is locked.
    pub mlocked: bool,
    /// The loop is pinned to its CPU.
    pub pinned: bool,
    /// What could not be set up, one sentence each.
    #[serde(default)]
    pub warnings: Vec<String>,
}

/// Which file of a run's log directory an event's copy is in.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct LogFileRef {
    /// Its index in the run, from 0.
    pub index: u64,
    /// Its path.
    pub path: String,
    /// The file before it, if any.
    pub previous: Option<String>,
}

/// The daemon's start-up (kind `startup`): what ran, with what, where and when. A
/// replay's log writes one too, with `replay_of`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct StartupEvent {
    /// The configuration's origin (a path, or `built-in default`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub config_file: Option<String>,
    /// The whole configuration (the daemon's document).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub config: Option<Value>,
    /// The gains' synthesis.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub synthesis: Option<Value>,
    /// The exact parameters of the step, for a bit-exact replay.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub controller: Option<ControllerParams>,
    /// The law that proposes the voltage while balancing.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub controller_kind: Option<ControllerKind>,
    /// The MPC's set-up (`null` for the DLQR).
    #[serde(default)]
    pub mpc: Option<Value>,
    /// Which samples the loop reads.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensor_mode: Option<SensorMode>,
    /// Raw mode: the estimator's parameters and its design's evidence (`null` in ideal
    /// mode).
    #[serde(default)]
    pub estimator: Option<Value>,
    /// The loop's period, ns.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub period_ns: Option<u64>,
    /// The iceoryx2 service prefix.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub service_prefix: Option<String>,
    /// Dead iceoryx2 nodes cleaned up at start-up.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dead_nodes_cleaned: Option<u64>,
    /// Dead iceoryx2 nodes that could not be cleaned up.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dead_nodes_failed: Option<u64>,
    /// The real-time set-up.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub realtime: Option<RealtimeReport>,
    /// Who can reach the daemon: its runtime directory and iceoryx2's root in it,
    /// whether `/dev/shm` is private, the operators' socket, its mode and group.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub access: Option<Value>,
    /// The process.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pid: Option<u32>,
    /// The machine's host name.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub host: Option<String>,
    /// The daemon's version.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub version: Option<String>,
    /// The preset the plant came from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub preset: Option<Value>,
    /// Both clocks at start-up (the log's clock anchor is the same reading).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wall_clock_start: Option<ClockReading>,
    /// The first tick's deadline on both clocks, with its number (`null` when no tick
    /// ran).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub first_tick: Option<Option<ClockReading>>,
    /// Which file of the run this copy is in (a log directory).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub log_file: Option<LogFileRef>,
    /// A replay's log: the log it replays.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub replay_of: Option<String>,
    /// Fields this reader does not know, kept as written.
    #[serde(flatten)]
    pub other: Map<String, Value>,
}

impl LogEvent for StartupEvent {
    fn kind(&self) -> &'static str {
        "startup"
    }
}

impl StartupEvent {
    /// The first start-up event of `log`, if it has one that reads.
    pub fn of(log: &LogContents) -> Option<Self> {
        first(log, "startup").and_then(Result::ok)
    }

    /// The preset's name, from the synthesis (or the preset itself).
    pub fn preset_name(&self) -> Option<String> {
        let of = |v: Option<&Value>| v.and_then(Value::as_str).map(str::to_owned);
        of(self.synthesis.as_ref().and_then(|s| s.get("preset")))
            .or_else(|| of(self.preset.as_ref().and_then(|p| p.get("name"))))
    }

    /// The configuration's `[limits]`, when it records them.
    pub fn limits(&self) -> Option<LimitsConfig> {
        section(self.config.as_ref()?, "limits")
    }

    /// The configuration's estimator (`sensors.estimator`), when it records one.
    pub fn estimator_kind(&self) -> Option<EstimatorKind> {
        let sensors = self.config.as_ref()?.get("sensors")?;
        EstimatorKind::deserialize(sensors.get("estimator")?).ok()
    }
}

/// One section of a configuration document, read as its type (`None` when absent or
/// of another shape).
fn section<T: DeserializeOwned>(config: &Value, key: &str) -> Option<T> {
    T::deserialize(config.get(key)?).ok()
}

/// A change of the safety mode (kind `mode`), in the tick that made it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModeEvent {
    /// The tick.
    pub tick: u64,
    /// The mode before it.
    pub from: ModeKind,
    /// The mode after it.
    pub to: ModeKind,
    /// Into the safe state: why, as a kind.
    pub reason_kind: Option<SafeReasonKind>,
    /// Into the safe state: why, as a sentence with the values.
    pub reason: Option<String>,
}

impl ModeEvent {
    /// The event of a change from `from` to `to` in `tick`.
    pub fn new(tick: u64, from: Mode, to: Mode) -> Self {
        Self {
            tick,
            from: from.kind(),
            to: to.kind(),
            reason_kind: to.safe_reason().map(|r| r.kind()),
            reason: to.safe_reason().map(|r| r.to_string()),
        }
    }

    /// Every mode event of `log` that reads, with its stamp, in order.
    pub fn all(log: &LogContents) -> Vec<(u64, Self)> {
        all(log, "mode")
    }
}

impl LogEvent for ModeEvent {
    fn kind(&self) -> &'static str {
        "mode"
    }

    fn level(&self) -> EventLevel {
        if self.to == ModeKind::Safe {
            EventLevel::Warning
        } else {
            EventLevel::Info
        }
    }
}

/// An operator's arm or disarm request and what the controller made of it, in the
/// tick that handled it: kind `request` when it was accepted, `refusal` when not.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RequestEvent {
    /// The tick.
    pub tick: u64,
    /// What was asked.
    pub action: ArmAction,
    /// What became of it.
    pub result: RequestResult,
    /// Refused because the estimator had not converged: its gyro bias's and current
    /// offset's standard deviations then, deg/s and A.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub not_converged: Option<(f64, f64)>,
    /// Who asked: the user id the operators' socket saw (its peer credentials); absent
    /// in logs from before the socket.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub uid: Option<u32>,
    /// The asking process.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pid: Option<u32>,
}

impl RequestEvent {
    /// Every request and refusal of `log` that reads, with its stamp, in order.
    pub fn all(log: &LogContents) -> Vec<(u64, Self)> {
        let mut events: Vec<(u64, Self)> = all(log, "request");
        events.extend(all::<Self>(log, "refusal"));
        events.sort_by_key(|(stamp, e)| (*stamp, e.tick));
        events
    }
}

impl LogEvent for RequestEvent {
    fn kind(&self) -> &'static str {
        if self.result.is_refusal() {
            "refusal"
        } else {
            "request"
        }
    }

    fn level(&self) -> EventLevel {
        if self.result.is_refusal() {
            EventLevel::Warning
        } else {
            EventLevel::Info
        }
    }
}

/// A fault injected into the simulated bicycle (kind `fault`, on the simulator's
/// standard output).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FaultEvent {
    /// The fault's kind (`dropout`, `nan`, `freeze`, `kick`, `switch`, `exit`).
    pub kind: String,
    /// When it was due, s of simulated time.
    pub at_s: f64,
    /// What the bicycle was doing (`free`, `held`, `on_ground`).
    pub bicycle: String,
}

impl LogEvent for FaultEvent {
    fn kind(&self) -> &'static str {
        "fault"
    }

    fn level(&self) -> EventLevel {
        EventLevel::Error
    }
}

/// The daemon's shutdown (kind `shutdown`): its counters and the whole run's timing.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ShutdownEvent {
    /// Ticks run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ticks: Option<u64>,
    /// Deadlines skipped after overruns.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub missed_ticks: Option<u64>,
    /// Records the logger queue dropped.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dropped_records: Option<u64>,
    /// Mode changes the event queue dropped.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dropped_mode_changes: Option<u64>,
    /// Commands the transport refused to send.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub publish_errors: Option<u64>,
    /// The mode at the end.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub final_mode: Option<ModeKind>,
    /// What the log could not write.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub log_io: Option<Value>,
    /// The loop's timing over the whole run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub timing: Option<StatsRecord>,
    /// `controller = "mpc"`: the whole run's solve times (`null` for the DLQR).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mpc_timing: Option<Option<Percentiles>>,
    /// Whether the process counted its allocations.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub allocation_counting: Option<bool>,
    /// `/stats` records the queue dropped.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dropped_stats: Option<u64>,
    /// What the operator thread did.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub operator: Option<Value>,
    /// What the live view did (`null` when it did not run).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub live: Option<Value>,
    /// Why the daemon stopped before its loop, when it did.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    /// A replay's log.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub replay: Option<bool>,
    /// Fields this reader does not know, kept as written.
    #[serde(flatten)]
    pub other: Map<String, Value>,
}

impl LogEvent for ShutdownEvent {
    fn kind(&self) -> &'static str {
        "shutdown"
    }
}

impl ShutdownEvent {
    /// The first shutdown event of `log`, if it has one that reads.
    pub fn of(log: &LogContents) -> Option<Self> {
        first(log, "shutdown").and_then(Result::ok)
    }
}

/// Any event, read back.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// `startup`.
    Startup(Box<StartupEvent>),
    /// `mode`.
    Mode(ModeEvent),
    /// `request` or `refusal`.
    Request(RequestEvent),
    /// `fault`.
    Fault(FaultEvent),
    /// `shutdown`.
    Shutdown(Box<ShutdownEvent>),
    /// A kind this reader does not know, with its detail.
    Other {
        /// Its kind.
        kind: String,
        /// Its detail.
        detail: Value,
    },
}

impl Event {
    /// The event of kind `kind` whose detail is the JSON text `json`.
    ///
    /// # Errors
    /// A detail that is not JSON, or not of its kind's shape.
    pub fn decode(kind: &str, json: &str) -> Result<Self, serde_json::Error> {
        Ok(match kind {
            "startup" => Self::Startup(Box::new(serde_json::from_str(json)?)),
            "mode" => Self::Mode(serde_json::from_str(json)?),
            "request" | "refusal" => Self::Request(serde_json::from_str(json)?),
            "fault" => Self::Fault(serde_json::from_str(json)?),
            "shutdown" => Self::Shutdown(Box::new(serde_json::from_str(json)?)),
            _ => Self::Other {
                kind: kind.to_owned(),
                detail: serde_json::from_str(json)?,
            },
        })
    }

    /// Its kind.
    pub fn kind(&self) -> &str {
        match self {
            Self::Startup(e) => e.kind(),
            Self::Mode(e) => e.kind(),
            Self::Request(e) => e.kind(),
            Self::Fault(e) => e.kind(),
            Self::Shutdown(e) => e.kind(),
            Self::Other { kind, .. } => kind,
        }
    }

    /// Its level.
    pub fn level(&self) -> EventLevel {
        match self {
            Self::Startup(e) => e.level(),
            Self::Mode(e) => e.level(),
            Self::Request(e) => e.level(),
            Self::Fault(e) => e.level(),
            Self::Shutdown(e) => e.level(),
            Self::Other { .. } => EventLevel::Info,
        }
    }
}

/// The first event of `kind` in `log`, read as `E`.
fn first<E: DeserializeOwned>(
    log: &LogContents,
    kind: &str,
) -> Option<Result<E, serde_json::Error>> {
    let event = log.events.iter().find(|e| e.kind == kind)?;
    Some(serde_json::from_str(&event.json))
}

/// Every event of `kind` in `log` that reads as `E`, with its stamp.
fn all<E: DeserializeOwned>(log: &LogContents, kind: &str) -> Vec<(u64, E)> {
    log.events
        .iter()
        .filter(|e| e.kind == kind)
        .filter_map(|e| Some((e.stamp_ns, serde_json::from_str(&e.json).ok()?)))
        .collect()
}

/// The first start-up event of `log` read as its type, or why it cannot be.
///
/// # Errors
/// The log has no start-up event, or its detail does not read (the error's text).
pub fn startup_of(log: &LogContents) -> Result<StartupEvent, String> {
    match first(log, "startup") {
        None => Err("the log has no start-up event".to_owned()),
        Some(Err(e)) => Err(format!("its start-up event does not read: {e}")),
        Some(Ok(event)) => Ok(event),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::safety::SafeReason;

    /// A mode event reads back as written, and its JSON has the names the old untyped
    /// event had (so that logs written before the types read).
    #[test]
    fn a_mode_event_keeps_its_shape() {
        let event = ModeEvent::new(
            12,
            Mode::Balancing,
            Mode::Safe(SafeReason::RollLimit { roll_rad: 0.3 }),
        );
        let json = serde_json::to_value(&event).expect("json");
        assert_eq!(json["from"], "balancing");
        assert_eq!(json["to"], "safe");
        assert_eq!(json["reason_kind"], "roll_limit");
        assert_eq!(json["tick"], 12);
        assert_eq!(event.level(), EventLevel::Warning);
        let back = Event::decode("mode", &json.to_string()).expect("decodes");
        assert_eq!(back, Event::Mode(event));
        let old =
            r#"{"tick":3,"from":"waiting","to":"balancing","reason_kind":null,"reason":null}"#;
        let Event::Mode(old) = Event::decode("mode", old).expect("an old event") else {
            panic!("a mode event");
        };
        assert_eq!(
            (old.from, old.to, old.level()),
            (ModeKind::Waiting, ModeKind::Balancing, EventLevel::Info)
        );
    }

    /// Accepted requests and refusals are two kinds of one type.
    #[test]
    fn a_refusal_is_its_own_kind() {
        let refused = RequestEvent {
            tick: 4,
            action: ArmAction::Arm,
            result: RequestResult::RefusedFault,
            not_converged: None,
            uid: Some(1001),
            pid: Some(4242),
        };
        assert_eq!(
            (refused.kind(), refused.level()),
            ("refusal", EventLevel::Warning)
        );
        let accepted = RequestEvent {
            result: RequestResult::Accepted,
            ..refused
        };
        assert_eq!(
            (accepted.kind(), accepted.level()),
            ("request", EventLevel::Info)
        );
        // A refusal for the estimator carries its sigmas, and reads back.
        let waiting = RequestEvent {
            result: RequestResult::RefusedNotConverged,
            not_converged: Some((0.18, 0.004)),
            ..refused
        };
        let json = serde_json::to_string(&waiting).expect("json");
        assert_eq!(
            Event::decode("refusal", &json).expect("decodes"),
            Event::Request(waiting)
        );
        let json = serde_json::to_string(&accepted).expect("json");
        assert!(!json.contains("not_converged"), "{json}");
        assert!(json.contains(r#""uid":1001"#), "{json}");
        // A request of a log from before the socket reads, without a uid.
        let old = r#"{"tick":4,"action":"arm","result":"accepted"}"#;
        match Event::decode("request", old).expect("decodes") {
            Event::Request(e) => assert_eq!((e.uid, e.pid), (None, None)),
            other => panic!("{other:?}"),
        }
        assert_eq!(
            Event::decode("request", &json).expect("decodes"),
            Event::Request(accepted)
        );
    }

    /// A start-up event of an older writer (fields missing) and of a newer one (fields
    /// unknown here) both read; the unknown ones are kept.
    #[test]
    fn a_startup_event_reads_old_and_new_logs() {
        let old = r#"{"config_file":"x.toml","period_ns":10000000,"pid":7}"#;
        let Event::Startup(event) = Event::decode("startup", old).expect("reads") else {
            panic!("a start-up event");
        };
        assert_eq!(event.period_ns, Some(10_000_000));
        assert_eq!(event.controller, None);
        let newer = r#"{"pid":7,"a_field_from_the_future":[1,2]}"#;
        let Event::Startup(event) = Event::decode("startup", newer).expect("reads") else {
            panic!("a start-up event");
        };
        assert_eq!(
            event.other["a_field_from_the_future"],
            serde_json::json!([1, 2])
        );
        let again = serde_json::to_value(&*event).expect("json");
        assert_eq!(again["a_field_from_the_future"], serde_json::json!([1, 2]));
        assert_eq!(
            Event::decode("something_else", "{\"a\":1}")
                .map(|e| e.kind().to_owned())
                .ok(),
            Some("something_else".to_owned())
        );
    }
}
