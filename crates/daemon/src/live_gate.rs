//! The live view's gate: a token in front of the Foxglove SDK's server.
//!
//! The SDK's `WebSocketServer` has no authentication hook, so when the live view needs
//! a token (`--live-token-file`, required on any address that is not a loopback one,
//! see [`live_token`]) the SDK's server listens on an ephemeral loopback port and this
//! gate listens on the configured address. For each connection it reads the HTTP
//! request head of the WebSocket handshake (at most [`HEAD_LIMIT`] bytes, complete
//! within [`HEAD_TIMEOUT`]) and admits it only when the head carries the token: as the
//! query parameter `token` of the request target (`ws://BIKE:8765/?token=TOKEN`, a URL
//! Foxglove's connection dialog takes as it is) or as `Authorization: Bearer TOKEN`,
//! compared in constant time. Otherwise it answers `401 Unauthorized` (a head it cannot
//! read: `400`, one too large: `431`) and closes. An admitted connection is forwarded
//! to the SDK's port: the head, without the token, then bytes both ways until either
//! side closes. At most [`MAX_CONNECTIONS`] connections are open at once, those still
//! sending their head included; beyond that the gate answers `503`, so that a flood of
//! connections costs a bounded number of threads (two per connection).
//!
//! Only std threads and blocking sockets: the gate is spawned with the live view,
//! before the loop switches to `SCHED_FIFO`, and its connection threads are spawned by
//! its own thread, so all of them keep the normal scheduler. Its accept loop polls a
//! stop flag, so that stopping the daemon closes the gate's port.
//!
//! The token travels in clear text (there is no TLS): it keeps out whoever does not
//! know it, not whoever can read the network's traffic.

use std::fmt;
use std::io::{ErrorKind, Read, Write};
use std::net::{Shutdown, SocketAddr, TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::DaemonError;

/// The fewest characters a token may have (about 96 bits of a base64 token).
pub const TOKEN_MIN_CHARS: usize = 16;

/// The most bytes of the token file read: its first line must fit.
const TOKEN_FILE_MAX_BYTES: u64 = 4096;

/// The most connections open at once, through the gate or still sending their head.
pub const MAX_CONNECTIONS: usize = 8;

/// The longest request head read, bytes.
pub const HEAD_LIMIT: usize = 8 * 1024;

/// How long a client has to send its whole request head.
pub const HEAD_TIMEOUT: Duration = Duration::from_secs(5);

/// How often the accept loop looks at its stop flag while no one connects.
const ACCEPT_POLL: Duration = Duration::from_millis(20);

/// How long the gate waits for the SDK's server to take a forwarded connection.
const UPSTREAM_CONNECT_TIMEOUT: Duration = Duration::from_secs(2);

/// How long writing an answer to a refused client may take.
const ANSWER_TIMEOUT: Duration = Duration::from_secs(1);

/// The live view's token, read from its file. Its `Debug` does not show it, so that
/// it cannot end up in a log line.
#[derive(Clone, PartialEq, Eq)]
pub struct LiveToken(String);

impl fmt::Debug for LiveToken {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("LiveToken(..)")
    }
}

impl LiveToken {
    /// The token in the first line of `path` (trimmed), which must be a private file:
    /// neither group nor others may read or write it (mode `& 0o077 == 0`), except that
    /// in systemd's credentials directory (`$CREDENTIALS_DIRECTORY`) the group's read
    /// bit is allowed (see [`allowed_group_read`]).
    ///
    /// # Errors
    /// Why the file is refused, without the token: it cannot be read, its mode lets
    /// someone else at it, its first line is not a token of at least
    /// [`TOKEN_MIN_CHARS`] printable characters.
    pub fn read(path: &Path) -> Result<LiveToken, String> {
        let credentials = std::env::var_os("CREDENTIALS_DIRECTORY").map(PathBuf::from);
        Self::read_with(path, credentials.as_deref())
    }

