//! The log survives what the daemon may not: SIGKILL (every tick older than a second
//! is on disk), a full disk (the loop keeps running, the loss is counted), and a
//! restart (an existing log is never overwritten).

mod common;

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::Receiver;
use std::time::Duration;

use common::*;
use standstill_daemon::rt::monotonic_ns;

/// `sim` on `prefix` with its JSON events on a channel.
fn start_sim(prefix: &str) -> (Child, Receiver<serde_json::Value>) {
    let mut sim = Command::new(BIN)
        .args(["sim", "--prefix", prefix, "--stop-after-s", "60"])
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start sim");
    let rx = sim_events(&mut sim);
    (sim, rx)
}

/// How long a wait for the daemon may take before the test fails.
const WITHIN: Duration = Duration::from_secs(60);

fn stop(mut child: Child) -> std::process::ExitStatus {
    let _ = standstill_daemon::rt::send_signal(child.id(), libc::SIGTERM);
    child.wait().expect("exits")
}

#[test]
fn after_sigkill_every_tick_older_than_a_second_is_on_disk() {
    let dir = scratch_dir("sigkill");
    let prefix = format!("standstill-test-sigkill-{}", std::process::id());
    let log_path = dir.join("killed.mcap");
    let (sim, events) = start_sim(&prefix);
    let mut run = Command::new(BIN)
        .args(["run", "--prefix", &prefix, "--stop-after-s", "60", "--log"])
        .arg(&log_path)
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start run");
    arm(&prefix);
    assert!(
        wait_for_sim_event(&events, "released", Duration::from_secs(30)),
        "the daemon never started balancing"
    );
    // 3 s of the loop's own time balancing (300 ticks at 100 Hz), however loaded the
    // machine is, then the kill.
    let armed = status_tick(&wait_for_status(&prefix, WITHIN, "up", |_| true));
    let before_kill = wait_for_status(&prefix, WITHIN, "3 s further", |s| {
        status_tick(s) >= armed + 300
    });
    let kill_ns = monotonic_ns();
    run.kill().expect("SIGKILL run");
    let _ = run.wait();

    let log = standstill_log::read_log(&log_path).expect("the killed log reads back");
    assert!(!log.recovery.complete, "no footer after SIGKILL");
    let timing = channel(&log, "/timing");
    let ticks = ints(timing, "tick");
    let deadlines = ints(timing, "deadline_ns");
    let missed = ints(timing, "missed_ticks");

    // Consecutive: each tick follows the one before, skipping only the deadlines the
    // loop itself missed (counted in the record), so no record is missing in between.
    for i in 1..ticks.len() {
        assert_eq!(
            ticks[i],
            ticks[i - 1] + 1 + missed[i],
            "a gap before record {i}"
        );
    }
    assert_eq!(ticks[0], 0, "the log starts at the first tick");
    assert_eq!(ints(timing, "dropped_records").last(), Some(&0));
    let last_ns = *deadlines.last().expect("a tick");
    let lost_ns = kill_ns.saturating_sub(last_ns);
    eprintln!(
        "SIGKILL: {} ticks recovered; the last recovered tick was {:.1} ms before the kill",
        ticks.len(),
        lost_ns as f64 / 1e6
    );
    assert!(
        lost_ns < 1_000_000_000,
        "the last recovered tick is {lost_ns} ns before the kill"
    );
    // The kill came after the status of a tick 3 s into the run, so the log holds at
    // least 2 s of its own time.
    let span_s = log_seconds(&log, 0, ticks.len() - 1);
    assert!(
        span_s >= 2.0,
        "{span_s} s of log recovered; the daemon had reached {before_kill}"
    );
    // The start-up event is there, with the parameters a replay needs.
    assert!(standstill_controller::logged_params(&log).is_ok());

    assert!(stop(sim).success());
    let _ = std::fs::remove_dir_all(&dir);
}

fn run_expecting_failure(args: &[&str], log: &[&std::ffi::OsStr]) -> (Option<i32>, String) {
    let output = Command::new(BIN)
        .args(args)
        .args(log)
        .output()
        .expect("start run");
    (
        output.status.code(),
        String::from_utf8_lossy(&output.stderr).into_owned(),
    )
}

