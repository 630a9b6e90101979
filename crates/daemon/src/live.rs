//! The live view of a ride: `standstilld run --live [ADDR:PORT]` serves the bicycle's
//! scene and the daemon's events over the Foxglove WebSocket protocol, so that a laptop
//! on the bike's network watches the bicycle roll and the pendulum swing in Foxglove.
//!
//! The server is the Foxglove SDK's (`foxglove::WebSocketServer`, on its own tokio
//! runtime). Nothing of it runs on the control thread: the loop pushes a copy of every
//! `decimation`-th [`TickRecord`] and every [`ModeChange`] into bounded lock-free queues
//! (rtrb) and counts what does not fit, exactly as it feeds the logger; the live thread
//! (normal scheduler, spawned before the loop switches to `SCHED_FIFO`, so that it and
//! the runtime's threads inherit the normal policy) turns them into Foxglove messages.
//! A slow client costs the SDK's per-client backlog (oldest messages dropped), never a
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
//! only. An address beyond loopback needs a token (`--live-token-file`, checked by
//! [`crate::live_gate::live_token`] before anything starts); with a token, on any
//! address, the SDK's server listens on an ephemeral loopback port and the gate
//! ([`crate::live_gate`]) listens on the address asked for, admitting only the clients
//! that give the token. The token is not encrypted on the way (no TLS).

use std::net::{Ipv4Addr, SocketAddr};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::Duration;

use prost::Message as _;
use standstill_controller::events::LogEvent as _;
use standstill_log::foxglove::FoxgloveError;
use standstill_log::foxglove::messages::{Log, SceneUpdate};
use standstill_log::foxglove::{
    Channel, Context, PartialMetadata, RawChannel, Schema, WebSocketServer,
};
use standstill_log::{
    CHANNEL_COMMAND, CHANNEL_CONTROLLER, CHANNEL_ESTIMATE, CHANNEL_LOG, CHANNEL_RAW, CHANNEL_SCENE,
    CHANNEL_SENSOR, CHANNEL_TIMING, ClockAnchor, FILE_DESCRIPTOR_SET, MESSAGE_ENCODING_PROTOBUF,
    SCHEMA_COMMAND, SCHEMA_CONTROLLER, SCHEMA_ENCODING_PROTOBUF, SCHEMA_ESTIMATE, SCHEMA_RAW,
    SCHEMA_SENSOR, SCHEMA_TIMING, SceneGeometry, TickRecord, bicycle_scene, event_log, proto,
};

use crate::DaemonError;
use crate::live_gate::{GateReport, LiveGate, LiveToken};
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

/// How long `spawn` waits for the server to bind before it gives up.
const BIND_TIMEOUT: Duration = Duration::from_secs(10);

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
    /// The address clients connected to (the real port when 0 was asked for): the
    /// gate's when a token was required, the server's otherwise.
    pub address: String,
    /// Scene frames published.
    pub frames: u64,
    /// Events published on the log channel.
    pub events: u64,
    /// The most clients connected at once (sampled at each drain).
    pub clients_max: usize,
    /// Frames and events the loop dropped because the live thread was behind.
    pub dropped: u64,
    /// What the gate admitted and refused, when a token was required.
    pub gate: Option<GateReport>,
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
            "gate": self.gate.map(GateReport::to_json),
        })
    }
}

/// The running live view.
#[derive(Debug)]
pub struct LiveView {
    thread: JoinHandle<LiveReport>,
    done: Arc<AtomicBool>,
    address: SocketAddr,
    /// In front of the server when a token is required.
    gate: Option<LiveGate>,
}

