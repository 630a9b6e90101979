//! `standstilld replay` on a real demo log: through the log's own controller every
//! command comes back bit for bit; through another configuration the commands differ,
//! and the log written of that replay replays bit for bit in turn.

mod common;

use std::path::Path;
use std::process::Command;

use common::*;
use standstill_log::read_log;

/// Runs `standstilld replay ARGS --json`; returns the exit code and the report.
fn replay(args: &[&str]) -> (Option<i32>, serde_json::Value) {
    let output = Command::new(BIN)
        .arg("replay")
        .args(args)
        .arg("--json")
        .output()
        .expect("start standstilld replay");
    let stdout = String::from_utf8_lossy(&output.stdout);
    let report = serde_json::from_str(stdout.trim()).unwrap_or_else(|e| {
        panic!(
            "replay printed no JSON report ({e}); stdout {stdout}; stderr {}",
            String::from_utf8_lossy(&output.stderr)
        )
    });
    (output.status.code(), report)
}

fn path(p: &Path) -> &str {
    p.to_str().expect("a UTF-8 scratch path")
}

#[test]
fn a_demo_log_replays_bit_for_bit_and_through_another_controller() {
    let dir = scratch_dir("replay");
    let log_path = dir.join("demo.mcap");
    let (output, summary) = run_demo(&log_path, &["--duration", "6"]);
    assert!(output.status.success(), "demo failed: {summary}");
    let ticks = summary["ticks"].as_u64().expect("ticks");

    // Its own controller: every command, bit for bit, exit 0.
    let (code, report) = replay(&[path(&log_path)]);
    assert_eq!(code, Some(0), "{report}");
    assert_eq!(report["controller"], "log");
    assert_eq!(report["ticks"].as_u64(), Some(ticks));
    assert_eq!(report["mismatches"], 0, "{report}");
    assert_eq!(report["max_voltage_difference_v"], 0.0);

    // The paper's weights on the same samples: other commands, reported, exit 0.
    let paper = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../deploy/standstilld-paper-weights.toml"
    );
    let new_log = dir.join("paper.mcap");
    let (code, report) = replay(&[path(&log_path), "--config", paper, "--out", path(&new_log)]);
    assert_eq!(code, Some(0), "{report}");
    assert!(
        report["mismatches"].as_u64().is_some_and(|m| m > 0),
        "{report}"
    );
    assert!(
        report["max_voltage_difference_v"]
            .as_f64()
            .is_some_and(|d| d > 0.1),
        "{report}"
    );

    // The written log: the logged samples and timing, the other controller's commands,
    // and that controller in its start-up event, so that it replays bit for bit.
    let original = read_log(&log_path).expect("demo log");
    let written = read_log(&new_log).expect("replay log");
    assert!(written.recovery.complete, "{}", written.recovery);
    for (channel_name, field) in [
        ("/sensor", "roll_rate_rad_s"),
        ("/sensor", "motor_current_a"),
    ] {
        let a = floats(channel(&original, channel_name), field);
        let b = floats(channel(&written, channel_name), field);
        assert!(a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits()));
        assert_eq!(a.len(), b.len());
    }
    assert_eq!(
        ints(channel(&original, "/timing"), "deadline_ns"),
        ints(channel(&written, "/timing"), "deadline_ns")
    );
    // Its start-up event says when, where and on which bicycle the ride ran, as the
    // source's does (a report of the replay has its time of day), and what replayed it.
    let startup = |log: &standstill_log::LogContents| -> serde_json::Value {
        let event = log
            .events
            .iter()
            .find(|e| e.kind == "startup")
            .expect("a startup event");
        serde_json::from_str(&event.json).expect("JSON detail")
    };
    let (source_startup, replay_startup) = (startup(&original), startup(&written));
    for key in ["wall_clock_start", "host", "preset", "period_ns"] {
        assert!(
            !source_startup[key].is_null(),
            "the demo's startup lacks {key}"
        );
        assert_eq!(replay_startup[key], source_startup[key], "{key}");
    }
    assert_eq!(replay_startup["replay_of"], path(&log_path));
    assert_eq!(replay_startup["config_file"], paper);
    let (code, again) = replay(&[path(&new_log)]);
    assert_eq!(code, Some(0), "{again}");
    assert_eq!(again["mismatches"], 0, "{again}");
    assert_eq!(again["ticks"].as_u64(), Some(ticks));
    // ... and replayed through the demo's controller instead, it shows the difference.
    let default = concat!(env!("CARGO_MANIFEST_DIR"), "/../../deploy/standstilld.toml");
    let (code, back) = replay(&[path(&new_log), "--config", default]);
    assert_eq!(code, Some(0), "{back}");
    assert_eq!(back["mismatches"], report["mismatches"], "{back}");

    // A log that is not there is a run-time error (exit 1), never a pass.
    let missing = Command::new(BIN)
        .arg("replay")
        .arg(dir.join("missing.mcap"))
        .output()
        .expect("start standstilld replay");
    assert_eq!(missing.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&missing.stderr).contains("missing.mcap"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_raw_demo_log_reestimates_bit_for_bit_and_through_another_estimator() {
    let dir = scratch_dir("reestimate");
    let log_path = dir.join("demo.mcap");
    let (output, summary) = run_demo(&log_path, &["--duration", "3", "--kick", "5"]);
    assert!(output.status.success(), "demo failed: {summary}");
    let ticks = summary["ticks"].as_u64().expect("ticks");

    // The log holds every raw sample the estimator was given, in its tick: ten a tick
    // at 1 kHz, more in the first (the driver's backlog).
    let log = read_log(&log_path).expect("demo log");
    let samples = channel(&log, "/raw_samples").len() as u64;
    let used: u64 = ints(channel(&log, "/estimate"), "samples").iter().sum();
    assert!(
        samples >= used && samples > 5 * ticks,
        "{samples} samples, {used} used"
    );

    // Its own estimator: every estimate, bit for bit, exit 0.
    let (code, report) = replay(&[path(&log_path), "--reestimate"]);
    assert_eq!(code, Some(0), "{report}");
    assert_eq!(report["estimator"], "log");
    assert_eq!(report["ticks"].as_u64(), Some(ticks));
    assert_eq!(report["mismatches"], 0, "{report}");
    assert_eq!(report["every_sample_logged"], true, "{report}");
    assert_eq!(report["max_roll_difference_rad"], 0.0, "{report}");

    // Another estimator (a model noise thirty times the default's): other estimates,
    // exit 4, as for any configuration that is not the log's.
    let other = dir.join("other.toml");
    std::fs::write(
        &other,
        "[sensors]\nmode = \"raw\"\nmodel_roll_acc_noise_rad_s2_rt_hz = 0.01\n",
    )
    .expect("write");
    let (code, report) = replay(&[path(&log_path), "--reestimate", "--config", path(&other)]);
    assert_eq!(code, Some(4), "{report}");
    assert_eq!(report["same_estimator"], false, "{report}");
    assert!(
        report["mismatches"].as_u64().is_some_and(|m| m > 0),
        "{report}"
    );
    // The demo's own configuration, given as a file, is the log's estimator: exit 0.
    let same = dir.join("same.toml");
    std::fs::write(&same, "[sensors]\nmode = \"raw\"\n").expect("write");
    let (code, report) = replay(&[path(&log_path), "--reestimate", "--config", path(&same)]);
    assert_eq!(code, Some(0), "{report}");
    assert_eq!(report["same_estimator"], true, "{report}");

    // An ideal-mode log has no raw samples: a clear error, never a pass.
    let ideal = dir.join("ideal.mcap");
    let (output, summary) = run_demo(&ideal, &["--duration", "2", "--ideal"]);
    assert!(output.status.success(), "demo failed: {summary}");
    let refused = Command::new(BIN)
        .args(["replay", "--reestimate", path(&ideal)])
        .output()
        .expect("start standstilld replay");
    assert!(!refused.status.success());
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(stderr.contains("estimator"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}
