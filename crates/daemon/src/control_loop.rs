//! `standstilld run`: the fixed-rate control loop, in three parts: start (the
//! controller, the services, the threads, the start-up event), tick, and finish (the
//! motor off, the shutdown event, the run's figures).
//!
//! The loop sleeps to absolute deadlines on `CLOCK_MONOTONIC`; each tick it takes the
//! newest sensor sample and at most one arm request, runs the [`Controller`]'s tick
//! (the one the offline loop, a replay and the Python wheel run), publishes the
//! command, hands its status to the `operator` thread (which owns
//! the arm and status services, so that a tool connecting never costs a tick) and
//! pushes one [`TickRecord`] (and any mode change or request outcome) into a bounded
//! lock-free queue. A tick that overruns its period
//! makes the loop skip the deadlines it missed (counted in the next record's
//! `missed_ticks`) instead of running late ticks in a burst. The loop's path
//! allocates nothing, takes no lock and does no file I/O; the `logger`
//! thread drains the queues into the MCAP file, as typed events, and prints the mode
//! changes.
//!
//! Each tick is timed in parts (wake latency, IPC, the controller's step, the sample's
//! age) into the fixed-size histograms of `timing`; once a second
//! their summary goes to the `/stats` channel, and at exit the whole run's is printed
//! and written into the shutdown event. Under `standstilld`'s counting allocator the
//! loop also counts its allocations, tick by tick, in two parts: its own (none, by
//! design, once the driver is connected) and those inside iceoryx2's `send_copy`
//! (iceoryx2 0.10 allocates a small reference-counted shared state for every loaned
//! sample: one per tick). Both figures are in every summary. A driver that connects
//! while the loop runs costs the tick that sees it iceoryx2's connection set-up; the
//! loop connects to a driver that is already up before its first tick.
//!
//! With `--live [ADDR:PORT]` ([`RunOptions::live`]) the loop also offers every few
//! ticks' record and every mode change to the `live` thread's bounded queues
//! (dropped and counted when full), which serves them over the Foxglove WebSocket
//! protocol; beyond loopback, or with `--live-token-file`
//! ([`RunOptions::live_token_file`]), only to the clients that give the token in their
//! handshake.

use std::io::Write as _;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};

use standstill_controller::config::{LoadedConfig, SensorMode};
use standstill_controller::contract::{
    ArmRequest, COMMAND_MODE_OFF, DaemonStatus, MotorCommand, RawSensorSample, SensorSample,
};
use standstill_controller::estimator_design::EstimatorDesign;
use standstill_controller::events::{RealtimeReport, RequestEvent, ShutdownEvent, StartupEvent};
use standstill_controller::records::{command_record, estimate_record, raw_record, sensor_record};
use standstill_controller::{
    ArmAction, Clock, Controller, Design, Measurement, Mode, MpcController, RequestResult,
    TickOutput, TickTime,
};
use standstill_log::{
    ClockAnchor, LogSummary, Percentiles, SceneGeometry, StatsRecord, TickRecord, TimingRecord,
    WriterOptions,
};

use crate::DaemonError;
use crate::alloc_count;
use crate::config::{DaemonConfig, LogConfig, RealtimeConfig, RealtimeMode};
use crate::ipc;
use crate::live::{LiveQueues, LiveReport, LiveView};
use crate::live_gate::{self, LiveToken};
use crate::log_files::{self, LogSink, LogTarget};
use crate::logger::{Logger, LoggerQueues, LoopEvent, ModeChange, RawSampleEntry};
use crate::notify::Notifier;
use crate::operator::{Operator, OperatorQueues};
use crate::rt;
use crate::timing::{self, TickTiming, TimingWindow};

/// How often the loop's timing summary goes to `/stats`, ns.
const STATS_INTERVAL_NS: u64 = 1_000_000_000;

/// The loop thread's allocations so far (0 when the process does not count them).
fn allocations() -> u64 {
    alloc_count::thread_allocations().unwrap_or(0)
}

/// Where `run --live` without an address serves the live view: this machine's
/// loopback only, on Foxglove's usual port.
pub const DEFAULT_LIVE_ADDRESS: &str = crate::live::DEFAULT_ADDRESS;

/// How `run` runs, beyond the configuration.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RunOptions {
    /// Stop after this many seconds (a safety net for the demo; normally SIGTERM stops).
    pub stop_after_s: Option<f64>,
    /// Serve the live view over the Foxglove WebSocket protocol on this address (off
    /// when `None`). An address that is not a loopback one needs
    /// [`RunOptions::live_token_file`].
    pub live: Option<SocketAddr>,
    /// The live view's token file (its first line the token, the file private to its
    /// owner): clients must give the token, on any address.
    pub live_token_file: Option<PathBuf>,
}

