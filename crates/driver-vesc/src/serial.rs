//! The serial line to the VESC: a tty in raw mode at the configured speed, written a
//! packet at a time, read with a deadline through the packet decoder.

use std::fs::{File, OpenOptions};
use std::io::{Read, Write};
use std::os::fd::AsFd;
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};

use nix::poll::{PollFd, PollFlags, PollTimeout, poll};
use nix::sys::termios::{self, BaudRate, SetArg};

use crate::VescError;
use crate::packet::{self, Decoder};

/// The speeds a VESC's UART is set to, as termios names them.
fn baud_rate(baud: u32) -> Option<BaudRate> {
    Some(match baud {
        9600 => BaudRate::B9600,
        19200 => BaudRate::B19200,
        38400 => BaudRate::B38400,
        57600 => BaudRate::B57600,
        115200 => BaudRate::B115200,
        230400 => BaudRate::B230400,
        460800 => BaudRate::B460800,
        921600 => BaudRate::B921600,
        1000000 => BaudRate::B1000000,
        _ => return None,
    })
}

/// The speeds [`SerialLine::open`] accepts.
pub const BAUD_RATES: [u32; 9] = [
    9600, 19200, 38400, 57600, 115200, 230400, 460800, 921600, 1000000,
];

/// An open serial line with its decoder.
#[derive(Debug)]
pub struct SerialLine {
    path: PathBuf,
    file: File,
    decoder: Decoder,
}

impl SerialLine {
    /// Opens `path` (not as the controlling terminal, without blocking on the modem
    /// lines) in raw mode, 8N1, at `baud`.
    ///
    /// # Errors
    /// [`VescError::Serial`] naming the path: it cannot be opened, is not a tty, or the
    /// speed is not one of [`BAUD_RATES`].
    pub fn open(path: &Path, baud: u32) -> Result<Self, VescError> {
        let error = |problem: String| VescError::Serial {
            path: path.to_path_buf(),
            problem,
        };
        let speed = baud_rate(baud)
            .ok_or_else(|| error(format!("{baud} baud is not one of {BAUD_RATES:?}")))?;
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .custom_flags(libc::O_NOCTTY | libc::O_NONBLOCK)
            .open(path)
            .map_err(|e| error(format!("cannot open it: {e}")))?;
        let mut settings = termios::tcgetattr(file.as_fd())
            .map_err(|e| error(format!("not a serial line (tcgetattr: {e})")))?;
        termios::cfmakeraw(&mut settings);
        termios::cfsetspeed(&mut settings, speed)
            .map_err(|e| error(format!("cannot set {baud} baud: {e}")))?;
        termios::tcsetattr(file.as_fd(), SetArg::TCSANOW, &settings)
            .map_err(|e| error(format!("cannot set raw mode: {e}")))?;
        let _ = termios::tcflush(file.as_fd(), termios::FlushArg::TCIOFLUSH);
        Ok(Self {
            path: path.to_path_buf(),
            file,
            decoder: Decoder::new(),
        })
    }

    /// Sends `payload` as one packet.
    ///
    /// # Errors
    /// [`VescError::Serial`] when the write fails.
    pub fn send(&mut self, payload: &[u8]) -> Result<(), VescError> {
        let bytes = packet::encode(payload);
        let mut written = 0;
        while written < bytes.len() {
            match self.file.write(&bytes[written..]) {
                Ok(n) => written += n,
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                    self.wait(PollFlags::POLLOUT, 10)?;
                }
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => {
                    return Err(VescError::Serial {
                        path: self.path.clone(),
                        problem: format!("write: {e}"),
                    });
                }
            }
        }
        Ok(())
    }

    /// The next payload whose first byte is `command`, waiting at most `timeout_ms`;
    /// `None` when none came in time (the decoder then starts afresh, so that a broken
    /// packet cannot hide the next reply).
    ///
    /// # Errors
    /// [`VescError::Serial`] when the read fails.
    pub fn receive(&mut self, command: u8, timeout_ms: u64) -> Result<Option<Vec<u8>>, VescError> {
        let deadline = std::time::Instant::now() + std::time::Duration::from_millis(timeout_ms);
        loop {
            while let Some(payload) = self.decoder.next_payload() {
                if payload.first() == Some(&command) {
                    return Ok(Some(payload));
                }
            }
            let left = deadline.saturating_duration_since(std::time::Instant::now());
            if left.is_zero() {
                self.decoder = Decoder::new();
                return Ok(None);
            }
            if !self.wait(PollFlags::POLLIN, left.as_millis().max(1) as u64)? {
                continue;
            }
            let mut buffer = [0u8; 512];
            match self.file.read(&mut buffer) {
                Ok(0) => {}
                Ok(n) => self.decoder.push(&buffer[..n]),
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::Interrupted
                    ) => {}
                Err(e) => {
                    return Err(VescError::Serial {
                        path: self.path.clone(),
                        problem: format!("read: {e}"),
                    });
                }
            }
        }
    }

    /// Waits up to `timeout_ms` for the line to be ready for `what`.
    fn wait(&self, what: PollFlags, timeout_ms: u64) -> Result<bool, VescError> {
        let mut fds = [PollFd::new(self.file.as_fd(), what)];
        let timeout =
            PollTimeout::try_from(timeout_ms.min(60_000) as i32).unwrap_or(PollTimeout::MAX);
        match poll(&mut fds, timeout) {
            Ok(n) => Ok(n > 0),
            Err(nix::errno::Errno::EINTR) => Ok(false),
            Err(e) => Err(VescError::Serial {
                path: self.path.clone(),
                problem: format!("poll: {e}"),
            }),
        }
    }
}
