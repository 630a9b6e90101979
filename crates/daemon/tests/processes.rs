//! `run` and `sim` as separate real processes: the dead-man behaviour of the driver
//! when the daemon is killed, and the configuration errors (exit status 2).

mod common;

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::*;
use standstill_daemon::config::SimConfig;

#[test]
fn killing_run_makes_the_sim_zero_the_motor_within_its_dead_man_time() {
    let dir = scratch_dir("dead-man");
    let prefix = format!("standstill-test-deadman-{}", std::process::id());
    let mut sim = Command::new(BIN)
        .args(["sim", "--prefix", &prefix, "--stop-after-s", "60"])
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start sim");
    let mut run = Command::new(BIN)
        .args(["run", "--prefix", &prefix, "--stop-after-s", "60", "--log"])
        .arg(dir.join("run.mcap"))
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start run");
    let stdout = sim.stdout.take().expect("sim stdout");
    let (tx, rx) = std::sync::mpsc::channel::<serde_json::Value>();
    let reader = std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            if let Ok(v) = serde_json::from_str(&line)
                && tx.send(v).is_err()
            {
                break;
            }
        }
    });
    let wait_for = |name: &str, timeout: Duration| {
        let start = Instant::now();
        while start.elapsed() < timeout {
            if let Ok(event) = rx.recv_timeout(Duration::from_millis(100))
                && event["event"] == name
            {
                return Some(event);
            }
        }
        None
    };
    // Nothing moves until a person arms.
    arm(&prefix);
    let released = wait_for("released", Duration::from_secs(30));
    assert!(released.is_some(), "the daemon never started balancing");
    std::thread::sleep(Duration::from_millis(1500));
    // No dead-man while the daemon is alive.
    assert!(rx.try_iter().all(|e| e["event"] != "dead_man"));

    run.kill().expect("SIGKILL run"); // no clean shutdown, no last command
    let _ = run.wait();
    // First the newest command runs out (its valid_until_ns: two 10 ms periods after its
    // tick), long before the dead-man time.
    let expired = wait_for("command_expired", Duration::from_secs(5)).expect("expired");
    let since = expired["since_last_command_s"].as_f64().expect("since");
    let dead_man_s = SimConfig::default().dead_man_s;
    assert!(
        since <= 0.02 + 0.02,
        "the command held {since} s after it arrived, beyond its 20 ms validity"
    );
    assert!(
        since < dead_man_s,
        "expired only after the dead-man time: {since} s"
    );
    let event = wait_for("dead_man", Duration::from_secs(5)).expect("the sim noticed");
    let step_s = SimConfig::default().step_s;
    let since = event["since_last_command_s"]
        .as_f64()
        .expect("since_last_command_s");
    // Zeroed after the dead-man time and no later than one simulator step after it
    // (plus scheduling slack on a loaded machine).
    assert!(since > dead_man_s, "zeroed too early: {since} s");
    assert!(
        since <= dead_man_s + step_s + 0.02,
        "zeroed too late: {since} s"
    );
    assert_eq!(event["voltage_v"].as_f64(), Some(0.0));

    let _ = standstill_daemon::rt::send_signal(sim.id(), libc::SIGTERM);
    let status = sim.wait().expect("sim exits");
    assert!(status.success(), "sim exit {status}");
    let _ = reader.join();
    let _ = std::fs::remove_dir_all(&dir);
}

fn expect_exit_2(args: &[&str], config: &std::path::Path, needles: &[&str]) {
    let output = Command::new(BIN)
        .args(args)
        .arg("--config")
        .arg(config)
        .output()
        .expect("start standstilld");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{args:?}: {stderr}");
    for needle in needles {
        assert!(
            stderr.contains(needle),
            "{args:?}: `{needle}` not in: {stderr}"
        );
    }
}

