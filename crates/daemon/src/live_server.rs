//! The live view's server: the Foxglove WebSocket protocol, as much of it as a
//! read-only view needs, on std threads and `tungstenite`.
//!
//! Why not the Foxglove SDK's server: it has no way to ask for a token, so a token had
//! to be checked by a proxy in front of it, and the SDK's own port behind that proxy
//! (on loopback) stayed open to every local user. Here the token is checked in the
//! WebSocket handshake itself ([`crate::live_gate::admits`]), on the one port there is.
//!
//! What it speaks (the protocol's `foxglove.websocket.v1`, which the SDK calls
//! `foxglove.sdk.v1`; a client offers either in `Sec-WebSocket-Protocol`):
//! on connecting, a `serverInfo` (no capabilities: a client may subscribe, never
//! publish, set parameters, call services or fetch assets) and an `advertise` of every
//! channel, with its schema; a channel added later is advertised then. A client's
//! `subscribe` and `unsubscribe` choose what it is sent: each message as a binary frame
//! (opcode 1, the subscription's id, the log time, the payload). Anything else a client
//! sends is ignored.
//!
//! One thread accepts (polling a stop flag, so that stopping closes the port), one per
//! client serves it (at most [`MAX_CLIENTS`], those still in their handshake
//! included; beyond that `503`). Publishing never blocks: each client has a bounded
//! queue, and a message that does not fit is dropped and counted (a slow client loses
//! frames, never the live thread, never a tick).

use std::io::ErrorKind;
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tungstenite::protocol::WebSocketConfig;
use tungstenite::{Message, WebSocket};

use crate::live_gate::{self, GateReport, LiveToken, Refusal};

/// Clients at once, those still in their handshake included.
pub const MAX_CLIENTS: usize = 8;
/// The most channels (a client's subscriptions are a bit mask of them).
pub const MAX_CHANNELS: u32 = 63;
/// Messages waiting for one client: about 1 s of the view at its rate on every channel.
const CLIENT_QUEUE: usize = 512;
/// How long a client has for its handshake.
const HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(5);
/// How long a client's thread waits for the client before it sends what is queued.
const CLIENT_POLL: Duration = Duration::from_millis(5);
/// How long writing to a client may block before the client is dropped.
const WRITE_TIMEOUT: Duration = Duration::from_secs(2);
/// How often the accept loop looks at its stop flag while no one connects.
const ACCEPT_POLL: Duration = Duration::from_millis(20);
/// The largest message a client may send (its `subscribe`s are a few hundred bytes).
const MAX_CLIENT_MESSAGE: usize = 64 * 1024;
/// The subprotocols accepted, the newer name first.
const SUBPROTOCOLS: [&str; 2] = ["foxglove.sdk.v1", "foxglove.websocket.v1"];
/// The binary opcode of a message on a subscribed channel.
const OP_MESSAGE_DATA: u8 = 0x01;

/// A channel as it is advertised.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelSpec {
    /// Its topic (`/scene`).
    pub topic: String,
    /// The messages' encoding (`protobuf`).
    pub encoding: String,
    /// The schema's name (`foxglove.SceneUpdate`).
    pub schema_name: String,
    /// The schema's encoding (`protobuf`: a binary `FileDescriptorSet`).
    pub schema_encoding: String,
    /// The schema (sent base64-encoded, as the protocol wants for binary schemas).
    pub schema: Vec<u8>,
}

/// One message for the clients subscribed to its channel.
struct Frame {
    channel: u32,
    stamp_ns: u64,
    payload: Vec<u8>,
}

/// A connected client as the publisher sees it.
struct ClientSlot {
    /// Bit `c` set: subscribed to channel `c`.
    subscribed: AtomicU64,
    queue: SyncSender<Arc<Frame>>,
    /// Cleared by its thread when it ends.
    alive: AtomicBool,
}