/// Counters of a finished run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunStats {
    /// Ticks executed.
    pub ticks: u64,
    /// Deadlines skipped after overruns.
    pub missed_ticks: u64,
    /// Records the logger queue dropped.
    pub dropped_records: u64,
    /// Mode changes the event queue dropped.
    pub dropped_mode_changes: u64,
    /// Commands iceoryx2 refused to send.
    pub publish_errors: u64,
    /// The loop's timing over the whole run.
    pub timing: StatsRecord,
    /// Heap allocations of the loop's thread while it ran, outside iceoryx2's
    /// `send_copy`, or `None` when the process does not count them (see
    /// [`alloc_count`]).
    pub loop_allocations: Option<u64>,
    /// Heap allocations inside iceoryx2's `send_copy` (0.10 allocates the shared
    /// state of every loaned sample), or `None` when not counted.
    pub send_allocations: Option<u64>,
    /// What the log holds.
    pub log: LogSummary,
    /// What the live view did, when it ran.
    pub live: Option<LiveReport>,
}

/// The next deadline after `deadline` that is later than `now_ns`, and how many
/// deadlines in between were missed. Never returns a deadline in the past, so an
/// overrun is never followed by a burst of late ticks.
pub fn next_deadline(deadline_ns: u64, period_ns: u64, now_ns: u64) -> (u64, u32) {
    let next = deadline_ns + period_ns;
    if now_ns < next {
        return (next, 0);
    }
    let behind = (now_ns - deadline_ns) / period_ns; // >= 1
    let missed = behind; // deadlines deadline+p .. deadline+behind*p are past
    (
        deadline_ns + (behind + 1) * period_ns,
        u32::try_from(missed).unwrap_or(u32::MAX),
    )
}

/// Runs the daemon until SIGTERM/SIGINT (or `options.stop_after_s`, a safety net for
/// the demo).
///
/// # Errors
/// A bad configuration or unstable gains (before anything starts), a live view beyond
/// loopback without a token or with a refused token file (before anything starts, as
/// configuration errors), IPC set-up, the log file, the live view's address.
pub fn run(config: &DaemonConfig, options: &RunOptions) -> Result<RunStats, DaemonError> {
    let mut daemon = Daemon::start(config, options)?;
    while daemon.tick() {}
    daemon.finish()
}

/// The sensor subscriber of the configured `sensors.mode`.
enum Sensors {
    /// The exact state, on `<prefix>/sensor`.
    Ideal(ipc::Sub<SensorSample>),
    /// Raw measurements, on `<prefix>/raw`, for the estimator.
    Raw(ipc::Sub<RawSensorSample>),
}

impl Sensors {
    /// The newest state sample since the last tick, or every raw sample, if any.
    fn receive(&self) -> Measurement {
        match self {
            Self::Ideal(subscriber) => {
                ipc::drain_newest(subscriber).map_or(Measurement::Nothing, Measurement::State)
            }
            Self::Raw(subscriber) => {
                let batch = ipc::drain_raw(subscriber);
                if batch.is_empty() {
                    Measurement::Nothing
                } else {
                    Measurement::Raw(batch)
                }
            }
        }
    }

    /// Connects to a driver that is already up.
    fn connect_now(&self) {
        match self {
            Self::Ideal(subscriber) => ipc::connect_now(subscriber),
            Self::Raw(subscriber) => ipc::connect_now(subscriber),
        }
    }
}

/// The loop's clock, `CLOCK_MONOTONIC`: the controller times the MPC with it.
struct Monotonic;

impl Clock for Monotonic {
    fn now_ns(&self) -> u64 {
        rt::monotonic_ns()
    }
}

/// What the loop counts over the run.
#[derive(Debug, Default)]
struct Counters {
    ticks_run: u64,
    missed_total: u64,
    dropped_records: u64,
    dropped_events: u64,
    publish_errors: u64,
    dropped_stats: u64,
}

/// systemd's notifications: readiness, the watchdog and the status line.
struct Systemd {
    notifier: Notifier,
    watchdog_interval_ns: Option<u64>,
    last_watchdog_ns: u64,
    last_status_ns: u64,
    ready_sent: bool,
}

impl Systemd {
    fn from_env() -> Self {
        let notifier = Notifier::from_env();
        Self {
            watchdog_interval_ns: notifier.watchdog_ping_interval_ns(),
            notifier,
            last_watchdog_ns: 0,
            last_status_ns: 0,
            ready_sent: false,
        }
    }