#[test]
fn bad_configs_exit_2_naming_the_key_and_the_file() {
    let dir = scratch_dir("bad-config");
    let unknown = dir.join("unknown.toml");
    std::fs::write(&unknown, "rate_hz = 100.0\n[limits]\nmax_rol_deg = 10.0\n").expect("write");
    let range = dir.join("range.toml");
    std::fs::write(&range, "rate_hz = 5000.0\n").expect("write");
    for cmd in [&["check"][..], &["run", "--stop-after-s", "1"][..]] {
        expect_exit_2(cmd, &unknown, &["max_rol_deg", "unknown.toml"]);
        expect_exit_2(cmd, &range, &["`rate_hz`", "range.toml", "5000"]);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn gains_that_do_not_stabilize_exit_2() {
    // With zero gains the loop is open, and the bicycle (an inverted pendulum) is
    // unstable on its own: the daemon must refuse to start.
    let dir = scratch_dir("unstable");
    let zero = dir.join("zero-gains.toml");
    std::fs::write(&zero, "[gains]\nk = [0.0, 0.0, 0.0, 0.0, 0.0]\n").expect("write");
    // The right magnitude with the wrong sign on roll: positive feedback.
    let wrong = dir.join("wrong-sign.toml");
    std::fs::write(
        &wrong,
        "[gains]\nk = [4000.0, 700.0, -1000.0, -120.0, -7.0]\n",
    )
    .expect("write");
    for config in [&zero, &wrong] {
        for cmd in [&["check"][..], &["run", "--stop-after-s", "1"][..]] {
            expect_exit_2(cmd, config, &["unstable", "spectral radius"]);
        }
    }
    // And a stable explicit gain row is accepted by `check`.
    let ok = dir.join("explicit.toml");
    std::fs::write(
        &ok,
        "[gains]\nk = [-4134.291, -721.7366, 1015.454, 124.0694, 7.014103]\n",
    )
    .expect("write");
    let output = Command::new(BIN)
        .args(["check", "--config"])
        .arg(&ok)
        .output()
        .expect("check");
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(String::from_utf8_lossy(&output.stdout).contains("given explicitly"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn required_real_time_that_fails_stops_before_any_command_and_best_effort_warns_once() {
    // Pinning to a CPU this machine does not have fails everywhere, privileged or not.
    let dir = scratch_dir("realtime");
    let prefix = format!("standstill-test-rt-{}", std::process::id());
    let write = |name: &str, mode: &str| {
        let path = dir.join(name);
        let log = dir.join(format!("{name}.mcap"));
        std::fs::write(
            &path,
            format!(
                "[realtime]\nmode = \"{mode}\"\ncpu = 1023\n[ipc]\nservice_prefix = \"{prefix}-{mode}\"\n[log]\npath = \"{}\"\n",
                log.display()
            ),
        )
        .expect("write");
        (path, log)
    };

    let (required, required_log) = write("required.toml", "required");
    expect_exit_2(
        &["run", "--stop-after-s", "5"],
        &required,
        &["real time is required", "CPU 1023"],
    );
    // The log is whole and says why: the start-up event's real-time report, no tick.
    let log = standstill_log::read_log(&required_log).expect("the log reads back");
    assert!(log.recovery.complete, "{}", log.recovery);
    assert_eq!(
        channel(&log, "/command").len(),
        0,
        "no command was published"
    );
    let startup = log
        .events
        .iter()
        .find(|e| e.kind == "startup")
        .expect("startup event");
    assert!(startup.json.contains("CPU 1023"), "{}", startup.json);

    let (best_effort, _) = write("best-effort.toml", "best-effort");
    let output = Command::new(BIN)
        .args(["run", "--stop-after-s", "0.3", "--config"])
        .arg(&best_effort)
        .output()
        .expect("run");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");
    assert_eq!(
        stderr.matches("cannot pin the control thread").count(),
        1,
        "{stderr}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_second_daemon_or_driver_on_the_same_services_refuses_to_start() {
    let dir = scratch_dir("second");
    let prefix = format!("standstill-test-second-{}", std::process::id());
    let spawn = |args: &[&str]| {
        Command::new(BIN)
            .args(args)
            .args(["--prefix", &prefix, "--stop-after-s", "30"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("start standstilld")
    };
    let log = dir.join("first.mcap");
    let mut sim = spawn(&["sim"]);
    let mut run = spawn(&["run", "--log", log.to_str().expect("utf-8 path")]);
    // Both have their publishers: the daemon answers on its status service (its
    // command publisher comes first) and has had the driver's samples.
    wait_for_status(
        &prefix,
        Duration::from_secs(60),
        "fed by the driver",
        has_sim_sample,
    );
    let second = |args: &[&str]| {
        Command::new(BIN)
            .args(args)
            .args(["--prefix", &prefix, "--stop-after-s", "2"])
            .output()
            .expect("start the second")
    };
    let second_log = dir.join("second.mcap");
    let out = second(&["run", "--log", second_log.to_str().expect("utf-8 path")]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("another standstilld run is already publishing")
            && stderr.contains(&format!("{prefix}/command")),
        "{stderr}"
    );
    assert!(
        !second_log.exists(),
        "the refused daemon must not start a log"
    );
    let out = second(&["sim"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("another motor driver is already publishing"),
        "{stderr}"
    );
    // The first pair is undisturbed and stops cleanly.
    for child in [&mut run, &mut sim] {
        assert!(
            child.try_wait().expect("poll").is_none(),
            "the first pair died"
        );
        let _ = standstill_daemon::rt::send_signal(child.id(), libc::SIGTERM);
        assert!(child.wait().expect("exit").success());
    }
    let _ = std::fs::remove_dir_all(&dir);
}
