//! The loop's pure part allocates nothing: `controller::step` and the push of a
//! `TickRecord` into the logger queue, counted by a global allocator that counts every
//! allocation of this test binary.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};

use standstill_controller::config::LimitsConfig;
use standstill_controller::contract::SensorSample;
use standstill_controller::records::{command_record, sensor_record};
use standstill_controller::step::{
    ArmAction, ControllerParams, ControllerState, SafetyLimits, TickInput, step,
};
use standstill_log::{TickRecord, TimingRecord};

struct Counting;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

// SAFETY: every method forwards to the system allocator with the same arguments; the
// counter is an atomic, so the allocator stays thread-safe.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        // SAFETY: the caller's contract for `alloc` is passed on unchanged.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` was allocated by `System` with `layout` (see `alloc`).
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        // SAFETY: as for `alloc` and `dealloc`.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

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

    let before = ALLOCATIONS.load(Ordering::SeqCst);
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
        };
        if producer.push(record).is_err() {
            dropped += 1;
        }
        if tick % 200 == 0 {
            while consumer.pop().is_ok() {}
        }
    }
    let after = ALLOCATIONS.load(Ordering::SeqCst);
    assert_eq!(
        after - before,
        0,
        "the loop's path allocated {} times",
        after - before
    );
    assert!(dropped > 0, "the full-queue branch was exercised");

    // The counter works: a Vec allocates.
    let probe = ALLOCATIONS.load(Ordering::SeqCst);
    let v: Vec<u64> = Vec::with_capacity(16);
    assert!(ALLOCATIONS.load(Ordering::SeqCst) > probe);
    drop(v);
}
