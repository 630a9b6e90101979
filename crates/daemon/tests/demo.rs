//! The main job end to end: `standstilld demo` starts `sim` and `run` as two real
//! processes over iceoryx2, and the bicycle balances from a 10 deg/s push.

mod common;

use common::*;
use standstill_log::read_log;

#[test]
fn the_demo_balances_from_10_deg_s_and_logs_every_tick() {
    let dir = scratch_dir("demo");
    let log_path = dir.join("demo.mcap");
    let (output, summary) = run_demo(&log_path, &["--duration", "10", "--kick", "10"]);
    assert!(
        output.status.success(),
        "demo failed: {}; {summary}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert_eq!(summary["balanced"], true, "{summary}");
    // On raw sensors (the demo's default) the roll wobbles with the noise: the last
    // second's RMS, recomputed from the log below, is the criterion, not one tick.
    assert_eq!(summary["sensors"], "raw", "{summary}");
    // The driver is up before the daemon's first tick: nothing allocated in the loop.
    assert_eq!(summary["loop_allocations"], 0, "{summary}");
    assert_eq!(
        summary["faults"].as_array().map(Vec::len),
        Some(0),
        "{summary}"
    );

    // The log, read back independently of the demo's own summary.
    let log = read_log(&log_path).expect("the demo's log reads back");
    assert!(log.recovery.complete, "{}", log.recovery);
    let roll = floats(channel(&log, "/sensor"), "roll_rad");
    let last_second = &roll[roll.len().saturating_sub(100)..];
    let rms_deg = (last_second.iter().map(|r| r * r).sum::<f64>() / last_second.len() as f64)
        .sqrt()
        .to_degrees();
    assert!(
        rms_deg < standstill_daemon::offline::BALANCED_RMS_ROLL_DEG,
        "RMS roll over the last second {rms_deg} deg"
    );
    let summary_rms = summary["final_rms_roll_deg"].as_f64().unwrap_or(f64::NAN);
    assert!(
        (summary_rms - rms_deg).abs() < 0.05,
        "{summary_rms} vs {rms_deg}"
    );
    let timing = channel(&log, "/timing");
    let ticks = timing.len();
    assert_eq!(summary["ticks"].as_u64(), Some(ticks as u64));
    // The demo balanced for its 10 s after the release (the first balancing tick's
    // command), by the log's own stamps, however many ticks a loaded machine skipped.
    let released = modes(&log).iter().position(|&m| m == 1).expect("balancing");
    let balanced_s = log_seconds(&log, released, ticks - 1);
    assert!(balanced_s >= 9.9, "{balanced_s} s logged after the release");
    for name in ["/sensor", "/command", "/controller"] {
        assert_eq!(
            channel(&log, name).len(),
            ticks,
            "{name}: one record per tick"
        );
    }
    // None lost: the tick numbers cover the run, the gaps being exactly the ticks the
    // loop reported as skipped, and the queue dropped nothing.
    let tick = ints(timing, "tick");
    let missed = ints(timing, "missed_ticks");
    for i in 1..ticks {
        assert_eq!(tick[i], tick[i - 1] + 1 + missed[i], "tick {i}");
    }
    assert_eq!(ints(timing, "dropped_records").last(), Some(&0));
    assert_eq!(summary["dropped_records"].as_u64(), Some(0));

    // The last logged roll is the summary's final roll (one tick of it wobbles with the
    // noise, so the band above is on the last second's RMS), and the controller never
    // left balancing once it started.
    let roll = floats(channel(&log, "/sensor"), "roll_rad");
    let final_roll_deg = summary["final_roll_deg"].as_f64().unwrap_or(f64::NAN);
    assert!(
        (roll[ticks - 1].to_degrees() - final_roll_deg).abs() < 1e-9,
        "{} vs {final_roll_deg}",
        roll[ticks - 1].to_degrees()
    );
    let modes = modes(&log);
    let first_balancing = modes.iter().position(|&m| m == 1).expect("balancing");
    assert!(modes[first_balancing..].iter().all(|&m| m == 1));
    // The push is visible: the bicycle rolled well away from upright before it was
    // brought back.
    let peak_roll_deg = roll
        .iter()
        .map(|r| r.abs().to_degrees())
        .fold(0.0, f64::max);
    assert!(peak_roll_deg > 1.0, "peak roll {peak_roll_deg} deg");

    // The start-up event holds the gains; the shutdown event the counters.
    let startup = log
        .events
        .iter()
        .find(|e| e.kind == "startup")
        .expect("startup event");
    let startup: serde_json::Value = serde_json::from_str(&startup.json).expect("json");
    assert_eq!(
        startup["synthesis"]["gains"].as_array().map(Vec::len),
        Some(5)
    );
    assert!(
        startup["synthesis"]["spectral_radius"]
            .as_f64()
            .is_some_and(|r| r < 1.0)
    );
    assert!(log.events.iter().any(|e| e.kind == "shutdown"));

    // Replay: the logged samples through the pure step, with the parameters the log
    // records, give the logged commands, bit for bit.
    let command = channel(&log, "/command");
    let voltage = floats(command, "voltage_v");
    let mode = ints(command, "mode");
    let replayed = replay(&log);
    assert_eq!(replayed.voltage_v.len(), voltage.len());
    for (i, (v, m)) in replayed
        .voltage_v
        .iter()
        .zip(&replayed.command_mode)
        .enumerate()
    {
        assert_eq!(
            v.to_bits(),
            voltage[i].to_bits(),
            "tick {i}: {v} vs {}",
            voltage[i]
        );
        assert_eq!(u64::from(*m), mode[i], "tick {i}");
    }
    assert_eq!(replayed.mismatches, 0);
    // The recorded gains are the ones the default configuration synthesizes.
    let loaded = standstill_controller::config::Config::load(None).expect("default config");
    let synthesized = standstill_controller::gains::synthesize(&loaded).expect("gains");
    let logged = standstill_controller::logged_params(&log).expect("logged params");
    assert_eq!(logged.gains, synthesized.gains);
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--log DIR` on an existing directory: each run writes a new file in it, named as
/// `run` names the files of its log directory, and says which; the directory stays a
/// directory, so the next run works too.
#[test]
fn the_demo_writes_a_new_log_in_a_directory_each_run() {
    use standstill_daemon::log_files::{FILE_PREFIX, FILE_SUFFIX};
    let dir = scratch_dir("demo-dir");
    let logs = dir.join("logs");
    std::fs::create_dir_all(&logs).expect("create the log directory");
    let mut written = Vec::new();
    for run in 0..2 {
        let (output, summary) = run_demo(&logs, &["--ideal", "--duration", "2"]);
        assert!(
            output.status.success(),
            "run {run} failed: {}; {summary}",
            String::from_utf8_lossy(&output.stderr)
        );
        assert!(
            logs.is_dir(),
            "run {run}: {} is no directory",
            logs.display()
        );
        let path = std::path::PathBuf::from(summary["log"].as_str().expect("the log's path"));
        assert_eq!(path.parent(), Some(logs.as_path()), "{summary}");
        let name = path
            .file_name()
            .expect("a file name")
            .to_string_lossy()
            .into_owned();
        assert!(
            name.starts_with(FILE_PREFIX) && name.ends_with(FILE_SUFFIX),
            "{name}"
        );
        let log = read_log(&path).expect("the run's log reads back");
        assert!(log.recovery.complete, "{}", log.recovery);
        assert_eq!(
            summary["ticks"].as_u64(),
            Some(channel(&log, "/timing").len() as u64),
            "{summary}"
        );
        written.push(path);
    }
    assert_ne!(written[0], written[1]);
    let mut in_dir: Vec<std::path::PathBuf> = std::fs::read_dir(&logs)
        .expect("read the log directory")
        .map(|e| e.expect("an entry").path())
        .collect();
    in_dir.sort();
    written.sort();
    assert_eq!(
        in_dir, written,
        "the directory holds the two logs, and only them"
    );
    assert!(in_dir.iter().all(|p| p.is_file()));
    // Nothing was moved aside next to the directory.
    let beside: Vec<_> = std::fs::read_dir(&dir)
        .expect("read the scratch directory")
        .map(|e| e.expect("an entry").file_name())
        .collect();
    assert_eq!(beside, [std::ffi::OsString::from("logs")]);
    let _ = std::fs::remove_dir_all(&dir);
}
