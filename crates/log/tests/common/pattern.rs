//! The deterministic tick pattern shared by the tests and the `write_sample_log`
//! example. `tests/python/test_log_mcap.py` recomputes the same numbers on its own (the
//! formulas are plain IEEE arithmetic, correctly rounded in both languages), so the
//! Python side checks the log against an independent computation, not against this
//! crate's reader.

use standstill_log::{
    ClockAnchor, EventLevel, PendulumKind, Percentiles, SceneGeometry, StatsRecord, TickRecord,
};

/// Log time of tick 0, ns: large enough that stamps exceed 2^32.
pub const BASE_NS: u64 = 1_000_000_000_000;
/// Tick period, ns (100 Hz).
pub const PERIOD_NS: u64 = 10_000_000;

/// The pattern's wall-clock anchor: the clocks read 5 s before tick 0, at
/// 2025-12-09T00:00:00Z (a day's worth of seconds, exactly).
pub fn clock() -> ClockAnchor {
    ClockAnchor::from_reading(1_765_238_400_000_000_000, BASE_NS - 5_000_000_000)
}

/// The pattern's bicycle: the small lateral-pendulum bike's figures.
pub fn scene() -> SceneGeometry {
    SceneGeometry::new(PendulumKind::Lateral, 0.2667, 0.13, 0.15)
}

/// Values that a lossy encoding would not keep: signed zero, extremes, a subnormal,
/// infinities and NaN.
fn special(i: u64) -> Option<f64> {
    match i % 50 {
        3 => Some(-0.0),
        5 => Some(f64::MAX),
        6 => Some(5e-324),
        7 => Some(f64::INFINITY),
        8 => Some(f64::NEG_INFINITY),
        9 => Some(f64::NAN),
        _ => None,
    }
}

/// The record of tick `i`.
pub fn tick_record(i: u64) -> TickRecord {
    let x = i as f64;
    let deadline_ns = BASE_NS + i * PERIOD_NS;
    let mut r = TickRecord::default();

    r.sensor.seq = i + 1_000;
    r.sensor.stamp_ns = deadline_ns - 250_000 + (i % 13) * 1_000;
    r.sensor.roll_rad = special(i).unwrap_or(0.001 * x - 0.25);
    r.sensor.roll_rate_rad_s = x / 3.0 - 7.5;
    r.sensor.pendulum_angle_rad = -x * 0.0625;
    r.sensor.pendulum_rate_rad_s = (x + 0.5) / 7.0;
    r.sensor.motor_current_a = 1.0 / (x + 1.0);
    r.sensor.status_flags = if i % 17 == 0 {
        u32::MAX
    } else {
        (i % 4) as u32
    };

    r.command.seq = i;
    r.command.stamp_ns = deadline_ns + 40_000 + (i % 5) * 100;
    r.command.voltage_v = 12.0 - x / 11.0;
    r.command.mode = (i % 2) as u32;

    r.controller.tick = i;
    r.controller.state = [x * 0.5 - 3.0, x / 5.0, -x / 9.0, x * 1e-3, x / 3.0 * 1e-3];
    r.controller.voltage_unsaturated_v = -(x * x) / 9.0;
    r.controller.mode = (i % 3) as u32;
    r.controller.sample_age_ticks = (i % 4) as u32;
    // 0 most ticks: proto3 leaves zeros out, so both present and absent values are read.
    r.controller.request = (i % 7 == 3) as u32 * (1 + (i % 2) as u32);
    r.controller.request_result = (i % 7 == 3) as u32 * (1 + (i % 6) as u32);
    // Cumulative, the full width included.
    r.controller.seq_regressions = if i % 50 == 48 { u64::MAX } else { i / 30 };
    // The acting law and the MPC's proposal (0 on most ticks, as in a DLQR log).
    r.controller.law = (i % 6) as u32;
    r.controller.proposal = (i % 4) as u32;
    r.controller.proposed_voltage_v = if i % 4 == 1 { 7.5 - x / 13.0 } else { 0.0 };

    r.timing.tick = i;
    r.timing.deadline_ns = deadline_ns;
    r.timing.wake_latency_ns = 20_000 + (i * 7_919) % 50_000;
    r.timing.compute_ns = 3_000 + (i * 104_729) % 9_000;
    r.timing.missed_ticks = u32::from(i % 10 == 9);
    r.timing.dropped_records = if i % 50 == 49 { u64::MAX } else { i / 100 };
    r.timing.ipc_ns = 1_500 + (i * 613) % 4_000;
    r.timing.controller_ns = if i % 50 == 47 { u64::MAX } else { 40 + i % 23 };
    r.timing.sample_age_ns = (i % 11) * 90_000;
    r.timing.mpc_ns = if i % 4 == 1 {
        150_000 + (i % 17) * 1_000
    } else {
        0
    };
    r.timing.command_latency_ns = if i % 50 == 46 {
        u64::MAX
    } else {
        r.timing.mpc_ns + 30_000 + i % 29
    };
    r
}

