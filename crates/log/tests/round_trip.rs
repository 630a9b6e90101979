//! Write the deterministic pattern, read it back: every tick present once on every
//! per-tick channel, every field equal bit for bit, every event back in order.

mod common;

use std::path::PathBuf;

use common::pattern::{self, BASE_NS, PERIOD_NS, tick_record};
use standstill_log::{
    CHANNEL_COMMAND, CHANNEL_CONTROLLER, CHANNEL_EVENTS, CHANNEL_LOG, CHANNEL_SCENE,
    CHANNEL_SENSOR, CHANNEL_STATS, CHANNEL_TIMING, ChannelColumns, Compression, FsyncPolicy,
    LogWriter, TickRecord, WriterOptions, read_log,
};

fn floats_bits(columns: &ChannelColumns, name: &str) -> Vec<u64> {
    columns.fields[name].iter().map(|v| v.to_bits()).collect()
}

fn expected_bits(n: u64, f: impl Fn(&TickRecord) -> f64) -> Vec<u64> {
    (0..n).map(|i| f(&tick_record(i)).to_bits()).collect()
}

fn expected_ints(n: u64, f: impl Fn(&TickRecord) -> u64) -> Vec<u64> {
    (0..n).map(|i| f(&tick_record(i))).collect()
}

fn round_trip(name: &str, options: &WriterOptions, n: u64) {
    let path: PathBuf = common::scratch_dir(name).join("log.mcap");
    let mut writer = LogWriter::create(&path, options).expect("create");
    pattern::write_pattern(&mut writer, n).expect("write");
    let summary = writer.finish().expect("finish");
    let events = pattern::events(n);
    for channel in [
        CHANNEL_SENSOR,
        CHANNEL_COMMAND,
        CHANNEL_CONTROLLER,
        CHANNEL_TIMING,
    ] {
        assert_eq!(summary.messages[channel], n, "{channel} in the summary");
    }
    assert_eq!(summary.messages[CHANNEL_EVENTS], events.len() as u64);
    // Each event also as a Foxglove log line; the scene (when drawn) every tick at
    // the pattern's 100 Hz.
    assert_eq!(summary.messages[CHANNEL_LOG], events.len() as u64);
    let scenes = if options.scene.is_some() { n } else { 0 };
    assert_eq!(summary.messages[CHANNEL_SCENE], scenes);
    let stats_records = n / pattern::STATS_EVERY;
    assert_eq!(summary.messages[CHANNEL_STATS], stats_records);
    assert_eq!(
        summary.bytes,
        std::fs::metadata(&path).expect("metadata").len()
    );

    let log = read_log(&path).expect("read");
    assert!(log.recovery.complete, "{}", log.recovery);
    assert_eq!(log.recovery.stop_reason, None);
    assert_eq!(log.clock, options.clock);
    assert_eq!(
        log.clock_offset_ns,
        options.clock.map(|c| c.realtime_minus_monotonic_ns)
    );
    // The MCAP log time of a message at monotonic time `t`.
    let offset = log.clock_offset_ns.unwrap_or(0);
    let wall = |t: u64| t.saturating_add_signed(offset);
    assert_eq!(log.recovery.bytes_read, summary.bytes);
    assert_eq!(log.recovery.bytes_total, summary.bytes);
    assert_eq!(log.recovery.chunks, summary.chunks);
    assert_eq!(
        log.recovery.messages,
        4 * n + stats_records + events.len() as u64
    );
    assert_eq!(
        log.channels.keys().collect::<Vec<_>>(),
        [
            CHANNEL_COMMAND,
            CHANNEL_CONTROLLER,
            "/estimate",
            "/raw",
            "/raw_samples",
            CHANNEL_SENSOR,
            CHANNEL_STATS,
            CHANNEL_TIMING
        ]
    );
    // Raw mode only: declared, empty here.
    assert!(log.channels["/raw"].is_empty() && log.channels["/estimate"].is_empty());
    assert!(log.channels["/raw_samples"].is_empty());

    let deadlines: Vec<u64> = (0..n).map(|i| wall(BASE_NS + i * PERIOD_NS)).collect();
    let per_tick = [
        CHANNEL_SENSOR,
        CHANNEL_COMMAND,
        CHANNEL_CONTROLLER,
        CHANNEL_TIMING,
    ];
    for (topic, columns) in log
        .channels
        .iter()
        .filter(|(t, _)| per_tick.contains(&t.as_str()))
    {
        assert_eq!(columns.len(), n as usize, "{topic}: one message per tick");
        assert_eq!(
            columns.log_time_ns, deadlines,
            "{topic}: log time = deadline (+ the clock offset)"
        );
        for (field, values) in columns.fields.iter() {
            assert_eq!(values.len(), n as usize, "{topic}.{field}");
        }
        for (field, values) in columns.integers.iter() {
            assert_eq!(values.len(), n as usize, "{topic}.{field}");
        }
    }

    let sensor = &log.channels[CHANNEL_SENSOR];
    assert_eq!(sensor.fields.len(), 5);
    assert_eq!(sensor.integers.len(), 3);
    assert_eq!(
        floats_bits(sensor, "roll_rad"),
        expected_bits(n, |r| r.sensor.roll_rad)
    );
    assert_eq!(
        floats_bits(sensor, "roll_rate_rad_s"),
        expected_bits(n, |r| r.sensor.roll_rate_rad_s)
    );
    assert_eq!(
        floats_bits(sensor, "pendulum_angle_rad"),
        expected_bits(n, |r| r.sensor.pendulum_angle_rad)
    );
    assert_eq!(
        floats_bits(sensor, "pendulum_rate_rad_s"),
        expected_bits(n, |r| r.sensor.pendulum_rate_rad_s)
    );
    assert_eq!(
        floats_bits(sensor, "motor_current_a"),
        expected_bits(n, |r| r.sensor.motor_current_a)
    );
    assert_eq!(sensor.integers["seq"], expected_ints(n, |r| r.sensor.seq));
    assert_eq!(
        sensor.integers["stamp_ns"],
        expected_ints(n, |r| r.sensor.stamp_ns)
    );
    assert_eq!(
        sensor.integers["status_flags"],
        expected_ints(n, |r| u64::from(r.sensor.status_flags))
    );

    let command = &log.channels[CHANNEL_COMMAND];
    assert_eq!(command.fields.len(), 1);
    assert_eq!(command.integers.len(), 3);
    assert_eq!(
        floats_bits(command, "voltage_v"),
        expected_bits(n, |r| r.command.voltage_v)
    );
    assert_eq!(command.integers["seq"], expected_ints(n, |r| r.command.seq));
    assert_eq!(
        command.integers["stamp_ns"],
        expected_ints(n, |r| r.command.stamp_ns)
    );
    assert_eq!(
        command.integers["mode"],
        expected_ints(n, |r| u64::from(r.command.mode))
    );

    let controller = &log.channels[CHANNEL_CONTROLLER];
    assert_eq!(controller.fields.len(), 7);
    assert_eq!(controller.integers.len(), 8);
    for (k, name) in [
        "roll_rad",
        "roll_rate_rad_s",
        "pendulum_angle_rad",
        "pendulum_rate_rad_s",
        "motor_torque_n_m",
    ]
    .into_iter()
    .enumerate()
    {
        assert_eq!(
            floats_bits(controller, name),
            expected_bits(n, |r| r.controller.state[k]),
            "controller state {k} ({name})"
        );
    }
    assert_eq!(
        floats_bits(controller, "voltage_unsaturated_v"),
        expected_bits(n, |r| r.controller.voltage_unsaturated_v)
    );
    assert_eq!(
        controller.integers["tick"],
        expected_ints(n, |r| r.controller.tick)
    );
    assert_eq!(
        controller.integers["mode"],
        expected_ints(n, |r| u64::from(r.controller.mode))
    );
    assert_eq!(
        controller.integers["sample_age_ticks"],
        expected_ints(n, |r| u64::from(r.controller.sample_age_ticks))
    );
    assert_eq!(
        controller.integers["request"],
        expected_ints(n, |r| u64::from(r.controller.request))
    );
    assert_eq!(
        controller.integers["request_result"],
        expected_ints(n, |r| u64::from(r.controller.request_result))
    );
    assert_eq!(
        controller.integers["seq_regressions"],
        expected_ints(n, |r| r.controller.seq_regressions)
    );
    assert_eq!(
        controller.integers["law"],
        expected_ints(n, |r| u64::from(r.controller.law))
    );
    assert_eq!(
        controller.integers["proposal"],
        expected_ints(n, |r| u64::from(r.controller.proposal))
    );
    assert_eq!(
        floats_bits(controller, "proposed_voltage_v"),
        expected_bits(n, |r| r.controller.proposed_voltage_v)
    );

    let timing = &log.channels[CHANNEL_TIMING];
    assert!(timing.fields.is_empty());
    assert_eq!(timing.integers.len(), 11);
    assert_eq!(timing.integers["tick"], expected_ints(n, |r| r.timing.tick));
    assert_eq!(
        timing.integers["deadline_ns"],
        expected_ints(n, |r| r.timing.deadline_ns)
    );
    assert_eq!(
        timing.integers["wake_latency_ns"],
        expected_ints(n, |r| r.timing.wake_latency_ns)
    );
    assert_eq!(
        timing.integers["compute_ns"],
        expected_ints(n, |r| r.timing.compute_ns)
    );
    assert_eq!(
        timing.integers["missed_ticks"],
        expected_ints(n, |r| u64::from(r.timing.missed_ticks))
    );
    assert_eq!(
        timing.integers["dropped_records"],
        expected_ints(n, |r| r.timing.dropped_records)
    );
    assert_eq!(
        timing.integers["ipc_ns"],
        expected_ints(n, |r| r.timing.ipc_ns)
    );
    assert_eq!(
        timing.integers["controller_ns"],
        expected_ints(n, |r| r.timing.controller_ns)
    );
    assert_eq!(
        timing.integers["sample_age_ns"],
        expected_ints(n, |r| r.timing.sample_age_ns)
    );
    assert_eq!(
        timing.integers["mpc_ns"],
        expected_ints(n, |r| r.timing.mpc_ns)
    );
    assert_eq!(
        timing.integers["command_latency_ns"],
        expected_ints(n, |r| r.timing.command_latency_ns)
    );

    let stats = &log.channels[CHANNEL_STATS];
    assert!(stats.fields.is_empty());
    assert_eq!(stats.len() as u64, stats_records);
    let expected_stats: Vec<_> = (0..stats_records).map(pattern::stats_record).collect();
    let column = |name: &str| stats.integers[name].clone();
    let expect = |f: &dyn Fn(&standstill_log::StatsRecord) -> u64| -> Vec<u64> {
        expected_stats.iter().map(f).collect()
    };
    assert_eq!(stats.log_time_ns, expect(&|s| wall(s.window_end_ns)));
    assert_eq!(column("window_start_ns"), expect(&|s| s.window_start_ns));
    assert_eq!(column("window_end_ns"), expect(&|s| s.window_end_ns));
    assert_eq!(column("ticks"), expect(&|s| s.ticks));
    assert_eq!(column("missed_ticks"), expect(&|s| s.missed_ticks));
    assert_eq!(column("dropped_records"), expect(&|s| s.dropped_records));
    assert_eq!(column("loop_allocations"), expect(&|s| s.loop_allocations));
    assert_eq!(column("send_allocations"), expect(&|s| s.send_allocations));
    type Figure = fn(&standstill_log::StatsRecord) -> standstill_log::Percentiles;
    let figures: [(&str, Figure); 4] = [
        ("wake_latency", |s| s.wake_latency),
        ("ipc", |s| s.ipc),
        ("controller", |s| s.controller),
        ("sample_age", |s| s.sample_age),
    ];
    for (name, figure) in figures {
        assert_eq!(
            column(&format!("{name}_count")),
            expect(&|s| figure(s).count)
        );
        assert_eq!(
            column(&format!("{name}_p50_ns")),
            expect(&|s| figure(s).p50_ns)
        );
        assert_eq!(
            column(&format!("{name}_p99_ns")),
            expect(&|s| figure(s).p99_ns)
        );
        assert_eq!(
            column(&format!("{name}_p999_ns")),
            expect(&|s| figure(s).p999_ns)
        );
        assert_eq!(
            column(&format!("{name}_max_ns")),
            expect(&|s| figure(s).max_ns)
        );
    }

    assert_eq!(log.events.len(), events.len());
    for (read, (after, kind, detail)) in log.events.iter().zip(&events) {
        assert_eq!(read.stamp_ns, pattern::event_stamp_ns(*after));
        assert_eq!(read.kind, *kind);
        let parsed: serde_json::Value = serde_json::from_str(&read.json).expect("event json");
        assert_eq!(&parsed, detail);
    }
    std::fs::remove_dir_all(path.parent().expect("dir")).ok();
}

