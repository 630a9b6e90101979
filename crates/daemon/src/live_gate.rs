//! Who may watch the live view: its token, and the check of a client's handshake.
//!
//! A token is required on any address that is not a loopback one (see [`live_token`]),
//! and on any address when a token file is given (`--live-token-file`): a private
//! file whose first line is the token. The live view's server
//! ([`crate::live_server`]) admits a WebSocket handshake only when it carries the token
//! ([`admits`]): as the query parameter `token` of the request target
//! (`ws://BIKE:8765/?token=TOKEN`, a URL Foxglove's connection dialog takes as it is)
//! or as `Authorization: Bearer TOKEN`, compared in constant time; otherwise it answers
//! `401 Unauthorized` and closes.
//!
//! The token travels in clear text (there is no TLS): it keeps out whoever does not
//! know it, not whoever can read the network's traffic.

use std::fmt;
use std::io::{Read, Write};
use std::net::{Shutdown, SocketAddr, TcpStream};
use std::path::{Path, PathBuf};
use std::time::Duration;

use crate::DaemonError;

/// The fewest characters a token may have (about 96 bits of a base64 token).
pub const TOKEN_MIN_CHARS: usize = 16;

/// The most bytes of the token file read: its first line must fit.
const TOKEN_FILE_MAX_BYTES: u64 = 4096;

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
    /// Handshakes admitted (with the token, when one is required).
    pub accepted: u64,
    /// Handshakes turned away: no token or a wrong one (401), no Foxglove
    /// subprotocol offered (400).
    pub refused: u64,
    /// Connections turned away because every client slot was taken (503).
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

/// Why a connection is refused, and so what it is answered.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refusal {
    /// Not a handshake of the Foxglove WebSocket protocol.
    BadRequest,
    /// No token, or a wrong one.
    Unauthorized,
    /// Every slot taken.
    Busy,
}

impl Refusal {
    /// The HTTP status and the body that says why.
    pub fn status_and_body(self) -> (u16, &'static str) {
        match self {
            Self::BadRequest => (
                400,
                "not a Foxglove WebSocket handshake (Sec-WebSocket-Protocol: foxglove.sdk.v1)\n",
            ),
            Self::Unauthorized => (
                401,
                "the live view needs its token: ws://HOST:PORT/?token=TOKEN, or the header Authorization: Bearer TOKEN\n",
            ),
            Self::Busy => (
                503,
                "too many connections to the live view; try again later\n",
            ),
        }
    }

    /// The whole HTTP answer, for a connection refused before its handshake.
    fn response(self) -> String {
        let (status, body) = self.status_and_body();
        let reason = match status {
            400 => "Bad Request",
            401 => "Unauthorized",
            _ => "Service Unavailable",
        };
        let extra = if self == Self::Busy {
            "Retry-After: 5\r\n"
        } else {
            ""
        };
        format!(
            "HTTP/1.1 {status} {reason}\r\nContent-Type: text/plain; charset=utf-8\r\nContent-Length: {}\r\nConnection: close\r\n{extra}\r\n{body}",
            body.len()
        )
    }
}

/// Writes the answer to a connection refused before its handshake (on the accept
/// thread, which must not wait on the client: what the client sent so far is read
/// without waiting, so that closing does not reset the connection before the answer
/// is read), then closes it.
pub fn answer(mut client: TcpStream, refusal: Refusal) {
    let mut scratch = [0u8; 1024];
    if client.set_nonblocking(true).is_ok() {
        for _ in 0..8 {
            if !matches!(client.read(&mut scratch), Ok(n) if n > 0) {
                break;
            }
        }
    }
    let _ = client.set_nonblocking(false);
    let _ = client.set_write_timeout(Some(ANSWER_TIMEOUT));
    let _ = client.write_all(refusal.response().as_bytes());
    let _ = client.shutdown(Shutdown::Write);
}

/// Whether a WebSocket handshake carries `token`: the first `token` query parameter of
/// its target (`%XX` escapes decoded), or the first `Authorization: Bearer` header.
/// Both are compared, whichever is there, so that the time does not say which.
pub fn admits(request: &tungstenite::handshake::server::Request, token: &LiveToken) -> bool {
    let in_query = request
        .uri()
        .query()
        .unwrap_or_default()
        .split('&')
        .find_map(|parameter| match parameter.split_once('=') {
            Some(("token", value)) => Some(percent_decoded(value)),
            _ => None,
        });
    let bearer = request
        .headers()
        .get("authorization")
        .and_then(|v| v.to_str().ok())
        .and_then(bearer_credentials);
    let query_matches = in_query.is_some_and(|t| token.matches(&t));
    let bearer_matches = bearer.is_some_and(|t| token.matches(t.as_bytes()));
    query_matches | bearer_matches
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

    fn request(
        target: &str,
        authorization: Option<&str>,
    ) -> tungstenite::handshake::server::Request {
        let mut builder = tungstenite::http::Request::builder().uri(target);
        if let Some(value) = authorization {
            builder = builder.header("Authorization", value);
        }
        builder.body(()).expect("a request")
    }

    #[test]
    fn a_handshake_is_admitted_with_the_token_in_its_query_or_as_a_bearer() {
        let token = token();
        let escaped = TOKEN.replace('+', "%2B").replace('/', "%2f");
        for target in [
            format!("/?token={TOKEN}"),
            format!("/?token={escaped}"),
            format!("/?a=1&token={TOKEN}&b=2"),
        ] {
            assert!(admits(&request(&target, None), &token), "{target}");
        }
        assert!(admits(
            &request("/?a=1&token=x&b=2", Some(&format!("bearer {TOKEN}"))),
            &token
        ));
    }

    #[test]
    fn a_handshake_without_the_token_is_refused() {
        let token = token();
        for (target, authorization) in [
            ("/".to_owned(), None),
            ("/?token=".to_owned(), None),
            ("/?token=wrong-but-long-enough-token".to_owned(), None),
            (format!("/?tok={TOKEN}"), None),
            (format!("/?token={}", &TOKEN[..TOKEN.len() - 1]), None),
            ("/".to_owned(), Some(format!("Basic {TOKEN}"))),
            (
                "/".to_owned(),
                Some("Bearer wrong-but-long-enough".to_owned()),
            ),
            // The first token in the query counts.
            (format!("/?token=wrong&token={TOKEN}"), None),
        ] {
            assert!(
                !admits(&request(&target, authorization.as_deref()), &token),
                "{target} {authorization:?}"
            );
        }
        assert!(
            Refusal::Unauthorized
                .response()
                .starts_with("HTTP/1.1 401 Unauthorized\r\n")
        );
        assert!(Refusal::Busy.response().contains("Retry-After"));
    }
}
