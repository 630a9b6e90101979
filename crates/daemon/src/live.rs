//! The live view of a ride: `standstilld run --live [ADDR:PORT]` serves the bicycle's
//! scene and the daemon's events over the Foxglove WebSocket protocol, so that a laptop
//! on the bike's network watches the bicycle roll and the pendulum swing in Foxglove.
//!
//! The server is our own ([`crate::live_server`]: the protocol on std threads and
//! `tungstenite`, so that the token is checked in the handshake, on the one port
//! there is). Nothing of it runs on the control thread: the loop pushes a copy of every
//! `decimation`-th [`TickRecord`] and every [`ModeChange`] into bounded lock-free queues
//! (rtrb) and counts what does not fit, exactly as it feeds the logger; the live thread
//! (normal scheduler, spawned before the loop switches to `SCHED_FIFO`, so that it and
//! the server's threads inherit the normal policy) turns them into Foxglove messages.
//! A slow client costs its own bounded queue (messages dropped and counted), never a
//! tick.
//!
//! The channels are the log's own, with the log's schemas and encodings: the scene
//! ([`standstill_log::CHANNEL_SCENE`]) and the events ([`standstill_log::CHANNEL_LOG`]),
//! built by the same functions as in the log, and the per-tick `/sensor`, `/command`,
//! `/controller` and `/timing` messages (at the view's rate), encoded by the same `From`
//! conversions as the log writer's; in raw mode also `/raw` (the driver's raw sample)
//! and `/estimate` (the estimator's state, innovations and NIS), advertised with the
//! first tick that carries them. So the layout in `docs/foxglove-layout.json` works
//! on a live daemon as on a log file, and a live message is byte for byte the log's
//! message of the same tick.
//!
//! The view is read-only: the server declares no capability (no client publishing, no
//! parameters, no services, no assets), so a client can subscribe and nothing else.
//!
//! Who may watch: `--live` alone serves on [`DEFAULT_ADDRESS`], this machine's loopback
//! only (where every local user may watch, unless a token is given). An address beyond
//! loopback needs a token (`--live-token-file`, checked by
//! [`crate::live_gate::live_token`] before anything starts); with a token, on any
//! address, the server admits only the handshakes that give it
//! ([`crate::live_gate::admits`]). The token is not encrypted on the way (no TLS).

use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use prost::Message as _;
use standstill_controller::events::LogEvent as _;
use standstill_log::foxglove::Encode;
use standstill_log::foxglove::messages::{Log, SceneUpdate};
use standstill_log::{
    CHANNEL_COMMAND, CHANNEL_CONTROLLER, CHANNEL_ESTIMATE, CHANNEL_LOG, CHANNEL_RAW, CHANNEL_SCENE,
    CHANNEL_SENSOR, CHANNEL_TIMING, ClockAnchor, FILE_DESCRIPTOR_SET, MESSAGE_ENCODING_PROTOBUF,
    SCHEMA_COMMAND, SCHEMA_CONTROLLER, SCHEMA_ENCODING_PROTOBUF, SCHEMA_ESTIMATE, SCHEMA_RAW,
    SCHEMA_SENSOR, SCHEMA_TIMING, SceneGeometry, TickRecord, bicycle_scene, event_log, proto,
};

use crate::DaemonError;
use crate::live_gate::{GateReport, LiveToken};
use crate::live_server::{ChannelSpec, LiveServer};
use crate::logger::ModeChange;

/// Where `--live` without an address serves: this machine's loopback only, Foxglove's
/// usual port.
pub const DEFAULT_ADDRESS: &str = "127.0.0.1:8765";

/// The live view's frame rate, Hz: enough for the eye (the bicycle's fastest mode is a
/// few hertz), and it keeps the WebSocket traffic at a few tens of kB/s whatever the
/// loop's rate.
pub const LIVE_RATE_HZ: f64 = 50.0;

/// Capacity of the loop-to-live queues, frames: about 5 s at [`LIVE_RATE_HZ`].
const QUEUE_CAPACITY: usize = 256;