#[test]
fn zstd_small_chunks_round_trip_bit_for_bit() {
    let options = WriterOptions {
        chunk_size_bytes: 2048,
        ..WriterOptions::default()
    };
    round_trip("rt-zstd-small", &options, 1_000);
}

#[test]
fn anchored_and_drawn_round_trip_bit_for_bit() {
    let options = WriterOptions {
        clock: Some(pattern::clock()),
        scene: Some(pattern::scene()),
        ..WriterOptions::default()
    };
    round_trip("rt-anchored", &options, 1_000);
}

#[test]
fn the_anchor_is_one_reading_and_maps_monotonic_to_the_wall_clock() {
    let clock = pattern::clock();
    assert_eq!(
        clock.realtime_minus_monotonic_ns,
        1_765_238_400_000_000_000 - (BASE_NS as i64 - 5_000_000_000)
    );
    assert_eq!(
        clock.wall_clock_ns(clock.wall_clock_start_monotonic_ns),
        clock.wall_clock_start_unix_ns
    );
    assert_eq!(
        standstill_log::ClockAnchor::from_metadata(&clock.to_metadata()),
        Some(clock)
    );
    assert_eq!(
        standstill_log::ClockAnchor::from_metadata(&Default::default()),
        None
    );
}

#[test]
fn the_scene_is_decimated_to_100_hz() {
    // 1 kHz for 1 s: one scene every 10th tick, at the controller's state of that tick.
    let path = common::scratch_dir("rt-1khz").join("log.mcap");
    let options = WriterOptions {
        clock: Some(pattern::clock()),
        scene: Some(pattern::scene()),
        ..WriterOptions::default()
    };
    let mut writer = LogWriter::create(&path, &options).expect("create");
    for i in 0..1_000_u64 {
        let mut record = tick_record(i);
        record.timing.deadline_ns = BASE_NS + i * 1_000_000;
        writer.write_tick(&record).expect("write");
    }
    let summary = writer.finish().expect("finish");
    assert_eq!(summary.messages[CHANNEL_SCENE], 100);
    assert_eq!(summary.messages[CHANNEL_CONTROLLER], 1_000);

    // 300 Hz, its period rounded to 3 333 333 ns: every third tick, not every fourth.
    let path = path.with_file_name("log-300hz.mcap");
    let mut writer = LogWriter::create(&path, &options).expect("create");
    for i in 0..3_000_u64 {
        let mut record = tick_record(i);
        record.timing.deadline_ns = BASE_NS + i * 3_333_333;
        writer.write_tick(&record).expect("write");
    }
    let summary = writer.finish().expect("finish");
    assert_eq!(summary.messages[CHANNEL_SCENE], 1_000);
    std::fs::remove_dir_all(path.parent().expect("dir")).ok();
}

