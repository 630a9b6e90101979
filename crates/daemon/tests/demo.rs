//! The main job end to end: `standstilld demo` starts `sim` and `run` as two real
//! processes over iceoryx2, and the bicycle balances from a 10 deg/s push.

mod common;

use common::*;
use standstill_log::{LogContents, read_log};

/// A number of the summary, or a panic naming it.
fn number(summary: &serde_json::Value, path: &[&str]) -> f64 {
    let mut value = summary;
    for key in path {
        value = &value[*key];
    }
    value
        .as_f64()
        .unwrap_or_else(|| panic!("no number at {path:?} in {summary}"))
}

/// Whether `a` and `b` agree to a relative `1e-9` (both near zero: to `1e-15`).
fn same(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs()) + 1e-15
}

/// The simulator's truth in the summary: present, from its clean stop, as of the end of
/// the log (the newest command it received: the daemon's last tick's, or the command
/// that switched the motor off after it), and the summary's rolls are its rolls.
fn assert_the_rolls_are_the_truth(summary: &serde_json::Value, log: &LogContents) {
    assert_eq!(summary["roll_source"], "simulator", "{summary}");
    let truth = &summary["truth"];
    assert_eq!(truth["at_stop"], true, "{summary}");
    assert_eq!(truth["fell"], false, "{summary}");
    assert_eq!(truth["falls"], 0, "{summary}");
    for (field, in_truth) in [
        ("peak_roll_deg", "peak_roll_deg"),
        ("final_roll_deg", "final_roll_deg"),
        ("final_rms_roll_deg", "rms_roll_last_second_deg"),
    ] {
        assert_eq!(
            number(summary, &[field]),
            number(truth, &[in_truth]),
            "{field}: {summary}"
        );
    }
    assert!(number(truth, &["rms_window_s"]) > 0.999, "{summary}");
    // The command stamps are the daemon's clock, the truth's the simulator's: the same
    // CLOCK_MONOTONIC. The simulator read its clock just before it took the command, so
    // a few microseconds before that command's stamp at most; a loaded machine may
    // delay the off command after the last tick, hence the generous upper bound.
    let stamps = ints(channel(log, "/command"), "stamp_ns");
    let last_ns = *stamps.last().expect("commands") as f64;
    let as_of_ns = number(truth, &["as_of_ns"]);
    assert!(
        as_of_ns >= last_ns - 10e6 && as_of_ns <= last_ns + 2e9,
        "the truth is as of {as_of_ns}, the last logged command {last_ns}"
    );
}

/// The summary's command at rest against the log's own `/command` records from the
/// window's start on, computed here; the window starts 2 s after the release (the
/// first balancing tick's command released the bicycle).
fn assert_the_command_at_rest(summary: &serde_json::Value, log: &LogContents) {
    let rest = &summary["command_at_rest"];
    let from_ns = rest["from_stamp_ns"]
        .as_u64()
        .unwrap_or_else(|| panic!("no command at rest in {summary}"));
    let command = channel(log, "/command");
    let stamps = ints(command, "stamp_ns");
    let first_balancing = modes(log).iter().position(|&m| m == 1).expect("balancing");
    let released_ns = stamps[first_balancing] as f64;
    assert!(
        (from_ns as f64) >= released_ns + 2e9 - 10e6 && (from_ns as f64) <= released_ns + 2.5e9,
        "the window starts at {from_ns}, the first balancing command at {released_ns}"
    );
    let v: Vec<f64> = stamps
        .iter()
        .zip(floats(command, "voltage_v"))
        .filter(|&(&stamp, _)| stamp >= from_ns)
        .map(|(_, &v)| v)
        .collect();
    assert!(v.len() > 50, "{} commands at rest", v.len());
    assert_eq!(rest["commands"].as_u64(), Some(v.len() as u64), "{summary}");
    let n = v.len() as f64;
    let rms = (v.iter().map(|x| x * x).sum::<f64>() / n).sqrt();
    let max = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let min = v.iter().copied().fold(f64::INFINITY, f64::min);
    let diffs: Vec<f64> = (1..v.len()).map(|i| v[i] - v[i - 1]).collect();
    let diff_rms = (diffs.iter().map(|d| d * d).sum::<f64>() / diffs.len() as f64).sqrt();
    for (field, expected) in [
        ("rms_v", rms),
        ("peak_to_peak_v", max - min),
        ("tick_to_tick_rms_v", diff_rms),
    ] {
        let got = number(rest, &[field]);
        assert!(same(got, expected), "{field}: {got} vs {expected}");
    }
}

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
    // That is the estimate's RMS: the summary reports it beside the truth.
    let summary_rms = number(&summary, &["sensor_roll", "final_rms_roll_deg"]);
    assert!(
        (summary_rms - rms_deg).abs() < 0.05,
        "{summary_rms} vs {rms_deg}"
    );
    // The summary's rolls and verdict are the simulator's truth: the bicycle itself
    // balanced, within the band, whatever the estimate said.
    assert_the_rolls_are_the_truth(&summary, &log);
    let true_rms = number(&summary, &["final_rms_roll_deg"]);
    assert!(
        true_rms < standstill_daemon::offline::BALANCED_RMS_ROLL_DEG,
        "true RMS roll over the last second {true_rms} deg"
    );
    assert!(number(&summary, &["peak_roll_deg"]) > 1.0, "{summary}");
    assert_the_command_at_rest(&summary, &log);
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
    let final_roll_deg = number(&summary, &["sensor_roll", "final_roll_deg"]);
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