/// How often the live thread drains its queues.
const POLL: Duration = Duration::from_millis(5);

/// The loop's side of the live view.
#[derive(Debug)]
pub struct LiveQueues {
    /// Every `decimation`-th tick.
    pub ticks: rtrb::Producer<TickRecord>,
    /// Every change of the safety mode.
    pub modes: rtrb::Producer<ModeChange>,
    /// Push a tick when `tick % decimation == 0`.
    pub decimation: u64,
    /// Frames the loop could not push (the live thread was behind).
    pub dropped: u64,
}

impl LiveQueues {
    /// Called by the loop each tick: hands the record over when it is one of the
    /// view's frames, counts it when the queue is full. Never blocks, never allocates.
    pub fn offer_tick(&mut self, record: &TickRecord) {
        if record.timing.tick % self.decimation == 0 && self.ticks.push(*record).is_err() {
            self.dropped += 1;
        }
    }

    /// Called by the loop on a change of the safety mode.
    pub fn offer_mode(&mut self, change: ModeChange) {
        if self.modes.push(change).is_err() {
            self.dropped += 1;
        }
    }
}

/// What the live view did, for the shutdown event and the exit lines.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct LiveReport {
    /// The address clients connected to (the real port when 0 was asked for).
    pub address: String,
    /// Scene frames published.
    pub frames: u64,
    /// Events published on the log channel.
    pub events: u64,
    /// The most clients connected at once (sampled at each drain).
    pub clients_max: usize,
    /// Frames and events the loop dropped because the live thread was behind.
    pub dropped: u64,
    /// Messages dropped because a client was behind (its queue full).
    pub dropped_to_clients: u64,
    /// Who was let in and who was not (with `requires_token`, the token's check).
    pub gate: GateReport,
    /// Whether a client had to give a token.
    pub requires_token: bool,
}

impl LiveReport {
    /// The report as JSON (the shutdown event's `live`).
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "address": self.address,
            "frames": self.frames,
            "events": self.events,
            "clients_max": self.clients_max,
            "dropped": self.dropped,
            "dropped_to_clients": self.dropped_to_clients,
            "requires_token": self.requires_token,
            "gate": self.gate.to_json(),
        })
    }
}

/// The running live view.
#[derive(Debug)]
pub struct LiveView {
    thread: JoinHandle<(LiveReport, LiveServer)>,
    done: Arc<AtomicBool>,
    address: SocketAddr,
    requires_token: bool,
}

impl LiveView {
    /// Starts the server on `address` (a client must give `token` when there is one)
    /// and the live thread; returns once the server listens, so that a port in use is
    /// an error at start-up (exit 1), not a silent missing view.
    ///
    /// `clock` is the log's anchor (one reading of both clocks at start): the messages
    /// carry the same wall-clock times as the log's, so that Foxglove shows the time of
    /// day and a live frame has the log time of the tick it draws.
    ///
    /// # Errors
    /// [`DaemonError::Live`] when the server cannot bind or a thread cannot start.
    pub fn spawn(
        address: SocketAddr,
        token: Option<LiveToken>,
        geometry: SceneGeometry,
        clock: ClockAnchor,
        rate_hz: f64,
    ) -> Result<(LiveView, LiveQueues), DaemonError> {
        let live_error = |reason: String| DaemonError::Live {
            address: address.to_string(),
            reason,
        };
        let requires_token = token.is_some();
        let server = LiveServer::bind(
            address,
            token,
            concat!("standstilld ", env!("CARGO_PKG_VERSION")),
        )
        .map_err(|e| live_error(format!("cannot serve the live view: {e}")))?;
        let bound = server.address();
        let (ticks_tx, ticks_rx) = rtrb::RingBuffer::<TickRecord>::new(QUEUE_CAPACITY);
        let (modes_tx, modes_rx) = rtrb::RingBuffer::<ModeChange>::new(QUEUE_CAPACITY);
        let done = Arc::new(AtomicBool::new(false));
        let thread_done = Arc::clone(&done);
        let thread = std::thread::Builder::new()
            .name("standstilld-live".into())
            .spawn(move || live_thread(server, geometry, clock, ticks_rx, modes_rx, &thread_done))
            .map_err(|e| live_error(format!("cannot start the live thread: {e}")))?;
        let decimation = (rate_hz / LIVE_RATE_HZ).round().max(1.0) as u64;
        Ok((
            LiveView {
                thread,
                done,
                address: bound,
                requires_token,
            },
            LiveQueues {
                ticks: ticks_tx,
                modes: modes_tx,
                decimation,
                dropped: 0,
            },
        ))
    }