#[test]
fn default_options_round_trip_bit_for_bit() {
    round_trip("rt-default", &WriterOptions::default(), 3_000);
}

#[test]
fn uncompressed_round_trip_bit_for_bit() {
    let options = WriterOptions {
        compression: Compression::None,
        chunk_size_bytes: 10_000,
        max_chunk_duration_ns: None,
        fsync: FsyncPolicy::Never,
        clock: None,
        scene: None,
    };
    round_trip("rt-none", &options, 500);
}

#[test]
fn an_empty_log_reads_back_empty_and_complete() {
    round_trip("rt-empty", &WriterOptions::default(), 0);
}

#[test]
fn chunks_close_on_log_time_as_well_as_on_size() {
    // 1 s of log time per chunk at 100 Hz: 1000 ticks span 10 s, so about 10 chunks,
    // though 64 KiB would hold far more ticks than that.
    let path = common::scratch_dir("rt-duration").join("log.mcap");
    let mut writer = LogWriter::create(&path, &WriterOptions::default()).expect("create");
    for i in 0..1_000 {
        writer.write_tick(&tick_record(i)).expect("write");
    }
    let summary = writer.finish().expect("finish");
    // `create` closes a first chunk holding the schemas and channels, so that they are
    // on disk from the start. Then a chunk closes at the first tick 1 s after the
    // chunk's first tick, so chunks hold ticks 0..=100, 101..=201, ...: 101 ticks each,
    // 9 full ones and one of 91 ticks for 1000 ticks.
    assert_eq!(summary.chunks, 1 + 10);
    let log = read_log(&path).expect("read");
    assert_eq!(log.recovery.chunks, 1 + 10);
    std::fs::remove_dir_all(path.parent().expect("dir")).ok();
}