/// What the server shares with its threads.
struct Shared {
    channels: Mutex<Vec<(u32, ChannelSpec)>>,
    /// Bumped by every new channel, so that client threads advertise it.
    generation: AtomicU64,
    clients: Mutex<Vec<Arc<ClientSlot>>>,
    /// Client threads running (handshakes included), for [`MAX_CLIENTS`].
    connections: AtomicU64,
    stop: AtomicBool,
    token: Option<LiveToken>,
    name: String,
    accepted: AtomicU64,
    refused: AtomicU64,
    busy: AtomicU64,
    dropped: AtomicU64,
}

impl Shared {
    fn lock_clients(&self) -> std::sync::MutexGuard<'_, Vec<Arc<ClientSlot>>> {
        self.clients.lock().unwrap_or_else(PoisonError::into_inner)
    }

    fn lock_channels(&self) -> std::sync::MutexGuard<'_, Vec<(u32, ChannelSpec)>> {
        self.channels.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

/// The running server.
pub struct LiveServer {
    shared: Arc<Shared>,
    accept: JoinHandle<()>,
    address: SocketAddr,
}

impl std::fmt::Debug for LiveServer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveServer")
            .field("address", &self.address)
            .field("token", &self.shared.token.is_some())
            .finish_non_exhaustive()
    }
}

/// What the server counted, for the shutdown event.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ServerCounts {
    /// Who was let in and who was not.
    pub gate: GateReport,
    /// Messages dropped because a client's queue was full.
    pub dropped: u64,
}

impl LiveServer {
    /// Listens on `address`; a client must give `token` in its handshake when there is
    /// one. `name` is the `serverInfo`'s.
    ///
    /// # Errors
    /// The address cannot be bound, or the accept thread cannot start.
    pub fn bind(
        address: SocketAddr,
        token: Option<LiveToken>,
        name: &str,
    ) -> std::io::Result<LiveServer> {
        let listener = TcpListener::bind(address)?;
        listener.set_nonblocking(true)?;
        let address = listener.local_addr()?;
        let shared = Arc::new(Shared {
            channels: Mutex::new(Vec::new()),
            generation: AtomicU64::new(0),
            clients: Mutex::new(Vec::new()),
            connections: AtomicU64::new(0),
            stop: AtomicBool::new(false),
            token,
            name: name.to_owned(),
            accepted: AtomicU64::new(0),
            refused: AtomicU64::new(0),
            busy: AtomicU64::new(0),
            dropped: AtomicU64::new(0),
        });
        let accept = {
            let shared = Arc::clone(&shared);
            std::thread::Builder::new()
                .name("standstilld-live-accept".into())
                .spawn(move || accept_loop(&listener, &shared))?
        };
        Ok(LiveServer {
            shared,
            accept,
            address,
        })
    }

    /// The address it listens on (with the real port when 0 was asked for).
    pub fn address(&self) -> SocketAddr {
        self.address
    }

    /// Adds a channel and advertises it to the clients; its id, or `None` beyond
    /// [`MAX_CHANNELS`].
    pub fn add_channel(&self, spec: ChannelSpec) -> Option<u32> {
        let mut channels = self.shared.lock_channels();
        let id = u32::try_from(channels.len() + 1).ok()?;
        if id > MAX_CHANNELS {
            return None;
        }
        channels.push((id, spec));
        self.shared.generation.fetch_add(1, Ordering::Release);
        Some(id)
    }

    /// Whether any client is subscribed to `channel` (if not, the message need not be
    /// encoded at all).
    pub fn has_subscribers(&self, channel: u32) -> bool {
        let bit = 1u64 << channel;
        self.shared
            .lock_clients()
            .iter()
            .any(|c| c.subscribed.load(Ordering::Acquire) & bit != 0)
    }