    /// [`LiveToken::read`], with the credentials directory given rather than read from
    /// the environment (for the tests).
    fn read_with(path: &Path, credentials: Option<&Path>) -> Result<LiveToken, String> {
        use std::os::unix::fs::PermissionsExt as _;
        // The mode of the file that is read, not of whatever the path names a moment
        // earlier or later.
        let file = std::fs::File::open(path).map_err(|e| format!("cannot be read: {e}"))?;
        let mode = file
            .metadata()
            .map_err(|e| format!("cannot be read: {e}"))?
            .permissions()
            .mode();
        let allowed = if allowed_group_read(path, credentials) {
            0o040
        } else {
            0
        };
        if mode & 0o077 & !allowed != 0 {
            return Err(format!(
                "mode {:04o} lets group or others read or write it; make it private (chmod 600)",
                mode & 0o7777
            ));
        }
        let mut text = Vec::new();
        file.take(TOKEN_FILE_MAX_BYTES + 1)
            .read_to_end(&mut text)
            .map_err(|e| format!("cannot be read: {e}"))?;
        let line = match text.iter().position(|&b| b == b'\n') {
            Some(end) => &text[..end],
            None if text.len() as u64 > TOKEN_FILE_MAX_BYTES => {
                return Err(format!(
                    "its first line is longer than {TOKEN_FILE_MAX_BYTES} bytes"
                ));
            }
            None => &text[..],
        };
        let token = std::str::from_utf8(line)
            .map_err(|_| "its first line is not text".to_owned())?
            .trim();
        // The token travels in a URL's query and in an HTTP header: a space or a
        // control character there would make a token no client can send.
        if !token.bytes().all(|b| b.is_ascii_graphic()) {
            return Err(
                "the token (its first line) may hold only printable ASCII characters, no spaces"
                    .to_owned(),
            );
        }
        if token.len() < TOKEN_MIN_CHARS {
            return Err(format!(
                "its first line holds {} characters; the token needs at least {TOKEN_MIN_CHARS} (e.g. `head -c 24 /dev/urandom | base64`)",
                token.len()
            ));
        }
        Ok(LiveToken(token.to_owned()))
    }

    /// Whether `candidate` is the token, in a time that depends on the token's length
    /// and the candidate's, never on where they first differ.
    pub fn matches(&self, candidate: &[u8]) -> bool {
        let expected = self.0.as_bytes();
        let mut difference = expected.len() ^ candidate.len();
        for (i, &byte) in expected.iter().enumerate() {
            let other = candidate.get(i).copied().unwrap_or(0);
            difference |= usize::from(byte ^ other);
        }
        // Keeps the compiler from turning the loop back into an early exit.
        std::hint::black_box(difference) == 0
    }
}

/// Whether the token file at `path` may have the group's read bit: when it is in
/// systemd's credentials directory (`LoadCredential=`). systemd writes a credential as
/// a read-only file of root's and lets the service's user read it through an ACL
/// entry; `stat` shows that ACL's mask as the group's read bit (mode 0440) although
/// neither the file's group nor others can read it.
fn allowed_group_read(path: &Path, credentials: Option<&Path>) -> bool {
    credentials.is_some_and(|dir| path.parent() == Some(dir))
}

/// The live view's token for `address`: read from `token_file` when one is given (then
/// required on any address), `None` on a loopback address without one.
///
/// # Errors
/// [`DaemonError::LiveTokenRequired`] for an address beyond loopback without a token
/// file, [`DaemonError::LiveTokenFile`] for a token file that is refused; both are
/// configuration errors (exit status 2).
pub fn live_token(
    address: SocketAddr,
    token_file: Option<&Path>,
) -> Result<Option<LiveToken>, DaemonError> {
    match token_file {
        Some(path) => {
            LiveToken::read(path)
                .map(Some)
                .map_err(|reason| DaemonError::LiveTokenFile {
                    address: address.to_string(),
                    path: path.to_path_buf(),
                    reason,
                })
        }
        None if address.ip().is_loopback() => Ok(None),
        None => Err(DaemonError::LiveTokenRequired {
            address: address.to_string(),
        }),
    }
}

/// What the gate did, for the shutdown event and the exit line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct GateReport {
    /// Connections that gave the token and were forwarded to the server.
    pub accepted: u64,
    /// Connections turned away: no token or a wrong one (401), a head that could not
    /// be read (400, 431, or not complete in time), too many connections at once (503,
    /// counted in `busy` too).
    pub refused: u64,
    /// Of the refused, those turned away because [`MAX_CONNECTIONS`] were open.
    pub busy: u64,
}

impl GateReport {
    /// The report as JSON (the shutdown event's `live.gate`).
    pub fn to_json(self) -> serde_json::Value {
        serde_json::json!({
            "accepted": self.accepted,
            "refused": self.refused,
            "busy": self.busy,
        })
    }
}

/// The gate's counts, shared by its threads.
#[derive(Debug, Default)]
struct Counts {
    accepted: AtomicU64,
    refused: AtomicU64,
    busy: AtomicU64,
    /// Connections open now (each holds a slot until its threads end).
    open: AtomicUsize,
}

impl Counts {
    fn count(counter: &AtomicU64) {
        counter.fetch_add(1, Ordering::Relaxed);
    }

