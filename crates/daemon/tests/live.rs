//! The live view: while the demo runs with `--live` (on raw sensors, the default), a
//! WebSocket client on the loopback address speaks the Foxglove protocol to the daemon,
//! subscribes to the bicycle's scene, the event log and the per-tick channels (raw
//! mode's `/raw` and `/estimate` among them), and receives them. Every scene it receives
//! is checked against the log of the same run: the tick whose deadline is the scene's
//! time (through the log's wall-clock anchor), drawn from that tick's logged roll and
//! pendulum angle; every estimate is the logged one of its tick.

mod common;

use std::net::TcpListener;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::foxglove_client::{LiveClient, Received};
use common::*;
use standstill_daemon::log_files::scene_geometry;
use standstill_dynamics::builtin_preset;
use standstill_log::foxglove::Decode;
use standstill_log::foxglove::messages::{Log, SceneUpdate};
use standstill_log::{bicycle_scene, proto, read_log};

/// A port that was free a moment ago.
fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free loopback port")
}

#[test]
fn a_websocket_client_receives_the_bicycles_scene_while_the_demo_runs() {
    let dir = scratch_dir("live");
    let log_path = dir.join("live.mcap");
    let port = free_port();
    let demo = Command::new(env!("CARGO_BIN_EXE_standstilld"))
        .args(["demo", "--json", "--duration", "3", "--live"])
        .arg(format!("127.0.0.1:{port}"))
        .arg("--log")
        .arg(&log_path)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start standstilld demo");

    let mut client = LiveClient::connect(&format!("127.0.0.1:{port}"), Duration::from_secs(30))
        .unwrap_or_else(|e| panic!("{e}"));
    let mut scenes: Vec<(u64, SceneUpdate)> = Vec::new();
    let mut logs: Vec<(u64, Log)> = Vec::new();
    let mut controllers: Vec<(u64, proto::ControllerState)> = Vec::new();
    let mut commands = 0usize;
    let mut estimates: Vec<proto::Estimate> = Vec::new();
    let mut raws = 0usize;
    let deadline = Instant::now() + Duration::from_secs(60);
    while Instant::now() < deadline {
        match client.next() {
            Received::Data {
                topic,
                stamp_ns,
                payload,
            } => match topic.as_str() {
                "/scene" => scenes.push((
                    stamp_ns,
                    SceneUpdate::decode(payload.as_slice()).expect("a SceneUpdate"),
                )),
                "/log" => logs.push((stamp_ns, Log::decode(payload.as_slice()).expect("a Log"))),
                "/controller" => controllers.push((
                    stamp_ns,
                    prost::Message::decode(payload.as_slice()).expect("a ControllerState"),
                )),
                "/command" => commands += 1,
                "/estimate" => {
                    estimates.push(prost::Message::decode(payload.as_slice()).expect("an Estimate"))
                }
                "/raw" => {
                    let _: proto::RawSensorSample =
                        prost::Message::decode(payload.as_slice()).expect("a RawSensorSample");
                    raws += 1;
                }
                _ => {}
            },
            Received::Other => {}
            // The daemon stopped at the end of the demo and closed the connection.
            Received::Closed => break,
        }
    }
    let topics = client.topics();
    let output = demo.wait_with_output().expect("the demo finishes");
    assert!(
        output.status.success(),
        "demo failed: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(
        topics.iter().any(|t| t == "/scene") && topics.iter().any(|t| t == "/log"),
        "advertised: {topics:?}"
    );
    // 50 frames a second over the 3 s hold and the 3 s balance; the client connects
    // once the daemon is up, so somewhat fewer.
    assert!(scenes.len() >= 100, "{} scenes received", scenes.len());

    // The oracle: the log of the same run.
    let log = read_log(&log_path).expect("the demo's log reads back");
    let startup = log
        .events
        .iter()
        .find(|e| e.kind == "startup")
        .expect("a startup event");
    let detail: serde_json::Value = serde_json::from_str(&startup.json).expect("JSON detail");
    // The live view stamps its messages with the log's own wall-clock anchor.
    let offset = i128::from(log.clock_offset_ns.expect("the log's clock anchor"));
    let controller = channel(&log, "/controller");
    let timing = channel(&log, "/timing");
    let deadlines = ints(timing, "deadline_ns");
    let roll = floats(controller, "roll_rad");
    let angle = floats(controller, "pendulum_angle_rad");
    let preset_name = detail["preset"]["name"].as_str().expect("a preset");
    let preset = builtin_preset(preset_name).expect("a built-in preset");
    let geometry = scene_geometry(&preset.bike);
    let mut moved = false;
    for (stamp, scene) in &scenes {
        let deadline = u64::try_from(i128::from(*stamp) - offset).expect("after the epoch");
        let tick = deadlines
            .binary_search(&deadline)
            .unwrap_or_else(|_| panic!("no logged tick at the scene's time {stamp}"));
        let expected = bicycle_scene(&geometry, roll[tick], angle[tick], *stamp);
        assert_eq!(scene, &expected, "scene at tick index {tick}");
        moved |= angle[tick].abs() > 1e-3;
    }
    assert!(moved, "the pendulum never moved in the scenes received");
    // The log's per-tick channels come along at the view's rate, with the log's schema:
    // each /controller message is the logged one of its tick, field for field.
    assert!(
        controllers.len() >= 100 && commands >= 100,
        "{} {commands}",
        controllers.len()
    );
    let logged_ticks = ints(controller, "tick");
    for (stamp, message) in &controllers {
        let deadline = u64::try_from(i128::from(*stamp) - offset).expect("after the epoch");
        let index = deadlines
            .binary_search(&deadline)
            .unwrap_or_else(|_| panic!("no logged tick at the message's time {stamp}"));
        assert_eq!(message.tick, logged_ticks[index]);
        assert_eq!(
            message.roll_rad.map(f64::to_bits),
            Some(roll[index].to_bits())
        );
        assert_eq!(
            message.pendulum_angle_rad.map(f64::to_bits),
            Some(angle[index].to_bits())
        );
    }
    // Raw mode's channels come along too: each estimate is the logged one of its tick.
    assert!(
        topics.iter().any(|t| t == "/raw") && topics.iter().any(|t| t == "/estimate"),
        "advertised: {topics:?}"
    );
    assert!(
        estimates.len() >= 100 && raws >= 100,
        "{} estimates, {raws} raw samples",
        estimates.len()
    );
    let logged_estimate = channel(&log, "/estimate");
    let estimate_ticks = ints(logged_estimate, "tick");
    let estimate_roll = floats(logged_estimate, "roll_rad");
    let estimate_nis = floats(logged_estimate, "nis");
    for message in &estimates {
        let index = estimate_ticks
            .binary_search(&message.tick)
            .unwrap_or_else(|_| panic!("no logged estimate of tick {}", message.tick));
        assert_eq!(
            message.roll_rad.map(f64::to_bits),
            Some(estimate_roll[index].to_bits()),
            "estimated roll of tick {}",
            message.tick
        );
        assert_eq!(
            message.nis.map(f64::to_bits),
            Some(estimate_nis[index].to_bits()),
            "NIS of tick {}",
            message.tick
        );
    }
    // The arm is a mode change (waiting to balancing): it is on the event log.
    assert!(
        logs.iter().any(|(_, l)| l.message.contains("balancing")),
        "log lines: {:?}",
        logs.iter().map(|(_, l)| &l.message).collect::<Vec<_>>()
    );
    let shutdown = log
        .events
        .iter()
        .find(|e| e.kind == "shutdown")
        .expect("a shutdown event");
    let shutdown: serde_json::Value = serde_json::from_str(&shutdown.json).expect("JSON detail");
    let live = &shutdown["live"];
    assert_eq!(live["dropped"], 0, "{live}");
    assert!(live["clients_max"].as_u64() >= Some(1), "{live}");
    std::fs::remove_dir_all(&dir).ok();
}