    /// Queues `payload` on `channel` for every client subscribed to it.
    pub fn publish(&self, channel: u32, stamp_ns: u64, payload: &[u8]) {
        let bit = 1u64 << channel;
        let mut clients = self.shared.lock_clients();
        clients.retain(|c| c.alive.load(Ordering::Acquire));
        let mut frame = None;
        for client in clients.iter() {
            if client.subscribed.load(Ordering::Acquire) & bit == 0 {
                continue;
            }
            let frame = frame
                .get_or_insert_with(|| {
                    Arc::new(Frame {
                        channel,
                        stamp_ns,
                        payload: payload.to_vec(),
                    })
                })
                .clone();
            if let Err(TrySendError::Full(_)) = client.queue.try_send(frame) {
                self.shared.dropped.fetch_add(1, Ordering::Relaxed);
            }
        }
    }

    /// Clients connected now (past their handshake).
    pub fn client_count(&self) -> usize {
        self.shared
            .lock_clients()
            .iter()
            .filter(|c| c.alive.load(Ordering::Acquire))
            .count()
    }

    /// Closes the port and every connection; returns the counts.
    pub fn stop(self) -> ServerCounts {
        self.shared.stop.store(true, Ordering::Release);
        let _ = self.accept.join();
        // Client threads see the flag within a poll; wait for them a moment, so that
        // their connections are closed when this returns.
        let deadline = Instant::now() + WRITE_TIMEOUT;
        while self.shared.connections.load(Ordering::Acquire) > 0 && Instant::now() < deadline {
            std::thread::sleep(CLIENT_POLL);
        }
        ServerCounts {
            gate: GateReport {
                accepted: self.shared.accepted.load(Ordering::Relaxed),
                refused: self.shared.refused.load(Ordering::Relaxed),
                busy: self.shared.busy.load(Ordering::Relaxed),
            },
            dropped: self.shared.dropped.load(Ordering::Relaxed),
        }
    }
}

/// Accepts until the stop flag: a thread per client, [`MAX_CLIENTS`] at most.
fn accept_loop(listener: &TcpListener, shared: &Arc<Shared>) {
    while !shared.stop.load(Ordering::Acquire) {
        let stream = match listener.accept() {
            Ok((stream, _)) => stream,
            Err(e) if e.kind() == ErrorKind::WouldBlock => {
                std::thread::sleep(ACCEPT_POLL);
                continue;
            }
            Err(_) => {
                std::thread::sleep(ACCEPT_POLL);
                continue;
            }
        };
        // The accepted socket must block (with timeouts), whatever the listener does.
        if stream.set_nonblocking(false).is_err() {
            continue;
        }
        if shared.connections.load(Ordering::Acquire) >= MAX_CLIENTS as u64 {
            shared.busy.fetch_add(1, Ordering::Relaxed);
            live_gate::answer(stream, Refusal::Busy);
            continue;
        }
        shared.connections.fetch_add(1, Ordering::AcqRel);
        let client_shared = Arc::clone(shared);
        let spawned = std::thread::Builder::new()
            .name("standstilld-live-client".into())
            .spawn(move || {
                serve(stream, &client_shared);
                client_shared.connections.fetch_sub(1, Ordering::AcqRel);
            });
        if spawned.is_err() {
            shared.connections.fetch_sub(1, Ordering::AcqRel);
        }
    }
}

/// The subprotocol to answer with, of those `request` offers.
fn subprotocol(request: &Request) -> Option<&'static str> {
    let offered: Vec<&str> = request
        .headers()
        .get_all("sec-websocket-protocol")
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(','))
        .map(str::trim)
        .collect();
    SUBPROTOCOLS.into_iter().find(|p| offered.contains(p))
}

/// The HTTP answer to a refused handshake.
fn refusal(refusal: Refusal) -> ErrorResponse {
    let (status, body) = refusal.status_and_body();
    let mut response = ErrorResponse::new(Some(body.to_owned()));
    *response.status_mut() = tungstenite::http::StatusCode::from_u16(status)
        .unwrap_or(tungstenite::http::StatusCode::BAD_REQUEST);
    if refusal == Refusal::Unauthorized
        && let Ok(value) = "Bearer realm=\"standstilld live view\"".parse()
    {
        response.headers_mut().insert("WWW-Authenticate", value);
    }
    response
}