    fn report(&self) -> GateReport {
        GateReport {
            accepted: self.accepted.load(Ordering::Relaxed),
            refused: self.refused.load(Ordering::Relaxed),
            busy: self.busy.load(Ordering::Relaxed),
        }
    }
}

/// One of the [`MAX_CONNECTIONS`] slots, given back when dropped (so also when its
/// thread panics or cannot start).
struct Slot(Arc<Counts>);

impl Drop for Slot {
    fn drop(&mut self) {
        self.0.open.fetch_sub(1, Ordering::AcqRel);
    }
}

/// The running gate.
#[derive(Debug)]
pub struct LiveGate {
    thread: JoinHandle<()>,
    stop: Arc<AtomicBool>,
    counts: Arc<Counts>,
    address: SocketAddr,
}

impl LiveGate {
    /// Listens on `address` (bound before it returns, so that a port in use is an
    /// error at start-up) and forwards the connections that give `token` to
    /// `upstream`, the SDK server's loopback address.
    ///
    /// # Errors
    /// The address cannot be bound, or the gate's thread cannot start.
    pub fn spawn(
        address: SocketAddr,
        upstream: SocketAddr,
        token: LiveToken,
    ) -> std::io::Result<LiveGate> {
        let listener = TcpListener::bind(address)?;
        // Non-blocking, so that the accept loop sees the stop flag without a client.
        listener.set_nonblocking(true)?;
        let address = listener.local_addr()?;
        let stop = Arc::new(AtomicBool::new(false));
        let counts = Arc::new(Counts::default());
        let (thread_stop, thread_counts) = (Arc::clone(&stop), Arc::clone(&counts));
        let token = Arc::new(token);
        let thread = std::thread::Builder::new()
            .name("standstilld-gate".into())
            .spawn(move || {
                accept_loop(&listener, upstream, &token, &thread_stop, &thread_counts)
            })?;
        Ok(LiveGate {
            thread,
            stop,
            counts,
            address,
        })
    }

    /// The address the gate listens on (with the real port when 0 was asked for).
    pub fn address(&self) -> SocketAddr {
        self.address
    }

    /// Stops accepting connections and closes the gate's port; the connections
    /// already forwarded end when the server closes them. Returns the counts.
    pub fn finish(self) -> GateReport {
        self.stop.store(true, Ordering::Release);
        let _ = self.thread.join();
        self.counts.report()
    }
}

/// The gate's thread: accepts connections until `stop`, each handed to a thread of
/// its own while a slot is free. The listener is dropped, and its port closed, on
/// return.
fn accept_loop(
    listener: &TcpListener,
    upstream: SocketAddr,
    token: &Arc<LiveToken>,
    stop: &AtomicBool,
    counts: &Arc<Counts>,
) {
    while !stop.load(Ordering::Acquire) {
        match listener.accept() {
            Ok((stream, _)) => admit(stream, upstream, token, counts),
            Err(e) if e.kind() == ErrorKind::Interrupted => {}
            // Nobody waiting, or an error such as too many open files: wait rather
            // than spin, and try again.
            Err(_) => std::thread::sleep(ACCEPT_POLL),
        }
    }
}

/// A new connection: a thread of its own reads its head, or a `503` when every slot
/// is taken.
fn admit(stream: TcpStream, upstream: SocketAddr, token: &Arc<LiveToken>, counts: &Arc<Counts>) {
    // Linux's accepted sockets do not inherit the listener's O_NONBLOCK; set it rather
    // than rely on it: the connection's reads block, with timeouts.
    let _ = stream.set_nonblocking(false);
    if counts.open.fetch_add(1, Ordering::AcqRel) >= MAX_CONNECTIONS {
        counts.open.fetch_sub(1, Ordering::AcqRel);
        Counts::count(&counts.refused);
        Counts::count(&counts.busy);
        answer_busy(stream);
        return;
    }
    let slot = Slot(Arc::clone(counts));
    let (token, thread_counts) = (Arc::clone(token), Arc::clone(counts));
    let spawned = std::thread::Builder::new()
        .name("standstilld-gate".into())
        .spawn(move || {
            let _slot = slot;
            serve(stream, upstream, &token, &thread_counts);
        });
    if spawned.is_err() {
        // The closure, and with it the connection and its slot, is dropped: the client
        // sees the connection closed.
        Counts::count(&counts.refused);
    }
}

