//! `standstilld run`: the fixed-rate control loop.
//!
//! The loop sleeps to absolute deadlines on `CLOCK_MONOTONIC`; each tick it takes the
//! newest sensor sample and at most one arm request, calls [`step()`], publishes the
//! command, hands its status to the [`operator`](crate::operator) thread (which owns
//! the arm and status services, so that a tool connecting never costs a tick) and
//! pushes one [`TickRecord`] into a bounded lock-free queue. A tick that overruns its period
//! makes the loop skip the deadlines it missed (counted in the next record's
//! `missed_ticks`) instead of running late ticks in a burst. The loop's path
//! allocates nothing, takes no lock and does no file I/O; the [`logger`](crate::logger)
//! thread drains the queue into the MCAP file and prints the mode changes.
//!
//! Each tick is timed in parts (wake latency, IPC, the controller's step, the sample's
//! age) into the fixed-size histograms of [`timing`](crate::timing); once a second
//! their summary goes to the `/stats` channel, and at exit the whole run's is printed
//! and written into the shutdown event. Under `standstilld`'s counting allocator the
//! loop also counts its allocations, tick by tick, in two parts: its own (none, by
//! design, once the driver is connected) and those inside iceoryx2's `send_copy`
//! (iceoryx2 0.10 allocates a small reference-counted shared state for every loaned
//! sample: one per tick). Both figures are in every summary. A driver that connects
//! while the loop runs costs the tick that sees it iceoryx2's connection set-up; the
//! loop connects to a driver that is already up before its first tick.
//!
//! With `--live ADDR:PORT` ([`RunOptions::live`]) the loop also offers every few ticks'
//! record and every mode change to the [`live`](crate::live) thread's bounded queues
//! (dropped and counted when full), which serves them over the Foxglove WebSocket
//! protocol.

use std::io::Write as _;
use std::net::SocketAddr;
use std::sync::atomic::Ordering;

use standstill_controller::config::RealtimeMode;
use standstill_controller::config::SensorMode;
use standstill_controller::contract::RawSensorSample;
use standstill_controller::contract::{COMMAND_MODE_OFF, DaemonStatus, MotorCommand, SensorSample};
use standstill_controller::estimator::{EstimatorState, estimate as run_estimator};
use standstill_controller::estimator_design::design_estimator;
use standstill_controller::records::{command_record, estimate_record, raw_record, sensor_record};
use standstill_controller::{
    ArmAction, ControllerState, LoadedConfig, Mode, MpcController, Proposal, TickInput, gains, step,
};
use standstill_log::{
    ClockAnchor, LogSummary, StatsRecord, TickRecord, TimingRecord, WriterOptions,
};

use crate::DaemonError;
use crate::alloc_count;
use crate::ipc;
use crate::live::{LiveReport, LiveView};
use crate::log_files::{self, LogSink, LogTarget};
use crate::logger::{Logger, LoggerQueues, ModeChange};
use crate::notify::Notifier;
use crate::operator::{Operator, OperatorQueues};
use crate::rt;
use crate::timing::{self, TickTiming, TimingWindow};

/// How often the loop's timing summary goes to `/stats`, ns.
const STATS_INTERVAL_NS: u64 = 1_000_000_000;

/// The sensor subscriber of the configured `sensors.mode`.
enum Sensors {
    /// The exact state, on `<prefix>/sensor`.
    Ideal(ipc::Sub<SensorSample>),
    /// Raw measurements, on `<prefix>/raw`, for the estimator.
    Raw(ipc::Sub<RawSensorSample>),
}

/// The loop thread's allocations so far (0 when the process does not count them).
fn allocations() -> u64 {
    alloc_count::thread_allocations().unwrap_or(0)
}