/// One client, from its handshake to its end.
fn serve(stream: TcpStream, shared: &Shared) {
    if stream.set_read_timeout(Some(HANDSHAKE_TIMEOUT)).is_err()
        || stream.set_write_timeout(Some(WRITE_TIMEOUT)).is_err()
    {
        return;
    }
    let config = WebSocketConfig::default()
        .max_message_size(Some(MAX_CLIENT_MESSAGE))
        .max_frame_size(Some(MAX_CLIENT_MESSAGE));
    let check = |request: &Request, mut response: Response| {
        if let Some(token) = &shared.token
            && !live_gate::admits(request, token)
        {
            shared.refused.fetch_add(1, Ordering::Relaxed);
            return Err(refusal(Refusal::Unauthorized));
        }
        let Some(protocol) = subprotocol(request) else {
            shared.refused.fetch_add(1, Ordering::Relaxed);
            return Err(refusal(Refusal::BadRequest));
        };
        if let Ok(value) = protocol.parse() {
            response
                .headers_mut()
                .insert("Sec-WebSocket-Protocol", value);
        }
        shared.accepted.fetch_add(1, Ordering::Relaxed);
        Ok(response)
    };
    let Ok(mut socket) = tungstenite::accept_hdr_with_config(stream, check, Some(config)) else {
        // Refused (answered by the check), not a WebSocket handshake, or too slow.
        return;
    };
    if socket
        .get_ref()
        .set_read_timeout(Some(CLIENT_POLL))
        .is_err()
    {
        return;
    }
    let (queue, frames) = std::sync::mpsc::sync_channel(CLIENT_QUEUE);
    let slot = Arc::new(ClientSlot {
        subscribed: AtomicU64::new(0),
        queue,
        alive: AtomicBool::new(true),
    });
    shared.lock_clients().push(Arc::clone(&slot));
    let _ = talk(&mut socket, shared, &slot, &frames);
    slot.alive.store(false, Ordering::Release);
    let _ = socket.close(None);
    let _ = socket.flush();
}

/// A client's subscriptions: (subscription id, channel id).
type Subscriptions = Vec<(u32, u32)>;

/// Sends the server's info and the channels, then serves the client until it goes,
/// fails, or the server stops.
fn talk(
    socket: &mut WebSocket<TcpStream>,
    shared: &Shared,
    slot: &ClientSlot,
    frames: &Receiver<Arc<Frame>>,
) -> Result<(), tungstenite::Error> {
    let info = serde_json::json!({
        "op": "serverInfo",
        "name": shared.name,
        "capabilities": [],
        "supportedEncodings": [],
        "metadata": {},
        "sessionId": format!("{}", crate::rt::monotonic_ns()),
    });
    socket.send(Message::text(info.to_string()))?;
    let mut advertised = 0usize;
    let mut generation = u64::MAX;
    let mut subscriptions: Subscriptions = Vec::new();
    while !shared.stop.load(Ordering::Acquire) {
        let now = shared.generation.load(Ordering::Acquire);
        if now != generation {
            generation = now;
            advertised = advertise(socket, shared, advertised)?;
        }
        match socket.read() {
            Ok(Message::Text(text)) => {
                on_request(&text, &mut subscriptions);
                let mask = subscriptions
                    .iter()
                    .fold(0u64, |mask, &(_, channel)| mask | (1u64 << channel));
                slot.subscribed.store(mask, Ordering::Release);
            }
            Ok(Message::Close(_)) => return Ok(()),
            Ok(_) => {}
            Err(tungstenite::Error::Io(e))
                if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {}
            Err(e) => return Err(e),
        }
        while let Ok(frame) = frames.try_recv() {
            for &(subscription, _) in subscriptions.iter().filter(|(_, c)| *c == frame.channel) {
                let mut data = Vec::with_capacity(13 + frame.payload.len());
                data.push(OP_MESSAGE_DATA);
                data.extend_from_slice(&subscription.to_le_bytes());
                data.extend_from_slice(&frame.stamp_ns.to_le_bytes());
                data.extend_from_slice(&frame.payload);
                socket.write(Message::binary(data))?;
            }
        }
        socket.flush()?;
    }
    Ok(())
}

