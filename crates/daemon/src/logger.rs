//! The logger thread: it drains the loop's queues into the MCAP log, so that the loop
//! itself never touches a file.
//!
//! The loop hands over plain data through three bounded lock-free queues (rtrb): one
//! [`TickRecord`] per tick, a [`LoopEvent`] per change of the safety mode and per arm
//! or disarm request, and a [`StatsRecord`] (the loop's timing) once a second. The
//! thread writes them as the typed events of `standstill_controller::events`; it
//! writes the start-up event first (it waits for it, so that the log begins
//! with the configuration and the gains), then drains the queues until the loop says
//! it is done, and hands the writer back for the shutdown event.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use standstill_controller::Mode;
use standstill_controller::events::{ClockReading, ModeEvent, RequestEvent, StartupEvent};
use standstill_log::{StatsRecord, TickRecord};

use crate::DaemonError;
use crate::log_files::{LogSink, clock_reading};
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
    /// The log's event of the change.
    pub fn event(&self) -> ModeEvent {
        ModeEvent::new(self.tick, self.from, self.to)
    }
}

/// What the loop tells the log besides its ticks, in the order it happened.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LoopEvent {
    /// The safety mode changed.
    Mode(ModeChange),
    /// An arm or disarm request was handled, at this `CLOCK_MONOTONIC` time, ns.
    Request(u64, RequestEvent),
}

/// One raw sample the estimator was given, with the tick that took it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RawSampleEntry {
    /// The tick.
    pub tick: u64,
    /// Its deadline, `CLOCK_MONOTONIC`, ns (the log time of its records).
    pub deadline_ns: u64,
    /// The sample.
    pub raw: standstill_log::RawRecord,
}

/// The loop's side of the logger's queues.
#[derive(Debug)]
pub struct LoggerQueues {
    /// One record per tick.
    pub ticks: rtrb::Producer<TickRecord>,
    /// Raw mode: every raw sample the estimator was given, pushed before its tick's
    /// record.
    pub raw_samples: rtrb::Producer<RawSampleEntry>,
    /// One event per change of the safety mode and per request.
    pub events: rtrb::Producer<LoopEvent>,
    /// The loop's timing, once a second.
    pub stats: rtrb::Producer<StatsRecord>,
}

/// The logger's side of the queues.
struct Consumers {
    ticks: rtrb::Consumer<TickRecord>,
    raw_samples: rtrb::Consumer<RawSampleEntry>,
    events: rtrb::Consumer<LoopEvent>,
    stats: rtrb::Consumer<StatsRecord>,
}

