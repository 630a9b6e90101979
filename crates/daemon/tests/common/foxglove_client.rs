//! A minimal client of the Foxglove WebSocket protocol, for the live view's test and
//! the `live_watch` example: it connects, subscribes to every channel the server
//! advertises and hands over each message with its topic and time, and keeps the
//! capabilities the server declares.

use std::collections::HashMap;
use std::io::ErrorKind;
use std::net::TcpStream;
use std::time::{Duration, Instant};

use tungstenite::client::IntoClientRequest;
use tungstenite::stream::MaybeTlsStream;
use tungstenite::{Message, WebSocket};

/// The WebSocket subprotocol of the Foxglove SDK's server.
const SUBPROTOCOL: &str = "foxglove.sdk.v1";
/// The binary opcode of a message on a subscribed channel.
const OP_MESSAGE_DATA: u8 = 0x01;
/// Opcode, subscription id (u32) and log time (u64) before the payload.
const HEADER_BYTES: usize = 13;

/// What one read of the socket gave.
#[derive(Debug)]
pub enum Received {
    /// A message on a subscribed channel.
    Data {
        /// The channel's topic.
        topic: String,
        /// The message's log time, ns.
        stamp_ns: u64,
        /// The encoded message.
        payload: Vec<u8>,
    },
    /// A protocol message (server info, advertisements) or a read timeout.
    Other,
    /// The server closed the connection.
    Closed,
}

/// A connected client.
pub struct LiveClient {
    socket: WebSocket<MaybeTlsStream<TcpStream>>,
    subscriptions: HashMap<u32, String>,
    capabilities: Option<Vec<String>>,
    /// Every channel advertised, as the server described it.
    advertised: HashMap<String, serde_json::Value>,
}

impl LiveClient {
    /// Connects to `ws://address`, retrying for `within` while nothing listens yet.
    /// `address` may go on with a path and a query (`127.0.0.1:8765/?token=TOKEN`).
    pub fn connect(address: &str, within: Duration) -> Result<LiveClient, String> {
        let start = Instant::now();
        let socket = loop {
            let mut request = format!("ws://{address}")
                .into_client_request()
                .map_err(|e| format!("bad address {address}: {e}"))?;
            let protocol = SUBPROTOCOL.parse().map_err(|e| format!("{e}"))?;
            request
                .headers_mut()
                .insert("Sec-WebSocket-Protocol", protocol);
            match tungstenite::connect(request) {
                Ok((socket, _)) => break socket,
                Err(_) if start.elapsed() < within => {
                    std::thread::sleep(Duration::from_millis(100));
                }
                Err(e) => return Err(format!("no live view on {address} after {within:?}: {e}")),
            }
        };
        if let MaybeTlsStream::Plain(stream) = socket.get_ref() {
            stream
                .set_read_timeout(Some(Duration::from_millis(500)))
                .map_err(|e| format!("{e}"))?;
        }
        Ok(LiveClient {
            socket,
            subscriptions: HashMap::new(),
            capabilities: None,
            advertised: HashMap::new(),
        })
    }

    /// The topics subscribed so far (every one advertised).
    pub fn topics(&self) -> Vec<String> {
        self.subscriptions.values().cloned().collect()
    }

    /// The advertisement of the channel of `topic` (its id, encoding, schema name,
    /// schema encoding and schema), once received.
    pub fn advertised(&self, topic: &str) -> Option<&serde_json::Value> {
        self.advertised.get(topic)
    }

    /// The capabilities the server declared in its `serverInfo`, once received.
    pub fn capabilities(&self) -> Option<&[String]> {
        self.capabilities.as_deref()
    }

    /// Reads one message; subscribes to the channels of an advertisement.
    pub fn next(&mut self) -> Received {
        let message = match self.socket.read() {
            Ok(message) => message,
            Err(tungstenite::Error::Io(e))
                if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) =>
            {
                return Received::Other;
            }
            Err(_) => return Received::Closed,
        };
        match message {
            Message::Text(text) => {
                self.subscribe_advertised(&text);
                Received::Other
            }
            Message::Binary(data)
                if data.first() == Some(&OP_MESSAGE_DATA) && data.len() >= HEADER_BYTES =>
            {
                let subscription = u32::from_le_bytes([data[1], data[2], data[3], data[4]]);
                let mut stamp = [0u8; 8];
                stamp.copy_from_slice(&data[5..HEADER_BYTES]);
                match self.subscriptions.get(&subscription) {
                    Some(topic) => Received::Data {
                        topic: topic.clone(),
                        stamp_ns: u64::from_le_bytes(stamp),
                        payload: data[HEADER_BYTES..].to_vec(),
                    },
                    None => Received::Other,
                }
            }
            Message::Close(_) => Received::Closed,
            _ => Received::Other,
        }
    }

    fn subscribe_advertised(&mut self, text: &str) {
        let Ok(json) = serde_json::from_str::<serde_json::Value>(text) else {
            return;
        };
        if json["op"] == "serverInfo" {
            self.capabilities = Some(
                json["capabilities"]
                    .as_array()
                    .into_iter()
                    .flatten()
                    .filter_map(|c| c.as_str().map(str::to_owned))
                    .collect(),
            );
            return;
        }
        if json["op"] != "advertise" {
            return;
        }
        let mut subscriptions = Vec::new();
        for channel in json["channels"].as_array().into_iter().flatten() {
            let (Some(id), Some(topic)) = (channel["id"].as_u64(), channel["topic"].as_str())
            else {
                continue;
            };
            self.advertised.insert(topic.to_owned(), channel.clone());
            let Ok(subscription) = u32::try_from(self.subscriptions.len() + 1) else {
                continue;
            };
            self.subscriptions.insert(subscription, topic.to_owned());
            subscriptions.push(serde_json::json!({"id": subscription, "channelId": id}));
        }
        let subscribe = serde_json::json!({"op": "subscribe", "subscriptions": subscriptions});
        let _ = self.socket.send(Message::text(subscribe.to_string()));
    }
}