/// Advertises the channels from `from` on; returns how many are advertised now.
fn advertise(
    socket: &mut WebSocket<TcpStream>,
    shared: &Shared,
    from: usize,
) -> Result<usize, tungstenite::Error> {
    let channels: Vec<serde_json::Value> = shared
        .lock_channels()
        .iter()
        .skip(from)
        .map(|(id, spec)| {
            serde_json::json!({
                "id": id,
                "topic": spec.topic,
                "encoding": spec.encoding,
                "schemaName": spec.schema_name,
                "schemaEncoding": spec.schema_encoding,
                "schema": data_encoding::BASE64.encode(&spec.schema),
            })
        })
        .collect();
    if channels.is_empty() {
        return Ok(from);
    }
    let count = from + channels.len();
    let message = serde_json::json!({"op": "advertise", "channels": channels});
    socket.send(Message::text(message.to_string()))?;
    Ok(count)
}

/// Applies a client's `subscribe` or `unsubscribe` (anything else is ignored).
fn on_request(text: &str, subscriptions: &mut Subscriptions) {
    let Ok(request) = serde_json::from_str::<serde_json::Value>(text) else {
        return;
    };
    match request["op"].as_str() {
        Some("subscribe") => {
            for s in request["subscriptions"].as_array().into_iter().flatten() {
                let (Some(id), Some(channel)) = (s["id"].as_u64(), s["channelId"].as_u64()) else {
                    continue;
                };
                let (Ok(id), Ok(channel)) = (u32::try_from(id), u32::try_from(channel)) else {
                    continue;
                };
                if (1..=MAX_CHANNELS).contains(&channel)
                    && !subscriptions.iter().any(|&(existing, _)| existing == id)
                {
                    subscriptions.push((id, channel));
                }
            }
        }
        Some("unsubscribe") => {
            let gone: Vec<u64> = request["subscriptionIds"]
                .as_array()
                .into_iter()
                .flatten()
                .filter_map(serde_json::Value::as_u64)
                .collect();
            subscriptions.retain(|&(id, _)| !gone.contains(&u64::from(id)));
        }
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn subscriptions_follow_subscribe_and_unsubscribe_and_ignore_the_rest() {
        let mut subscriptions = Subscriptions::new();
        on_request(
            r#"{"op":"subscribe","subscriptions":[{"id":7,"channelId":2},{"id":8,"channelId":99},{"id":9,"channelId":3}]}"#,
            &mut subscriptions,
        );
        // Channel 99 does not exist (beyond the mask): not subscribed.
        assert_eq!(subscriptions, vec![(7, 2), (9, 3)]);
        // The same id again does not duplicate; garbage changes nothing.
        on_request(
            r#"{"op":"subscribe","subscriptions":[{"id":7,"channelId":4}]}"#,
            &mut subscriptions,
        );
        on_request("not json", &mut subscriptions);
        on_request(
            r#"{"op":"setParameters","parameters":[]}"#,
            &mut subscriptions,
        );
        assert_eq!(subscriptions, vec![(7, 2), (9, 3)]);
        on_request(
            r#"{"op":"unsubscribe","subscriptionIds":[7]}"#,
            &mut subscriptions,
        );
        assert_eq!(subscriptions, vec![(9, 3)]);
    }
}