#[test]
fn an_existing_log_or_an_unwritable_directory_stops_run_at_start() {
    let dir = scratch_dir("refuse");
    let prefix = format!("standstill-test-refuse-{}", std::process::id());
    let existing = dir.join("crashed-run.mcap");
    std::fs::write(&existing, b"the log of the run that crashed").expect("write");
    let (code, stderr) = run_expecting_failure(
        &["run", "--prefix", &prefix, "--stop-after-s", "5", "--log"],
        &[existing.as_os_str()],
    );
    assert_eq!(code, Some(1), "{stderr}");
    assert!(
        stderr.contains("crashed-run.mcap") && stderr.contains("never overwritten"),
        "{stderr}"
    );
    assert_eq!(
        std::fs::read(&existing).expect("read"),
        b"the log of the run that crashed"
    );

    // A log directory under a plain file cannot be created.
    let config = dir.join("unwritable.toml");
    let blocked = dir.join("crashed-run.mcap").join("logs");
    std::fs::write(&config, format!("[log]\ndir = \"{}\"\n", blocked.display())).expect("write");
    let (code, stderr) = run_expecting_failure(
        &[
            "run",
            "--prefix",
            &prefix,
            "--stop-after-s",
            "5",
            "--config",
        ],
        &[config.as_os_str()],
    );
    assert_eq!(code, Some(1), "{stderr}");
    assert!(stderr.contains(&blocked.display().to_string()), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A file-size limit (`ulimit -f`, with SIGXFSZ ignored so that the write fails with
/// EFBIG instead of killing the process) stands in for a full disk: the writes fail
/// mid-run on the logger thread, the loop keeps commanding (the simulator's dead-man
/// never fires), stderr says so once, the status service reports it while it runs,
/// and the loss is counted at the stop.
#[test]
fn a_log_that_cannot_be_written_does_not_stop_the_loop() {
    if !Path::new("/bin/sh").exists() {
        eprintln!("no /bin/sh; skipped");
        return;
    }
    let dir = scratch_dir("efbig");
    let prefix = format!("standstill-test-efbig-{}", std::process::id());
    let log_path = dir.join("full.mcap");
    let (sim, events) = start_sim(&prefix);
    // 64 blocks of 512 bytes: about 1.5 s of log at 100 Hz.
    let script = format!(
        "trap '' XFSZ; ulimit -f 64 && exec \"$0\" run --prefix {prefix} --stop-after-s 60 --log \"$1\""
    );
    let run = Command::new("/bin/sh")
        .arg("-c")
        .arg(script)
        .arg(BIN)
        .arg(&log_path)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start run under ulimit");
    arm(&prefix);
    assert!(wait_for_sim_event(
        &events,
        "released",
        Duration::from_secs(30)
    ));
    // The status service says so while it runs: the limit is reached about 1.5 s into
    // the log, whenever that is on the test's clock.
    let status = wait_for_status(&prefix, WITHIN, "counting lost records", |s| {
        s["log_errors"].as_u64() > Some(0) && s["log_lost"].as_u64() > Some(0)
    });
    assert_eq!(status["mode"], "balancing", "{status}");
    let pid = run.id();
    let _ = standstill_daemon::rt::send_signal(pid, libc::SIGTERM);
    let output = run.wait_with_output().expect("run exits");
    let stderr = String::from_utf8_lossy(&output.stderr);
    // The log failed: exit 1 after a clean stop, not a crash.
    assert_eq!(output.status.code(), Some(1), "{stderr}");
    assert_eq!(
        stderr.matches("writing the log failed").count(),
        1,
        "{stderr}"
    );
    assert!(stderr.contains("records and"), "{stderr}");
    // The loop kept publishing commands all along: the driver never went dead-man.
    let seen: Vec<serde_json::Value> = events.try_iter().collect();
    assert!(
        seen.iter().all(|e| e["event"] != "dead_man"),
        "the loop stalled: {seen:?}"
    );
    // What reached the disk before the limit reads back.
    let log = standstill_log::read_log(&log_path).expect("the cut log reads back");
    assert!(channel(&log, "/timing").len() > 10, "{}", log.recovery);
    assert!(std::fs::metadata(&log_path).expect("stat").len() <= 64 * 512);
    assert!(stop(sim).success());
    let _ = std::fs::remove_dir_all(&dir);
}