/// `503` on the accept thread, which must not wait on the client: what the client
/// has sent so far is read without waiting (so that closing the socket does not reset
/// the connection before the answer is read), then the answer is written.
fn answer_busy(mut stream: TcpStream) {
    let mut scratch = [0u8; 1024];
    if stream.set_nonblocking(true).is_ok() {
        for _ in 0..HEAD_LIMIT / scratch.len() {
            if !matches!(stream.read(&mut scratch), Ok(n) if n > 0) {
                break;
            }
        }
    }
    let _ = stream.set_nonblocking(false);
    let _ = stream.set_write_timeout(Some(Duration::from_millis(100)));
    let _ = stream.write_all(Refusal::Busy.response().as_bytes());
    let _ = stream.shutdown(Shutdown::Write);
}

/// One connection: its head read and judged, then forwarded or refused.
fn serve(mut client: TcpStream, upstream: SocketAddr, token: &LiveToken, counts: &Counts) {
    let (buffer, end) = match read_head(&mut client, Instant::now() + HEAD_TIMEOUT) {
        Ok(head) => head,
        Err(HeadError::TooLarge) => return refuse(client, Refusal::TooLarge, counts),
        // The client went away, or was too slow: nobody to answer.
        Err(HeadError::Incomplete) => return Counts::count(&counts.refused),
    };
    let judged = std::str::from_utf8(&buffer[..end])
        .map_err(|_| Refusal::BadRequest)
        .and_then(|head| judge(head, token));
    let forwarded = match judged {
        Ok(forwarded) => forwarded,
        Err(refusal) => return refuse(client, refusal, counts),
    };
    Counts::count(&counts.accepted);
    let Ok(mut server) = TcpStream::connect_timeout(&upstream, UPSTREAM_CONNECT_TIMEOUT) else {
        answer(&mut client, Refusal::Unavailable);
        return;
    };
    // What the client sent after its head (nothing, normally: a WebSocket client waits
    // for the handshake's answer) follows it.
    let rest = &buffer[end + HEAD_END.len()..];
    if server.write_all(forwarded.as_bytes()).is_err() || server.write_all(rest).is_err() {
        return;
    }
    // A watcher may be idle for as long as it likes once admitted.
    let _ = client.set_read_timeout(None);
    let _ = client.set_write_timeout(None);
    // The live view's frames are small and should not wait for more.
    let _ = client.set_nodelay(true);
    let _ = server.set_nodelay(true);
    pipe(client, server);
}

/// Copies bytes both ways until either side closes, then closes both.
fn pipe(client: TcpStream, server: TcpStream) {
    let (Ok(mut from_client), Ok(mut to_server)) = (client.try_clone(), server.try_clone()) else {
        return;
    };
    let upward = std::thread::Builder::new()
        .name("standstilld-gate".into())
        .spawn(move || {
            let _ = std::io::copy(&mut from_client, &mut to_server);
            close(&from_client, &to_server);
        });
    let Ok(upward) = upward else {
        return;
    };
    let (mut from_server, mut to_client) = (server, client);
    let _ = std::io::copy(&mut from_server, &mut to_client);
    // Shutting the sockets down also ends the other direction's copy.
    close(&from_server, &to_client);
    let _ = upward.join();
}

/// Shuts both sockets down, both ways.
fn close(a: &TcpStream, b: &TcpStream) {
    let _ = a.shutdown(Shutdown::Both);
    let _ = b.shutdown(Shutdown::Both);
}

/// The end of a request head.
const HEAD_END: &[u8] = b"\r\n\r\n";

/// Why a head could not be had.
#[derive(Debug, PartialEq, Eq)]
enum HeadError {
    /// More than [`HEAD_LIMIT`] bytes without the head's end.
    TooLarge,
    /// The client closed, failed or was not done by the deadline.
    Incomplete,
}

/// Reads until the end of the request head (an empty line) or [`HEAD_LIMIT`] bytes,
/// whatever comes first, by `deadline`; returns what was read and where the head ends
/// (the index of its closing `\r\n\r\n`).
fn read_head(stream: &mut TcpStream, deadline: Instant) -> Result<(Vec<u8>, usize), HeadError> {
    let mut buffer = Vec::with_capacity(1024);
    let mut chunk = [0u8; 1024];
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        // A zero timeout would mean "none"; the deadline is checked here instead.
        if left.is_zero() {
            return Err(HeadError::Incomplete);
        }
        stream
            .set_read_timeout(Some(left))
            .map_err(|_| HeadError::Incomplete)?;
        let room = chunk.len().min(HEAD_LIMIT - buffer.len());
        let read = match stream.read(&mut chunk[..room]) {
            Ok(0) => return Err(HeadError::Incomplete),
            Ok(read) => read,
            Err(e) if e.kind() == ErrorKind::Interrupted => continue,
            Err(_) => return Err(HeadError::Incomplete),
        };
        // The end may straddle two reads.
        let from = buffer.len().saturating_sub(HEAD_END.len() - 1);
        buffer.extend_from_slice(&chunk[..read]);
        if let Some(at) = buffer[from..]
            .windows(HEAD_END.len())
            .position(|w| w == HEAD_END)
        {
            return Ok((buffer, from + at));
        }
        if buffer.len() >= HEAD_LIMIT {
            return Err(HeadError::TooLarge);
        }
    }
}