    /// The address clients connect to (with the real port when 0 was asked for).
    pub fn address(&self) -> SocketAddr {
        self.address
    }

    /// Whether clients must give a token.
    pub fn requires_token(&self) -> bool {
        self.requires_token
    }

    /// Stops the live thread once the queues are drained, then the server (its port
    /// and every connection closed); `dropped` is the loop's count
    /// ([`LiveQueues::dropped`]).
    pub fn finish(self, dropped: u64) -> LiveReport {
        self.done.store(true, Ordering::Release);
        let Ok((mut report, server)) = self.thread.join() else {
            return LiveReport {
                address: self.address.to_string(),
                dropped,
                requires_token: self.requires_token,
                ..LiveReport::default()
            };
        };
        let counts = server.stop();
        report.address = self.address.to_string();
        report.dropped = dropped;
        report.dropped_to_clients = counts.dropped;
        report.gate = counts.gate;
        report.requires_token = self.requires_token;
        report
    }
}

/// A per-tick channel of the log: protobuf, with the log's schema.
fn per_tick_channel(server: &LiveServer, topic: &str, schema: &str) -> Option<u32> {
    server.add_channel(ChannelSpec {
        topic: topic.to_owned(),
        encoding: MESSAGE_ENCODING_PROTOBUF.to_owned(),
        schema_name: schema.to_owned(),
        schema_encoding: SCHEMA_ENCODING_PROTOBUF.to_owned(),
        schema: FILE_DESCRIPTOR_SET.to_vec(),
    })
}

/// A channel of one of the SDK's well-known messages (the scene, the events), with
/// the SDK's schema and encoding.
fn well_known_channel<T: Encode>(server: &LiveServer, topic: &str) -> Option<u32> {
    let schema = T::get_schema()?;
    server.add_channel(ChannelSpec {
        topic: topic.to_owned(),
        encoding: T::get_message_encoding(),
        schema_name: schema.name,
        schema_encoding: schema.encoding,
        schema: schema.data.into_owned(),
    })
}

/// The per-tick channels of the log, served at the view's rate.
struct TickChannels {
    sensor: Option<u32>,
    command: Option<u32>,
    controller: Option<u32>,
    timing: Option<u32>,
    /// Raw mode's `/raw` and `/estimate`, added by the first tick that has them (a
    /// daemon on the exact state never advertises them).
    raw: Option<u32>,
    estimate: Option<u32>,
}

impl TickChannels {
    /// The four channels every tick has.
    fn open(server: &LiveServer) -> Self {
        Self {
            sensor: per_tick_channel(server, CHANNEL_SENSOR, SCHEMA_SENSOR),
            command: per_tick_channel(server, CHANNEL_COMMAND, SCHEMA_COMMAND),
            controller: per_tick_channel(server, CHANNEL_CONTROLLER, SCHEMA_CONTROLLER),
            timing: per_tick_channel(server, CHANNEL_TIMING, SCHEMA_TIMING),
            raw: None,
            estimate: None,
        }
    }

