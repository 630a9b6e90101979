//! The loop allocates nothing.
//!
//! - In a real process: `standstilld run` at 1 kHz beside the simulated driver for
//!   thousands of ticks, armed, balancing, with operator tools connecting meanwhile. The
//!   daemon's own counting allocator (see `alloc_count`) counts every allocation of the
//!   loop's thread, tick by tick, IPC receive and send included; the test reads the
//!   counts from the log's `/stats` records and shutdown event, and from the exit report.
//! - In this test binary: `controller::step` and the push of a `TickRecord` into the
//!   logger queue, through every branch of the state machine and every kind of MPC
//!   proposal the step may be handed, counted by the same allocator installed here (per
//!   thread).
//!
//! `controller = "mpc"` is outside this guarantee: clarabel allocates inside each solve,
//! which the controller's tick runs before the step, so an MPC run's `/stats` count its
//! allocations.
//! The step itself, with whatever proposal, allocates nothing (the first test).

mod common;

use std::io::{BufRead, BufReader, Read as _};
use std::process::{Command, Stdio};
use std::time::Duration;

use common::{
    BIN, arm, channel, event_detail, ints, log_seconds, scratch_dir, status_tick, wait_for_status,
};
use standstill_daemon::alloc_count::{CountingAllocator, thread_allocations};

use standstill_controller::config::LimitsConfig;
use standstill_controller::contract::{RawSensorSample, SensorSample};
use standstill_controller::estimator::RawBatch;
use standstill_controller::records::{command_record, sensor_record};
use standstill_controller::{
    ArmAction, Controller, ControllerParams, ControllerState, Measurement, NoClock, Proposal,
    SafetyLimits, TickInput, TickTime, step,
};
use standstill_log::{TickRecord, TimingRecord};

/// The daemon's own counting allocator: it counts per thread, so that this test's
/// count is not disturbed by the process test running beside it in this binary.
#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

/// Allocations of the calling thread so far.
fn allocations() -> u64 {
    thread_allocations().expect("the counting allocator is installed")
}

#[test]
fn step_and_queue_push_allocate_nothing() {
    let params = ControllerParams {
        gains: [-300.0, -40.0, 3.0, 0.4, 1.5],
        torque_constant_nm_per_a: 5.5,
        voltage_limit_v: 30.0,
        limits: SafetyLimits::from_config(&LimitsConfig::default()),
        require_arm_switch: false,
        command_validity_ns: 20_000_000,
    };
    let (mut producer, mut consumer) = rtrb::RingBuffer::<TickRecord>::new(64);
    let mut state = ControllerState::new();
    let mut dropped = 0u64;

    let before = allocations();
    for tick in 0..1000u64 {
        // Every branch of the state machine: an arm, fresh samples, a NaN, stale
        // repeats, refused arms while latched, a disarm and a re-arm, a full queue
        // (nothing is consumed for a while).
        let seq = if (300..320).contains(&tick) {
            300
        } else {
            tick + 1
        };
        let sample = SensorSample {
            seq,
            stamp_ns: tick * 10_000_000,
            roll_rad: 1e-3 * (tick as f64 * 0.1).sin(),
            roll_rate_rad_s: if tick == 500 { f64::NAN } else { 1e-3 },
            pendulum_angle_rad: 0.01,
            pendulum_rate_rad_s: 0.0,
            motor_current_a: 0.2,
            status_flags: 0,
            reserved: 0,
        };
        let request = match tick {
            0 | 502 | 520 => ArmAction::Arm,
            510 => ArmAction::Disarm,
            _ => ArmAction::None,
        };
        let input = TickInput {
            tick,
            now_ns: tick * 10_000_000,
            missed_ticks: 0,
            request,
            estimator_fault: None,
            estimator_not_converged: false,
            // The DLQR law and each outcome of an MPC solve, in turn.
            proposal: match tick % 5 {
                0 => Proposal::None,
                1 => Proposal::Voltage(1.5),
                2 => Proposal::NotSolved,
                3 => Proposal::OverBudget { voltage_v: 2.0 },
                _ => Proposal::Voltage(f64::NAN),
            },
        };
        let (next, command, controller) = step(&state, &sample, input, &params);
        state = next;
        let record = TickRecord {
            sensor: sensor_record(&sample),
            command: command_record(&command),
            controller,
            timing: TimingRecord {
                tick,
                dropped_records: dropped,
                ..Default::default()
            },
            ..Default::default()
        };
        if producer.push(record).is_err() {
            dropped += 1;
        }
        if tick % 200 == 0 {
            while consumer.pop().is_ok() {}
        }
    }
    let after = allocations();
    assert_eq!(
        after - before,
        0,
        "the loop's path allocated {} times",
        after - before
    );
    assert!(dropped > 0, "the full-queue branch was exercised");

    // The counter works: a Vec allocates.
    let probe = allocations();
    let v: Vec<u64> = Vec::with_capacity(16);
    assert!(allocations() > probe);
    drop(v);
}

