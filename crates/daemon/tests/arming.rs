//! Arming with the real binary: nothing moves until `standstilld arm`; an arm is
//! refused with its reason while the bicycle's switch is open, a fault is latched, or
//! a fault condition is present (the fallen bicycle's roll); a fault latches the safe
//! state until `disarm`; `status` reports the mode; and the log, requests included,
//! replays bit for bit. The waits read the daemon's own tick count and the
//! simulator's events, never the test's clock, and the log's checks its own stamps.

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

/// How long a wait for the daemon may take before the test fails (a bound on a daemon
/// that never gets there, not a measure of anything).
const WITHIN: Duration = Duration::from_secs(60);

/// Ticks the daemon runs unarmed before the test arms it: 1.5 s at 100 Hz.
const UNARMED_TICKS: u64 = 150;

/// Waits for the simulator's next event named `name`.
fn wait_for_event(events: &std::sync::mpsc::Receiver<serde_json::Value>, name: &str) {
    assert!(
        wait_for_sim_event(events, name, WITHIN),
        "no `{name}` event from the simulator within {WITHIN:?}"
    );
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
    // The daemon is up and has the driver's samples (so the switch is what refuses).
    wait_for_status(&prefix, WITHIN, "fed by the driver", has_sim_sample);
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
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("start sim");
    let sim_events = sim_events(&mut sim);
    let mut run = start(&["run"], &prefix, &config);

    // A healthy, upright bicycle, and nobody armed: waiting, motor off, for 1.5 s of
    // the daemon's own time (150 ticks at 100 Hz), however long it took to start.
    let s = wait_for_status(&prefix, WITHIN, "150 ticks into its run", |s| {
        status_tick(s) >= UNARMED_TICKS && has_sim_sample(s)
    });
    assert_eq!(s["mode"], "waiting", "{s}");

    let (code, out) = tool(&["arm"], &prefix);
    assert_eq!(code, Some(0), "{out}");
    assert!(
        out.contains("accepted") && out.contains("balancing"),
        "{out}"
    );
    assert_eq!(status(&prefix)["mode"], "balancing");

    // The switch opens: safe, and it stays safe after the switch closes again.
    let s = wait_for_status(&prefix, WITHIN, "safe with the switch closed again", |s| {
        s["mode"] == "safe" && s["arm_switch_closed"] == true
    });
    assert_eq!(s["reason"], "arm_switch_open", "{s}");
    assert_eq!(s["arm_switch_closed"], true, "the switch closed again: {s}");
    assert_eq!(s["faults"], 1, "{s}");
    let (code, out) = tool(&["arm"], &prefix);
    assert_eq!(code, Some(5), "{out}");
    assert!(out.contains("latched"), "{out}");

    // Disarm clears it. With the motor off since the fault, the simulated bicycle falls
    // over; once the simulator says it lies on the ground, a new arm is refused with
    // the fault condition its roll is. (Outside the engage envelope but inside the
    // roll limit it is for only about 0.35 s of the fall, too short a window for a
    // test to aim at; the step's unit tests cover that refusal.)
    wait_for_event(&sim_events, "fell");
    let (code, out) = tool(&["disarm"], &prefix);
    assert_eq!(code, Some(0), "{out}");
    assert_eq!(status(&prefix)["mode"], "waiting");
    let (code, out) = tool(&["arm"], &prefix);
    assert_eq!(code, Some(5), "{out}");
    assert!(out.contains("roll_limit"), "{out}");
    assert_eq!(status(&prefix)["mode"], "waiting");
    std::thread::sleep(Duration::from_millis(300));
    stop([&mut run, &mut sim]);

    let log = read_log(&log_path).expect("log");
    let modes = modes(&log);
    let command = channel(&log, "/command");
    let command_modes = ints(command, "mode");
    let voltages = floats(command, "voltage_v");
    let requests = ints(channel(&log, "/controller"), "request");
    let first_arm = requests
        .iter()
        .position(|&r| r == 1)
        .expect("an arm request");
    // 1.5 s unarmed first, by the log's own stamps: the arm came after the status of
    // tick 150, and nothing was commanded, nothing moved, before it.
    let unarmed_s = log_seconds(&log, 0, first_arm);
    assert!(unarmed_s >= 1.5, "armed {unarmed_s} s into the log");
    assert!(command_modes[..first_arm].iter().all(|&m| m == 0));
    assert!(voltages[..first_arm].iter().all(|&v| v == 0.0));
    assert!(modes[..first_arm].iter().all(|&m| m == 0));
    let sensor = channel(&log, "/sensor");
    let seq = ints(sensor, "seq");
    assert!(seq[first_arm] > seq[0], "the driver's samples kept coming");
    for name in [
        "roll_rad",
        "roll_rate_rad_s",
        "pendulum_angle_rad",
        "pendulum_rate_rad_s",
    ] {
        assert!(
            floats(sensor, name)[..first_arm].iter().all(|&x| x == 0.0),
            "{name}: the bicycle moved before the arm"
        );
    }
    // Every request the tools sent is in the log, with its result: arm accepted, arm
    // refused (latched), disarm accepted, arm refused (a fault condition: the roll).
    let results = ints(channel(&log, "/controller"), "request_result");
    let sent: Vec<(u64, u64)> = requests
        .iter()
        .zip(results)
        .filter(|(r, _)| **r != 0)
        .map(|(r, x)| (*r, *x))
        .collect();
    assert_eq!(sent, [(1, 1), (1, 6), (2, 1), (1, 3)], "{sent:?}");
    // The log, requests included, replays bit for bit through its own controller.
    let params = standstill_controller::logged_params(&log).expect("params");
    let replay = standstill_controller::replay(&log, &params).expect("replay");
    assert_eq!(replay.mismatches, 0);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn on_raw_sensors_an_arm_waits_for_the_estimator_and_says_why() {
    // The estimator's covariance settles slowly here (within 10 % of its steady state,
    // and no good-enough shortcut), so that the first arm is refused whatever the
    // machine's load; the default settles in about a second.
    let dir = scratch_dir("arm-estimator");
    let prefix = format!("standstill-test-estimator-{}", std::process::id());
    let config = dir.join("raw.toml");
    let log = dir.join("run.mcap");
    std::fs::write(
        &config,
        format!(
            "[sensors]\nmode = \"raw\"\narm_settled_ratio = 1.1\narm_gyro_bias_std_deg_s = 1e-6\narm_current_offset_std_a = 1e-6\n[log]\npath = \"{}\"\n",
            log.display()
        ),
    )
    .expect("write");
    let mut sim = start(&["sim"], &prefix, &config);
    let mut run = start(&["run"], &prefix, &config);
    wait_for_status(&prefix, WITHIN, "fed by the driver", has_sim_sample);
    let s = status(&prefix);
    assert_eq!(s["estimator_converged"], false, "{s}");
    let (code, out) = tool(&["arm"], &prefix);
    assert_eq!(code, Some(5), "{out}");
    assert!(
        out.contains("estimator not converged: gyro bias sigma"),
        "{out}"
    );
    let converged = wait_for_status(&prefix, WITHIN, "the estimator converged", |s| {
        s["estimator_converged"] == true
    });
    assert_eq!(converged["mode"], "waiting", "{converged}");
    let (code, out) = tool(&["arm"], &prefix);
    assert_eq!(code, Some(0), "{out}");
    stop([&mut run, &mut sim]);

    let log = read_log(&log).expect("log");
    // The refusal is on /events with the estimator's sigmas.
    let refusal = log
        .events
        .iter()
        .find(|e| e.kind == "refusal")
        .expect("a refusal event");
    let detail: serde_json::Value = serde_json::from_str(&refusal.json).expect("json");
    assert_eq!(detail["result"], "refused_not_converged", "{detail}");
    let sigmas = detail["not_converged"].as_array().expect("sigmas");
    assert!(sigmas[0].as_f64().is_some_and(|s| s > 0.0), "{detail}");
    // The log's estimator converged about when the design says, by the log's own
    // stamps: from the first tick with a sample to the first converged one. (The
    // design's recursion leaves out what a still pendulum's encoder adds when the
    // estimate strays from its count, and the first tick takes the samples the driver
    // published before the daemon started: 8 % apart measured.)
    let estimate = channel(&log, "/estimate");
    let stamps = ints(channel(&log, "/command"), "stamp_ns");
    let samples = ints(estimate, "samples");
    let flags = ints(estimate, "converged");
    let first = samples.iter().position(|&n| n > 0).expect("samples");
    let at = flags.iter().position(|&c| c == 1).expect("converged");
    let measured_s = (stamps[at] - stamps[first]) as f64 * 1e-9;
    let startup = standstill_controller::events::StartupEvent::of(&log).expect("start-up");
    let design_s = startup
        .estimator
        .as_ref()
        .and_then(|e| e["convergence_time_s"].as_f64())
        .expect("the design's convergence time");
    assert!(
        (measured_s - design_s).abs() < 0.15 * design_s + 0.05,
        "converged after {measured_s} s, the design says {design_s} s"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// One raw exchange on the daemon's operators' socket: `bytes` written, the answer line
/// read (empty when the daemon closed without one).
fn raw_exchange(socket: &std::path::Path, bytes: &[u8]) -> String {
    use std::io::{BufRead, Write};
    let mut stream = std::os::unix::net::UnixStream::connect(socket).expect("connect");
    stream
        .set_read_timeout(Some(Duration::from_secs(10)))
        .expect("timeout");
    stream.write_all(bytes).expect("write");
    let mut line = String::new();
    let _ = std::io::BufReader::new(stream).read_line(&mut line);
    line
}

#[test]
fn bad_questions_on_the_operators_socket_get_errors_and_idle_tools_hold_no_one_up() {
    let dir = scratch_dir("socket");
    let prefix = format!("standstill-test-socket-{}", std::process::id());
    let config = dir.join("run.toml");
    let log_path = dir.join("run.mcap");
    std::fs::write(
        &config,
        format!("[log]\npath = \"{}\"\n", log_path.display()),
    )
    .expect("write");
    let mut sim = start(&["sim"], &prefix, &config);
    let mut run = start(&["run"], &prefix, &config);
    let before = wait_for_status(&prefix, WITHIN, "fed by the driver", has_sim_sample);
    let socket = standstill_daemon::config::IpcConfig {
        service_prefix: prefix.clone(),
        ..Default::default()
    }
    .operator_socket();

    // Malformed, unknown, over-long: each gets an error naming what is wrong, and the
    // connection is closed.
    let answer = raw_exchange(&socket, b"arm please\n");
    assert!(answer.contains("malformed question"), "{answer}");
    let answer = raw_exchange(&socket, b"{\"action\":\"fire\"}\n");
    assert!(answer.contains("malformed question"), "{answer}");
    let answer = raw_exchange(&socket, b"{\"action\":\"arm\",\"uid\":0}\n");
    assert!(
        answer.contains("malformed question"),
        "a tool cannot claim a uid: {answer}"
    );
    let answer = raw_exchange(&socket, &[b'x'; 600]);
    assert!(answer.contains("too long"), "{answer}");
    // Tools that connect and say nothing: up to the thread's limit of 16 they hold no
    // one up (the next question is answered at once); beyond it one more is told the
    // thread is busy; once one goes, there is room again.
    let mut idle: Vec<_> = (0..15)
        .map(|_| std::os::unix::net::UnixStream::connect(&socket).expect("connect"))
        .collect();
    let answer = raw_exchange(&socket, b"{\"action\":\"status\"}\n");
    assert!(
        answer.contains("\"status\""),
        "with 15 idle tools: {answer}"
    );
    idle.push(std::os::unix::net::UnixStream::connect(&socket).expect("connect"));
    let answer = raw_exchange(&socket, b"{\"action\":\"status\"}\n");
    assert!(answer.contains("busy"), "with 16 idle tools: {answer}");
    idle.pop();
    let s = wait_for_status(&prefix, WITHIN, "a status with room again", |s| {
        status_tick(s) > status_tick(&before)
    });
    assert_eq!(s["mode"], "waiting", "{s}");
    drop(idle);
    // A well-formed question on a raw connection works as the tools' do.
    let answer = raw_exchange(&socket, b"{\"action\":\"status\"}\n");
    let answer: serde_json::Value = serde_json::from_str(&answer).expect("JSON");
    assert!(answer["status"]["tick"].as_u64() > Some(0), "{answer}");
    stop([&mut run, &mut sim]);
    // The socket is gone with the daemon, and nothing was ever commanded.
    assert!(!socket.exists(), "{} left behind", socket.display());
    let log = read_log(&log_path).expect("log");
    assert!(
        ints(channel(&log, "/command"), "mode")
            .iter()
            .all(|&m| m == 0)
    );
    let detail = event_detail(&log, "shutdown");
    let operator = &detail["operator"];
    assert!(operator["refused"].as_u64() >= Some(5), "{operator}");
    assert_eq!(operator["requests"].as_u64(), Some(0), "{operator}");
    let _ = std::fs::remove_dir_all(&dir);
}
