//! The systemd side of `run`: with `$NOTIFY_SOCKET` set it sends `READY=1` once the
//! sensor stream is healthy, `WATCHDOG=1` at half of `$WATCHDOG_USEC`, and on SIGTERM
//! `STOPPING=1`, exits 0 and leaves a complete MCAP file.

mod common;

use std::os::unix::net::UnixDatagram;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::*;
use standstill_log::read_log;

#[test]
fn run_speaks_sd_notify_and_finishes_its_log_on_sigterm() {
    let dir = scratch_dir("systemd");
    let socket_path = dir.join("notify.sock");
    let socket = UnixDatagram::bind(&socket_path).expect("bind the notify socket");
    socket
        .set_read_timeout(Some(Duration::from_millis(100)))
        .expect("timeout");
    let prefix = format!("standstill-test-systemd-{}", std::process::id());
    let log_path = dir.join("run.mcap");
    let mut sim = Command::new(BIN)
        .args(["sim", "--prefix", &prefix, "--stop-after-s", "60"])
        .stdout(Stdio::null())
        .spawn()
        .expect("start sim");
    let mut run = Command::new(BIN)
        .args(["run", "--prefix", &prefix, "--stop-after-s", "60", "--log"])
        .arg(&log_path)
        .env("NOTIFY_SOCKET", &socket_path)
        .env("WATCHDOG_USEC", "200000") // pings every 100 ms
        .stdout(Stdio::null())
        .spawn()
        .expect("start run");

    let mut messages: Vec<(Instant, String)> = Vec::new();
    let mut buf = [0u8; 256];
    let deadline = Instant::now() + Duration::from_secs(30);
    let mut ready_at = None;
    while Instant::now() < deadline {
        if let Ok(n) = socket.recv(&mut buf) {
            let text = String::from_utf8_lossy(&buf[..n]).into_owned();
            if text == "READY=1" && ready_at.is_none() {
                ready_at = Some(Instant::now());
            }
            messages.push((Instant::now(), text));
        }
        if ready_at.is_some_and(|t| t.elapsed() > Duration::from_secs(2)) {
            break;
        }
    }
    let ready_at = ready_at.expect("READY=1 was sent");
    let pings = messages
        .iter()
        .filter(|(t, m)| m == "WATCHDOG=1" && *t >= ready_at)
        .count();
    // 2 s at one ping per 100 ms: about 20; allow for a loaded machine.
    assert!((10..=25).contains(&pings), "{pings} watchdog pings in 2 s");
    // STATUS= lines for `systemctl status`: the mode (nobody armed: waiting) and the tick.
    let statuses: Vec<&String> = messages
        .iter()
        .map(|(_, m)| m)
        .filter(|m| m.starts_with("STATUS="))
        .collect();
    assert!(!statuses.is_empty(), "no STATUS= line in {messages:?}");
    assert!(
        statuses
            .iter()
            .all(|m| m.starts_with("STATUS=waiting tick ")),
        "{statuses:?}"
    );

    standstill_daemon::rt::send_signal(run.id(), libc::SIGTERM).expect("SIGTERM run");
    let status = run.wait().expect("run exits");
    assert!(status.success(), "run exit {status}");
    let mut stopping = false;
    while let Ok(n) = socket.recv(&mut buf) {
        stopping |= &buf[..n] == b"STOPPING=1";
    }
    assert!(stopping, "STOPPING=1 was sent");
    let log = read_log(&log_path).expect("the log reads back");
    assert!(log.recovery.complete, "{}", log.recovery);
    assert!(log.events.iter().any(|e| e.kind == "shutdown"));
    assert!(channel(&log, "/timing").len() > 150);

    let _ = standstill_daemon::rt::send_signal(sim.id(), libc::SIGTERM);
    let _ = sim.wait();
    let _ = std::fs::remove_dir_all(&dir);
}