    /// After a tick: READY=1 once the sensor stream is healthy (fresh, valid samples;
    /// balancing waits for a person to arm), a STATUS= line once a second (formatted
    /// on the stack), the watchdog's ping when due.
    fn after_tick(&mut self, out: &TickOutput, status: &DaemonStatus, done_ns: u64) {
        if !self.ready_sent
            && out.sample.seq != 0
            && out.record.sample_age_ticks == 0
            && out.state.condition.is_none()
        {
            self.notifier.notify("READY=1");
            self.ready_sent = true;
        }
        if self.notifier.is_active() && done_ns.saturating_sub(self.last_status_ns) >= 1_000_000_000
        {
            self.last_status_ns = done_ns;
            const LINE_BYTES: usize = 160;
            let mut line = [0u8; LINE_BYTES];
            let mut cursor: &mut [u8] = &mut line;
            let mode = out.state.mode;
            let reason = mode.safe_reason().map_or("", |r| r.kind().name());
            let _ = write!(
                cursor,
                "STATUS={}{}{} tick {} faults {} missed {}",
                mode.name(),
                if reason.is_empty() { "" } else { ": " },
                reason,
                status.tick,
                status.faults,
                status.missed_ticks
            );
            let written = LINE_BYTES - cursor.len();
            self.notifier.notify_bytes(&line[..written]);
        }
        if let Some(interval) = self.watchdog_interval_ns
            && done_ns.saturating_sub(self.last_watchdog_ns) >= interval
        {
            self.notifier.notify("WATCHDOG=1");
            self.last_watchdog_ns = done_ns;
        }
    }
}

/// The running daemon: its controller, services, threads and the loop's progress.
struct Daemon {
    controller: Controller,
    sensors: Sensors,
    publisher: ipc::Pub<MotorCommand>,
    operator: Operator,
    arm_requests: rtrb::Consumer<ArmRequest>,
    status_tx: rtrb::Producer<DaemonStatus>,
    status: DaemonStatus,
    logger: Logger,
    log: LoggerQueues,
    live: Option<(LiveView, LiveQueues)>,
    systemd: Systemd,
    stop: &'static AtomicBool,
    stop_at_ns: Option<u64>,
    period_ns: u64,
    deadline_ns: u64,
    tick: u64,
    missed: u32,
    counters: Counters,
    /// Boxed: 32 KiB each, allocated here rather than on the loop's path.
    window: Box<TimingWindow>,
    whole_run: Box<TimingWindow>,
    /// `controller = "mpc"`: the whole run's distribution of the MPC's solve (each
    /// tick's is on /timing as `mpc_ns`), reported at exit beside the other figures.
    mpc_timing: Box<timing::Histogram>,
    counting: bool,
    /// The node the services were opened on, kept for the whole run (and dropped after
    /// them).
    _endpoint: ipc::Endpoint,
}

