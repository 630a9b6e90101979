//! The live view: while the demo runs with `--live` (on raw sensors, the default), a
//! WebSocket client on the loopback address speaks the Foxglove protocol to the daemon,
//! subscribes to the bicycle's scene, the event log and the per-tick channels (raw
//! mode's `/raw` and `/estimate` among them), and receives them. Every scene it receives
//! is checked against the log of the same run: the tick whose deadline is the scene's
//! time (through the log's wall-clock anchor), drawn from that tick's logged roll and
//! pendulum angle; every estimate is the logged one of its tick. The server declares
//! no capability: the view is read-only.
//!
//! Beyond loopback the daemon refuses to start without a private token file, and with
//! one only a client that gives the token is let through its gate: the others get
//! `401 Unauthorized`, and the shutdown event counts both.

mod common;

use std::net::TcpListener;
use std::os::unix::fs::PermissionsExt as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use common::foxglove_client::{LiveClient, Received};
use common::*;
use standstill_daemon::log_files::scene_geometry;
use standstill_dynamics::builtin_preset;
use standstill_log::foxglove::Decode;
use standstill_log::foxglove::messages::{Log, SceneUpdate};
use standstill_log::{LogContents, bicycle_scene, proto, read_log};

/// A port that was free a moment ago, on every address (so on loopback too).
fn free_port() -> u16 {
    TcpListener::bind("0.0.0.0:0")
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
    let capabilities = client.capabilities().map(<[String]>::to_vec);
    // Each channel is advertised with the schema a client decodes it by: the SDK's
    // own for the scene and the events, the log's descriptor set for the per-tick
    // messages, base64 as the protocol wants for binary schemas.
    let schema_of = |topic: &str| {
        let channel = client
            .advertised(topic)
            .unwrap_or_else(|| panic!("{topic} not advertised"));
        assert_eq!(channel["encoding"], "protobuf", "{channel}");
        assert_eq!(channel["schemaEncoding"], "protobuf", "{channel}");
        let schema = channel["schema"].as_str().expect("a schema");
        (
            channel["schemaName"]
                .as_str()
                .unwrap_or_default()
                .to_owned(),
            data_encoding::BASE64
                .decode(schema.as_bytes())
                .expect("base64"),
        )
    };
    let scene_schema =
        <SceneUpdate as standstill_log::foxglove::Encode>::get_schema().expect("the SDK's schema");
    assert_eq!(
        schema_of("/scene"),
        (scene_schema.name.clone(), scene_schema.data.to_vec())
    );
    assert_eq!(schema_of("/log").0, "foxglove.Log");
    assert_eq!(
        schema_of("/sensor"),
        (
            standstill_log::SCHEMA_SENSOR.to_owned(),
            standstill_log::FILE_DESCRIPTOR_SET.to_vec()
        )
    );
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
    // Read-only: no client publishing, parameters, services or assets.
    assert_eq!(capabilities, Some(Vec::new()), "the server's capabilities");
    // 50 frames a second over the 3 s hold and the 3 s balance; the client connects
    // once the daemon is up, so somewhat fewer.
    assert!(scenes.len() >= 100, "{} scenes received", scenes.len());

    // The oracle: the log of the same run.
    let log = read_log(&log_path).expect("the demo's log reads back");
    assert_scenes_are_the_logs(&log, &scenes);
    // The live view stamps its messages with the log's own wall-clock anchor.
    let offset = i128::from(log.clock_offset_ns.expect("the log's clock anchor"));
    let controller = channel(&log, "/controller");
    let deadlines = ints(channel(&log, "/timing"), "deadline_ns");
    let roll = floats(controller, "roll_rad");
    let angle = floats(controller, "pendulum_angle_rad");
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
    let live = &event_detail(&log, "shutdown")["live"];
    assert_eq!(live["dropped"], 0, "{live}");
    assert!(live["clients_max"].as_u64() >= Some(1), "{live}");
    // On loopback without a token file every handshake is admitted.
    assert_eq!(live["requires_token"], false, "{live}");
    assert_eq!(live["gate"]["refused"], 0, "{live}");
    assert!(live["gate"]["accepted"].as_u64() >= Some(1), "{live}");
    std::fs::remove_dir_all(&dir).ok();
}

