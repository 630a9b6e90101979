//! `standstill-vesc` as a process: a bad file exits 2 naming the key; against the
//! simulated VESC on a pty pair (the kernel's real tty path) and a simulated IIO IMU,
//! with no daemon, it polls the VESC at its rate and never moves the motor.

use std::process::Command;

use std::sync::{Arc, Mutex};

use standstill_driver_vesc::simulated::{HeldPendulum, SharedPlant, SimulatedImu, SimulatedVesc};

const BIN: &str = env!("CARGO_BIN_EXE_standstill-vesc");

fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("standstill-vesc-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

fn vesc_toml(serial: &std::path::Path, iio: &std::path::Path, extra: &str) -> String {
    format!(
        "daemon_config = \"standstilld.toml\"\nserial_port = \"{}\"\niio_device = \"{}\"\ncounts_per_rev = 2100\nvoltage_limit_v = 24.0\narm_switch_file = \"switch\"\nrate_hz = 200.0\n# The simulated VESC is a thread of the test, late on a loaded machine.\nreply_timeout_ms = 100\n{extra}",
        serial.display(),
        iio.display()
    )
}

#[test]
fn a_wrong_key_or_a_daemon_in_ideal_mode_exits_2_naming_it() {
    let dir = scratch("bad");
    let cases = [
        (
            vesc_toml(
                "/dev/null".as_ref(),
                "iio".as_ref(),
                "counts_per_turn = 3\n",
            ),
            "counts_per_turn",
            "sensors.mode = \"raw\"\n",
        ),
        (
            vesc_toml("/dev/null".as_ref(), "iio".as_ref(), "motor_sign = 2.0\n"),
            "motor_sign",
            "sensors.mode = \"raw\"\n",
        ),
        (
            vesc_toml("/dev/null".as_ref(), "iio".as_ref(), ""),
            "sensors.mode",
            "sensors.mode = \"ideal\"\n",
        ),
    ];
    for (text, key, sensors) in cases {
        std::fs::write(dir.join("vesc.toml"), &text).expect("write");
        std::fs::write(
            dir.join("standstilld.toml"),
            format!("[sensors]\n{sensors}"),
        )
        .expect("write");
        let output = Command::new(BIN)
            .arg("--config")
            .arg(dir.join("vesc.toml"))
            .output()
            .expect("run standstill-vesc");
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{key}: {stderr}");
        assert!(stderr.contains(key), "{key}: {stderr}");
    }
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn without_a_daemon_it_polls_the_vesc_and_never_moves_the_motor() {
    let dir = scratch("alone");
    let plant: SharedPlant = Arc::new(Mutex::new(HeldPendulum::default()));
    let vesc = SimulatedVesc::start(plant.clone(), 24.0, 2100).expect("a pty pair");
    let imu = SimulatedImu::start(&dir.join("iio"), plant).expect("the IIO files");
    std::fs::write(dir.join("switch"), "1\n").expect("switch");
    std::fs::write(
        dir.join("standstilld.toml"),
        format!(
            "[ipc]\nservice_prefix = \"standstill-vesc-alone-{}\"\n[sensors]\nmode = \"raw\"\n",
            std::process::id()
        ),
    )
    .expect("daemon config");
    std::fs::write(
        dir.join("vesc.toml"),
        vesc_toml(vesc.serial_port(), imu.dir(), ""),
    )
    .expect("write");
    let output = Command::new(BIN)
        .arg("--config")
        .arg(dir.join("vesc.toml"))
        .args(["--seconds", "1"])
        .output()
        .expect("run standstill-vesc");
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "{stdout} {}",
        String::from_utf8_lossy(&output.stderr)
    );
    let events: Vec<serde_json::Value> = stdout
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect();
    let start = events
        .iter()
        .find(|e| e["event"] == "start")
        .expect("a start event");
    let stop = events
        .iter()
        .find(|e| e["event"] == "stop")
        .expect("a stop event");
    assert_eq!(stop["missed_replies"], 0, "{stdout}");
    // Its rate, by its own stamps: 200 Hz over the second it ran (less a margin for a
    // loaded machine, which makes it late, never early).
    let ran_s = (stop["stamp_ns"].as_u64().unwrap_or(0) - start["stamp_ns"].as_u64().unwrap_or(0))
        as f64
        * 1e-9;
    let requests = vesc.requests() as f64;
    assert!(
        requests <= 200.0 * ran_s + 2.0,
        "{requests} requests in {ran_s} s"
    );
    assert!(
        requests >= 0.5 * 200.0 * ran_s,
        "{requests} requests in {ran_s} s"
    );
    let duties = vesc.duties();
    assert!(
        duties.len() as f64 >= requests,
        "a duty before each request"
    );
    assert!(
        duties.iter().all(|&(_, d)| d == 0.0),
        "nothing commanded it, yet it moved"
    );
    let _ = std::fs::remove_dir_all(dir);
}