impl LiveView {
    /// Starts the server on `address` and the live thread; returns once the server
    /// listens, so that a port in use is an error at start-up (exit 1), not a silent
    /// missing view. With a `token` the server listens on an ephemeral loopback port
    /// instead and the gate on `address`, in front of it.
    ///
    /// `clock` is the log's anchor (one reading of both clocks at start): the messages
    /// carry the same wall-clock times as the log's, so that Foxglove shows the time of
    /// day and a live frame has the log time of the tick it draws.
    ///
    /// # Errors
    /// [`DaemonError::Live`] when the server or the gate cannot bind or a thread
    /// cannot start.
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
        let (ticks_tx, ticks_rx) = rtrb::RingBuffer::<TickRecord>::new(QUEUE_CAPACITY);
        let (modes_tx, modes_rx) = rtrb::RingBuffer::<ModeChange>::new(QUEUE_CAPACITY);
        let done = Arc::new(AtomicBool::new(false));
        // Behind the gate the server must be off the network: on loopback, on a port the
        // kernel picks (this machine's other users can still reach it there; the SDK
        // has no way to listen for one process only).
        let server_address = if token.is_some() {
            SocketAddr::from((Ipv4Addr::LOCALHOST, 0))
        } else {
            address
        };
        let (bound_tx, bound_rx) = mpsc::channel::<Result<SocketAddr, String>>();
        let thread_done = Arc::clone(&done);
        let thread = std::thread::Builder::new()
            .name("standstilld-live".into())
            .spawn(move || {
                live_thread(
                    server_address,
                    geometry,
                    clock,
                    ticks_rx,
                    modes_rx,
                    &thread_done,
                    &bound_tx,
                )
            })
            .map_err(|e| live_error(format!("cannot start the live thread: {e}")))?;
        let bound = match bound_rx.recv_timeout(BIND_TIMEOUT) {
            Ok(Ok(bound)) => bound,
            Ok(Err(reason)) => {
                let _ = thread.join();
                return Err(live_error(reason));
            }
            Err(_) => {
                done.store(true, Ordering::Release);
                return Err(live_error(format!(
                    "the server did not start within {} s",
                    BIND_TIMEOUT.as_secs()
                )));
            }
        };
        let gate = match token {
            Some(token) => match LiveGate::spawn(address, bound, token) {
                Ok(gate) => Some(gate),
                Err(e) => {
                    done.store(true, Ordering::Release);
                    let _ = thread.join();
                    return Err(live_error(format!("cannot listen for clients: {e}")));
                }
            },
            None => None,
        };
        let decimation = (rate_hz / LIVE_RATE_HZ).round().max(1.0) as u64;
        Ok((
            LiveView {
                thread,
                done,
                address: gate.as_ref().map_or(bound, LiveGate::address),
                gate,
            },
            LiveQueues {
                ticks: ticks_tx,
                modes: modes_tx,
                decimation,
                dropped: 0,
            },
        ))
    }

    /// The address clients connect to (with the real port when 0 was asked for): the
    /// gate's when a token is required, the server's otherwise.
    pub fn address(&self) -> SocketAddr {
        self.address
    }

    /// Whether clients must give a token (the gate is in front of the server).
    pub fn requires_token(&self) -> bool {
        self.gate.is_some()
    }

    /// Stops the gate, then the live thread and the server once the queues are
    /// drained; `dropped` is the loop's count ([`LiveQueues::dropped`]).
    pub fn finish(self, dropped: u64) -> LiveReport {
        // The gate first, so that no client comes in while the server stops.
        let gate = self.gate.map(LiveGate::finish);
        self.done.store(true, Ordering::Release);
        let mut report = self.thread.join().unwrap_or_default();
        report.address = self.address.to_string();
        report.dropped = dropped;
        report.gate = gate;
        report
    }
}

/// A per-tick channel of the log on `context`: protobuf, with the log's schema.
fn per_tick_channel(
    context: &Arc<Context>,
    topic: &str,
    schema: &str,
) -> Result<Arc<RawChannel>, FoxgloveError> {
    context
        .channel_builder(topic)
        .message_encoding(MESSAGE_ENCODING_PROTOBUF)
        .schema(Schema::new(
            schema,
            SCHEMA_ENCODING_PROTOBUF,
            FILE_DESCRIPTOR_SET,
        ))
        .build_raw()
}

/// The channel in `slot`, opened on `context` first if it is not yet (`None` when that
/// fails; it is tried again next time).
fn opened<'a>(
    slot: &'a mut Option<Arc<RawChannel>>,
    context: &Arc<Context>,
    topic: &str,
    schema: &str,
) -> Option<&'a Arc<RawChannel>> {
    if slot.is_none() {
        *slot = per_tick_channel(context, topic, schema).ok();
    }
    slot.as_ref()
}

/// The per-tick channels of the log, served at the view's rate.
struct TickChannels {
    sensor: Arc<RawChannel>,
    command: Arc<RawChannel>,
    controller: Arc<RawChannel>,
    timing: Arc<RawChannel>,
    /// Raw mode's `/raw` and `/estimate`, opened by the first tick that has them (a
    /// daemon on the exact state never advertises them).
    raw: Option<Arc<RawChannel>>,
    estimate: Option<Arc<RawChannel>>,
}

