//! The logger thread: it drains the loop's queues into the MCAP log, so that the loop
//! itself never touches a file.
//!
//! The loop hands over plain data through two bounded lock-free queues (rtrb): one
//! [`TickRecord`] per tick, and a [`ModeChange`] per change of the safety mode. The
//! thread writes the start-up event first (it waits for it, so that the log begins
//! with the configuration and the gains), then drains both queues until the loop says
//! it is done, and hands the writer back for the shutdown event.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use standstill_controller::Mode;
use standstill_log::{LogError, LogWriter, TickRecord};

use crate::DaemonError;
use crate::rt;

/// A mode change, handed from the loop to the logger thread (plain data, no
/// allocation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModeChange {
    /// The tick in which it happened.
    pub tick: u64,
    /// The tick's time, `CLOCK_MONOTONIC`, ns.
    pub stamp_ns: u64,
    /// The mode before the tick.
    pub from: Mode,
    /// The mode after it.
    pub to: Mode,
}

impl ModeChange {
    /// The JSON detail of the `mode` event.
    pub fn to_json(&self) -> serde_json::Value {
        let (reason_kind, reason) = match &self.to {
            Mode::Safe(reason) => (
                serde_json::Value::from(reason.kind()),
                serde_json::Value::from(reason.to_string()),
            ),
            _ => (serde_json::Value::Null, serde_json::Value::Null),
        };
        serde_json::json!({
            "tick": self.tick,
            "from": self.from.name(),
            "to": self.to.name(),
            "reason_kind": reason_kind,
            "reason": reason,
        })
    }
}

/// The consumer side of the logger thread: drains both queues into the writer.
fn logger_thread(
    mut writer: LogWriter,
    mut ticks: rtrb::Consumer<TickRecord>,
    mut modes: rtrb::Consumer<ModeChange>,
    done: Arc<AtomicBool>,
) -> (LogWriter, Option<standstill_log::LogError>) {
    let mut first_error = None;
    loop {
        // Read the flag before draining, so that everything pushed before it was set
        // is written.
        let finished = done.load(Ordering::Acquire);
        let mut idle = true;
        while let Ok(change) = modes.pop() {
            idle = false;
            let detail = change.to_json();
            match &change.to {
                Mode::Safe(reason) => eprintln!(
                    "standstilld: tick {}: {} -> safe: {reason}",
                    change.tick,
                    change.from.name()
                ),
                to => eprintln!(
                    "standstilld: tick {}: {} -> {}",
                    change.tick,
                    change.from.name(),
                    to.name()
                ),
            }
            if let Err(e) = writer.write_event(change.stamp_ns, "mode", &detail) {
                first_error.get_or_insert(e);
            }
        }
        while let Ok(record) = ticks.pop() {
            idle = false;
            if let Err(e) = writer.write_tick(&record)
                && first_error.is_none()
            {
                eprintln!("standstilld: writing the log failed: {e}");
                first_error = Some(e);
            }
        }
        if finished && idle {
            return (writer, first_error);
        }
        if idle {
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

/// The running logger thread.
pub struct Logger {
    handle: JoinHandle<(LogWriter, Option<LogError>)>,
    done: Arc<AtomicBool>,
}

impl Logger {
    /// Starts the thread on `writer`. Its first job is the start-up event, which it
    /// waits for on `startup`; then it drains `ticks` and `modes`.
    ///
    /// Spawn it before the loop's thread switches to `SCHED_FIFO`: threads inherit the
    /// policy of their creator, and the logger must keep the normal scheduler.
    ///
    /// # Errors
    /// [`DaemonError::Os`] when the thread cannot be spawned.
    pub fn spawn(
        mut writer: LogWriter,
        ticks: rtrb::Consumer<TickRecord>,
        modes: rtrb::Consumer<ModeChange>,
        startup: std::sync::mpsc::Receiver<serde_json::Value>,
    ) -> Result<Self, DaemonError> {
        let done = Arc::new(AtomicBool::new(false));
        let handle = {
            let done = Arc::clone(&done);
            std::thread::Builder::new()
                .name("standstilld-log".into())
                .spawn(move || {
                    let mut first_error = None;
                    if let Ok(detail) = startup.recv()
                        && let Err(e) = writer.write_event(rt::monotonic_ns(), "startup", &detail)
                    {
                        first_error = Some(e);
                    }
                    let (writer, error) = logger_thread(writer, ticks, modes, done);
                    (writer, first_error.or(error))
                })
                .map_err(|source| DaemonError::Os {
                    context: "spawning the logger thread".into(),
                    source,
                })?
        };
        Ok(Self { handle, done })
    }

    /// Tells the thread that nothing more will be pushed, waits until it has written
    /// everything, and returns the writer with the first write error, if any.
    ///
    /// # Errors
    /// [`DaemonError::LoggerPanicked`] when the thread panicked.
    pub fn finish(self) -> Result<(LogWriter, Option<LogError>), DaemonError> {
        self.done.store(true, Ordering::Release);
        self.handle.join().map_err(|_| DaemonError::LoggerPanicked)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_mode_change_names_its_reason() {
        let change = ModeChange {
            tick: 7,
            stamp_ns: 1,
            from: Mode::Balancing,
            to: Mode::Safe(standstill_controller::SafeReason::StaleSample { age_ticks: 6 }),
        };
        let json = change.to_json();
        assert_eq!(json["reason_kind"], "stale_sample");
        assert_eq!(json["to"], "safe");
        assert_eq!(json["tick"], 7);
    }
}