/// Why a connection is refused, and so what it is answered.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Refusal {
    /// Not an HTTP request head the gate can read.
    BadRequest,
    /// No token, or a wrong one.
    Unauthorized,
    /// A head longer than [`HEAD_LIMIT`].
    TooLarge,
    /// Every slot taken.
    Busy,
    /// The SDK's server did not take the forwarded connection.
    Unavailable,
}

impl Refusal {
    /// The whole HTTP answer.
    fn response(self) -> String {
        let (status, extra, body) = match self {
            Self::BadRequest => ("400 Bad Request", "", "not an HTTP request\n"),
            Self::Unauthorized => (
                "401 Unauthorized",
                "WWW-Authenticate: Bearer realm=\"standstilld live view\"\r\n",
                "the live view needs its token: ws://HOST:PORT/?token=TOKEN, or the header Authorization: Bearer TOKEN\n",
            ),
            Self::TooLarge => (
                "431 Request Header Fields Too Large",
                "",
                "the request head is longer than 8 KiB\n",
            ),
            Self::Busy => (
                "503 Service Unavailable",
                "Retry-After: 5\r\n",
                "too many connections to the live view; try again later\n",
            ),
            Self::Unavailable => (
                "502 Bad Gateway",
                "",
                "the live view's server did not answer\n",
            ),
        };
        format!(
            "HTTP/1.1 {status}\r\nContent-Type: text/plain; charset=utf-8\r\nContent-Length: {}\r\nConnection: close\r\n{extra}\r\n{body}",
            body.len()
        )
    }
}

/// Answers `refusal`, counts it, and closes.
fn refuse(mut client: TcpStream, refusal: Refusal, counts: &Counts) {
    Counts::count(&counts.refused);
    answer(&mut client, refusal);
}

/// Writes the answer and closes the connection once the client has had it: reading
/// to its end (briefly, boundedly) before closing keeps unread bytes from turning the
/// close into a reset that could reach the client before the answer.
fn answer(client: &mut TcpStream, refusal: Refusal) {
    let _ = client.set_write_timeout(Some(ANSWER_TIMEOUT));
    if client.write_all(refusal.response().as_bytes()).is_err() {
        return;
    }
    let _ = client.shutdown(Shutdown::Write);
    let _ = client.set_read_timeout(Some(ANSWER_TIMEOUT));
    let mut scratch = [0u8; 1024];
    for _ in 0..64 {
        if !matches!(client.read(&mut scratch), Ok(n) if n > 0) {
            break;
        }
    }
}

/// Judges a request head (without its closing empty line): the head to forward,
/// without the token (neither its query parameter nor the `Authorization` header), or
/// why not.
fn judge(head: &str, token: &LiveToken) -> Result<String, Refusal> {
    let mut lines = head.split("\r\n");
    let mut request_line = lines.next().unwrap_or_default().split(' ');
    let (Some(method), Some(target), Some(version), None) = (
        request_line.next(),
        request_line.next(),
        request_line.next(),
        request_line.next(),
    ) else {
        return Err(Refusal::BadRequest);
    };
    if method.is_empty() || target.is_empty() || !version.starts_with("HTTP/") {
        return Err(Refusal::BadRequest);
    }
    let (path, query) = target.split_once('?').unwrap_or((target, ""));
    let mut in_query = None;
    let mut kept = Vec::new();
    for parameter in query.split('&').filter(|p| !p.is_empty()) {
        match parameter.split_once('=') {
            // The first one counts; none goes on to the server.
            Some(("token", value)) => {
                if in_query.is_none() {
                    in_query = Some(percent_decoded(value));
                }
            }
            _ => kept.push(parameter),
        }
    }
    let mut bearer = None;
    let mut headers = Vec::new();
    for line in lines {
        let Some((name, value)) = line.split_once(':') else {
            return Err(Refusal::BadRequest);
        };
        if name.trim().eq_ignore_ascii_case("authorization") {
            if bearer.is_none() {
                bearer = bearer_credentials(value);
            }
            continue;
        }
        headers.push(line);
    }
    // Both are compared, whichever is there, so that the time does not say which.
    let query_matches = in_query.is_some_and(|t| token.matches(&t));
    let bearer_matches = bearer.is_some_and(|t| token.matches(t.as_bytes()));
    if !(query_matches | bearer_matches) {
        return Err(Refusal::Unauthorized);
    }
    let path = if path.is_empty() { "/" } else { path };
    let mut forwarded = if kept.is_empty() {
        format!("{method} {path} {version}\r\n")
    } else {
        format!("{method} {path}?{} {version}\r\n", kept.join("&"))
    };
    for line in headers {
        forwarded.push_str(line);
        forwarded.push_str("\r\n");
    }
    forwarded.push_str("\r\n");
    Ok(forwarded)
}