impl TickChannels {
    /// The four channels every tick has.
    fn open(context: &Arc<Context>) -> Result<Self, FoxgloveError> {
        Ok(Self {
            sensor: per_tick_channel(context, CHANNEL_SENSOR, SCHEMA_SENSOR)?,
            command: per_tick_channel(context, CHANNEL_COMMAND, SCHEMA_COMMAND)?,
            controller: per_tick_channel(context, CHANNEL_CONTROLLER, SCHEMA_CONTROLLER)?,
            timing: per_tick_channel(context, CHANNEL_TIMING, SCHEMA_TIMING)?,
            raw: None,
            estimate: None,
        })
    }

    /// Sends one tick's messages, encoded as the log writer encodes them. A raw-mode
    /// channel that cannot be opened is skipped (and tried again next tick): the view
    /// then lacks it, the loop and the log are untouched.
    fn send(
        &mut self,
        context: &Arc<Context>,
        record: &TickRecord,
        stamp_ns: u64,
        scratch: &mut Vec<u8>,
    ) {
        let mut send = |channel: &RawChannel, message: &dyn Fn(&mut Vec<u8>)| {
            // No client subscribed: nothing to encode.
            if !channel.has_sinks() {
                return;
            }
            scratch.clear();
            message(scratch);
            channel.log_with_meta(scratch, PartialMetadata::with_log_time(stamp_ns));
        };
        // Encoding into a Vec cannot fail (it grows); the results are ignored for that.
        send(&self.sensor, &|buf| {
            let _ = proto::SensorSample::from(&record.sensor).encode(buf);
        });
        send(&self.command, &|buf| {
            let _ = proto::MotorCommand::from(&record.command).encode(buf);
        });
        send(&self.controller, &|buf| {
            let _ = proto::ControllerState::from(&record.controller).encode(buf);
        });
        send(&self.timing, &|buf| {
            let _ = proto::Timing::from(&record.timing).encode(buf);
        });
        if let Some(raw) = &record.raw
            && let Some(channel) = opened(&mut self.raw, context, CHANNEL_RAW, SCHEMA_RAW)
        {
            send(channel, &|buf| {
                let _ = proto::RawSensorSample::from(raw).encode(buf);
            });
        }
        if let Some(estimate) = &record.estimate
            && let Some(channel) = opened(
                &mut self.estimate,
                context,
                CHANNEL_ESTIMATE,
                SCHEMA_ESTIMATE,
            )
        {
            send(channel, &|buf| {
                let _ = proto::Estimate::from(estimate).encode(buf);
            });
        }
    }
}

/// The live thread: binds the server, reports the bound address (or why not), then
/// publishes what the loop hands over until `done`.
fn live_thread(
    address: SocketAddr,
    geometry: SceneGeometry,
    clock: ClockAnchor,
    mut ticks: rtrb::Consumer<TickRecord>,
    mut modes: rtrb::Consumer<ModeChange>,
    done: &AtomicBool,
    bound: &mpsc::Sender<Result<SocketAddr, String>>,
) -> LiveReport {
    // A context of our own rather than the SDK's global one: only these channels, only
    // this server. No capability is declared (and no handler given, which would declare
    // one): clients may subscribe, never publish, set parameters or call services.
    let context = Context::new();
    let server = WebSocketServer::new()
        .name(concat!("standstilld ", env!("CARGO_PKG_VERSION")))
        .context(&context)
        .bind(address.ip().to_string(), address.port())
        .start_blocking();
    let server = match server {
        Ok(server) => server,
        Err(e) => {
            let _ = bound.send(Err(format!("cannot serve the live view: {e}")));
            return LiveReport::default();
        }
    };
    let scene_channel: Channel<SceneUpdate> = context.channel_builder(CHANNEL_SCENE).build();
    let log_channel: Channel<Log> = context.channel_builder(CHANNEL_LOG).build();
    let mut channels = match TickChannels::open(&context) {
        Ok(channels) => channels,
        Err(e) => {
            let _ = bound.send(Err(format!("cannot open the live channels: {e}")));
            return LiveReport::default();
        }
    };
    let _ = bound.send(Ok(SocketAddr::new(address.ip(), server.port())));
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
            scene_channel.log_with_time(&scene, stamp);
            channels.send(&context, &record, stamp, &mut scratch);
            report.frames += 1;
        }
        while let Ok(change) = modes.pop() {
            let stamp = wall(change.stamp_ns);
            let event = change.event();
            if let Ok(detail) = serde_json::to_value(&event) {
                let line = event_log(stamp, event.kind(), event.level(), &detail);
                log_channel.log_with_time(&line, stamp);
            }
            report.events += 1;
        }
        report.clients_max = report.clients_max.max(server.client_count());
        if finished {
            break;
        }
        std::thread::sleep(POLL);
    }
    // Stops accepting clients and closes the open connections.
    server.stop().wait_blocking();
    report
}