impl Daemon {
    /// Everything before the first tick: the controller designed and checked, the
    /// services, the live view, the log, the operator and logger threads, the
    /// start-up event, the real-time set-up.
    fn start(daemon: &DaemonConfig, options: &RunOptions) -> Result<Self, DaemonError> {
        let (loaded, config) = (&daemon.controller, daemon.config());
        // Whether the live view may start, and with which token, is the command line's
        // question: settled before anything else starts.
        let live_access = match options.live {
            Some(address) => Some((
                address,
                live_gate::live_token(address, options.live_token_file.as_deref())?,
            )),
            None => None,
        };
        // One reading of both clocks: the start-up event's `wall_clock_start` and the
        // log's clock anchor (every MCAP log time = monotonic + this one offset) agree
        // exactly.
        let (start_unix_ns, start_monotonic_ns) = (log_files::unix_now_ns(), rt::monotonic_ns());
        rt::install_termination_handlers().map_err(|source| DaemonError::Os {
            context: "installing the SIGTERM/SIGINT handlers".into(),
            source,
        })?;
        let (controller, design) = Controller::from_config(loaded)?;
        announce(loaded, &controller, &design);

        let endpoint = ipc::create_node("standstilld-run", &daemon.ipc)?;
        eprintln!(
            "standstilld: cleaned up {} dead iceoryx2 node(s) at start-up ({} could not be)",
            endpoint.dead_nodes_cleaned, endpoint.dead_nodes_failed
        );
        let prefix = &daemon.ipc.service_prefix;
        let sensors = match config.sensors.mode {
            SensorMode::Ideal => Sensors::Ideal(ipc::SENSOR.subscriber(&endpoint.node, prefix)?),
            SensorMode::Raw => Sensors::Raw(ipc::RAW.subscriber(&endpoint.node, prefix)?),
        };
        let publisher = ipc::COMMAND.publisher(&endpoint.node, prefix)?;

        let clock = ClockAnchor::from_reading(start_unix_ns, start_monotonic_ns);
        let geometry = log_files::scene_geometry(&design.synthesis.preset.bike);
        // The live view before the log is opened, so that an address it cannot bind
        // stops the start-up without leaving a log behind; and, like the logger, before
        // this thread switches to SCHED_FIFO (its server's runtime threads are created
        // by its thread, and inherit the normal scheduler from it).
        let live = match live_access {
            Some((address, token)) => {
                Some(open_live(address, token, geometry, clock, config.rate_hz)?)
            }
            None => None,
        };
        let sink = open_log(&daemon.log, clock, geometry)?;
        // After the command publisher, so that a second daemon on the prefix has
        // already been refused; the thread needs the sink's health for the status.
        let (operator, operator_queues, operator_access) =
            Operator::spawn(&daemon.ipc, sink.health())?;
        let period_ns = (1e9 / config.rate_hz).round() as u64;

        // Logger first, so that it keeps the normal scheduler when this thread switches
        // to SCHED_FIFO (threads inherit the policy of their creator). Its first job is
        // the start-up event, which waits for the real-time report.
        let (startup_tx, startup_rx) = std::sync::mpsc::channel::<StartupEvent>();
        // Raw mode: every raw sample goes to the log too, ten a tick at 1 kHz; the queue
        // holds as many ticks' worth as the tick queue (at about 110 bytes a sample).
        let raw_capacity = match config.sensors.mode {
            SensorMode::Raw => daemon.log.queue_capacity.saturating_mul(
                ((config.sensors.sample_rate_hz / config.rate_hz).ceil() as usize).clamp(1, 32),
            ),
            SensorMode::Ideal => 1,
        };
        let (logger, log) =
            Logger::spawn(sink, daemon.log.queue_capacity, raw_capacity, startup_rx)?;
        let rt_report = enable_realtime(&daemon.realtime);
        let startup = StartupEvent {
            period_ns: Some(period_ns),
            service_prefix: Some(prefix.clone()),
            dead_nodes_cleaned: Some(endpoint.dead_nodes_cleaned),
            dead_nodes_failed: Some(endpoint.dead_nodes_failed),
            realtime: Some(rt_report.clone()),
            access: Some(serde_json::json!({
                "runtime": endpoint.runtime,
                "operators": operator_access,
            })),
            wall_clock_start: Some(log_files::clock_reading(start_unix_ns, start_monotonic_ns)),
            ..startup_event(daemon, &controller, &design)
        };
        let _ = startup_tx.send(startup);
        if daemon.realtime.mode == RealtimeMode::Required && !rt_report.warnings.is_empty() {
            return Err(stop_before_the_first_tick(
                operator,
                live,
                logger,
                rt_report.warnings,
            ));
        }
        // Touch the stack the loop will use while memory is locked, so that its first
        // deep call does not page-fault.
        rt::prefault_stack();
        // Connect to a driver that is already up now, so that iceoryx2's connection
        // set-up (it maps the other side's memory and allocates) is not in the first
        // tick.
        sensors.connect_now();
        ipc::connect_now(&publisher);
        eprintln!(
            "standstilld: running at {} Hz on services `{prefix}/sensor`, `{prefix}/command` (iceoryx2 root `{}`), operators' socket `{}`; disarmed until `standstilld arm`",
            config.rate_hz,
            endpoint.runtime.iceoryx2_root.display(),
            operator_access.socket.display()
        );
        let start_ns = rt::monotonic_ns();
        let OperatorQueues {
            requests: arm_requests,
            status: status_tx,
        } = operator_queues;
        Ok(Self {
            controller,
            sensors,
            publisher,
            operator,
            arm_requests,
            status_tx,
            status: DaemonStatus::default(),
            logger,
            log,
            live,
            systemd: Systemd::from_env(),
            stop: rt::termination_flag(),
            stop_at_ns: options.stop_after_s.map(|s| start_ns + (s * 1e9) as u64),
            period_ns,
            deadline_ns: start_ns + period_ns,
            tick: 0,
            missed: 0,
            counters: Counters::default(),
            window: Box::default(),
            whole_run: Box::default(),
            mpc_timing: Box::default(),
            counting: alloc_count::thread_allocations().is_some(),
            _endpoint: endpoint,
        })
    }