/// The credentials of an `Authorization: Bearer ...` header's value (the scheme's
/// name is case-insensitive), `None` for another scheme.
fn bearer_credentials(value: &str) -> Option<&str> {
    let (scheme, credentials) = value.trim().split_once(' ')?;
    scheme
        .eq_ignore_ascii_case("bearer")
        .then_some(credentials.trim())
}

/// A query value with its `%XX` escapes decoded (a client may escape the token's
/// characters); anything else, `+` included, is kept as it is.
fn percent_decoded(value: &str) -> Vec<u8> {
    let bytes = value.as_bytes();
    let mut decoded = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        let escaped = if bytes[i] == b'%' {
            bytes
                .get(i + 1..i + 3)
                // from_str_radix would also take a sign.
                .filter(|hex| hex.iter().all(u8::is_ascii_hexdigit))
                .and_then(|hex| std::str::from_utf8(hex).ok())
                .and_then(|hex| u8::from_str_radix(hex, 16).ok())
        } else {
            None
        };
        match escaped {
            Some(byte) => {
                decoded.push(byte);
                i += 3;
            }
            None => {
                decoded.push(bytes[i]);
                i += 1;
            }
        }
    }
    decoded
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt as _;

    const TOKEN: &str = "s3cret-Token+with/slash=and-plus";

    fn token() -> LiveToken {
        LiveToken(TOKEN.to_owned())
    }

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!(
            "standstilld-live-gate-{name}-{}",
            std::process::id()
        ));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("a scratch directory");
        dir
    }

    fn token_file(dir: &Path, text: &str, mode: u32) -> PathBuf {
        let path = dir.join("live.token");
        std::fs::write(&path, text).expect("write the token file");
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(mode)).expect("chmod");
        path
    }

    #[test]
    fn a_token_file_must_be_private_and_hold_a_long_enough_token() {
        let dir = scratch("file");
        let path = token_file(&dir, &format!("  {TOKEN}  \nsecond line\n"), 0o600);
        assert_eq!(LiveToken::read_with(&path, None), Ok(token()));
        for mode in [0o640, 0o604, 0o620, 0o644] {
            let path = token_file(&dir, TOKEN, mode);
            let refused = LiveToken::read_with(&path, None).expect_err("a readable token file");
            assert!(refused.contains(&format!("{mode:04o}")), "{refused}");
        }
        let path = token_file(&dir, "fifteen-chars15\n", 0o600);
        let refused = LiveToken::read_with(&path, None).expect_err("a short token");
        assert!(
            refused.contains("15 characters") && refused.contains("16"),
            "{refused}"
        );
        let path = token_file(&dir, "a token with spaces in it\n", 0o600);
        assert!(LiveToken::read_with(&path, None).is_err());
        let path = token_file(&dir, "\n", 0o600);
        assert!(LiveToken::read_with(&path, None).is_err());
        let missing = LiveToken::read_with(&dir.join("absent"), None).expect_err("no file");
        assert!(missing.contains("cannot be read"), "{missing}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn in_systemds_credentials_directory_the_acl_masks_group_read_bit_is_allowed() {
        let dir = scratch("credentials");
        let path = token_file(&dir, TOKEN, 0o440);
        assert_eq!(LiveToken::read_with(&path, Some(&dir)), Ok(token()));
        // Elsewhere 0440 is readable by the group; in there, nothing beyond it is.
        assert!(LiveToken::read_with(&path, None).is_err());
        assert!(LiveToken::read_with(&path, Some(&dir.join("other"))).is_err());
        let path = token_file(&dir, TOKEN, 0o444);
        assert!(LiveToken::read_with(&path, Some(&dir)).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn beyond_loopback_a_token_file_is_required() {
        let loopback: SocketAddr = "127.0.0.1:8765".parse().expect("an address");
        assert_eq!(live_token(loopback, None).ok(), Some(None));
        let v6_loopback: SocketAddr = "[::1]:8765".parse().expect("an address");
        assert_eq!(live_token(v6_loopback, None).ok(), Some(None));
        for open in ["0.0.0.0:8765", "192.168.1.20:8765", "[::]:8765"] {
            let address: SocketAddr = open.parse().expect("an address");
            let error = live_token(address, None).expect_err("no token beyond loopback");
            assert!(error.is_config_error(), "{error}");
            assert!(error.to_string().contains("--live-token-file"), "{error}");
        }
    }

    #[test]
    fn the_token_matches_only_itself() {
        let token = token();
        assert!(token.matches(TOKEN.as_bytes()));
        assert!(!token.matches(b""));
        assert!(!token.matches(&TOKEN.as_bytes()[..TOKEN.len() - 1]));
        assert!(!token.matches(format!("{TOKEN}x").as_bytes()));
        let mut last_differs = TOKEN.as_bytes().to_vec();
        if let Some(last) = last_differs.last_mut() {
            *last ^= 1;
        }
        assert!(!token.matches(&last_differs));
        assert_eq!(format!("{token:?}"), "LiveToken(..)");
    }

    fn head(target: &str, extra: &str) -> String {
        format!(
            "GET {target} HTTP/1.1\r\nHost: bike:8765\r\nUpgrade: websocket\r\n{extra}Sec-WebSocket-Protocol: foxglove.sdk.v1"
        )
    }

    #[test]
    fn a_head_is_admitted_with_the_token_in_its_query_or_as_a_bearer() {
        let token = token();
        let escaped = TOKEN.replace('+', "%2B").replace('/', "%2f");
        for target in [
            format!("/?token={TOKEN}"),
            format!("/?token={escaped}"),
            format!("/?a=1&token={TOKEN}&b=2"),
            format!("?token={TOKEN}"),
        ] {
            let forwarded =
                judge(&head(&target, ""), &token).unwrap_or_else(|r| panic!("{target}: {r:?}"));
            assert!(!forwarded.contains("token"), "{forwarded}");
            assert!(
                forwarded.ends_with("foxglove.sdk.v1\r\n\r\n"),
                "{forwarded}"
            );
        }
        let forwarded = judge(
            &head(
                "/?a=1&token=x&b=2",
                &format!("authorization: bearer {TOKEN}\r\n"),
            ),
            &token,
        )
        .expect("a bearer token");
        assert!(
            forwarded.starts_with("GET /?a=1&b=2 HTTP/1.1\r\n"),
            "{forwarded}"
        );
        assert!(
            !forwarded.contains(TOKEN) && !forwarded.to_ascii_lowercase().contains("authorization")
        );
    }

    #[test]
    fn a_head_without_the_token_is_unauthorized() {
        let token = token();
        for (target, extra) in [
            ("/".to_owned(), String::new()),
            ("/?token=".to_owned(), String::new()),
            (
                "/?token=wrong-but-long-enough-token".to_owned(),
                String::new(),
            ),
            (format!("/?tok={TOKEN}"), String::new()),
            (
                format!("/?token={}", &TOKEN[..TOKEN.len() - 1]),
                String::new(),
            ),
            ("/".to_owned(), format!("Authorization: Basic {TOKEN}\r\n")),
            (
                "/".to_owned(),
                "Authorization: Bearer wrong-but-long-enough\r\n".to_owned(),
            ),
            // The first token in the query counts.
            (format!("/?token=wrong&token={TOKEN}"), String::new()),
        ] {
            assert_eq!(
                judge(&head(&target, &extra), &token),
                Err(Refusal::Unauthorized),
                "{target} {extra}"
            );
        }
        for bad in [
            "",
            "GET /",
            "GET / HTTP/1.1 extra",
            "GET / SPDY",
            "GET / HTTP/1.1\r\nno colon",
        ] {
            assert_eq!(judge(bad, &token), Err(Refusal::BadRequest), "{bad:?}");
        }
    }

    /// A gate on an ephemeral loopback port in front of an echo server.
    fn echo_gate() -> (LiveGate, JoinHandle<Vec<u8>>) {
        let upstream = TcpListener::bind("127.0.0.1:0").expect("bind the upstream");
        let upstream_address = upstream.local_addr().expect("its address");
        // The upstream takes one connection: it echoes every byte, and returns the
        // head it received.
        let server = std::thread::spawn(move || {
            let (mut stream, _) = upstream.accept().expect("the forwarded connection");
            let mut received = Vec::new();
            let mut chunk = [0u8; 1024];
            while let Ok(n) = stream.read(&mut chunk) {
                if n == 0 {
                    break;
                }
                received.extend_from_slice(&chunk[..n]);
                if stream.write_all(&chunk[..n]).is_err() {
                    break;
                }
            }
            received
        });
        let gate = LiveGate::spawn(
            "127.0.0.1:0".parse().expect("an address"),
            upstream_address,
            token(),
        )
        .expect("the gate starts");
        (gate, server)
    }

    fn connect(gate: &LiveGate) -> TcpStream {
        let stream = TcpStream::connect(gate.address()).expect("connect to the gate");
        stream
            .set_read_timeout(Some(Duration::from_secs(20)))
            .expect("a read timeout");
        stream
    }

    fn read_to_close(stream: &mut TcpStream) -> String {
        let mut text = String::new();
        let _ = stream.read_to_string(&mut text);
        text
    }

    #[test]
    fn the_gate_refuses_without_the_token_forwards_with_it_and_closes_its_port_at_the_end() {
        let (gate, server) = echo_gate();
        let mut refused = connect(&gate);
        refused
            .write_all(b"GET /?token=wrong HTTP/1.1\r\nHost: x\r\n\r\n")
            .expect("send a head");
        let answer = read_to_close(&mut refused);
        assert!(
            answer.starts_with("HTTP/1.1 401 Unauthorized\r\n"),
            "{answer}"
        );

        let mut admitted = connect(&gate);
        let sent = format!("GET /?token={TOKEN} HTTP/1.1\r\nHost: x\r\n\r\nafter the head");
        admitted.write_all(sent.as_bytes()).expect("send a head");
        let expected = "GET / HTTP/1.1\r\nHost: x\r\n\r\nafter the head";
        let mut echoed = vec![0u8; expected.len()];
        admitted.read_exact(&mut echoed).expect("the echo");
        assert_eq!(String::from_utf8_lossy(&echoed), expected);
        admitted.write_all(b" and more").expect("send more");
        let mut more = [0u8; 9];
        admitted.read_exact(&mut more).expect("the echo");
        assert_eq!(&more, b" and more");
        // The client closes: the gate closes the server's side too.
        admitted.shutdown(Shutdown::Both).expect("close");
        let received = server.join().expect("the echo server");
        assert_eq!(
            String::from_utf8_lossy(&received),
            format!("{expected} and more")
        );

        let address = gate.address();
        let report = gate.finish();
        assert_eq!(
            report,
            GateReport {
                accepted: 1,
                refused: 1,
                busy: 0
            }
        );
        assert!(
            TcpStream::connect(address).is_err(),
            "the gate's port is still open after finish"
        );
    }

    #[test]
    fn an_oversized_or_unfinished_head_is_refused() {
        let (gate, _server) = echo_gate();
        let mut oversized = connect(&gate);
        let mut long = b"GET / HTTP/1.1\r\nX-Filler: ".to_vec();
        long.resize(HEAD_LIMIT + 100, b'a');
        // The gate may answer and close before it has read all of it.
        let _ = oversized.write_all(&long);
        let answer = read_to_close(&mut oversized);
        assert!(answer.starts_with("HTTP/1.1 431 "), "{answer}");

        // A head that never ends: closed without an answer after the head timeout.
        let mut silent = connect(&gate);
        silent
            .write_all(b"GET / HTTP/1.1\r\n")
            .expect("send part of a head");
        let start = Instant::now();
        assert_eq!(read_to_close(&mut silent), "");
        assert!(start.elapsed() >= HEAD_TIMEOUT - Duration::from_millis(500));
        let report = gate.finish();
        assert_eq!((report.accepted, report.refused), (0, 2), "{report:?}");
    }

    #[test]
    fn beyond_its_connections_the_gate_answers_busy() {
        let (gate, _server) = echo_gate();
        // MAX_CONNECTIONS clients that send nothing hold every slot; each is known to
        // hold one once the gate has taken it (the count of open connections).
        let holders: Vec<TcpStream> = (0..MAX_CONNECTIONS).map(|_| connect(&gate)).collect();
        let deadline = Instant::now() + Duration::from_secs(20);
        while gate.counts.open.load(Ordering::Acquire) < MAX_CONNECTIONS {
            assert!(
                Instant::now() < deadline,
                "the gate did not take the connections"
            );
            std::thread::sleep(Duration::from_millis(10));
        }
        // It is answered without being read: it need not send anything (what it sent
        // after the gate closed would only make its kernel reset the connection).
        let mut turned_away = connect(&gate);
        let answer = read_to_close(&mut turned_away);
        assert!(answer.starts_with("HTTP/1.1 503 "), "{answer}");
        drop(holders);
        let report = gate.finish();
        assert_eq!(report.busy, 1, "{report:?}");
    }
}