/// Every scene received is the one the log's tick at its time draws (through the log's
/// wall-clock anchor), and the pendulum moved in them.
fn assert_scenes_are_the_logs(log: &LogContents, scenes: &[(u64, SceneUpdate)]) {
    let detail = event_detail(log, "startup");
    let offset = i128::from(log.clock_offset_ns.expect("the log's clock anchor"));
    let controller = channel(log, "/controller");
    let deadlines = ints(channel(log, "/timing"), "deadline_ns");
    let roll = floats(controller, "roll_rad");
    let angle = floats(controller, "pendulum_angle_rad");
    let preset_name = detail["preset"]["name"].as_str().expect("a preset");
    let preset = builtin_preset(preset_name).expect("a built-in preset");
    let geometry = scene_geometry(&preset.bike);
    let mut moved = false;
    for (stamp, scene) in scenes {
        let deadline = u64::try_from(i128::from(*stamp) - offset).expect("after the epoch");
        let tick = deadlines
            .binary_search(&deadline)
            .unwrap_or_else(|_| panic!("no logged tick at the scene's time {stamp}"));
        let expected = bicycle_scene(&geometry, roll[tick], angle[tick], *stamp);
        assert_eq!(scene, &expected, "scene at tick index {tick}");
        moved |= angle[tick].abs() > 1e-3;
    }
    assert!(moved, "the pendulum never moved in the scenes received");
}

/// A token file in `dir` holding `token`, with `mode`.
fn token_file(dir: &Path, name: &str, token: &str, mode: u32) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, format!("{token}\n")).expect("write the token file");
    std::fs::set_permissions(&path, std::fs::Permissions::from_mode(mode)).expect("chmod");
    path
}

/// `standstilld run` with `args` and a safety net (it stops by itself after a while,
/// should it start after all); returns how it ended.
fn run_daemon(dir: &Path, args: &[&str]) -> Output {
    Command::new(BIN)
        .args(["run", "--stop-after-s", "20", "--prefix"])
        .arg(format!(
            "standstill-test-live-refused-{}",
            std::process::id()
        ))
        .arg("--log")
        .arg(dir.join("refused.mcap"))
        .args(args)
        // A systemd credentials directory would loosen the mode check (see
        // live_gate); these files are not credentials.
        .env_remove("CREDENTIALS_DIRECTORY")
        .output()
        .expect("start standstilld run")
}

#[test]
fn beyond_loopback_the_daemon_refuses_to_start_without_a_private_token_file() {
    let dir = scratch_dir("live-refused");
    let open = format!("0.0.0.0:{}", free_port());

    let output = run_daemon(&dir, &["--live", &open]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("--live-token-file") && stderr.contains(&open),
        "{stderr}"
    );

    let token = "a-token-long-enough-for-the-gate";
    let readable = token_file(&dir, "readable.token", token, 0o644);
    let output = run_daemon(
        &dir,
        &[
            "--live",
            &open,
            "--live-token-file",
            &readable.display().to_string(),
        ],
    );
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains(&readable.display().to_string()) && stderr.contains("mode 0644"),
        "{stderr}"
    );
    // Nor does the token leak into the message.
    assert!(!stderr.contains(token), "{stderr}");

    let short = token_file(&dir, "short.token", "15-characters..", 0o600);
    let output = run_daemon(
        &dir,
        &[
            "--live",
            &open,
            "--live-token-file",
            &short.display().to_string(),
        ],
    );
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains(&short.display().to_string())
            && stderr.contains("15 characters")
            && stderr.contains("at least 16"),
        "{stderr}"
    );

    // `--live` alone is loopback's default address; a token file given there is
    // checked there too.
    let output = run_daemon(
        &dir,
        &[
            "--live",
            "--live-token-file",
            &readable.display().to_string(),
        ],
    );
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("live view on 127.0.0.1:8765: token file"),
        "{stderr}"
    );
    // Refused before anything started: no log was opened.
    assert!(!dir.join("refused.mcap").exists());
    std::fs::remove_dir_all(&dir).ok();
}

