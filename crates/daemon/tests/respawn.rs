//! `sim --respawn`: a bicycle that fell is stood up again and can be armed again, and
//! the faults' clock runs on while it lies on the ground or is held.

mod common;

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::Receiver;
use std::time::{Duration, Instant};

use common::*;

/// The next event named `name` from the simulator, within `timeout`.
fn wait_for(
    events: &Receiver<serde_json::Value>,
    name: &str,
    timeout: Duration,
) -> serde_json::Value {
    let start = Instant::now();
    while start.elapsed() < timeout {
        if let Ok(event) = events.recv_timeout(Duration::from_millis(100))
            && event["event"] == name
        {
            return event;
        }
    }
    panic!("no `{name}` event from the simulator within {timeout:?}");
}

/// `standstilld arm` or `disarm` on `prefix`: its exit code and output.
fn tool(action: &str, prefix: &str) -> (Option<i32>, String) {
    let output = Command::new(BIN)
        .args([action, "--prefix", prefix, "--timeout-ms", "2000"])
        .output()
        .expect("start the tool");
    (
        output.status.code(),
        String::from_utf8_lossy(&output.stdout).into_owned(),
    )
}

fn stop(child: &mut Child) {
    let _ = standstill_daemon::rt::send_signal(child.id(), libc::SIGTERM);
    assert!(child.wait().expect("exit").success());
}

#[test]
fn a_fallen_bicycle_is_stood_up_again_and_armed_again() {
    let dir = scratch_dir("respawn");
    let prefix = format!("standstill-test-respawn-{}", std::process::id());
    // A push far beyond recovery at 0.5 s; a NaN at 3 s, which must start on time
    // although the bicycle spent part of the time on the ground and held.
    let mut sim = Command::new(BIN)
        .args(["sim", "--prefix", &prefix, "--stop-after-s", "60"])
        .args([
            "--respawn",
            "0.3",
            "--fault",
            "kick@0.5:200",
            "--fault",
            "nan@3.0",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("start sim");
    let mut run = Command::new(BIN)
        .args(["run", "--prefix", &prefix, "--stop-after-s", "60", "--log"])
        .arg(dir.join("run.mcap"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("start run");
    let stdout = sim.stdout.take().expect("sim stdout");
    let (tx, events) = std::sync::mpsc::channel::<serde_json::Value>();
    let reader = std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            if let Ok(v) = serde_json::from_str(&line)
                && tx.send(v).is_err()
            {
                break;
            }
        }
    });

    arm(&prefix);
    let released = wait_for(&events, "released", Duration::from_secs(30));
    let fell = wait_for(&events, "fell", Duration::from_secs(10));
    let respawned = wait_for(&events, "respawned", Duration::from_secs(10));
    let lay_ns =
        respawned["stamp_ns"].as_u64().unwrap_or(0) - fell["stamp_ns"].as_u64().unwrap_or(0);
    assert!(
        (300_000_000..600_000_000).contains(&lay_ns),
        "stood up {lay_ns} ns after the fall"
    );
    assert_eq!(respawned["respawns"], 1, "{respawned}");

    // Upright again: the latched fault is cleared by a disarm, and an arm is accepted
    // and lets the bicycle go a second time.
    assert_eq!(tool("disarm", &prefix).0, Some(0));
    let (code, out) = tool("arm", &prefix);
    assert_eq!(code, Some(0), "{out}");
    let again = wait_for(&events, "released", Duration::from_secs(5));
    assert!(again["t_s"].as_f64().unwrap_or(0.0) > 0.5, "{again}");

    // The faults' clock kept running: the NaN starts about 3 s after the first release.
    let nan = wait_for(&events, "fault", Duration::from_secs(10));
    assert_eq!(nan["kind"], "nan", "{nan}");
    assert_eq!(nan["bicycle"], "free", "{nan}");
    let after_release_s = (nan["stamp_ns"].as_u64().unwrap_or(0)
        - released["stamp_ns"].as_u64().unwrap_or(0)) as f64
        * 1e-9;
    assert!(
        (2.9..3.5).contains(&after_release_s),
        "the NaN started {after_release_s} s after the first release"
    );

    stop(&mut run);
    stop(&mut sim);
    let _ = reader.join();
    let _ = std::fs::remove_dir_all(&dir);
}