    /// One tick: sleep to its deadline, take the newest sample and at most one arm
    /// request, run the controller, publish the command, hand the status, the record
    /// and any event on, and move to the next deadline. `false` when the loop is to
    /// stop.
    fn tick(&mut self) -> bool {
        rt::sleep_until_ns(self.deadline_ns, self.stop);
        let wake_ns = rt::monotonic_ns();
        if self.stop.load(Ordering::Relaxed) || self.stop_at_ns.is_some_and(|t| wake_ns >= t) {
            return false;
        }
        let allocations_at_wake = allocations();
        let measurement = self.sensors.receive();
        let batch = match &measurement {
            Measurement::Raw(batch) => Some(*batch),
            _ => None,
        };
        // One arm request per tick, oldest first, so that each gets its own tick,
        // result and status.
        let request = self.arm_requests.pop().ok();
        let received_ns = rt::monotonic_ns();
        let action = request
            .and_then(|r| ArmAction::from_code(r.action))
            .unwrap_or_default();
        let time = TickTime {
            tick: self.tick,
            now_ns: wake_ns,
            missed_ticks: self.missed,
        };
        // controller = "mpc": solved inside, timed against its budget. (It allocates
        // inside clarabel: the DLQR loop never solves.)
        let out = self.controller.tick(measurement, action, time, &Monotonic);
        let stepped_ns = rt::monotonic_ns();
        let allocations_before_send = allocations();
        if self.publisher.send_copy(out.command).is_err() {
            self.counters.publish_errors += 1;
        }
        let done_ns = rt::monotonic_ns();
        let send_allocations = allocations().saturating_sub(allocations_before_send);

        self.publish_status(&out, request, wake_ns);
        if out.mpc_ns > 0 {
            self.mpc_timing.record(out.mpc_ns);
        }
        self.log_events(&out, request.map(|r| (action, r)), wake_ns);
        let sample_age_ns =
            (out.sample.seq != 0).then(|| wake_ns.saturating_sub(out.sample.stamp_ns));
        let ipc_ns = received_ns.saturating_sub(wake_ns) + done_ns.saturating_sub(stepped_ns);
        // The estimator and the step; the MPC's solve is apart, in `mpc_ns`.
        let controller_ns = stepped_ns
            .saturating_sub(received_ns)
            .saturating_sub(out.mpc_ns);
        let record = TickRecord {
            sensor: sensor_record(&out.sample),
            raw: out.raw.as_ref().map(raw_record),
            estimate: out.estimate.map(|e| estimate_record(self.tick, &e)),
            command: command_record(&out.command),
            controller: out.record,
            timing: TimingRecord {
                tick: self.tick,
                deadline_ns: self.deadline_ns,
                wake_latency_ns: wake_ns.saturating_sub(self.deadline_ns),
                compute_ns: done_ns.saturating_sub(wake_ns),
                missed_ticks: self.missed,
                dropped_records: self.counters.dropped_records,
                ipc_ns,
                controller_ns,
                sample_age_ns: sample_age_ns.unwrap_or(0),
                mpc_ns: out.mpc_ns,
                command_latency_ns: out.latency_ns,
            },
        };
        if let Some((_, live)) = &mut self.live {
            live.offer_tick(&record);
        }
        // Every raw sample the estimator was given, before the tick's record.
        for raw in batch.iter().flat_map(|b| b.samples()) {
            let entry = RawSampleEntry {
                tick: self.tick,
                deadline_ns: self.deadline_ns,
                raw: raw_record(raw),
            };
            if self.log.raw_samples.push(entry).is_err() {
                self.counters.dropped_records += 1;
            }
        }
        if self.log.ticks.push(record).is_err() {
            self.counters.dropped_records += 1;
        }
        self.counters.ticks_run += 1;
        self.systemd.after_tick(&out, &self.status, done_ns);

        // Counted last, so that the whole tick (IPC, step, status, queues, systemd's
        // notifications) is in the allocation count; the summary below belongs to the
        // next tick's count.
        self.window.record(&TickTiming {
            wake_ns,
            wake_latency_ns: wake_ns.saturating_sub(self.deadline_ns),
            ipc_ns,
            controller_ns,
            sample_age_ns,
            missed_ticks: self.missed,
            allocations: allocations()
                .saturating_sub(allocations_at_wake)
                .saturating_sub(send_allocations),
            send_allocations,
        });
        self.summarize_window(wake_ns);
        self.next_deadline();
        true
    }

    /// Once a second: the window's timing summary to `/stats`, merged into the run's.
    fn summarize_window(&mut self, wake_ns: u64) {
        if wake_ns.saturating_sub(self.window.start_ns) >= STATS_INTERVAL_NS {
            let summary = self.window.summary(self.counters.dropped_records);
            if self.log.stats.push(summary).is_err() {
                self.counters.dropped_stats += 1;
            }
            self.whole_run.merge(&self.window);
            self.window.clear();
        }
    }

    /// The next deadline later than now; the deadlines skipped are counted, not run.
    fn next_deadline(&mut self) {
        let (next_deadline_ns, skipped) =
            next_deadline(self.deadline_ns, self.period_ns, rt::monotonic_ns());
        self.missed = skipped;
        self.counters.missed_total += u64::from(skipped);
        self.tick += 1 + u64::from(skipped);
        self.deadline_ns = next_deadline_ns;
    }