    /// Sends one tick's messages, encoded as the log writer encodes them, to the
    /// clients subscribed to each.
    fn send(
        &mut self,
        server: &LiveServer,
        record: &TickRecord,
        stamp_ns: u64,
        scratch: &mut Vec<u8>,
    ) {
        let mut send = |channel: Option<u32>, message: &dyn Fn(&mut Vec<u8>)| {
            // No client subscribed: nothing to encode.
            let Some(channel) = channel.filter(|&c| server.has_subscribers(c)) else {
                return;
            };
            scratch.clear();
            message(scratch);
            server.publish(channel, stamp_ns, scratch);
        };
        // Encoding into a Vec cannot fail (it grows); the results are ignored for that.
        send(self.sensor, &|buf| {
            let _ = proto::SensorSample::from(&record.sensor).encode(buf);
        });
        send(self.command, &|buf| {
            let _ = proto::MotorCommand::from(&record.command).encode(buf);
        });
        send(self.controller, &|buf| {
            let _ = proto::ControllerState::from(&record.controller).encode(buf);
        });
        send(self.timing, &|buf| {
            let _ = proto::Timing::from(&record.timing).encode(buf);
        });
        if let Some(raw) = &record.raw {
            if self.raw.is_none() {
                self.raw = per_tick_channel(server, CHANNEL_RAW, SCHEMA_RAW);
            }
            send(self.raw, &|buf| {
                let _ = proto::RawSensorSample::from(raw).encode(buf);
            });
        }
        if let Some(estimate) = &record.estimate {
            if self.estimate.is_none() {
                self.estimate = per_tick_channel(server, CHANNEL_ESTIMATE, SCHEMA_ESTIMATE);
            }
            send(self.estimate, &|buf| {
                let _ = proto::Estimate::from(estimate).encode(buf);
            });
        }
    }
}

/// Encodes a well-known message into `scratch` and publishes it on `channel`.
fn send_well_known<T: Encode>(
    server: &LiveServer,
    channel: Option<u32>,
    message: &T,
    stamp_ns: u64,
    scratch: &mut Vec<u8>,
) {
    let Some(channel) = channel.filter(|&c| server.has_subscribers(c)) else {
        return;
    };
    scratch.clear();
    if message.encode(scratch).is_ok() {
        server.publish(channel, stamp_ns, scratch);
    }
}

/// The live thread: publishes what the loop hands over until `done`, then hands the
/// server back to be stopped.
fn live_thread(
    server: LiveServer,
    geometry: SceneGeometry,
    clock: ClockAnchor,
    mut ticks: rtrb::Consumer<TickRecord>,
    mut modes: rtrb::Consumer<ModeChange>,
    done: &AtomicBool,
) -> (LiveReport, LiveServer) {
    let scene_channel = well_known_channel::<SceneUpdate>(&server, CHANNEL_SCENE);
    let log_channel = well_known_channel::<Log>(&server, CHANNEL_LOG);
    let mut channels = TickChannels::open(&server);
    let mut scratch = Vec::with_capacity(256);
    let wall = |monotonic_ns: u64| clock.wall_clock_ns(monotonic_ns);

    let mut report = LiveReport::default();
    loop {
        // Read before draining, so that what the loop pushed before it set `done` is
        // still published.
        let finished = done.load(Ordering::Acquire);
        while let Ok(record) = ticks.pop() {
            let [roll, _, pendulum_angle, _, _] = record.controller.state;
            let stamp = wall(record.timing.deadline_ns);
            let scene = bicycle_scene(&geometry, roll, pendulum_angle, stamp);
            send_well_known(&server, scene_channel, &scene, stamp, &mut scratch);
            channels.send(&server, &record, stamp, &mut scratch);
            report.frames += 1;
        }
        while let Ok(change) = modes.pop() {
            let stamp = wall(change.stamp_ns);
            let event = change.event();
            if let Ok(detail) = serde_json::to_value(&event) {
                let line = event_log(stamp, event.kind(), event.level(), &detail);
                send_well_known(&server, log_channel, &line, stamp, &mut scratch);
            }
            report.events += 1;
        }
        report.clients_max = report.clients_max.max(server.client_count());
        if finished {
            break;
        }
        std::thread::sleep(POLL);
    }
    (report, server)
}