/// On the exact state (`--ideal`) the log's `/sensor` roll is the bicycle's true roll
/// a sensor delay ago, sampled at the ticks: the summary's true figures (from the
/// simulator) and the `/sensor` ones agree to within what that delay and the sampling
/// explain, and the command at rest is what the log's `/command` says.
#[test]
fn on_the_exact_state_the_true_roll_and_the_logged_roll_agree() {
    let dir = scratch_dir("demo-truth");
    let log_path = dir.join("demo.mcap");
    let (output, summary) = run_demo(&log_path, &["--ideal", "--duration", "5"]);
    assert!(
        output.status.success(),
        "demo failed: {}; {summary}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert_eq!(summary["balanced"], true, "{summary}");
    assert_eq!(summary["sensors"], "ideal", "{summary}");
    let log = read_log(&log_path).expect("the demo's log reads back");
    assert_the_rolls_are_the_truth(&summary, &log);
    assert_the_command_at_rest(&summary, &log);

    let sensor = channel(&log, "/sensor");
    let rate_deg_s: Vec<f64> = floats(sensor, "roll_rate_rad_s")
        .iter()
        .map(|r| r.abs().to_degrees())
        .collect();
    let max_rate_deg_s = rate_deg_s.iter().copied().fold(0.0, f64::max);
    // The states the ticks saw are at most this far apart (a loaded machine skips
    // ticks; the newest sample is up to one sensor period older than the tick).
    let deadlines = ints(channel(&log, "/timing"), "deadline_ns");
    let first = modes(&log).iter().position(|&m| m == 1).expect("balancing");
    let widest_gap_s = deadlines[first..]
        .windows(2)
        .map(|w| (w[1] - w[0]) as f64 * 1e-9)
        .fold(0.0, f64::max);
    let sim = standstill_daemon::config::SimConfig::default();
    let sample_period_s = 1.0 / sim.sensor_rate_hz;
    let delay_s = sim.sensor_delay_ms * 1e-3;

    // Every logged roll is one of the states the simulator integrated (a delay ago), so
    // the logged peak cannot exceed the true one; and the true peak is within half the
    // widest gap (plus a sensor period) of a logged state, which at the largest roll
    // rate moves the roll this much at most.
    let true_peak = number(&summary, &["peak_roll_deg"]);
    let sensor_peak = number(&summary, &["sensor_roll", "peak_roll_deg"]);
    let peak_band = max_rate_deg_s * (widest_gap_s / 2.0 + sample_period_s);
    assert!(
        sensor_peak <= true_peak + 1e-9 && true_peak - sensor_peak <= peak_band,
        "true peak {true_peak} deg, /sensor peak {sensor_peak} deg, band {peak_band} deg"
    );
    assert!(true_peak > 1.0, "the push shows: {summary}");

    // At rest both are still: the final rolls differ by what the last second's largest
    // roll rate moves in the delay, the time from the last tick to the truth's
    // (the simulator's newest command) and a sensor period.
    let last_second = &rate_deg_s[rate_deg_s.len().saturating_sub(100)..];
    let rate_at_rest = last_second.iter().copied().fold(0.0, f64::max);
    let last_ns = *ints(channel(&log, "/command"), "stamp_ns")
        .last()
        .expect("commands") as f64;
    let after_last_s = ((number(&summary, &["truth", "as_of_ns"]) - last_ns) * 1e-9).max(0.0);
    let final_band = rate_at_rest * (delay_s + sample_period_s + after_last_s) + 1e-6;
    let true_final = number(&summary, &["final_roll_deg"]);
    let sensor_final = number(&summary, &["sensor_roll", "final_roll_deg"]);
    assert!(
        (true_final - sensor_final).abs() <= final_band,
        "true final {true_final} deg, /sensor final {sensor_final} deg, band {final_band} deg"
    );
    let true_rms = number(&summary, &["final_rms_roll_deg"]);
    let sensor_rms = number(&summary, &["sensor_roll", "final_rms_roll_deg"]);
    assert!(
        true_rms < 0.05 && sensor_rms < 0.05 && (true_rms - sensor_rms).abs() < 0.01,
        "RMS over the last second: true {true_rms} deg, /sensor {sensor_rms} deg"
    );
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