/// The consumer side of the logger thread: drains the queues into the sink.
fn logger_thread(sink: &mut LogSink, queues: &mut Consumers, done: &AtomicBool) {
    let Consumers {
        ticks,
        raw_samples,
        events,
        stats,
    } = queues;
    loop {
        // Read the flag before draining, so that everything pushed before it was set
        // is written.
        let finished = done.load(Ordering::Acquire);
        let mut idle = true;
        while let Ok(event) = events.pop() {
            idle = false;
            match event {
                LoopEvent::Mode(change) => {
                    print_mode_change(&change);
                    sink.write(change.stamp_ns, &change.event());
                }
                LoopEvent::Request(stamp_ns, request) => sink.write(stamp_ns, &request),
            }
        }
        while let Ok(record) = ticks.pop() {
            idle = false;
            sink.write_tick(&record);
            // Its raw samples after it, in its file (they were pushed before it).
            while let Ok(entry) = raw_samples.peek()
                && entry.tick <= record.timing.tick
            {
                let entry = *entry;
                let _ = raw_samples.pop();
                sink.write_raw_sample(&entry);
            }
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

/// The operator's line for a mode change.
fn print_mode_change(change: &ModeChange) {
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
}

/// Adds `first_tick` to the start-up detail: the first tick's number, its deadline
/// (`CLOCK_MONOTONIC`) and that deadline in wall-clock time, mapped through the
/// `wall_clock_start` reading of the detail (so no clock is read on the loop's path).
fn with_first_tick(mut startup: StartupEvent, first: Option<&TickRecord>) -> StartupEvent {
    let first_tick = match (first, &startup.wall_clock_start) {
        (Some(record), Some(start)) => {
            let deadline = record.timing.deadline_ns;
            let unix = if deadline >= start.monotonic_ns {
                start.unix_ns.saturating_add(deadline - start.monotonic_ns)
            } else {
                start.unix_ns.saturating_sub(start.monotonic_ns - deadline)
            };
            Some(ClockReading {
                tick: Some(record.timing.tick),
                ..clock_reading(unix, deadline)
            })
        }
        _ => None,
    };
    startup.first_tick = Some(first_tick);
    startup
}

/// The running logger thread.
pub struct Logger {
    handle: JoinHandle<LogSink>,
    done: Arc<AtomicBool>,
}

impl Logger {
    /// Starts the thread on `sink`, with queues of `tick_capacity` tick records and
    /// `raw_capacity` raw samples, and returns it with the loop's ends of the queues.
    /// Its first job is the start-up event: it waits for its detail on `startup`, then
    /// for the first tick (or the end of the run) to add the first tick's wall-clock
    /// time; then it drains the queues.
    ///
    /// Spawn it before the loop's thread switches to `SCHED_FIFO`: threads inherit the
    /// policy of their creator, and the logger must keep the normal scheduler.
    ///
    /// # Errors
    /// [`DaemonError::Os`] when the thread cannot be spawned.
    pub fn spawn(
        mut sink: LogSink,
        tick_capacity: usize,
        raw_capacity: usize,
        startup: std::sync::mpsc::Receiver<StartupEvent>,
    ) -> Result<(Self, LoggerQueues), DaemonError> {
        let (tick_tx, tick_rx) = rtrb::RingBuffer::<TickRecord>::new(tick_capacity);
        let (raw_tx, raw_rx) = rtrb::RingBuffer::<RawSampleEntry>::new(raw_capacity.max(1));
        let (event_tx, event_rx) = rtrb::RingBuffer::<LoopEvent>::new(256);
        // A minute of summaries: the logger never falls that far behind unless the
        // disk hangs, and then the tick queue overflows first.
        let (stats_tx, stats_rx) = rtrb::RingBuffer::<StatsRecord>::new(64);
        let mut consumers = Consumers {
            ticks: tick_rx,
            raw_samples: raw_rx,
            events: event_rx,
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
            raw_samples: raw_tx,
            events: event_tx,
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
    use standstill_controller::{ModeKind, SafeReasonKind};

    #[test]
    fn a_mode_change_names_its_reason() {
        let change = ModeChange {
            tick: 7,
            stamp_ns: 1,
            from: Mode::Balancing,
            to: Mode::Safe(standstill_controller::SafeReason::StaleSample { age_ns: 60_000_000 }),
        };
        let event = change.event();
        assert_eq!(event.reason_kind, Some(SafeReasonKind::StaleSample));
        assert_eq!(
            (event.from, event.to, event.tick),
            (ModeKind::Balancing, ModeKind::Safe, 7)
        );
    }

    #[test]
    fn the_first_tick_is_mapped_to_the_wall_clock() {
        let startup = StartupEvent {
            wall_clock_start: Some(clock_reading(5_000_000_000, 1_000)),
            ..StartupEvent::default()
        };
        let mut record = TickRecord::default();
        record.timing.tick = 3;
        record.timing.deadline_ns = 2_000;
        let first = with_first_tick(startup.clone(), Some(&record)).first_tick;
        let first = first.flatten().expect("a first tick");
        assert_eq!(
            (first.unix_ns, first.monotonic_ns, first.tick),
            (5_000_001_000, 2_000, Some(3))
        );
        assert_eq!(with_first_tick(startup, None).first_tick, Some(None));
    }
}
