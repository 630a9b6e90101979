//! Who ran what, when: the run's identity from its start-up event (and its shutdown
//! event's final mode), as rows of `(what, value)`.

use serde_json::Value;

use crate::run::{Run, scalar};

/// Not in the log: said so rather than left blank.
const NOT_RECORDED: &str = "not recorded";

/// The identity rows of a run, in page order. Every row is there for every run, so
/// that two runs line up in one table.
pub fn identity(run: &Run) -> Vec<(String, String)> {
    let s = &run.startup;
    let text = |v: &Value| scalar(v).unwrap_or_else(|| NOT_RECORDED.to_owned());
    let preset = scalar(&s["synthesis"]["preset"])
        .or_else(|| scalar(&s["preset"]["name"]))
        .unwrap_or_else(|| NOT_RECORDED.to_owned());
    let gains = run.params.as_ref().map_or_else(
        || NOT_RECORDED.to_owned(),
        |p| {
            let entries: Vec<String> = p.gains.iter().map(|g| format!("{g:.4}")).collect();
            format!("K = [{}]", entries.join(", "))
        },
    );
    let realtime = &s["realtime"];
    let realtime = if realtime.is_object() {
        format!(
            "SCHED_FIFO {}, mlockall {}, pinned {}",
            text(&realtime["sched_fifo"]),
            text(&realtime["mlocked"]),
            text(&realtime["pinned"])
        )
    } else {
        NOT_RECORDED.to_owned()
    };
    let rate = if s["period_ns"].is_u64() {
        format!("{:.1} Hz", 1.0 / run.period_s)
    } else if run.t_s.len() > 1 {
        format!("{:.1} Hz (from the ticks' spacing)", 1.0 / run.period_s)
    } else {
        NOT_RECORDED.to_owned()
    };
    let mut sensor_mode = text(&s["sensor_mode"]);
    if let Some(estimator) = scalar(&s["config"]["sensors"]["estimator"]) {
        sensor_mode.push_str(&format!(" (estimator: {estimator})"));
    }
    vec![
        ("log".into(), run.path.clone()),
        ("when".into(), text(&s["wall_clock_start"]["utc"])),
        ("host".into(), text(&s["host"])),
        ("version".into(), text(&s["version"])),
        ("preset".into(), preset),
        ("config file".into(), text(&s["config_file"])),
        ("sensor mode".into(), sensor_mode),
        ("rate".into(), rate),
        (
            "duration".into(),
            format!("{:.2} s, {} ticks", run.duration_s(), run.t_s.len()),
        ),
        ("gains".into(), gains),
        ("real time".into(), realtime),
        (
            "replay of".into(),
            scalar(&s["replay_of"]).unwrap_or_else(|| "-".to_owned()),
        ),
        ("final mode".into(), text(&run.shutdown["final_mode"])),
        ("pid".into(), text(&s["pid"])),
        ("read".into(), run.contents.recovery.to_string()),
    ]
}

/// The start-up event's configuration, pretty-printed (`None` without one).
pub fn config_json(run: &Run) -> Option<String> {
    let config = &run.startup["config"];
    (!config.is_null()).then(|| serde_json::to_string_pretty(config).unwrap_or_default())
}
