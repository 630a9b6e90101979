//! The logger thread: it drains the loop's queues into the MCAP log, so that the loop
//! itself never touches a file.
//!
//! The loop hands over plain data through three bounded lock-free queues (rtrb): one
//! [`TickRecord`] per tick, a [`ModeChange`] per change of the safety mode, and a
//! [`StatsRecord`] (the loop's timing) once a second. The
//! thread writes the start-up event first (it waits for it, so that the log begins
//! with the configuration and the gains), then drains the queues until the loop says
//! it is done, and hands the writer back for the shutdown event.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use standstill_controller::Mode;
use standstill_log::{StatsRecord, TickRecord};

use crate::DaemonError;
use crate::log_files::{LogSink, clock_reading_json};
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

/// The loop's side of the logger's queues.
#[derive(Debug)]
pub struct LoggerQueues {
    /// One record per tick.
    pub ticks: rtrb::Producer<TickRecord>,
    /// One change per change of the safety mode.
    pub modes: rtrb::Producer<ModeChange>,
    /// The loop's timing, once a second.
    pub stats: rtrb::Producer<StatsRecord>,
}

/// The logger's side of the queues.
struct Consumers {
    ticks: rtrb::Consumer<TickRecord>,
    modes: rtrb::Consumer<ModeChange>,
    stats: rtrb::Consumer<StatsRecord>,
}

/// The consumer side of the logger thread: drains the queues into the sink.
fn logger_thread(sink: &mut LogSink, queues: &mut Consumers, done: &AtomicBool) {
    let Consumers {
        ticks,
        modes,
        stats,
    } = queues;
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
            sink.write_event(change.stamp_ns, "mode", &detail);
        }
        while let Ok(record) = ticks.pop() {
            idle = false;
            sink.write_tick(&record);
        }
        // After the ticks, so that a window's summary follows its last tick.
        while let Ok(record) = stats.pop() {
            idle = false;
            sink.write_stats(&record);
        }
        if finished && idle {
            return;
        }
        if idle {
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

/// Adds `first_tick` to the start-up detail: the first tick's number, its deadline
/// (`CLOCK_MONOTONIC`) and that deadline in wall-clock time, mapped through the
/// `wall_clock_start` reading of the detail (so no clock is read on the loop's path).
fn with_first_tick(mut detail: serde_json::Value, first: Option<&TickRecord>) -> serde_json::Value {
    let start = &detail["wall_clock_start"];
    let first_tick = match (
        first,
        start["unix_ns"].as_u64(),
        start["monotonic_ns"].as_u64(),
    ) {
        (Some(record), Some(unix_ns), Some(monotonic_ns)) => {
            let deadline = record.timing.deadline_ns;
            let unix = if deadline >= monotonic_ns {
                unix_ns.saturating_add(deadline - monotonic_ns)
            } else {
                unix_ns.saturating_sub(monotonic_ns - deadline)
            };
            let mut reading = clock_reading_json(unix, deadline);
            reading["tick"] = record.timing.tick.into();
            reading
        }
        _ => serde_json::Value::Null,
    };
    if let Some(object) = detail.as_object_mut() {
        object.insert("first_tick".into(), first_tick);
    }
    detail
}

/// The running logger thread.
pub struct Logger {
    handle: JoinHandle<LogSink>,
    done: Arc<AtomicBool>,
}

impl Logger {
    /// Starts the thread on `sink`, with queues of `tick_capacity` tick records, and
    /// returns it with the loop's ends of the queues. Its first job is the start-up
    /// event: it waits for its detail on `startup`, then for the first tick (or the end
    /// of the run) to add the first tick's wall-clock time; then it drains the queues.
    ///
    /// Spawn it before the loop's thread switches to `SCHED_FIFO`: threads inherit the
    /// policy of their creator, and the logger must keep the normal scheduler.
    ///
    /// # Errors
    /// [`DaemonError::Os`] when the thread cannot be spawned.
    pub fn spawn(
        mut sink: LogSink,
        tick_capacity: usize,
        startup: std::sync::mpsc::Receiver<serde_json::Value>,
    ) -> Result<(Self, LoggerQueues), DaemonError> {
        let (tick_tx, tick_rx) = rtrb::RingBuffer::<TickRecord>::new(tick_capacity);
        let (mode_tx, mode_rx) = rtrb::RingBuffer::<ModeChange>::new(256);
        // A minute of summaries: the logger never falls that far behind unless the
        // disk hangs, and then the tick queue overflows first.
        let (stats_tx, stats_rx) = rtrb::RingBuffer::<StatsRecord>::new(64);
        let mut consumers = Consumers {
            ticks: tick_rx,
            modes: mode_rx,
            stats: stats_rx,
        };
        let done = Arc::new(AtomicBool::new(false));
        let handle = {
            let done = Arc::clone(&done);
            std::thread::Builder::new()
                .name("standstilld-log".into())
                .spawn(move || {
                    if let Ok(detail) = startup.recv() {
                        // Mode changes wait in their queue meanwhile, so that the
                        // start-up event stays the first message of the log.
                        while consumers.ticks.is_empty() && !done.load(Ordering::Acquire) {
                            std::thread::sleep(Duration::from_millis(1));
                        }
                        let detail = with_first_tick(detail, consumers.ticks.peek().ok());
                        sink.write_startup(rt::monotonic_ns(), detail);
                    }
                    logger_thread(&mut sink, &mut consumers, &done);
                    sink
                })
                .map_err(|source| DaemonError::Os {
                    context: "spawning the logger thread".into(),
                    source,
                })?
        };
        let queues = LoggerQueues {
            ticks: tick_tx,
            modes: mode_tx,
            stats: stats_tx,
        };
        Ok((Self { handle, done }, queues))
    }

    /// Tells the thread that nothing more will be pushed, waits until it has written
    /// everything, and returns the sink (with its counts of what could not be written).
    ///
    /// # Errors
    /// [`DaemonError::LoggerPanicked`] when the thread panicked.
    pub fn finish(self) -> Result<LogSink, DaemonError> {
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
            to: Mode::Safe(standstill_controller::SafeReason::StaleSample { age_ns: 60_000_000 }),
        };
        let json = change.to_json();
        assert_eq!(json["reason_kind"], "stale_sample");
        assert_eq!(json["to"], "safe");
        assert_eq!(json["tick"], 7);
    }
}