    /// Hands the tick's status to the operator thread (a full queue means it is
    /// behind; the next tick's status replaces this one anyway).
    fn publish_status(&mut self, out: &TickOutput, request: Option<ArmRequest>, wake_ns: u64) {
        let status = &mut self.status;
        if matches!(out.state.mode, Mode::Safe(_)) {
            status.safe_ticks += 1;
            if !matches!(out.previous_mode, Mode::Safe(_)) {
                status.faults += 1;
            }
        }
        if let Some(r) = request {
            status.last_request_id = r.id;
            status.last_request_result = out.record.request_result;
        }
        status.tick = self.tick;
        status.stamp_ns = wake_ns;
        status.missed_ticks = self.counters.missed_total;
        status.seq_regressions = out.state.seq_regressions;
        status.dropped_records = self.counters.dropped_records;
        status.mode = out.state.mode.code();
        status.reason = match out.state.mode {
            Mode::Safe(reason) => reason.code(),
            _ => out.state.condition.map_or(0, |c| c.code()),
        };
        status.driver_flags = out.sample.status_flags;
        match &out.estimate {
            Some(e) => {
                status.dropped_samples = e.dropped_samples;
                status.gyro_bias_std_rad_s = e.gyro_bias_std_rad_s();
                status.current_offset_std_a = e.current_offset_std_a();
                status.estimator_converged = u32::from(e.converged);
            }
            None => status.estimator_converged = 1,
        }
        let _ = self.status_tx.push(*status);
    }

    /// The tick's events for the log (and the live view): a request's outcome, a
    /// change of the safety mode.
    fn log_events(
        &mut self,
        out: &TickOutput,
        request: Option<(ArmAction, ArmRequest)>,
        wake_ns: u64,
    ) {
        if let Some((action, asked)) = request {
            let result = RequestResult::from_code(out.record.request_result).unwrap_or_default();
            let event = RequestEvent {
                tick: self.tick,
                action,
                result,
                not_converged: out
                    .estimate
                    .filter(|_| result == RequestResult::RefusedNotConverged)
                    .map(|e| {
                        (
                            e.gyro_bias_std_rad_s().to_degrees(),
                            e.current_offset_std_a(),
                        )
                    }),
                uid: Some(asked.uid),
                pid: Some(asked.pid),
            };
            if self
                .log
                .events
                .push(LoopEvent::Request(wake_ns, event))
                .is_err()
            {
                self.counters.dropped_events += 1;
            }
        }
        if out.state.mode != out.previous_mode {
            let change = ModeChange {
                tick: self.tick,
                stamp_ns: wake_ns,
                from: out.previous_mode,
                to: out.state.mode,
            };
            if self.log.events.push(LoopEvent::Mode(change)).is_err() {
                self.counters.dropped_events += 1;
            }
            if let Some((_, live)) = &mut self.live {
                live.offer_mode(change);
            }
        }
    }

    /// After the last tick: the motor off, the threads stopped, the shutdown event
    /// and the run's figures.
    fn finish(mut self) -> Result<RunStats, DaemonError> {
        self.whole_run.merge(&self.window);
        let counters = &self.counters;
        let run_timing = self.whole_run.summary(counters.dropped_records);
        let mpc_percentiles = self.controller.mpc().map(|_| self.mpc_timing.percentiles());
        self.systemd.notifier.notify("STOPPING=1");
        // Leave the motor off: a driver that is still listening stops at once rather
        // than after its dead-man time.
        let off = MotorCommand {
            seq: self.tick,
            stamp_ns: rt::monotonic_ns(),
            valid_until_ns: 0,
            voltage_v: 0.0,
            mode: COMMAND_MODE_OFF,
            reserved: 0,
        };
        let _ = self.publisher.send_copy(off);
        // The operator thread publishes the last status (the final mode) before it stops.
        let operator_counts = self.operator.finish();
        let live_report = self.live.map(|(view, queues)| view.finish(queues.dropped));

        let mut sink = self.logger.finish()?;
        let log_io = sink.io_errors().clone();
        if log_io.errors > 0 {
            eprintln!(
                "standstilld: the log lost {} records and {} events to write errors (first: {})",
                log_io.dropped_records,
                log_io.dropped_events,
                log_io.first_error.as_deref().unwrap_or("")
            );
        }
        let log_files = sink.files().to_vec();
        let shutdown = ShutdownEvent {
            ticks: Some(counters.ticks_run),
            missed_ticks: Some(counters.missed_total),
            dropped_records: Some(counters.dropped_records),
            dropped_mode_changes: Some(counters.dropped_events),
            publish_errors: Some(counters.publish_errors),
            final_mode: Some(self.controller.state().mode.kind()),
            log_io: Some(log_io.to_json()),
            timing: Some(run_timing),
            mpc_timing: Some(mpc_percentiles),
            allocation_counting: Some(self.counting),
            dropped_stats: Some(counters.dropped_stats),
            operator: Some(operator_counts.to_json()),
            live: Some(
                live_report
                    .as_ref()
                    .map_or(serde_json::Value::Null, LiveReport::to_json),
            ),
            ..ShutdownEvent::default()
        };
        sink.write(rt::monotonic_ns(), &shutdown);
        // The footer is attempted even after write errors; the first one is returned.
        let log = sink.finish()?;
        let stats = RunStats {
            ticks: counters.ticks_run,
            missed_ticks: counters.missed_total,
            dropped_records: counters.dropped_records,
            dropped_mode_changes: counters.dropped_events,
            publish_errors: counters.publish_errors,
            timing: run_timing,
            loop_allocations: self.counting.then_some(run_timing.loop_allocations),
            send_allocations: self.counting.then_some(run_timing.send_allocations),
            log,
            live: live_report,
        };
        print_summary(&stats, &log_files, mpc_percentiles.as_ref());
        Ok(stats)
    }
}