/// How `run` runs, beyond the configuration.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RunOptions {
    /// Stop after this many seconds (a safety net for the demo; normally SIGTERM stops).
    pub stop_after_s: Option<f64>,
    /// Serve the live view over the Foxglove WebSocket protocol on this address (off
    /// when `None`).
    pub live: Option<SocketAddr>,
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
/// A bad configuration or unstable gains (before anything starts), IPC set-up, the
/// log file, the live view's address.
pub fn run(loaded: &LoadedConfig, options: &RunOptions) -> Result<RunStats, DaemonError> {
    let config = &loaded.config;
    let stop_after_s = options.stop_after_s;
    // One reading of both clocks: the start-up event's `wall_clock_start` and the log's
    // clock anchor (every MCAP log time = monotonic + this one offset) agree exactly.
    let (start_unix_ns, start_monotonic_ns) = (log_files::unix_now_ns(), rt::monotonic_ns());
    let wall_clock_start = log_files::clock_reading_json(start_unix_ns, start_monotonic_ns);
    rt::install_termination_handlers().map_err(|source| DaemonError::Os {
        context: "installing the SIGTERM/SIGINT handlers".into(),
        source,
    })?;
    let stop = rt::termination_flag();

    let synthesis = gains::synthesize(loaded)?;
    eprintln!("standstilld: config {}", loaded.origin);
    eprintln!(
        "standstilld: {}",
        synthesis.report().replace('\n', "\nstandstilld: ")
    );
    let params = synthesis.controller_params(loaded);
    // controller = "mpc": the MPC, set up (and its problem checked) before anything
    // starts; its proposals reach the step through the tick's input.
    let mut mpc = MpcController::from_config(loaded, &synthesis)?;
    match &mpc {
        Some(m) => eprintln!("standstilld: {}", m.describe()),
        None => eprintln!(
            "standstilld: controller dlqr: V = -K x, saturated at +-{} V",
            params.voltage_limit_v
        ),
    }
    // Raw mode: the estimator, designed and checked with the whole loop before anything
    // starts (an unstable combination is a configuration error, exit 2).
    let estimator = match config.sensors.mode {
        SensorMode::Ideal => None,
        SensorMode::Raw => {
            let design = design_estimator(loaded, &synthesis)?;
            eprintln!(
                "standstilld: {}",
                design.report().replace('\n', "\nstandstilld: ")
            );
            let model = gains::plant(&synthesis.preset, &loaded.origin)?;
            Some((design, model))
        }
    };
    let torque_constant = synthesis.torque_constant_nm_per_a();

    let endpoint = ipc::create_node("standstilld-run")?;
    eprintln!(
        "standstilld: cleaned up {} dead iceoryx2 node(s) at start-up ({} could not be)",
        endpoint.dead_nodes_cleaned, endpoint.dead_nodes_failed
    );
    let prefix = &config.ipc.service_prefix;
    let sensors = match config.sensors.mode {
        SensorMode::Ideal => Sensors::Ideal(ipc::sensor_subscriber(&endpoint.node, prefix)?),
        SensorMode::Raw => Sensors::Raw(ipc::raw_subscriber(&endpoint.node, prefix)?),
    };
    let publisher = ipc::command_publisher(&endpoint.node, prefix)?;

    let clock = ClockAnchor::from_reading(start_unix_ns, start_monotonic_ns);
    // The live view before the log is opened, so that an address it cannot bind stops
    // the start-up without leaving a log behind; and, like the logger, before this
    // thread switches to SCHED_FIFO (its server's runtime threads are created by its
    // thread, and inherit the normal scheduler from it).
    let (live, mut live_queues) = match options.live {
        Some(address) => {
            let (view, queues) = LiveView::spawn(
                address,
                log_files::scene_geometry(&synthesis.preset.bike),
                clock,
                config.rate_hz,
            )?;
            eprintln!(
                "standstilld: live view on ws://{} (Foxglove: open connection, Foxglove WebSocket)",
                view.address()
            );
            (Some(view), Some(queues))
        }
        None => (None, None),
    };

    // Opened before anything runs: an unwritable log directory or an existing
    // explicit file is an error at start-up (exit 1, the path in the message).
    let log_options = WriterOptions {
        fsync: config.log.fsync,
        // Half a second per chunk, so that a SIGKILL loses less than a second of log
        // even when it falls just before a chunk would close.
        max_chunk_duration_ns: Some(500_000_000),
        clock: Some(clock),
        scene: config
            .log
            .scene
            .then(|| log_files::scene_geometry(&synthesis.preset.bike)),
        ..WriterOptions::default()
    };
    let sink = LogSink::open(LogTarget::from_config(&config.log), log_options)?;
    eprintln!("standstilld: log {}", sink.path().display());
    // After the command publisher, so that a second daemon on the prefix has already
    // been refused; the thread needs the sink's health for the status.
    let (operator, operator_queues) = Operator::spawn(prefix, sink.health())?;
    let OperatorQueues {
        requests: mut arm_requests,
        status: mut status_tx,
    } = operator_queues;
    let period_ns = (1e9 / config.rate_hz).round() as u64;

    // Logger first, so that it keeps the normal scheduler when this thread switches
    // to SCHED_FIFO (threads inherit the policy of their creator). Its first job is the
    // start-up event, which waits for the real-time report.
    let (startup_tx, startup_rx) = std::sync::mpsc::channel::<serde_json::Value>();
    let (logger, queues) = Logger::spawn(sink, config.log.queue_capacity, startup_rx)?;
    let LoggerQueues {
        ticks: mut tick_tx,
        modes: mut mode_tx,
        stats: mut stats_tx,
    } = queues;
    let rt_report = rt::enable_realtime(
        config.realtime.priority,
        config.realtime.cpu,
        config.realtime.mlock,
    );
    for warning in &rt_report.warnings {
        eprintln!("standstilld: WARNING: {warning}");
    }
    if rt_report.sched_fifo || rt_report.mlocked {
        eprintln!(
            "standstilld: real-time: SCHED_FIFO {}, mlockall {}, pinned {}",
            rt_report.sched_fifo, rt_report.mlocked, rt_report.pinned
        );
    }
    let startup_detail = serde_json::json!({
        "config_file": loaded.origin,
        "config": serde_json::to_value(config).unwrap_or(serde_json::Value::Null),
        "synthesis": synthesis.to_json(),
        // The exact parameters of the step, for a bit-exact replay of this log.
        "controller": serde_json::to_value(params).unwrap_or(serde_json::Value::Null),
        // The law that proposes the voltage while balancing (`dlqr` or `mpc`), and the
        // MPC's set-up (null for the DLQR); its proposals are on /controller.
        "controller_kind": config.controller.name(),
        "mpc": mpc.as_ref().map(MpcController::to_json),
        "sensor_mode": serde_json::to_value(config.sensors.mode).unwrap_or(serde_json::Value::Null),
        // Raw mode: the estimator's exact parameters and its design's evidence.
        "estimator": estimator.as_ref().map(|(design, _)| serde_json::json!({
            "params": serde_json::to_value(&design.params).unwrap_or(serde_json::Value::Null),
            "noise_std": design.noise_std,
            "posterior_std": design.posterior_std,
            "estimator_eigenvalues": design.estimator_eigenvalues.iter().map(|z| [z.re, z.im]).collect::<Vec<_>>(),
            "closed_loop_eigenvalues": design.closed_loop_eigenvalues.iter().map(|z| [z.re, z.im]).collect::<Vec<_>>(),
            "spectral_radius": design.spectral_radius,
        })),
        "period_ns": period_ns,
        "service_prefix": prefix,
        "dead_nodes_cleaned": endpoint.dead_nodes_cleaned,
        "dead_nodes_failed": endpoint.dead_nodes_failed,
        "realtime": {
            "sched_fifo": rt_report.sched_fifo,
            "mlocked": rt_report.mlocked,
            "pinned": rt_report.pinned,
            "warnings": rt_report.warnings,
        },
        "pid": std::process::id(),
        "host": log_files::host_name(),
        "version": env!("CARGO_PKG_VERSION"),
        "preset": serde_json::to_value(&synthesis.preset).unwrap_or(serde_json::Value::Null),
        "wall_clock_start": wall_clock_start,
    });
    let _ = startup_tx.send(startup_detail);
    if config.realtime.mode == RealtimeMode::Required && !rt_report.warnings.is_empty() {
        // Stop before the first command, and leave a whole log that says why (its
        // start-up event holds the real-time report).
        operator.finish();
        if let Some(view) = live {
            view.finish(0);
        }
        let mut sink = logger.finish()?;
        let log_io = sink.io_errors().to_json();
        sink.write_event(
            rt::monotonic_ns(),
            "shutdown",
            &serde_json::json!({ "ticks": 0, "reason": "realtime.mode = required, not achieved", "log_io": log_io }),
        );
        sink.finish()?;
        return Err(DaemonError::RealtimeRequired {
            failures: rt_report.warnings,
        });
    }
    // Touch the stack the loop will use while memory is locked, so that its first
    // deep call does not page-fault.
    rt::prefault_stack();

    let notifier = Notifier::from_env();
    let watchdog_interval_ns = notifier.watchdog_ping_interval_ns();
    let mut last_watchdog_ns = 0u64;
    let mut last_status_ns = 0u64;
    let mut ready_sent = false;

    let start_ns = rt::monotonic_ns();
    let stop_at_ns = stop_after_s.map(|s| start_ns + (s * 1e9) as u64);
    let mut deadline_ns = start_ns + period_ns;
    let mut tick: u64 = 0;
    let mut missed: u32 = 0;
    let mut state = ControllerState::new();
    let mut latest = SensorSample::default();
    let mut latest_raw = RawSensorSample::default();
    let mut estimator_state = EstimatorState::default();
    let mut ticks_run: u64 = 0;
    let mut missed_total: u64 = 0;
    let mut dropped: u64 = 0;
    let mut dropped_modes: u64 = 0;
    let mut publish_errors: u64 = 0;
    let mut status = DaemonStatus::default();
    // Connect to a driver that is already up now, so that iceoryx2's connection
    // set-up (it maps the other side's memory and allocates) is not in the first tick.
    match &sensors {
        Sensors::Ideal(subscriber) => ipc::connect_now(subscriber),
        Sensors::Raw(subscriber) => ipc::connect_now(subscriber),
    }
    ipc::connect_now(&publisher);
    // Boxed: 32 KiB each, allocated here rather than on the loop's path.
    let mut window = Box::<TimingWindow>::default();
    let mut whole_run = Box::<TimingWindow>::default();
    // controller = "mpc": the whole run's distribution of the MPC's solve (each tick's
    // is on /timing as `mpc_ns`), reported at exit beside the other figures.
    let mut mpc_timing = Box::<timing::Histogram>::default();
    let mut dropped_stats: u64 = 0;
    let counting = alloc_count::thread_allocations().is_some();
    eprintln!(
        "standstilld: running at {} Hz on services `{prefix}/sensor`, `{prefix}/command`, `{prefix}/arm` and `{prefix}/status`; disarmed until `standstilld arm`",
        config.rate_hz
    );

    while !stop.load(Ordering::Relaxed) {
        rt::sleep_until_ns(deadline_ns, stop);
        let wake_ns = rt::monotonic_ns();
        if stop.load(Ordering::Relaxed) || stop_at_ns.is_some_and(|t| wake_ns >= t) {
            break;
        }
        let allocations_at_wake = allocations();
        match &sensors {
            Sensors::Ideal(subscriber) => {
                if let Some(sample) = ipc::drain_newest(subscriber) {
                    latest = sample;
                }
            }
            Sensors::Raw(subscriber) => {
                if let Some(sample) = ipc::drain_newest(subscriber) {
                    latest_raw = sample;
                }
            }
        }
        // One arm request per tick, oldest first, so that each gets its own tick,
        // result and status.
        let request = arm_requests.pop().ok();
        let received_ns = rt::monotonic_ns();
        // Raw mode: the estimate becomes the sample the step sees (its sequence number,
        // stamp and flags are the raw sample's).
        let estimate = estimator.as_ref().map(|(design, model)| {
            let (next, estimate) =
                run_estimator(&design.params, model, &estimator_state, &latest_raw);
            estimator_state = next;
            latest = estimate.as_sample(&latest_raw, torque_constant);
            estimate
        });
        let action = request.map_or(ArmAction::None, |r| ArmAction::from_code(r.action));
        // controller = "mpc": solved in the ticks that can end balancing (balancing and
        // not disarmed, or an arm while waiting), timed against its budget; the step
        // uses the proposal or falls back to -K x. (It allocates inside clarabel: the
        // DLQR loop never comes here.)
        let (proposal, mpc_ns) = match &mut mpc {
            Some(m) if MpcController::solves_in(state.mode, action) => {
                let start_ns = rt::monotonic_ns();
                let voltage_v = m.solve(&latest);
                let elapsed_ns = rt::monotonic_ns().saturating_sub(start_ns).max(1);
                (
                    Proposal::of_solve(voltage_v, elapsed_ns, m.budget_ns()),
                    elapsed_ns,
                )
            }
            _ => (Proposal::None, 0),
        };
        if mpc_ns > 0 {
            mpc_timing.record(mpc_ns);
        }
        let input = TickInput {
            tick,
            now_ns: wake_ns,
            missed_ticks: missed,
            request: action,
            estimator_fault: estimate.and_then(|e| e.fault),
            proposal,
        };
        let (next, command, controller_record) = step(&state, &latest, input, &params);
        estimator_state.commanded(&command);
        let stepped_ns = rt::monotonic_ns();
        let allocations_before_send = allocations();
        if publisher.send_copy(command).is_err() {
            publish_errors += 1;
        }
        let done_ns = rt::monotonic_ns();
        let send_allocations = allocations().saturating_sub(allocations_before_send);

        if matches!(next.mode, Mode::Safe(_)) {
            status.safe_ticks += 1;
            if !matches!(state.mode, Mode::Safe(_)) {
                status.faults += 1;
            }
        }
        if let Some(r) = request {
            status.last_request_id = r.id;
            status.last_request_result = controller_record.request_result;
        }
        status.tick = tick;
        status.stamp_ns = wake_ns;
        status.missed_ticks = missed_total;
        status.seq_regressions = next.seq_regressions;
        status.dropped_records = dropped;
        status.mode = next.mode.code();
        status.reason = match next.mode {
            Mode::Safe(reason) => reason.code(),
            _ => next.condition.map_or(0, |c| c.code()),
        };
        status.driver_flags = latest.status_flags;
        // A full queue means the operator thread is behind; the next tick's status
        // replaces this one anyway.
        let _ = status_tx.push(status);
        let sample_age_ns = (latest.seq != 0).then(|| wake_ns.saturating_sub(latest.stamp_ns));
        let ipc_ns = received_ns.saturating_sub(wake_ns) + done_ns.saturating_sub(stepped_ns);
        // The estimator and the step; the MPC's solve is apart, in `mpc_ns`.
        let controller_ns = stepped_ns
            .saturating_sub(received_ns)
            .saturating_sub(mpc_ns);
        if !ready_sent
            && latest.seq != 0
            && controller_record.sample_age_ticks == 0
            && next.condition.is_none()
        {
            // The loop runs and the sensor stream is healthy (fresh, valid samples);
            // balancing waits for a person to arm.
            notifier.notify("READY=1");
            ready_sent = true;
        }

        if next.mode != state.mode {
            let change = ModeChange {
                tick,
                stamp_ns: wake_ns,
                from: state.mode,
                to: next.mode,
            };
            if mode_tx.push(change).is_err() {
                dropped_modes += 1;
            }
            if let Some(live) = &mut live_queues {
                live.offer_mode(change);
            }
        }
        state = next;

        let record = TickRecord {
            sensor: sensor_record(&latest),
            raw: estimate.is_some().then(|| raw_record(&latest_raw)),
            estimate: estimate.map(|e| estimate_record(tick, &e)),
            command: command_record(&command),
            controller: controller_record,
            timing: TimingRecord {
                tick,
                deadline_ns,
                wake_latency_ns: wake_ns.saturating_sub(deadline_ns),
                compute_ns: done_ns.saturating_sub(wake_ns),
                missed_ticks: missed,
                dropped_records: dropped,
                ipc_ns,
                controller_ns,
                sample_age_ns: sample_age_ns.unwrap_or(0),
                mpc_ns,
            },
        };
        if let Some(live) = &mut live_queues {
            live.offer_tick(&record);
        }
        if tick_tx.push(record).is_err() {
            dropped += 1;
        }
        ticks_run += 1;

        // A STATUS= line for `systemctl status` once a second, formatted on the stack.
        if notifier.is_active() && done_ns.saturating_sub(last_status_ns) >= 1_000_000_000 {
            last_status_ns = done_ns;
            const LINE_BYTES: usize = 160;
            let mut line = [0u8; LINE_BYTES];
            let mut cursor: &mut [u8] = &mut line;
            let reason = match next.mode {
                Mode::Safe(reason) => reason.kind(),
                _ => "",
            };
            let _ = write!(
                cursor,
                "STATUS={}{}{} tick {} faults {} missed {}",
                next.mode.name(),
                if reason.is_empty() { "" } else { ": " },
                reason,
                tick,
                status.faults,
                missed_total
            );
            let written = LINE_BYTES - cursor.len();
            notifier.notify_bytes(&line[..written]);
        }
        if let Some(interval) = watchdog_interval_ns
            && done_ns.saturating_sub(last_watchdog_ns) >= interval
        {
            notifier.notify("WATCHDOG=1");
            last_watchdog_ns = done_ns;
        }

        // Counted last, so that the whole tick (IPC, step, status, queues, systemd's
        // notifications) is in the allocation count; the summary below belongs to the
        // next tick's count.
        window.record(&TickTiming {
            wake_ns,
            wake_latency_ns: wake_ns.saturating_sub(deadline_ns),
            ipc_ns,
            controller_ns,
            sample_age_ns,
            missed_ticks: missed,
            allocations: allocations()
                .saturating_sub(allocations_at_wake)
                .saturating_sub(send_allocations),
            send_allocations,
        });
        if wake_ns.saturating_sub(window.start_ns) >= STATS_INTERVAL_NS {
            if stats_tx.push(window.summary(dropped)).is_err() {
                dropped_stats += 1;
            }
            whole_run.merge(&window);
            window.clear();
        }

        let (next_deadline_ns, skipped) = next_deadline(deadline_ns, period_ns, rt::monotonic_ns());
        missed = skipped;
        missed_total += u64::from(skipped);
        tick += 1 + u64::from(skipped);
        deadline_ns = next_deadline_ns;
    }

    whole_run.merge(&window);
    let run_timing = whole_run.summary(dropped);
    let mpc_percentiles = mpc.as_ref().map(|_| mpc_timing.percentiles());
    notifier.notify("STOPPING=1");
    // Leave the motor off: a driver that is still listening stops at once rather than
    // after its dead-man time.
    let off = MotorCommand {
        seq: tick,
        stamp_ns: rt::monotonic_ns(),
        valid_until_ns: 0,
        voltage_v: 0.0,
        mode: COMMAND_MODE_OFF,
        reserved: 0,
    };
    let _ = publisher.send_copy(off);
    // The operator thread publishes the last status (the final mode) before it stops.
    let operator_counts = operator.finish();
    let live_report = live.map(|view| view.finish(live_queues.as_ref().map_or(0, |q| q.dropped)));

    let mut sink = logger.finish()?;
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
    sink.write_event(
        rt::monotonic_ns(),
        "shutdown",
        &serde_json::json!({
            "ticks": ticks_run,
            "missed_ticks": missed_total,
            "dropped_records": dropped,
            "dropped_mode_changes": dropped_modes,
            "publish_errors": publish_errors,
            "final_mode": state.mode.name(),
            "log_io": log_io.to_json(),
            "timing": serde_json::to_value(run_timing).unwrap_or(serde_json::Value::Null),
            "mpc_timing": mpc_percentiles
                .map(|p| serde_json::to_value(p).unwrap_or(serde_json::Value::Null)),
            "allocation_counting": counting,
            "dropped_stats": dropped_stats,
            "operator": operator_counts.to_json(),
            "live": live_report.as_ref().map(LiveReport::to_json),
        }),
    );
    // The footer is attempted even after write errors; the first one is returned.
    let log = sink.finish()?;
    eprintln!(
        "standstilld: stopped after {ticks_run} ticks, {missed_total} missed, {dropped} records dropped; log {}",
        log_files
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    for line in timing::report_lines(&run_timing) {
        eprintln!("standstilld: {line}");
    }
    if let Some(p) = &mpc_percentiles {
        eprintln!(
            "standstilld: timing mpc count={} p50={} p99={} p99.9={} max={}",
            p.count, p.p50_ns, p.p99_ns, p.p999_ns, p.max_ns
        );
    }
    if let Some(live) = &live_report {
        eprintln!(
            "standstilld: live view: {} frames, {} events, at most {} client(s), {} dropped",
            live.frames, live.events, live.clients_max, live.dropped
        );
    }
    let loop_allocations = counting.then_some(run_timing.loop_allocations);
    let send_allocations = counting.then_some(run_timing.send_allocations);
    match (loop_allocations, send_allocations) {
        (Some(ours), Some(sends)) => eprintln!(
            "standstilld: loop allocations {ours} (outside iceoryx2's send), {sends} in iceoryx2's send_copy"
        ),
        _ => eprintln!("standstilld: loop allocations not counted"),
    }
    Ok(RunStats {
        ticks: ticks_run,
        missed_ticks: missed_total,
        dropped_records: dropped,
        dropped_mode_changes: dropped_modes,
        publish_errors,
        timing: run_timing,
        loop_allocations,
        send_allocations,
        log,
        live: live_report,
    })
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