#[test]
fn raw_samples_and_estimates_round_trip_bit_for_bit() {
    use standstill_log::{CHANNEL_ESTIMATE, CHANNEL_RAW, EstimateRecord, RawRecord};
    let path: PathBuf = common::scratch_dir("rt-raw").join("log.mcap");
    let mut writer = LogWriter::create(&path, &WriterOptions::default()).expect("create");
    let n = 300u64;
    // Raw mode on every tick but every 7th (a record may lack them).
    let raw = |i: u64| {
        (i % 7 != 0).then(|| RawRecord {
            seq: i + 5,
            stamp_ns: BASE_NS + i * PERIOD_NS - 1_000_000,
            imu_stamp_ns: BASE_NS + i * PERIOD_NS - 1_050_000,
            gyro_rad_s: [i as f64 * 1e-3, -0.0, f64::MIN_POSITIVE],
            accel_m_s2: [0.01, 9.81 * (i as f64 * 0.01).sin(), 9.81 - i as f64 * 1e-4],
            motor_current_a: if i % 11 == 0 {
                f64::NAN
            } else {
                0.5 - i as f64 / 300.0
            },
            encoder_count: i as i64 * 37 - 5_000,
            encoder_counts_per_rev: 4096,
            status_flags: (i % 3) as u32,
            raw_flags: (i % 2) as u32,
        })
    };
    let estimate = |i: u64| {
        (i % 7 != 0).then(|| EstimateRecord {
            tick: i,
            state: [i as f64 * 1e-4, -0.5, 0.25, i as f64, -1e-300],
            gyro_bias_rad_s: 0.0087,
            innovation: [1e-3, -2e-3, 0.0, i as f64 * 1e-5],
            nis: i as f64 / 7.0,
            nis_average: 4.0,
            fault: (i % 5) as u32,
            current_offset_a: 0.02 + i as f64 * 1e-6,
            gyro_bias_std_rad_s: 3.5e-4 / (1.0 + i as f64),
            current_offset_std_a: 2e-3,
            samples: (i % 12) as u32,
            dropped_samples: i / 3,
            pushes: i / 11,
            converged: i % 4 != 0,
        })
    };
    for i in 0..n {
        let mut record = tick_record(i);
        record.raw = raw(i);
        record.estimate = estimate(i);
        writer.write_tick(&record).expect("write");
    }
    let summary = writer.finish().expect("finish");
    let with_raw = (0..n).filter(|i| i % 7 != 0).count() as u64;
    assert_eq!(summary.messages[CHANNEL_RAW], with_raw);
    assert_eq!(summary.messages[CHANNEL_ESTIMATE], with_raw);
    let log = read_log(&path).expect("read");
    let ticks: Vec<u64> = (0..n).filter(|i| i % 7 != 0).collect();
    let r = &log.channels[CHANNEL_RAW];
    let e = &log.channels[CHANNEL_ESTIMATE];
    assert_eq!(r.len(), ticks.len());
    assert_eq!(
        r.log_time_ns,
        ticks
            .iter()
            .map(|i| BASE_NS + i * PERIOD_NS)
            .collect::<Vec<_>>()
    );
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let want = |f: &dyn Fn(&RawRecord) -> f64| -> Vec<u64> {
        ticks
            .iter()
            .map(|&i| f(&raw(i).expect("raw")).to_bits())
            .collect()
    };
    for (axis, name) in ["gyro_x_rad_s", "gyro_y_rad_s", "gyro_z_rad_s"]
        .iter()
        .enumerate()
    {
        assert_eq!(
            bits(&r.fields[*name]),
            want(&|x| x.gyro_rad_s[axis]),
            "{name}"
        );
    }
    for (axis, name) in ["accel_x_m_s2", "accel_y_m_s2", "accel_z_m_s2"]
        .iter()
        .enumerate()
    {
        assert_eq!(
            bits(&r.fields[*name]),
            want(&|x| x.accel_m_s2[axis]),
            "{name}"
        );
    }
    assert_eq!(
        bits(&r.fields["motor_current_a"]),
        want(&|x| x.motor_current_a)
    );
    assert_eq!(
        bits(&r.fields["encoder_count"]),
        want(&|x| x.encoder_count as f64)
    );
    let ints = |f: &dyn Fn(&RawRecord) -> u64| -> Vec<u64> {
        ticks.iter().map(|&i| f(&raw(i).expect("raw"))).collect()
    };
    assert_eq!(r.integers["seq"], ints(&|x| x.seq));
    assert_eq!(r.integers["stamp_ns"], ints(&|x| x.stamp_ns));
    assert_eq!(r.integers["imu_stamp_ns"], ints(&|x| x.imu_stamp_ns));
    assert_eq!(
        r.integers["encoder_counts_per_rev"],
        ints(&|x| u64::from(x.encoder_counts_per_rev))
    );
    assert_eq!(
        r.integers["status_flags"],
        ints(&|x| u64::from(x.status_flags))
    );
    assert_eq!(r.integers["raw_flags"], ints(&|x| u64::from(x.raw_flags)));

    let want_e = |f: &dyn Fn(&EstimateRecord) -> f64| -> Vec<u64> {
        ticks
            .iter()
            .map(|&i| f(&estimate(i).expect("estimate")).to_bits())
            .collect()
    };
    for (k, name) in [
        "roll_rad",
        "roll_rate_rad_s",
        "pendulum_angle_rad",
        "pendulum_rate_rad_s",
        "motor_torque_n_m",
    ]
    .iter()
    .enumerate()
    {
        assert_eq!(bits(&e.fields[*name]), want_e(&|x| x.state[k]), "{name}");
    }
    for (k, name) in [
        "innovation_gyro",
        "innovation_accel",
        "innovation_encoder",
        "innovation_current",
    ]
    .iter()
    .enumerate()
    {
        assert_eq!(
            bits(&e.fields[*name]),
            want_e(&|x| x.innovation[k]),
            "{name}"
        );
    }
    assert_eq!(
        bits(&e.fields["gyro_bias_rad_s"]),
        want_e(&|x| x.gyro_bias_rad_s)
    );
    assert_eq!(bits(&e.fields["nis"]), want_e(&|x| x.nis));
    assert_eq!(bits(&e.fields["nis_average"]), want_e(&|x| x.nis_average));
    for (name, field) in [
        (
            "current_offset_a",
            (|x| x.current_offset_a) as fn(&EstimateRecord) -> f64,
        ),
        ("gyro_bias_std_rad_s", |x| x.gyro_bias_std_rad_s),
        ("current_offset_std_a", |x| x.current_offset_std_a),
    ] {
        assert_eq!(bits(&e.fields[name]), want_e(&field), "{name}");
    }
    for (name, field) in [
        ("samples", (|i| i % 12) as fn(u64) -> u64),
        ("dropped_samples", |i| i / 3),
        ("pushes", |i| i / 11),
        ("converged", |i| u64::from(i % 4 != 0)),
    ] {
        assert_eq!(
            e.integers[name],
            ticks.iter().map(|&i| field(i)).collect::<Vec<_>>(),
            "{name}"
        );
    }
    assert_eq!(e.integers["tick"], ticks);
    assert_eq!(
        e.integers["fault"],
        ticks.iter().map(|i| i % 5).collect::<Vec<_>>()
    );
    std::fs::remove_dir_all(path.parent().expect("dir")).ok();
}