/// Raw mode: the controller's tick with the estimator on every sample (ten a tick,
/// as at 1 kHz) allocates nothing either, while it converges, balances and latches a
/// fault.
#[test]
fn the_estimators_tick_allocates_nothing() {
    let mut loaded = standstill_controller::config::LoadedConfig::from_toml_str(
        "[sensors]\nmode = \"raw\"\n",
        "test.toml",
    )
    .expect("config");
    loaded.config.arming.require_driver_switch = false;
    let (mut controller, _) = Controller::from_config(&loaded).expect("controller");
    let raw = |seq: u64| RawSensorSample {
        seq,
        stamp_ns: 1_000_000_000 + seq * 1_000_000,
        imu_stamp_ns: 1_000_000_000 + seq * 1_000_000,
        gyro_rad_s: [
            1e-4 * ((seq * 7919) % 13) as f64,
            1e-5 * (seq % 5) as f64,
            0.0,
        ],
        accel_m_s2: [0.0, 1e-3 * ((seq * 104_729) % 11) as f64, 9.81],
        motor_current_a: 0.02,
        encoder_count: (seq / 50 % 3) as i64,
        encoder_counts_per_rev: 4096,
        raw_flags: standstill_controller::contract::RAW_CURRENT_MEASURED,
        ..RawSensorSample::default()
    };
    let mut allocated = 0;
    for tick in 0..600u64 {
        let mut batch = RawBatch::default();
        for k in 0..10 {
            batch.push(raw(tick * 10 + k + 1));
        }
        if tick == 500 {
            batch.push(RawSensorSample {
                gyro_rad_s: [f64::NAN, 0.0, 0.0],
                ..raw(tick * 10 + 11)
            });
        }
        let request = match tick {
            50 | 300 => ArmAction::Arm,
            _ => ArmAction::None,
        };
        let time = TickTime {
            tick,
            now_ns: 1_000_000_000 + (tick + 1) * 10_000_000,
            missed_ticks: 0,
        };
        let before = allocations();
        let out = controller.tick(Measurement::Raw(batch), request, time, &NoClock);
        allocated += allocations() - before;
        assert!(out.estimate.is_some_and(|e| e.samples > 0));
    }
    assert_eq!(allocated, 0, "the raw tick allocated {allocated} times");
}

/// `key=value` of an exit-report line (`standstilld: timing <name> count=.. p50=..`).
fn report_value(line: &str, key: &str) -> Option<u64> {
    line.split_whitespace()
        .find_map(|word| word.strip_prefix(&format!("{key}=")))
        .and_then(|v| v.parse().ok())
}

/// How long a wait for the daemon may take before the test fails.
const WITHIN: Duration = Duration::from_secs(120);

