//! Files that are not logs, and the embedded schema.

mod common;

use prost::Message as _;
use standstill_log::{
    FILE_DESCRIPTOR_SET, LogError, LogWriter, SCHEMA_COMMAND, SCHEMA_CONTROLLER, SCHEMA_SENSOR,
    SCHEMA_STATS, SCHEMA_TIMING, WriterOptions, read_log,
};

#[test]
fn a_file_that_is_not_mcap_is_a_format_error_naming_the_file() {
    let dir = common::scratch_dir("garbage");
    // Pseudo-random bytes (a fixed LCG), a text file, and a file one byte off the magic.
    let mut state = 0x2545_f491_4f6c_dd1d_u64;
    let noise: Vec<u8> = (0..10_000)
        .map(|_| {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1);
            (state >> 56) as u8
        })
        .collect();
    let mut off_by_one = mcap::MAGIC.to_vec();
    off_by_one[5] ^= 1;
    off_by_one.extend_from_slice(&noise[..100]);
    for (name, bytes) in [
        ("noise.mcap", noise.clone()),
        ("text.mcap", b"roll,roll_rate\n0.1,0.2\n".to_vec()),
        ("bad-magic.mcap", off_by_one),
    ] {
        let path = dir.join(name);
        std::fs::write(&path, &bytes).expect("write");
        match read_log(&path) {
            Err(LogError::Format { path: p, reason }) => {
                assert!(p.ends_with(name), "{p}");
                assert!(reason.contains("not an MCAP file"), "{reason}");
                let message = read_log(&path).expect_err("again").to_string();
                assert!(message.contains(name), "{message}");
            }
            other => panic!("{name}: expected a Format error, got {other:?}"),
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn mcap_magic_then_garbage_recovers_nothing_and_says_why() {
    let dir = common::scratch_dir("magic-garbage");
    let path = dir.join("damaged.mcap");
    let mut bytes = mcap::MAGIC.to_vec();
    bytes.extend((0..5_000_u32).map(|i| (i.wrapping_mul(2_654_435_761) >> 24) as u8));
    std::fs::write(&path, &bytes).expect("write");
    let log = read_log(&path).expect("an MCAP start is read as a damaged log");
    assert!(!log.recovery.complete);
    assert_eq!(log.recovery.messages, 0);
    assert!(log.recovery.stop_reason.is_some());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_missing_file_is_an_io_error_naming_it() {
    let path = std::env::temp_dir().join("standstill-log-test-does-not-exist.mcap");
    match read_log(&path) {
        Err(LogError::Io { path: p, .. }) => assert!(p.contains("does-not-exist"), "{p}"),
        other => panic!("expected an Io error, got {other:?}"),
    }
    let dir = path.join("no-such-dir").join("log.mcap");
    assert!(matches!(
        LogWriter::create(&dir, &WriterOptions::default()),
        Err(LogError::Io { .. })
    ));
}

#[test]
fn the_embedded_descriptor_set_describes_every_message() {
    let set = prost_types::FileDescriptorSet::decode(FILE_DESCRIPTOR_SET).expect("parses");
    assert_eq!(set.file.len(), 1, "one file, no imports");
    let file = &set.file[0];
    assert_eq!(file.name(), "standstill_log.proto");
    assert_eq!(file.package(), "standstill.log");
    let names: Vec<String> = file
        .message_type
        .iter()
        .map(|m| format!("{}.{}", file.package(), m.name()))
        .collect();
    assert_eq!(
        names,
        [
            SCHEMA_SENSOR,
            SCHEMA_COMMAND,
            SCHEMA_CONTROLLER,
            SCHEMA_TIMING,
            "standstill.log.Percentiles",
            SCHEMA_STATS,
            "standstill.log.RawSensorSample",
            "standstill.log.Estimate"
        ]
    );
    let controller = &file.message_type[2];
    let fields: Vec<&str> = controller.field.iter().map(|f| f.name()).collect();
    for state in [
        "roll_rad",
        "roll_rate_rad_s",
        "pendulum_angle_rad",
        "pendulum_rate_rad_s",
        "motor_torque_n_m",
    ] {
        assert!(fields.contains(&state), "{state} in {fields:?}");
    }
}

#[test]
fn the_reader_columns_are_exactly_the_protobuf_fields() {
    // The columns are named by hand in the reader; the descriptor is the authority.
    let set = prost_types::FileDescriptorSet::decode(FILE_DESCRIPTOR_SET).expect("parses");
    let dir = common::scratch_dir("columns");
    let path = dir.join("log.mcap");
    let mut writer = LogWriter::create(&path, &WriterOptions::default()).expect("create");
    writer
        .write_tick(&common::pattern::tick_record(1))
        .expect("write");
    writer.finish().expect("finish");
    let log = read_log(&path).expect("read");
    use prost_types::field_descriptor_proto::Type;
    for (topic, message) in [
        ("/sensor", "SensorSample"),
        ("/command", "MotorCommand"),
        ("/controller", "ControllerState"),
        ("/timing", "Timing"),
    ] {
        let descriptor = set.file[0]
            .message_type
            .iter()
            .find(|m| m.name() == message)
            .expect("message");
        let mut doubles: Vec<&str> = descriptor
            .field
            .iter()
            .filter(|f| f.r#type() == Type::Double)
            .map(|f| f.name())
            .collect();
        let mut integers: Vec<&str> = descriptor
            .field
            .iter()
            .filter(|f| matches!(f.r#type(), Type::Uint64 | Type::Uint32))
            .map(|f| f.name())
            .collect();
        assert_eq!(doubles.len() + integers.len(), descriptor.field.len());
        doubles.sort_unstable();
        integers.sort_unstable();
        let columns = &log.channels[topic];
        assert_eq!(
            columns
                .fields
                .keys()
                .map(String::as_str)
                .collect::<Vec<_>>(),
            doubles,
            "{topic}"
        );
        assert_eq!(
            columns
                .integers
                .keys()
                .map(String::as_str)
                .collect::<Vec<_>>(),
            integers,
            "{topic}"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_foxglove_channels_carry_the_sdk_schemas_and_decode_to_the_scene() {
    use standstill_log::foxglove::{Encode, messages};
    let dir = common::scratch_dir("foxglove");
    let path = dir.join("log.mcap");
    let options = WriterOptions {
        clock: Some(common::pattern::clock()),
        scene: Some(common::pattern::scene()),
        ..WriterOptions::default()
    };
    let mut writer = LogWriter::create(&path, &options).expect("create");
    common::pattern::write_pattern(&mut writer, 30).expect("write");
    writer.finish().expect("finish");
    let bytes = std::fs::read(&path).expect("read");
    let offset = common::pattern::clock().realtime_minus_monotonic_ns;

    let mut scenes = 0_u64;
    let mut lines = Vec::new();
    for message in mcap::MessageStream::new(&bytes).expect("mcap") {
        let message = message.expect("message");
        let schema = message.channel.schema.as_ref().expect("schema");
        match message.channel.topic.as_str() {
            "/scene" => {
                let sdk = messages::SceneUpdate::get_schema().expect("sdk schema");
                assert_eq!(
                    (schema.name.as_str(), schema.encoding.as_str()),
                    ("foxglove.SceneUpdate", "protobuf")
                );
                assert_eq!(schema.data.as_ref(), sdk.data.as_ref());
                assert_eq!(message.channel.message_encoding, "protobuf");
                let update = messages::SceneUpdate::decode(message.data.as_ref()).expect("decode");
                let tick = common::pattern::tick_record(scenes);
                assert_eq!(
                    message.log_time,
                    tick.timing.deadline_ns.saturating_add_signed(offset)
                );
                let want = standstill_log::bicycle_scene(
                    &common::pattern::scene(),
                    tick.controller.state[0],
                    tick.controller.state[2],
                    message.log_time,
                );
                assert_eq!(update, want);
                scenes += 1;
            }
            "/log" => {
                assert_eq!(
                    (schema.name.as_str(), schema.encoding.as_str()),
                    ("foxglove.Log", "protobuf")
                );
                let line = messages::Log::decode(message.data.as_ref()).expect("decode");
                let stamp = line.timestamp.expect("stamped").total_nanos();
                assert_eq!(stamp, message.log_time);
                lines.push(line.message);
            }
            _ => {}
        }
    }
    assert_eq!(scenes, 30);
    let kinds: Vec<String> = common::pattern::events(30)
        .iter()
        .map(|(_, kind, detail)| format!("{kind}: {detail}"))
        .collect();
    assert_eq!(lines, kinds);
    std::fs::remove_dir_all(&dir).ok();
}
