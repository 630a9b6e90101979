//! The operator's side of the daemon: a thread that owns the `<prefix>/arm` subscriber
//! and the `<prefix>/status` publisher, so that the control loop never talks to an
//! operator's tool itself.
//!
//! Why a thread: every `standstilld arm`, `disarm` or `status` is a new iceoryx2 port
//! that connects to the daemon's. iceoryx2 sets a connection up inside the next
//! `receive` or `send` of the other side, and that set-up opens and maps the new port's
//! shared memory and allocates (37 allocations, measured, for one `arm`). Done on the
//! loop's thread it would land in a tick, at `SCHED_FIFO` priority, whenever someone
//! types a command. Here it lands on this thread, which keeps the normal scheduler.
//!
//! The loop and this thread share two bounded lock-free queues (rtrb): arm requests in
//! (oldest first, one taken per tick, so that each gets its own tick and result) and
//! the loop's [`DaemonStatus`] out (the thread publishes the newest it has). The thread
//! polls every [`POLL_INTERVAL`], so a request reaches the loop, and a status the
//! tools, within about a millisecond more than before.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use standstill_controller::contract::{ArmRequest, DaemonStatus};

use crate::DaemonError;
use crate::ipc;
use crate::log_files::LogHealth;

/// How often the thread moves requests in and the status out.
pub const POLL_INTERVAL: Duration = Duration::from_millis(1);
/// Arm requests waiting for the loop; more than a person can type between two ticks.
const REQUEST_QUEUE: usize = 16;
/// Statuses waiting for the thread: the loop pushes one a tick; the thread takes them
/// every millisecond and publishes the newest.
const STATUS_QUEUE: usize = 64;

/// The loop's ends of the operator thread's queues.
#[derive(Debug)]
pub struct OperatorQueues {
    /// Arm requests, oldest first.
    pub requests: rtrb::Consumer<ArmRequest>,
    /// The loop's status, one a tick.
    pub status: rtrb::Producer<DaemonStatus>,
}

/// What the operator thread counted, for the shutdown event.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct OperatorCounts {
    /// Arm requests received.
    pub requests: u64,
    /// Arm requests dropped because the loop's queue was full.
    pub dropped_requests: u64,
    /// Statuses published.
    pub statuses_published: u64,
    /// Statuses iceoryx2 refused to send.
    pub publish_errors: u64,
}

impl OperatorCounts {
    /// The JSON form, for the shutdown event.
    pub fn to_json(self) -> serde_json::Value {
        serde_json::json!({
            "requests": self.requests,
            "dropped_requests": self.dropped_requests,
            "statuses_published": self.statuses_published,
            "publish_errors": self.publish_errors,
        })
    }
}

/// The running operator thread.
#[derive(Debug)]
pub struct Operator {
    handle: JoinHandle<OperatorCounts>,
    stop: Arc<AtomicBool>,
}

impl Operator {
    /// Starts the thread on the services under `prefix` and waits until its ports are
    /// open, so that a second daemon on the same prefix fails here, before the loop.
    /// Every status it publishes carries the log's health from `log` (the logger
    /// thread's counts, which the loop does not see).
    ///
    /// Spawn it before the loop's thread switches to `SCHED_FIFO`, as the logger.
    ///
    /// # Errors
    /// [`DaemonError::AlreadyRunning`] when another daemon publishes the status, any
    /// other IPC error of opening the ports, [`DaemonError::Os`] when the thread cannot
    /// be spawned.
    pub fn spawn(prefix: &str, log: Arc<LogHealth>) -> Result<(Self, OperatorQueues), DaemonError> {
        let (mut request_tx, request_rx) = rtrb::RingBuffer::<ArmRequest>::new(REQUEST_QUEUE);
        let (status_tx, mut status_rx) = rtrb::RingBuffer::<DaemonStatus>::new(STATUS_QUEUE);
        let (opened_tx, opened_rx) = std::sync::mpsc::channel::<Result<(), DaemonError>>();
        let stop = Arc::new(AtomicBool::new(false));
        let prefix = prefix.to_string();
        let handle = {
            let stop = Arc::clone(&stop);
            std::thread::Builder::new()
                .name("standstilld-operator".into())
                .spawn(move || {
                    // iceoryx2's `ipc` ports are single-threaded: this thread opens and
                    // keeps its own node and ports.
                    let ports = ipc::create_node("standstilld-operator").and_then(|endpoint| {
                        let requests = ipc::ARM.subscriber(&endpoint.node, &prefix)?;
                        let status = ipc::STATUS.publisher(&endpoint.node, &prefix)?;
                        Ok((endpoint, requests, status))
                    });
                    let (_endpoint, requests, status) = match ports {
                        Ok(ports) => {
                            let _ = opened_tx.send(Ok(()));
                            ports
                        }
                        Err(error) => {
                            let _ = opened_tx.send(Err(error));
                            return OperatorCounts::default();
                        }
                    };
                    let mut counts = OperatorCounts::default();
                    loop {
                        // Read the flag first, so that the last status the loop pushed
                        // before it was set is still published.
                        let stopping = stop.load(Ordering::Acquire);
                        while let Some(request) = ipc::receive_oldest(&requests) {
                            counts.requests += 1;
                            if request_tx.push(request).is_err() {
                                counts.dropped_requests += 1;
                            }
                        }
                        let mut newest = None;
                        while let Ok(s) = status_rx.pop() {
                            newest = Some(s);
                        }
                        if let Some(mut s) = newest {
                            s.log_errors = log.errors();
                            s.log_lost = log.lost();
                            if status.send_copy(s).is_ok() {
                                counts.statuses_published += 1;
                            } else {
                                counts.publish_errors += 1;
                            }
                        }
                        if stopping {
                            return counts;
                        }
                        std::thread::sleep(POLL_INTERVAL);
                    }
                })
                .map_err(|source| DaemonError::Os {
                    context: "spawning the operator thread".into(),
                    source,
                })?
        };
        let opened = opened_rx.recv().unwrap_or_else(|_| {
            Err(DaemonError::Os {
                context: "the operator thread stopped before opening its ports".into(),
                source: std::io::Error::other("thread ended"),
            })
        });
        let operator = Self { handle, stop };
        if let Err(error) = opened {
            let _ = operator.finish();
            return Err(error);
        }
        Ok((
            operator,
            OperatorQueues {
                requests: request_rx,
                status: status_tx,
            },
        ))
    }

    /// Publishes what the loop left in the queue, stops the thread and returns its
    /// counts (zeros if it panicked: nothing of the loop depends on them).
    pub fn finish(self) -> OperatorCounts {
        self.stop.store(true, Ordering::Release);
        self.handle.join().unwrap_or_default()
    }
}
