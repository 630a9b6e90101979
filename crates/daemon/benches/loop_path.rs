//! Criterion benches of the loop's own work per tick: the controller step, the step
//! plus building the record and pushing it into the logger queue, and a raw-mode tick
//! (the estimator on the ten samples a 1 kHz driver publishes per tick, then the
//! step).
//!
//! `cargo bench -p standstill-daemon --bench loop_path -- --warm-up-time 1 --measurement-time 3`
#![allow(missing_docs)]

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use standstill_controller::config::{LimitsConfig, LoadedConfig};
use standstill_controller::contract::{RAW_CURRENT_MEASURED, RawSensorSample, SensorSample};
use standstill_controller::estimator::RawBatch;
use standstill_controller::records::{command_record, sensor_record};
use standstill_controller::{
    ArmAction, Controller, ControllerParams, ControllerState, Measurement, NoClock, Proposal,
    SafetyLimits, TickInput, TickTime, step,
};
use standstill_log::{TickRecord, TimingRecord};

fn params() -> ControllerParams {
    ControllerParams {
        gains: [-4134.3, -721.7, 1015.5, 124.1, 7.01],
        torque_constant_nm_per_a: 5.5,
        voltage_limit_v: 30.0,
        limits: SafetyLimits::from_config(&LimitsConfig::default()),
        require_arm_switch: false,
        command_validity_ns: 20_000_000,
    }
}

fn sample(seq: u64) -> SensorSample {
    SensorSample {
        seq,
        // Measured at the tick that uses it: fresh, so the bench stays on the
        // balancing path.
        stamp_ns: seq * 10_000_000,
        roll_rad: 0.01,
        roll_rate_rad_s: 0.05 + seq as f64 * 1e-9,
        pendulum_angle_rad: 0.1,
        pendulum_rate_rad_s: -0.2,
        motor_current_a: 0.3,
        status_flags: 0,
        reserved: 0,
    }
}

/// The ten raw samples of tick `tick` from a still bicycle with a little noise.
fn raw_batch(tick: u64) -> RawBatch {
    let mut batch = RawBatch::default();
    for k in 0..10 {
        let seq = tick * 10 + k + 1;
        let wobble = ((seq * 7919) % 13) as f64 - 6.0;
        batch.push(RawSensorSample {
            seq,
            stamp_ns: 1_000_000_000 + seq * 1_000_000,
            imu_stamp_ns: 1_000_000_000 + seq * 1_000_000,
            gyro_rad_s: [1e-3 * wobble, 1e-4 * wobble, 0.0],
            accel_m_s2: [0.0, 1e-2 * wobble, 9.81],
            motor_current_a: 0.02 + 1e-3 * wobble,
            encoder_count: (seq / 40 % 2) as i64,
            encoder_counts_per_rev: 4096,
            raw_flags: RAW_CURRENT_MEASURED,
            ..RawSensorSample::default()
        });
    }
    batch
}

fn benches(c: &mut Criterion) {
    let p = params();
    c.bench_function("raw tick: estimator on 10 samples + step", |b| {
        let loaded = LoadedConfig::from_toml_str("[sensors]\nmode = \"raw\"\n", "bench.toml")
            .expect("config");
        let (mut controller, _) = Controller::from_config(&loaded).expect("controller");
        let mut tick = 0u64;
        b.iter(|| {
            tick += 1;
            let time = TickTime {
                tick,
                now_ns: 1_000_000_000 + (tick * 10 + 11) * 1_000_000,
                missed_ticks: 0,
            };
            black_box(controller.tick(
                Measurement::Raw(raw_batch(tick)),
                ArmAction::None,
                time,
                &NoClock,
            ))
        })
    });
    c.bench_function("controller step (balancing)", |b| {
        let mut state = ControllerState::new();
        let mut seq = 1u64;
        b.iter(|| {
            let tick = TickInput {
                tick: seq,
                now_ns: seq * 10_000_000,
                missed_ticks: 0,
                // Armed in the first tick; balancing from then on.
                request: if seq == 1 {
                    ArmAction::Arm
                } else {
                    ArmAction::None
                },
                estimator_fault: None,
                estimator_not_converged: false,
                proposal: Proposal::None,
            };
            let (next, command, record) = step(&state, black_box(&sample(seq)), tick, &p);
            state = next;
            seq += 1;
            black_box((command, record))
        })
    });
    c.bench_function("step + record + queue push", |b| {
        let (mut producer, mut consumer) = rtrb::RingBuffer::<TickRecord>::new(1024);
        let mut state = ControllerState::new();
        let mut seq = 1u64;
        b.iter(|| {
            let s = sample(seq);
            let tick = TickInput {
                tick: seq,
                now_ns: seq * 10_000_000,
                missed_ticks: 0,
                // Armed in the first tick; balancing from then on.
                request: if seq == 1 {
                    ArmAction::Arm
                } else {
                    ArmAction::None
                },
                estimator_fault: None,
                estimator_not_converged: false,
                proposal: Proposal::None,
            };
            let (next, command, controller) = step(&state, black_box(&s), tick, &p);
            state = next;
            let record = TickRecord {
                sensor: sensor_record(&s),
                command: command_record(&command),
                controller,
                timing: TimingRecord {
                    tick: seq,
                    ..Default::default()
                },
                ..Default::default()
            };
            let pushed = producer.push(record).is_ok();
            // Keep the queue from filling: the logger's side, outside the measured path
            // in the daemon, is cheap here.
            let _ = consumer.pop();
            seq += 1;
            black_box(pushed)
        })
    });
}

criterion_group!(daemon, benches);
criterion_main!(daemon);