/// The HTTP status the live view answers a WebSocket handshake to `url` with, retrying
/// while nothing listens there yet (for up to `within`); 101 for a handshake that
/// succeeds.
fn handshake_status(url: &str, bearer: Option<&str>, within: Duration) -> u16 {
    use tungstenite::client::IntoClientRequest as _;
    let start = Instant::now();
    loop {
        let mut request = url.into_client_request().expect("a WebSocket URL");
        let headers = request.headers_mut();
        headers.insert(
            "Sec-WebSocket-Protocol",
            "foxglove.sdk.v1".parse().expect("a header value"),
        );
        if let Some(token) = bearer {
            headers.insert(
                "Authorization",
                format!("Bearer {token}").parse().expect("a header value"),
            );
        }
        match tungstenite::connect(request) {
            Ok((_, response)) => return response.status().as_u16(),
            Err(tungstenite::Error::Http(response)) => return response.status().as_u16(),
            // Nothing listens yet (tungstenite's word for a refused connection): the
            // daemon is starting.
            Err(tungstenite::Error::Url(tungstenite::error::UrlError::UnableToConnect(_)))
                if start.elapsed() < within =>
            {
                std::thread::sleep(Duration::from_millis(100));
            }
            Err(e) => panic!("handshake with {url}: {e}"),
        }
    }
}

#[test]
fn beyond_loopback_only_a_client_with_the_token_is_let_through() {
    let dir = scratch_dir("live-gate");
    let log_path = dir.join("gate.mcap");
    let token = "Zm9yLXRoZS1saXZlLXZpZXcncy1nYXRl+/=";
    let token_path = token_file(&dir, "live.token", token, 0o600);
    let port = free_port();
    let demo = Command::new(BIN)
        .args(["demo", "--json", "--duration", "3", "--live"])
        .arg(format!("0.0.0.0:{port}"))
        .arg("--live-token-file")
        .arg(&token_path)
        .arg("--log")
        .arg(&log_path)
        .env_remove("CREDENTIALS_DIRECTORY")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start standstilld demo");

    let base = format!("ws://127.0.0.1:{port}/");
    let within = Duration::from_secs(30);
    // The first answer also says the gate is up: the connections refused below are
    // all the gate's, none a closed port's.
    assert_eq!(handshake_status(&base, None, within), 401, "no token");
    let wrong = "a-wrong-token-of-the-same-kind..";
    assert_eq!(
        handshake_status(&format!("{base}?token={wrong}"), None, within),
        401,
        "a wrong token in the query"
    );
    assert_eq!(
        handshake_status(&base, Some(wrong), within),
        401,
        "a wrong bearer token"
    );
    assert_eq!(
        handshake_status(&base, Some(token), within),
        101,
        "the bearer token"
    );

    // With the token in the query, as Foxglove's connection dialog sends it (its `+`,
    // `/` and `=` as they are), the view is the one on loopback.
    let mut client = LiveClient::connect(&format!("127.0.0.1:{port}/?token={token}"), within)
        .unwrap_or_else(|e| panic!("{e}"));
    let mut scenes: Vec<(u64, SceneUpdate)> = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(60);
    while Instant::now() < deadline {
        match client.next() {
            Received::Data {
                topic,
                stamp_ns,
                payload,
            } if topic == "/scene" => scenes.push((
                stamp_ns,
                SceneUpdate::decode(payload.as_slice()).expect("a SceneUpdate"),
            )),
            Received::Data { .. } | Received::Other => {}
            Received::Closed => break,
        }
    }
    let output = demo.wait_with_output().expect("the demo finishes");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "demo failed: {stderr}");
    assert!(stderr.contains("token required"), "{stderr}");
    assert!(!stderr.contains(token), "the token is printed: {stderr}");
    assert!(scenes.len() >= 100, "{} scenes received", scenes.len());
    let log = read_log(&log_path).expect("the demo's log reads back");
    assert_scenes_are_the_logs(&log, &scenes);

    // The shutdown event counts the gate's decisions: the three refusals, the two
    // clients let through (the bearer's handshake and the watcher).
    let live = &event_detail(&log, "shutdown")["live"];
    assert_eq!(live["address"], format!("0.0.0.0:{port}"), "{live}");
    assert_eq!(
        live["gate"],
        serde_json::json!({"accepted": 2, "refused": 3, "busy": 0}),
        "{live}"
    );
    std::fs::remove_dir_all(&dir).ok();
}