/// Ticks per `/stats` record of the pattern: one after every 100th tick.
pub const STATS_EVERY: u64 = 100;

/// The `/stats` record written after tick `(k + 1) * STATS_EVERY - 1`.
pub fn stats_record(k: u64) -> StatsRecord {
    let first = k * STATS_EVERY;
    let last = first + STATS_EVERY - 1;
    let figure = |f: u64| {
        let p50_ns = 1_000 * (f + 1) + k;
        Percentiles {
            count: STATS_EVERY - f,
            p50_ns,
            p99_ns: 10 * p50_ns,
            p999_ns: 20 * p50_ns,
            max_ns: if k % 5 == 4 { u64::MAX } else { 30 * p50_ns },
        }
    };
    StatsRecord {
        window_start_ns: BASE_NS + first * PERIOD_NS,
        window_end_ns: BASE_NS + last * PERIOD_NS,
        ticks: STATS_EVERY,
        missed_ticks: k % 3,
        dropped_records: k,
        wake_latency: figure(0),
        ipc: figure(1),
        controller: figure(2),
        sample_age: figure(3),
        // 0 (absent on the wire) every other record.
        loop_allocations: (k % 2 == 0) as u64 * k,
        send_allocations: 2 * STATS_EVERY + k,
    }
}

/// The events written with ticks `0..n`: `(tick index it follows, kind, detail)`.
/// A `startup` before tick 0, a `mode` event every 25 ticks, a `shutdown` after the last.
pub fn events(n: u64) -> Vec<(u64, &'static str, serde_json::Value)> {
    let mut events = vec![(
        0,
        "startup",
        serde_json::json!({"rate_hz": 100, "gains": [1.5, -2.25, 0.125, 3.0, -0.5]}),
    )];
    for i in (0..n).step_by(25) {
        events.push((
            i,
            "mode",
            serde_json::json!({"tick": i, "from": "waiting", "to": "balancing", "reason": format!("tick {i}")}),
        ));
    }
    events.push((n, "shutdown", serde_json::json!({"ticks": n})));
    events
}

/// Stamp of an event that follows tick `i`: the tick's deadline plus 1 µs.
pub fn event_stamp_ns(i: u64) -> u64 {
    BASE_NS + i * PERIOD_NS + 1_000
}

/// Writes `n` ticks of the pattern, its stats records and its events, interleaved in
/// time order.
pub fn write_pattern(
    writer: &mut standstill_log::LogWriter,
    n: u64,
) -> Result<(), standstill_log::LogError> {
    let events = events(n);
    let mut next_event = events.iter().peekable();
    for i in 0..=n {
        if i < n {
            writer.write_tick(&tick_record(i))?;
            if i % STATS_EVERY == STATS_EVERY - 1 {
                writer.write_stats(&stats_record(i / STATS_EVERY))?;
            }
        }
        while let Some((after, kind, detail)) = next_event.next_if(|e| e.0 <= i) {
            writer.write_event(event_stamp_ns(*after), kind, EventLevel::Info, detail)?;
        }
    }
    Ok(())
}
