//! The systemd side of `run`: with `$NOTIFY_SOCKET` set it sends `READY=1` once the
//! sensor stream is healthy, `WATCHDOG=1` at half of `$WATCHDOG_USEC`, and on SIGTERM
//! `STOPPING=1`, exits 0 and leaves a complete MCAP file.

mod common;

use std::os::unix::net::UnixDatagram;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::*;
use standstill_log::read_log;

/// The tick of a `STATUS=<mode> tick <n> ...` line.
fn status_line_tick(message: &str) -> Option<u64> {
    let rest = message.strip_prefix("STATUS=")?;
    let mut words = rest.split_whitespace();
    words.find(|w| *w == "tick")?;
    words.next()?.parse().ok()
}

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

    // The messages in the order sent (a datagram socket keeps it), until the daemon's
    // STATUS= lines, once a second of its loop, span 2 s of its ticks after READY=1.
    let mut messages: Vec<String> = Vec::new();
    let mut buf = [0u8; 256];
    let deadline = Instant::now() + Duration::from_secs(60);
    let mut ready = None;
    let mut statuses: Vec<(usize, u64)> = Vec::new();
    while Instant::now() < deadline {
        if let Ok(n) = socket.recv(&mut buf) {
            let text = String::from_utf8_lossy(&buf[..n]).into_owned();
            if text == "READY=1" && ready.is_none() {
                ready = Some(messages.len());
            }
            if ready.is_some()
                && let Some(tick) = status_line_tick(&text)
            {
                statuses.push((messages.len(), tick));
            }
            messages.push(text);
        }
        if statuses
            .last()
            .is_some_and(|&(_, tick)| tick >= statuses[0].1 + 200)
        {
            break;
        }
    }
    assert!(ready.is_some(), "READY=1 was sent: {messages:?}");
    let (&(first, first_tick), &(last, last_tick)) = (
        statuses.first().expect("a STATUS= line after READY=1"),
        statuses.last().expect("a STATUS= line after READY=1"),
    );
    assert!(
        last_tick >= first_tick + 200,
        "STATUS= lines over only {} ticks: {messages:?}",
        last_tick - first_tick
    );
    let pings = messages[first..last]
        .iter()
        .filter(|m| *m == "WATCHDOG=1")
        .count();
    // STATUS= lines for `systemctl status`: the mode (nobody armed: waiting) and the tick.
    let status_lines: Vec<&String> = messages
        .iter()
        .filter(|m| m.starts_with("STATUS="))
        .collect();
    assert!(
        status_lines
            .iter()
            .all(|m| m.starts_with("STATUS=waiting tick ")),
        "{status_lines:?}"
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
    // Every tick is in the log, from the first through those the STATUS= lines name.
    let timing = channel(&log, "/timing");
    let ticks = ints(timing, "tick");
    let missed = ints(timing, "missed_ticks");
    assert_eq!(ticks[0], 0);
    for i in 1..ticks.len() {
        assert_eq!(
            ticks[i],
            ticks[i - 1] + 1 + missed[i],
            "a gap before record {i}"
        );
    }
    assert!(ticks[ticks.len() - 1] >= last_tick, "{ticks:?}");
    // One watchdog ping per 100 ms of the loop's own time, by the log's stamps of the
    // two STATUS= lines' ticks: about 20 over 2 s; at least half of them, as a loaded
    // machine may stall the loop, and never more than one per interval.
    let index = |tick: u64| ticks.binary_search(&tick).expect("the tick is logged");
    let loop_s = log_seconds(&log, index(first_tick), index(last_tick));
    let expected = loop_s / 0.1;
    assert!(
        pings as f64 >= expected / 2.0 && pings as f64 <= expected + 1.0,
        "{pings} watchdog pings in {loop_s} s of the loop"
    );

    let _ = standstill_daemon::rt::send_signal(sim.id(), libc::SIGTERM);
    let _ = sim.wait();
    let _ = std::fs::remove_dir_all(&dir);
}
