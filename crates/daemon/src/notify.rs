//! systemd's notification protocol (`sd_notify`): datagrams such as `READY=1` and
//! `WATCHDOG=1` to the unix socket named by `$NOTIFY_SOCKET`. Outside systemd the
//! variable is unset and every call does nothing.

use std::os::unix::net::{SocketAddr, UnixDatagram};

/// A connection to systemd's notification socket, or nothing outside systemd.
#[derive(Debug)]
pub struct Notifier {
    socket: Option<(UnixDatagram, SocketAddr)>,
    watchdog_interval_ns: Option<u64>,
}

impl Notifier {
    /// Connects to `$NOTIFY_SOCKET` if it is set; reads `$WATCHDOG_USEC` for the
    /// interval systemd expects pings at.
    pub fn from_env() -> Self {
        let socket = std::env::var_os("NOTIFY_SOCKET").and_then(|path| {
            let path = path.to_string_lossy().into_owned();
            let addr = if let Some(name) = path.strip_prefix('@') {
                use std::os::linux::net::SocketAddrExt;
                SocketAddr::from_abstract_name(name.as_bytes()).ok()?
            } else {
                SocketAddr::from_pathname(&path).ok()?
            };
            let socket = UnixDatagram::unbound().ok()?;
            // Non-blocking: a full socket buffer loses a ping rather than stalling the
            // loop.
            socket.set_nonblocking(true).ok()?;
            Some((socket, addr))
        });
        let watchdog_interval_ns = std::env::var("WATCHDOG_USEC")
            .ok()
            .and_then(|v| v.parse::<u64>().ok())
            .map(|us| us * 1000);
        Self {
            socket,
            watchdog_interval_ns,
        }
    }

    /// Whether there is a socket to notify.
    pub fn is_active(&self) -> bool {
        self.socket.is_some()
    }

    /// How often the watchdog should be pinged (half of systemd's `WatchdogSec`), ns.
    pub fn watchdog_ping_interval_ns(&self) -> Option<u64> {
        self.watchdog_interval_ns.map(|ns| ns / 2)
    }

    /// Sends one notification (`READY=1`, `WATCHDOG=1`, `STOPPING=1`, `STATUS=...`).
    /// Failures are ignored: the protocol has no answer, and the daemon must not stop
    /// because systemd is busy.
    pub fn notify(&self, message: &str) {
        self.notify_bytes(message.as_bytes());
    }

    /// [`notify`](Self::notify) for a message formatted into a buffer of the caller's
    /// (the loop formats `STATUS=` lines on its stack, without allocating).
    pub fn notify_bytes(&self, message: &[u8]) {
        if let Some((socket, addr)) = &self.socket {
            let _ = socket.send_to_addr(message, addr);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sends_datagrams_to_a_path_socket() {
        let dir = std::env::temp_dir().join(format!("standstill-notify-{}", std::process::id()));
        let _ = std::fs::create_dir_all(&dir);
        let path = dir.join("notify.sock");
        let _ = std::fs::remove_file(&path);
        let server = UnixDatagram::bind(&path).expect("bind a test socket");
        let addr = SocketAddr::from_pathname(&path).expect("socket address");
        let client = UnixDatagram::unbound().expect("socket");
        let notifier = Notifier {
            socket: Some((client, addr)),
            watchdog_interval_ns: Some(2_000_000_000),
        };
        notifier.notify("READY=1");
        let mut buf = [0u8; 64];
        let n = server.recv(&mut buf).expect("receive");
        assert_eq!(&buf[..n], b"READY=1");
        assert_eq!(notifier.watchdog_ping_interval_ns(), Some(1_000_000_000));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn does_nothing_without_a_socket() {
        let notifier = Notifier {
            socket: None,
            watchdog_interval_ns: None,
        };
        assert!(!notifier.is_active());
        notifier.notify("READY=1");
    }
}
