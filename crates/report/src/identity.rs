//! Who ran what, when: the run's identity from its start-up event (and its shutdown
//! event's final mode), as rows of `(what, value)`.

use crate::run::Run;

/// Not in the log: said so rather than left blank.
const NOT_RECORDED: &str = "not recorded";

/// The identity rows of a run, in page order. Every row is there for every run, so
/// that two runs line up in one table.
pub fn identity(run: &Run) -> Vec<(String, String)> {
    let startup = run.startup.clone().unwrap_or_default();
    let recorded = |v: Option<String>| v.unwrap_or_else(|| NOT_RECORDED.to_owned());
    let gains = run.params.as_ref().map_or_else(
        || NOT_RECORDED.to_owned(),
        |p| {
            let entries: Vec<String> = p.gains.iter().map(|g| format!("{g:.4}")).collect();
            format!("K = [{}]", entries.join(", "))
        },
    );
    let realtime = startup.realtime.as_ref().map(|r| {
        format!(
            "SCHED_FIFO {}, mlockall {}, pinned {}",
            r.sched_fifo, r.mlocked, r.pinned
        )
    });
    let rate = if startup.period_ns.is_some() {
        format!("{:.1} Hz", 1.0 / run.period_s)
    } else if run.t_s.len() > 1 {
        format!("{:.1} Hz (from the ticks' spacing)", 1.0 / run.period_s)
    } else {
        NOT_RECORDED.to_owned()
    };
    let mut sensor_mode = recorded(startup.sensor_mode.map(|m| m.name().to_owned()));
    if let Some(estimator) = startup.estimator_kind() {
        sensor_mode.push_str(&format!(" (estimator: {})", estimator.name()));
    }
    let final_mode = run
        .shutdown
        .as_ref()
        .and_then(|s| s.final_mode)
        .map(|m| m.name().to_owned());
    vec![
        ("log".into(), run.path.clone()),
        (
            "when".into(),
            recorded(startup.wall_clock_start.as_ref().map(|c| c.utc.clone())),
        ),
        ("host".into(), recorded(startup.host.clone())),
        ("version".into(), recorded(startup.version.clone())),
        ("preset".into(), recorded(startup.preset_name())),
        ("config file".into(), recorded(startup.config_file.clone())),
        ("sensor mode".into(), sensor_mode),
        ("rate".into(), rate),
        (
            "duration".into(),
            format!("{:.2} s, {} ticks", run.duration_s(), run.t_s.len()),
        ),
        ("gains".into(), gains),
        ("real time".into(), recorded(realtime)),
        (
            "replay of".into(),
            startup.replay_of.clone().unwrap_or_else(|| "-".to_owned()),
        ),
        ("final mode".into(), recorded(final_mode)),
        ("pid".into(), recorded(startup.pid.map(|p| p.to_string()))),
        ("read".into(), run.contents.recovery.to_string()),
    ]
}

/// The start-up event's configuration, pretty-printed (`None` without one).
pub fn config_json(run: &Run) -> Option<String> {
    let config = run.startup.as_ref()?.config.as_ref()?;
    Some(serde_json::to_string_pretty(config).unwrap_or_default())
}