/// The live view on `address` (`run --live`), for the clients with the token when there
/// is one.
fn open_live(
    address: SocketAddr,
    token: Option<LiveToken>,
    geometry: SceneGeometry,
    clock: ClockAnchor,
    rate_hz: f64,
) -> Result<(LiveView, LiveQueues), DaemonError> {
    let (view, queues) = LiveView::spawn(address, token, geometry, clock, rate_hz)?;
    if view.requires_token() {
        eprintln!(
            "standstilld: live view on ws://{}, token required (Foxglove: open connection, Foxglove WebSocket, ws://HOST:{}/?token=TOKEN)",
            view.address(),
            view.address().port()
        );
    } else {
        eprintln!(
            "standstilld: live view on ws://{} (Foxglove: open connection, Foxglove WebSocket)",
            view.address()
        );
    }
    Ok((view, queues))
}

/// The log of `[log]` (`config`), opened before anything runs: an unwritable log directory or an
/// existing explicit file is an error at start-up (exit 1, the path in the message).
fn open_log(
    config: &LogConfig,
    clock: ClockAnchor,
    geometry: SceneGeometry,
) -> Result<LogSink, DaemonError> {
    let options = WriterOptions {
        fsync: config.fsync,
        // Half a second per chunk, so that a SIGKILL loses less than a second of log
        // even when it falls just before a chunk would close.
        max_chunk_duration_ns: Some(500_000_000),
        clock: Some(clock),
        scene: config.scene.then_some(geometry),
        ..WriterOptions::default()
    };
    let sink = LogSink::open(LogTarget::from_config(config), options)?;
    eprintln!("standstilld: log {}", sink.path().display());
    Ok(sink)
}

/// `realtime.mode = "required"` not achieved: stops before the first command, and
/// leaves a whole log that says why (its start-up event holds the real-time report).
fn stop_before_the_first_tick(
    operator: Operator,
    live: Option<(LiveView, LiveQueues)>,
    logger: Logger,
    failures: Vec<String>,
) -> DaemonError {
    operator.finish();
    if let Some((view, _)) = live {
        view.finish(0);
    }
    let mut sink = match logger.finish() {
        Ok(sink) => sink,
        Err(e) => return e,
    };
    let shutdown = ShutdownEvent {
        ticks: Some(0),
        reason: Some("realtime.mode = required, not achieved".into()),
        log_io: Some(sink.io_errors().to_json()),
        ..ShutdownEvent::default()
    };
    sink.write(rt::monotonic_ns(), &shutdown);
    if let Err(e) = sink.finish() {
        return e.into();
    }
    DaemonError::RealtimeRequired { failures }
}

/// The start-up lines for the operator: the configuration, the gains, the law, the
/// estimator.
fn announce(loaded: &LoadedConfig, controller: &Controller, design: &Design) {
    eprintln!("standstilld: config {}", loaded.origin);
    let lines = |text: String| text.replace('\n', "\nstandstilld: ");
    eprintln!("standstilld: {}", lines(design.synthesis.report()));
    match controller.mpc() {
        Some(m) => eprintln!("standstilld: {}", m.describe()),
        None => eprintln!(
            "standstilld: controller dlqr: V = -K x, saturated at +-{} V",
            controller.params().voltage_limit_v
        ),
    }
    if let Some(estimator) = &design.estimator {
        eprintln!("standstilld: {}", lines(estimator.report()));
    }
}

/// The real-time set-up of `[realtime]` (`config`), its warnings printed.
fn enable_realtime(config: &RealtimeConfig) -> RealtimeReport {
    let report = rt::enable_realtime(config.priority, config.cpu, config.mlock);
    for warning in &report.warnings {
        eprintln!("standstilld: WARNING: {warning}");
    }
    if report.sched_fifo || report.mlocked {
        eprintln!(
            "standstilld: real-time: SCHED_FIFO {}, mlockall {}, pinned {}",
            report.sched_fifo, report.mlocked, report.pinned
        );
    }
    report
}

