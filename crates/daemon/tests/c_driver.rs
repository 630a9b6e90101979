//! The C example driver (`crates/driver-c/examples/example_driver.c`) against the real
//! daemon: built with `cc` and the flags of the kit's pkg-config file against
//! `libstandstill_driver.so` (and once statically against the `.a`), it connects, the
//! daemon arms and commands it, and when the daemon is killed the kit's obligations
//! zero its motor: first the newest command runs out, then the dead-man engages. Every
//! time checked is read from the driver's own `CLOCK_MONOTONIC` stamps.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use common::*;

/// Where cargo put the kit's C libraries: next to this test's executable.
fn library_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("the test's path");
    let dir = exe.parent().expect("the deps directory").to_path_buf();
    for name in ["libstandstill_driver.so", "libstandstill_driver.a"] {
        assert!(
            dir.join(name).exists(),
            "{name} is not in {} (cargo builds it with the daemon's tests)",
            dir.display()
        );
    }
    dir
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The kit's pkg-config file for this build, and the flags pkg-config gives from it.
fn pkg_config_flags(dir: &Path, libdir: &Path, args: &[&str]) -> Vec<String> {
    let template = std::fs::read_to_string(repo().join("crates/driver-c/standstill-driver.pc.in"))
        .expect("the pkg-config template");
    let include = repo().join("include");
    let pc = template
        .replace("@PREFIX@", &repo().display().to_string())
        .replace("@LIBDIR@", &libdir.display().to_string())
        .replace("@INCLUDEDIR@", &include.display().to_string())
        .replace("@VERSION@", env!("CARGO_PKG_VERSION"));
    std::fs::write(dir.join("standstill-driver.pc"), pc).expect("write the .pc");
    let output = Command::new("pkg-config")
        .args(args)
        .arg("standstill-driver")
        .env("PKG_CONFIG_PATH", dir)
        .output()
        .expect("pkg-config is needed for this test");
    assert!(
        output.status.success(),
        "pkg-config: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8_lossy(&output.stdout)
        .split_whitespace()
        .map(str::to_owned)
        .collect()
}

/// Compiles the example with `flags`; the binary's path.
fn compile(dir: &Path, name: &str, flags: &[String]) -> PathBuf {
    let source = repo().join("crates/driver-c/examples/example_driver.c");
    let binary = dir.join(name);
    let compiler = std::env::var("CC").unwrap_or_else(|_| "cc".to_owned());
    let output = Command::new(&compiler)
        .args(["-std=c11", "-Wall", "-Wextra", "-Werror", "-o"])
        .arg(&binary)
        .arg(&source)
        .args(flags)
        .arg("-lm")
        .output()
        .expect("a C compiler (`cc`) is needed for this test");
    assert!(
        output.status.success(),
        "{name} does not build: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    binary
}

fn wait_for(
    events: &std::sync::mpsc::Receiver<serde_json::Value>,
    within: Duration,
    what: &str,
    done: impl Fn(&serde_json::Value) -> bool,
) -> serde_json::Value {
    let start = std::time::Instant::now();
    while start.elapsed() < within {
        if let Ok(event) = events.recv_timeout(Duration::from_millis(100))
            && done(&event)
        {
            return event;
        }
    }
    panic!("the C driver: no {what} within {within:?}");
}

fn u64_of(event: &serde_json::Value, key: &str) -> u64 {
    event[key]
        .as_u64()
        .unwrap_or_else(|| panic!("no {key} in {event}"))
}

#[test]
fn the_c_example_driver_is_armed_commanded_and_zeroed_when_the_daemon_dies() {
    let dir = scratch_dir("c-driver");
    let libdir = library_dir();
    let prefix = format!("standstill-test-c-driver-{}", std::process::id());

    // Linked statically: it opens and closes a link on its own (no daemon yet).
    let static_flags = pkg_config_flags(&dir, &libdir, &["--cflags"])
        .into_iter()
        .chain([libdir.join("libstandstill_driver.a").display().to_string()])
        .chain(
            pkg_config_flags(&dir, &libdir, &["--libs-only-l", "--static"])
                .into_iter()
                .filter(|f| f != "-lstandstill_driver"),
        )
        .collect::<Vec<_>>();
    let static_driver = compile(&dir, "example_driver_static", &static_flags);
    let alone = Command::new(&static_driver)
        .args(["--prefix", &format!("{prefix}-alone"), "--seconds", "0.05"])
        .output()
        .expect("run the static driver");
    let alone_out = String::from_utf8_lossy(&alone.stdout);
    assert!(
        alone.status.success(),
        "{alone_out} {}",
        String::from_utf8_lossy(&alone.stderr)
    );
    assert!(alone_out.contains("\"event\":\"open\""), "{alone_out}");
    assert!(
        alone_out.contains("\"commands\":0"),
        "nothing commands it: {alone_out}"
    );

    // A setting it got wrong is refused with the kit's code and the key's name.
    let refused = Command::new(&static_driver)
        .args(["--prefix", "not a prefix", "--seconds", "0.05"])
        .output()
        .expect("run the static driver");
    let refused_err = String::from_utf8_lossy(&refused.stderr);
    assert_eq!(refused.status.code(), Some(1), "{refused_err}");
    assert!(
        refused_err.contains(&format!("({})", driver_c::STANDSTILL_ERR_SETTINGS))
            && refused_err.contains("ipc.service_prefix"),
        "{refused_err}"
    );

    // Linked against the shared library, as pkg-config says.
    let mut shared_flags = pkg_config_flags(&dir, &libdir, &["--cflags", "--libs"]);
    shared_flags.push(format!("-Wl,-rpath,{}", libdir.display()));
    let shared_driver = compile(&dir, "example_driver", &shared_flags);

    // Both read the same file: its [ipc] section (a driver ignores the rest).
    let config = dir.join("standstilld.toml");
    std::fs::write(&config, format!("[ipc]\nservice_prefix = \"{prefix}\"\n")).expect("config");
    let mut driver = Command::new(&shared_driver)
        .arg("--config")
        .arg(&config)
        .args(["--seconds", "120"])
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start the C driver");
    let events = sim_events(&mut driver);
    wait_for(&events, Duration::from_secs(10), "open", |e| {
        e["event"] == "open"
    });
    let mut run = Command::new(BIN)
        .args(["run", "--stop-after-s", "120", "--config"])
        .arg(&config)
        .arg("--log")
        .arg(dir.join("run.mcap"))
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start run");

    // Nothing moves until a person arms: the commands before are at zero volts.
    let first = wait_for(&events, Duration::from_secs(20), "first command", |e| {
        e["event"] == "command"
    });
    assert_eq!(first["applied_voltage_v"].as_f64(), Some(0.0), "{first}");
    arm(&prefix);
    let moving = wait_for(&events, Duration::from_secs(20), "a voltage", |e| {
        e["event"] == "command"
            && e["applied_voltage_v"]
                .as_f64()
                .is_some_and(|v| v.abs() > 0.01)
    });
    let applied = moving["applied_voltage_v"].as_f64().expect("voltage");
    assert!(
        applied.abs() <= 24.0,
        "clamped to the driver's limit: {applied}"
    );
    // The daemon's commands are valid for about two periods of its 100 Hz loop.
    let validity_ns = u64_of(&moving, "valid_until_ns") - u64_of(&moving, "command_stamp_ns");
    assert!(
        (5_000_000..=40_000_000).contains(&validity_ns),
        "a command valid for {validity_ns} ns"
    );
    // Balancing goes on, without a fault: the daemon keeps commanding (its own count
    // of ticks).
    wait_for_balancing_ticks(&prefix, 50);

    run.kill().expect("SIGKILL run"); // no last command, no clean shutdown
    let _ = run.wait();
    let expired = wait_for(&events, Duration::from_secs(10), "expiry", |e| {
        e["event"] == "expired"
    });
    assert_eq!(
        expired["applied_voltage_v"].as_f64(),
        Some(0.0),
        "{expired}"
    );
    // Zeroed in the driver's first poll after the limit (1 kHz; slack for a loaded
    // machine), by its own stamps.
    let late_ns = u64_of(&expired, "stamp_ns") - u64_of(&expired, "valid_until_ns");
    assert!(
        late_ns < 50_000_000,
        "zeroed {late_ns} ns after the command ran out"
    );
    let dead_man = wait_for(&events, Duration::from_secs(10), "dead-man", |e| {
        e["event"] == "dead_man"
    });
    assert_eq!(dead_man["applied_voltage_v"].as_f64(), Some(0.0));
    assert!(u64_of(&dead_man, "stamp_ns") >= u64_of(&expired, "stamp_ns"));

    let _ = standstill_daemon::rt::send_signal(driver.id(), libc::SIGTERM);
    let stop = wait_for(&events, Duration::from_secs(10), "stop", |e| {
        e["event"] == "stop"
    });
    assert!(u64_of(&stop, "commands") > 50, "{stop}");
    let status = driver.wait().expect("the driver exits");
    assert!(status.success(), "driver exit {status}");
    let _ = std::fs::remove_dir_all(&dir);
}