#[test]
fn the_running_daemon_allocates_nothing_in_thousands_of_ticks() {
    let dir = scratch_dir("no-alloc-process");
    let prefix = format!("standstill-test-noalloc-{}", std::process::id());
    let log_path = dir.join("run.mcap");
    let mut sim = Command::new(BIN)
        .args([
            "sim",
            "--prefix",
            &prefix,
            "--rate-hz",
            "1000",
            "--stop-after-s",
            "60",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("start sim");
    // The driver first, as on a bike: the loop connects to it before its first tick.
    // Its `start` event says its ports are open; the rest of its output is drained.
    let mut sim_out = BufReader::new(sim.stdout.take().expect("sim stdout")).lines();
    let started = sim_out.by_ref().map_while(Result::ok).any(|line| {
        serde_json::from_str::<serde_json::Value>(&line).is_ok_and(|v| v["event"] == "start")
    });
    assert!(started, "the simulator never started");
    std::thread::spawn(move || sim_out.for_each(drop));
    let mut run = Command::new(BIN)
        .args([
            "run",
            "--prefix",
            &prefix,
            "--rate-hz",
            "1000",
            "--stop-after-s",
            "60",
            "--log",
        ])
        .arg(&log_path)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start run");
    arm(&prefix);
    // Operator tools come and go while it balances (each poll below is a `status`
    // tool connecting): their connections are the operator thread's, not the loop's.
    // The run lasts until the loop itself has run 3000 ticks balancing and 6 s in all,
    // by its own counts (`tick` includes the skipped deadlines, `missed_ticks` counts
    // them), however loaded the machine is.
    let ran = |s: &serde_json::Value| status_tick(s) - s["missed_ticks"].as_u64().unwrap_or(0);
    let armed = wait_for_status(&prefix, WITHIN, "balancing", |s| s["mode"] == "balancing");
    let ran_at_arm = ran(&armed);
    wait_for_status(&prefix, WITHIN, "3000 ticks balancing", |s| {
        s["mode"] == "balancing" && ran(s) >= ran_at_arm + 3_000 && status_tick(s) >= 6_000
    });
    let _ = standstill_daemon::rt::send_signal(run.id(), libc::SIGTERM);
    let mut stderr = String::new();
    run.stderr
        .take()
        .expect("stderr")
        .read_to_string(&mut stderr)
        .expect("read stderr");
    assert!(run.wait().expect("run exits").success(), "{stderr}");
    let _ = standstill_daemon::rt::send_signal(sim.id(), libc::SIGTERM);
    let _ = sim.wait();

    let log = standstill_log::read_log(&log_path).expect("log");
    let ticks = channel(&log, "/timing").len() as u64;
    assert!(ticks >= 3_000, "thousands of ticks: {ticks}");
    let modes = ints(channel(&log, "/controller"), "mode");
    assert!(
        modes.iter().filter(|&&m| m == 1).count() >= 3_000,
        "balanced for most of the run"
    );
    // At least 6 s of the log's own time, so several one-second /stats windows.
    let span_s = log_seconds(&log, 0, ticks as usize - 1);
    assert!(span_s >= 5.99, "{span_s} s of log");

    // Every one-second window, the first included: nothing allocated outside iceoryx2's
    // send, and at most one allocation per send (iceoryx2 0.10's sample state).
    let stats = channel(&log, "/stats");
    assert!(stats.len() >= 4, "{} /stats records", stats.len());
    let window_ticks = ints(stats, "ticks");
    for (k, &allocations) in ints(stats, "loop_allocations").iter().enumerate() {
        assert_eq!(allocations, 0, "window {k}: the loop allocated");
        assert!(
            ints(stats, "send_allocations")[k] <= window_ticks[k],
            "window {k}"
        );
        assert_eq!(ints(stats, "wake_latency_count")[k], window_ticks[k]);
    }
    assert!(window_ticks.iter().sum::<u64>() <= ticks);

    let detail = event_detail(&log, "shutdown");
    let timing = &detail["timing"];
    assert_eq!(detail["allocation_counting"], true);
    assert_eq!(timing["ticks"].as_u64(), Some(ticks));
    assert_eq!(timing["loop_allocations"].as_u64(), Some(0), "{timing}");
    let sends = timing["send_allocations"]
        .as_u64()
        .expect("send_allocations");
    assert!(sends <= ticks, "{sends} allocations in {ticks} sends");
    // The tools' questions (the arm, every status poll) were answered, on the
    // operator thread.
    let answers = detail["operator"]["answers"].as_u64().expect("answers");
    assert!(answers > 1, "{}", detail["operator"]);
    assert_eq!(
        detail["operator"]["refused"].as_u64(),
        Some(0),
        "{}",
        detail["operator"]
    );

    // The exit report says the same, in the format `bench/latency` reads.
    assert!(
        stderr.contains("loop allocations 0 (outside iceoryx2's send)"),
        "{stderr}"
    );
    for name in ["wake_latency", "ipc", "controller", "sample_age"] {
        let line = stderr
            .lines()
            .find(|l| l.contains(&format!("timing {name} ")))
            .unwrap_or_else(|| panic!("no {name} line in {stderr}"));
        let p50 = report_value(line, "p50").expect("p50");
        let p99 = report_value(line, "p99").expect("p99");
        let max = report_value(line, "max").expect("max");
        assert!(p50 <= p99 && p99 <= max, "{line}");
        assert_eq!(
            report_value(line, "max"),
            timing[name]["max_ns"].as_u64(),
            "{line}"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}