/// What the start-up event says of the configuration and the controller.
fn startup_event(daemon: &DaemonConfig, controller: &Controller, design: &Design) -> StartupEvent {
    let (loaded, config) = (&daemon.controller, daemon.config());
    let json = |value: Result<serde_json::Value, serde_json::Error>| value.ok();
    StartupEvent {
        config_file: Some(loaded.origin.clone()),
        // The whole file's document: the controller's sections and the daemon's.
        config: daemon
            .to_table()
            .ok()
            .and_then(|t| json(serde_json::to_value(t))),
        synthesis: Some(design.synthesis.to_json()),
        // The exact parameters of the step, for a bit-exact replay of this log.
        controller: Some(*controller.params()),
        // The law that proposes the voltage while balancing, and the MPC's set-up
        // (null for the DLQR); its proposals are on /controller.
        controller_kind: Some(config.controller),
        mpc: controller.mpc().map(MpcController::to_json),
        sensor_mode: Some(config.sensors.mode),
        // Raw mode: the estimator's exact parameters and its design's evidence.
        estimator: design.estimator.as_ref().map(estimator_json),
        pid: Some(std::process::id()),
        host: Some(log_files::host_name()),
        version: Some(env!("CARGO_PKG_VERSION").to_owned()),
        preset: json(serde_json::to_value(&design.synthesis.preset)),
        ..StartupEvent::default()
    }
}

/// The estimator's design as the start-up event records it.
fn estimator_json(design: &EstimatorDesign) -> serde_json::Value {
    let pairs =
        |zs: &[standstill_control::Complex64]| zs.iter().map(|z| [z.re, z.im]).collect::<Vec<_>>();
    serde_json::json!({
        "params": serde_json::to_value(&design.params).ok(),
        "noise_std": design.noise_std,
        "posterior_std": design.posterior_std,
        "samples_per_tick": design.samples_per_tick,
        "convergence_time_s": design.convergence_time_s,
        "estimator_eigenvalues": pairs(&design.estimator_eigenvalues),
        "closed_loop_eigenvalues": pairs(&design.closed_loop_eigenvalues),
        "spectral_radius": design.spectral_radius,
    })
}

/// The run's figures for the operator, at exit.
fn print_summary(stats: &RunStats, log_files: &[std::path::PathBuf], mpc: Option<&Percentiles>) {
    eprintln!(
        "standstilld: stopped after {} ticks, {} missed, {} records dropped; log {}",
        stats.ticks,
        stats.missed_ticks,
        stats.dropped_records,
        log_files
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    for line in timing::report_lines(&stats.timing) {
        eprintln!("standstilld: {line}");
    }
    if let Some(p) = mpc {
        eprintln!(
            "standstilld: timing mpc count={} p50={} p99={} p99.9={} max={}",
            p.count, p.p50_ns, p.p99_ns, p.p999_ns, p.max_ns
        );
    }
    if let Some(live) = &stats.live {
        eprintln!(
            "standstilld: live view: {} frames, {} events, at most {} client(s), {} dropped ({} more by slow clients)",
            live.frames, live.events, live.clients_max, live.dropped, live.dropped_to_clients
        );
        let gate = &live.gate;
        eprintln!(
            "standstilld: live view's clients: {} admitted, {} refused{}, {} turned away busy",
            gate.accepted,
            gate.refused,
            if live.requires_token {
                " (no or a wrong token, or not Foxglove's protocol)"
            } else {
                ""
            },
            gate.busy
        );
    }
    match (stats.loop_allocations, stats.send_allocations) {
        (Some(ours), Some(sends)) => eprintln!(
            "standstilld: loop allocations {ours} (outside iceoryx2's send), {sends} in iceoryx2's send_copy"
        ),
        _ => eprintln!("standstilld: loop allocations not counted"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_on_time_tick_moves_one_period() {
        assert_eq!(next_deadline(1000, 100, 1050), (1100, 0));
        assert_eq!(next_deadline(1000, 100, 1099), (1100, 0));
    }

    #[test]
    fn an_overrun_skips_the_missed_deadlines() {
        // Finished exactly at the next deadline: that one is missed.
        assert_eq!(next_deadline(1000, 100, 1100), (1200, 1));
        // 3.5 periods late: deadlines 1100, 1200, 1300 are past; 1400 is next.
        assert_eq!(next_deadline(1000, 100, 1350), (1400, 3));
        // The next deadline is always in the future and on the original grid.
        for now in 1000..2000 {
            let (d, missed) = next_deadline(1000, 100, now);
            assert!(d > now && (d - 1000) % 100 == 0);
            assert_eq!(u64::from(missed), (d - 1000) / 100 - 1);
        }
    }
}
