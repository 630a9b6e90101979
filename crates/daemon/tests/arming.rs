//! Arming with the real binary: nothing moves until `standstilld arm`; an arm is
//! refused with its reason while the bicycle's switch is open, a fault is latched, or
//! the bicycle is outside the engage envelope; a fault latches the safe state until
//! `disarm`; `status` reports the mode; and the log, requests included, replays bit
//! for bit.

mod common;

use std::process::{Child, Command, Stdio};
use std::time::Duration;

use common::*;
use standstill_log::read_log;

/// `standstilld ARGS --prefix PREFIX`; returns the exit code and stdout.
fn tool(args: &[&str], prefix: &str) -> (Option<i32>, String) {
    let output = Command::new(BIN)
        .args(args)
        .args(["--prefix", prefix, "--timeout-ms", "2000"])
        .output()
        .expect("start the tool");
    (
        output.status.code(),
        format!(
            "{}{}",
            String::from_utf8_lossy(&output.stdout),
            String::from_utf8_lossy(&output.stderr)
        ),
    )
}

fn status(prefix: &str) -> serde_json::Value {
    let (code, out) = tool(&["status", "--json"], prefix);
    assert_eq!(code, Some(0), "{out}");
    serde_json::from_str(out.trim()).unwrap_or_else(|e| panic!("{e}: {out}"))
}

fn start(args: &[&str], prefix: &str, config: &std::path::Path) -> Child {
    Command::new(BIN)
        .args(args)
        .args(["--prefix", prefix, "--stop-after-s", "60", "--config"])
        .arg(config)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("start standstilld")
}

fn stop(children: [&mut Child; 2]) {
    for child in children {
        let _ = standstill_daemon::rt::send_signal(child.id(), libc::SIGTERM);
        assert!(child.wait().expect("exit").success());
    }
}

#[test]
fn an_open_arming_switch_refuses_the_arm_with_its_reason() {
    let dir = scratch_dir("arm-switch");
    let prefix = format!("standstill-test-switch-{}", std::process::id());
    let config = dir.join("open.toml");
    let log = dir.join("run.mcap");
    std::fs::write(
        &config,
        format!(
            "[sim]\narm_switch = false\n[log]\npath = \"{}\"\n",
            log.display()
        ),
    )
    .expect("write");
    let mut sim = start(&["sim"], &prefix, &config);
    let mut run = start(&["run"], &prefix, &config);
    std::thread::sleep(Duration::from_millis(1000));
    let (code, out) = tool(&["arm"], &prefix);
    assert_eq!(code, Some(5), "{out}");
    assert!(out.contains("arming switch"), "{out}");
    let s = status(&prefix);
    assert_eq!(s["mode"], "waiting", "{s}");
    assert_eq!(s["arm_switch_closed"], false, "{s}");
    stop([&mut run, &mut sim]);
    // Nothing was ever commanded.
    let log = read_log(&log).expect("log");
    assert!(
        ints(channel(&log, "/command"), "mode")
            .iter()
            .all(|&m| m == 0)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn nothing_moves_unarmed_and_a_fault_latches_until_disarm() {
    let dir = scratch_dir("arming");
    let prefix = format!("standstill-test-arming-{}", std::process::id());
    let config = dir.join("run.toml");
    let log_path = dir.join("run.mcap");
    std::fs::write(
        &config,
        format!("[log]\npath = \"{}\"\n", log_path.display()),
    )
    .expect("write");
    // The sim opens the bicycle's arming switch 1 s after the release, for 0.3 s.
    let mut sim = Command::new(BIN)
        .args(["sim", "--fault", "switch@1.0:0.3", "--prefix", &prefix])
        .args(["--stop-after-s", "60", "--config"])
        .arg(&config)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("start sim");
    let mut run = start(&["run"], &prefix, &config);

    // A healthy, upright bicycle, and nobody armed: waiting, motor off.
    std::thread::sleep(Duration::from_millis(1500));
    assert_eq!(status(&prefix)["mode"], "waiting");

    let (code, out) = tool(&["arm"], &prefix);
    assert_eq!(code, Some(0), "{out}");
    assert!(
        out.contains("accepted") && out.contains("balancing"),
        "{out}"
    );
    assert_eq!(status(&prefix)["mode"], "balancing");

    // The switch opens: safe, and it stays safe after the switch closes again.
    std::thread::sleep(Duration::from_millis(2000));
    let s = status(&prefix);
    assert_eq!(s["mode"], "safe", "{s}");
    assert_eq!(s["reason"], "arm_switch_open", "{s}");
    assert_eq!(s["arm_switch_closed"], true, "the switch closed again: {s}");
    assert_eq!(s["faults"], 1, "{s}");
    let (code, out) = tool(&["arm"], &prefix);
    assert_eq!(code, Some(5), "{out}");
    assert!(out.contains("latched"), "{out}");

    // Disarm clears it. With the motor off since the fault, the simulated bicycle has
    // fallen over meanwhile, so a new arm is refused: outside the engage envelope.
    let (code, out) = tool(&["disarm"], &prefix);
    assert_eq!(code, Some(0), "{out}");
    assert_eq!(status(&prefix)["mode"], "waiting");
    let (code, out) = tool(&["arm"], &prefix);
    assert_eq!(code, Some(5), "{out}");
    assert!(out.contains("engage envelope"), "{out}");
    assert_eq!(status(&prefix)["mode"], "waiting");
    std::thread::sleep(Duration::from_millis(300));
    stop([&mut run, &mut sim]);

    let log = read_log(&log_path).expect("log");
    let modes = modes(&log);
    let command_modes = ints(channel(&log, "/command"), "mode");
    let requests = ints(channel(&log, "/controller"), "request");
    let first_arm = requests
        .iter()
        .position(|&r| r == 1)
        .expect("an arm request");
    assert!(first_arm > 100, "1.5 s unarmed first");
    assert!(command_modes[..first_arm].iter().all(|&m| m == 0));
    assert!(modes[..first_arm].iter().all(|&m| m == 0));
    // Every request the tools sent is in the log, with its result: arm accepted, arm
    // refused (latched), disarm accepted, arm refused (outside the envelope).
    let results = ints(channel(&log, "/controller"), "request_result");
    let sent: Vec<(u64, u64)> = requests
        .iter()
        .zip(results)
        .filter(|(r, _)| **r != 0)
        .map(|(r, x)| (*r, *x))
        .collect();
    assert_eq!(sent, [(1, 1), (1, 6), (2, 1), (1, 4)], "{sent:?}");
    // The log, requests included, replays bit for bit through its own controller.
    let params = standstill_controller::logged_params(&log).expect("params");
    let replay = standstill_controller::replay(&log, &params).expect("replay");
    assert_eq!(replay.mismatches, 0);
    let _ = std::fs::remove_dir_all(&dir);
}
