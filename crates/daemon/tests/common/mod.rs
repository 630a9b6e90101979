//! Helpers of the process tests: run the real `standstilld` binary, read its log.
#![allow(dead_code)]

pub mod foxglove_client;

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output};
use std::sync::mpsc::Receiver;
use std::time::{Duration, Instant};

use standstill_controller::contract::SensorSample;
use standstill_controller::{Replay, logged_inputs, logged_params};
use standstill_log::{ChannelColumns, LogContents};

/// The binary under test.
pub const BIN: &str = env!("CARGO_BIN_EXE_standstilld");

/// The simulator's JSON events (its standard output, which `sim` must have piped), on
/// a channel.
pub fn sim_events(sim: &mut Child) -> Receiver<serde_json::Value> {
    let stdout = sim.stdout.take().expect("sim stdout");
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            if let Ok(v) = serde_json::from_str(&line)
                && tx.send(v).is_err()
            {
                break;
            }
        }
    });
    rx
}

/// Whether the simulator's event named `name` comes within `timeout`.
pub fn wait_for_sim_event(
    events: &Receiver<serde_json::Value>,
    name: &str,
    timeout: Duration,
) -> bool {
    let start = Instant::now();
    while start.elapsed() < timeout {
        if let Ok(event) = events.recv_timeout(Duration::from_millis(100))
            && event["event"] == name
        {
            return true;
        }
    }
    false
}

/// A fresh directory for one test's files.
pub fn scratch_dir(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("standstilld-test-{test}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create a scratch dir");
    dir
}

/// Runs `standstilld demo` with `args`; returns the process output and the parsed
/// JSON summary.
pub fn run_demo(log: &Path, args: &[&str]) -> (Output, serde_json::Value) {
    let output = Command::new(BIN)
        .arg("demo")
        .arg("--json")
        .arg("--log")
        .arg(log)
        .args(args)
        .output()
        .expect("start standstilld demo");
    let stdout = String::from_utf8_lossy(&output.stdout);
    let summary = serde_json::from_str(stdout.trim()).unwrap_or_else(|e| {
        panic!(
            "demo printed no JSON summary ({e}); status {}; stdout {stdout}; stderr {}",
            output.status,
            String::from_utf8_lossy(&output.stderr)
        )
    });
    (output, summary)
}

/// Arms the daemon on `prefix` as a person would (`standstilld arm`), retrying while it
/// is not up yet or has no sample yet; panics after 20 s with its last answer.
pub fn arm(prefix: &str) {
    let start = std::time::Instant::now();
    let mut last = String::new();
    while start.elapsed() < std::time::Duration::from_secs(20) {
        let output = Command::new(BIN)
            .args(["arm", "--prefix", prefix, "--timeout-ms", "300"])
            .output()
            .expect("start standstilld arm");
        if output.status.success() {
            return;
        }
        last = format!(
            "{} {}",
            String::from_utf8_lossy(&output.stdout),
            String::from_utf8_lossy(&output.stderr)
        );
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    panic!("could not arm the daemon on {prefix}: {last}");
}

/// The status of the daemon on `prefix` (`standstilld status --json`), or `None` while
/// no daemon answers there.
pub fn daemon_status(prefix: &str) -> Option<serde_json::Value> {
    let output = Command::new(BIN)
        .args([
            "status",
            "--json",
            "--prefix",
            prefix,
            "--timeout-ms",
            "500",
        ])
        .output()
        .expect("start standstilld status");
    if !output.status.success() {
        return None;
    }
    serde_json::from_slice(&output.stdout).ok()
}

/// Polls the status of the daemon on `prefix` until `done` holds of it, and returns
/// that status; panics after `within` naming `what` and the last status.
///
/// The conditions read the daemon's own counts (its `tick`, at the loop's rate, with
/// the skipped deadlines included), so a test waits for "1.5 s of the loop" rather
/// than sleeping 1.5 s of its own and hoping the daemon was running meanwhile;
/// `within` only bounds a daemon that never gets there.
pub fn wait_for_status(
    prefix: &str,
    within: std::time::Duration,
    what: &str,
    done: impl Fn(&serde_json::Value) -> bool,
) -> serde_json::Value {
    let start = std::time::Instant::now();
    let mut last = None;
    while start.elapsed() < within {
        if let Some(status) = daemon_status(prefix) {
            if done(&status) {
                return status;
            }
            last = Some(status);
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    panic!("the daemon on {prefix}: not {what} within {within:?}; last status {last:?}");
}

/// Waits until the daemon on `prefix` has balanced `ticks` more of its own ticks
/// (counted from its status now), panicking as soon as a status shows a fault.
pub fn wait_for_balancing_ticks(prefix: &str, ticks: u64) {
    let from = status_tick(&daemon_status(prefix).expect("the daemon answers"));
    wait_for_status(
        prefix,
        std::time::Duration::from_secs(20),
        &format!("balancing for {ticks} ticks"),
        |s| {
            assert_eq!(s["faults"], 0, "the daemon went safe: {s}");
            s["mode"] == "balancing" && status_tick(s) > from + ticks
        },
    );
}

/// The `tick` of a status.
pub fn status_tick(status: &serde_json::Value) -> u64 {
    status["tick"]
        .as_u64()
        .unwrap_or_else(|| panic!("no tick in {status}"))
}

/// Whether a status says the daemon has had a sample from the simulated driver (its
/// flags carry the driver's `STATUS_SIMULATED`).
pub fn has_sim_sample(status: &serde_json::Value) -> bool {
    status["driver_flags"]
        .as_u64()
        .is_some_and(|f| f & u64::from(standstill_controller::contract::STATUS_SIMULATED) != 0)
}

/// Seconds of log time between two records of a channel, from their `/timing`
/// deadlines (the loop's own `CLOCK_MONOTONIC` stamps).
pub fn log_seconds(log: &LogContents, from: usize, to: usize) -> f64 {
    let deadlines = ints(channel(log, "/timing"), "deadline_ns");
    (deadlines[to] as f64 - deadlines[from] as f64) * 1e-9
}

/// A column of a channel, or a panic naming it.
pub fn floats<'a>(c: &'a ChannelColumns, name: &str) -> &'a [f64] {
    c.fields
        .get(name)
        .unwrap_or_else(|| panic!("no field {name}"))
}

/// An integer column of a channel, or a panic naming it.
pub fn ints<'a>(c: &'a ChannelColumns, name: &str) -> &'a [u64] {
    c.integers
        .get(name)
        .unwrap_or_else(|| panic!("no field {name}"))
}

/// Each tick's time, ns: the deadline it slept to plus how late it woke, both on
/// `/timing` (the command's stamp is later by the time the tick took to form it).
pub fn tick_times_ns(log: &LogContents) -> Vec<u64> {
    let timing = channel(log, "/timing");
    ints(timing, "deadline_ns")
        .iter()
        .zip(ints(timing, "wake_latency_ns"))
        .map(|(deadline, late)| deadline + late)
        .collect()
}

/// The channel `name` of a log.
pub fn channel<'a>(log: &'a LogContents, name: &str) -> &'a ChannelColumns {
    log.channels
        .get(name)
        .unwrap_or_else(|| panic!("no channel {name}"))
}

/// The sensor samples of a log, one per tick, as the loop saw them.
pub fn samples(log: &LogContents) -> Vec<SensorSample> {
    logged_inputs(log)
        .expect("the log has every channel a replay needs")
        .into_iter()
        .map(|(sample, _)| sample)
        .collect()
}

/// The controller mode of every tick (0 waiting, 1 balancing, 2 safe).
pub fn modes(log: &LogContents) -> Vec<u64> {
    ints(channel(log, "/controller"), "mode").to_vec()
}

/// The `mode` events of the log as JSON.
pub fn mode_events(log: &LogContents) -> Vec<serde_json::Value> {
    log.events
        .iter()
        .filter(|e| e.kind == "mode")
        .filter_map(|e| serde_json::from_str(&e.json).ok())
        .collect()
}

/// Feeds the log's samples through the controller step with the parameters the log
/// records (its start-up event), as `standstill_controller::replay` does.
pub fn replay(log: &LogContents) -> Replay {
    let params = logged_params(log).expect("the log records its controller");
    standstill_controller::replay(log, &params).expect("the log replays")
}

/// Checks the safe transition of a fault: the oracle tick (computed from the logged
/// samples by the test) is the first tick in the safe mode, the tick before it was
/// balancing, its command is zero volts with the motor off, and an event names the
/// reason at that tick.
pub fn assert_safe_at(log: &LogContents, oracle_index: usize, reason_kind: &str) {
    let modes = modes(log);
    let ticks = ints(channel(log, "/controller"), "tick");
    let first_safe = modes.iter().position(|&m| m == 2);
    assert_eq!(
        first_safe,
        Some(oracle_index),
        "the safe state must start in the tick the condition is visible (tick {})",
        ticks[oracle_index]
    );
    assert_eq!(modes[oracle_index - 1], 1, "balancing before the fault");
    let command = channel(log, "/command");
    assert_eq!(floats(command, "voltage_v")[oracle_index], 0.0);
    assert_eq!(ints(command, "mode")[oracle_index], 0);
    let events = mode_events(log);
    let event = events
        .iter()
        .find(|e| e["to"] == "safe")
        .unwrap_or_else(|| panic!("no safe transition event in {events:?}"));
    assert_eq!(event["reason_kind"], reason_kind, "{event}");
    assert_eq!(event["tick"].as_u64(), Some(ticks[oracle_index]), "{event}");
    assert!(event["reason"].as_str().is_some_and(|r| !r.is_empty()));
}

/// Runs `program` with `args`, panics with its output unless it succeeds, and returns
/// its standard output.
pub fn run_checked(program: &str, args: &[&str]) -> String {
    let output = Command::new(program)
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("{program}: {e}"));
    assert!(
        output.status.success(),
        "{program} {args:?}: {}{}",
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8_lossy(&output.stdout).into_owned()
}

/// The JSON detail of the log's first event of `kind`.
pub fn event_detail(log: &LogContents, kind: &str) -> serde_json::Value {
    let event = log
        .events
        .iter()
        .find(|e| e.kind == kind)
        .unwrap_or_else(|| panic!("no {kind} event"));
    serde_json::from_str(&event.json).expect("JSON detail")
}
