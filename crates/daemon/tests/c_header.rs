//! `include/standstill_ipc.h` matches the Rust contract: a C program compiled with the
//! system's C compiler prints every size, alignment, offset and constant of the header,
//! and each is compared with Rust's `size_of`/`align_of`/`offset_of!` and constants.

use std::collections::BTreeMap;
use std::mem::{align_of, offset_of, size_of};
use std::process::Command;

use standstill_controller::contract::*;
use standstill_daemon::ipc::{COMMAND, RAW, SENSOR, SUBSCRIBER_BUFFER_SIZE};

const PROGRAM: &str = r#"
#include <stddef.h>
#include <stdio.h>
#include "standstill_ipc.h"
#define FIELD(T, f) printf(#T "." #f " %zu\n", offsetof(T, f))
int main(void) {
    printf("sensor.size %zu\n", sizeof(StandstillSensorSample));
    printf("sensor.align %zu\n", _Alignof(StandstillSensorSample));
    FIELD(StandstillSensorSample, seq);
    FIELD(StandstillSensorSample, stamp_ns);
    FIELD(StandstillSensorSample, roll_rad);
    FIELD(StandstillSensorSample, roll_rate_rad_s);
    FIELD(StandstillSensorSample, pendulum_angle_rad);
    FIELD(StandstillSensorSample, pendulum_rate_rad_s);
    FIELD(StandstillSensorSample, motor_current_a);
    FIELD(StandstillSensorSample, status_flags);
    FIELD(StandstillSensorSample, reserved);
    printf("command.size %zu\n", sizeof(StandstillMotorCommand));
    printf("command.align %zu\n", _Alignof(StandstillMotorCommand));
    FIELD(StandstillMotorCommand, seq);
    FIELD(StandstillMotorCommand, stamp_ns);
    FIELD(StandstillMotorCommand, valid_until_ns);
    FIELD(StandstillMotorCommand, voltage_v);
    FIELD(StandstillMotorCommand, mode);
    FIELD(StandstillMotorCommand, reserved);
    printf("raw.size %zu\n", sizeof(StandstillRawSensorSample));
    printf("raw.align %zu\n", _Alignof(StandstillRawSensorSample));
    FIELD(StandstillRawSensorSample, seq);
    FIELD(StandstillRawSensorSample, stamp_ns);
    FIELD(StandstillRawSensorSample, imu_stamp_ns);
    FIELD(StandstillRawSensorSample, gyro_rad_s);
    FIELD(StandstillRawSensorSample, accel_m_s2);
    FIELD(StandstillRawSensorSample, motor_current_a);
    FIELD(StandstillRawSensorSample, encoder_count);
    FIELD(StandstillRawSensorSample, encoder_counts_per_rev);
    FIELD(StandstillRawSensorSample, status_flags);
    FIELD(StandstillRawSensorSample, raw_flags);
    FIELD(StandstillRawSensorSample, reserved);
    printf("flag.raw_current %u\n", STANDSTILL_RAW_CURRENT_MEASURED);
    printf("name.raw %s\n", STANDSTILL_RAW_SENSOR_SAMPLE_TYPE_NAME);
    printf("suffix.raw %s\n", STANDSTILL_RAW_SERVICE_SUFFIX);
    printf("flag.sensor_fault %u\n", STANDSTILL_STATUS_SENSOR_FAULT);
    printf("flag.motor_fault %u\n", STANDSTILL_STATUS_MOTOR_FAULT);
    printf("flag.simulated %u\n", STANDSTILL_STATUS_SIMULATED);
    printf("flag.dead_man %u\n", STANDSTILL_STATUS_DEAD_MAN_ACTIVE);
    printf("flag.arm_switch %u\n", STANDSTILL_STATUS_ARM_SWITCH);
    printf("mode.off %u\n", STANDSTILL_COMMAND_MODE_OFF);
    printf("mode.voltage %u\n", STANDSTILL_COMMAND_MODE_VOLTAGE);
    printf("buffer %d\n", STANDSTILL_SUBSCRIBER_BUFFER_SIZE);
    printf("name.sensor %s\n", STANDSTILL_SENSOR_SAMPLE_TYPE_NAME);
    printf("name.command %s\n", STANDSTILL_MOTOR_COMMAND_TYPE_NAME);
    printf("suffix.sensor %s\n", STANDSTILL_SENSOR_SERVICE_SUFFIX);
    printf("suffix.command %s\n", STANDSTILL_COMMAND_SERVICE_SUFFIX);
    return 0;
}
"#;

fn c_layout() -> BTreeMap<String, String> {
    let include = concat!(env!("CARGO_MANIFEST_DIR"), "/../../include");
    let dir = std::env::temp_dir().join(format!("standstill-c-header-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let source = dir.join("layout.c");
    let binary = dir.join("layout");
    std::fs::write(&source, PROGRAM).expect("write the C program");
    let compiler = std::env::var("CC").unwrap_or_else(|_| "cc".to_owned());
    let status = Command::new(&compiler)
        .args(["-std=c11", "-Wall", "-Werror", "-I", include, "-o"])
        .arg(&binary)
        .arg(&source)
        .status()
        .expect("a C compiler (`cc`) is needed for this test");
    assert!(status.success(), "the header does not compile");
    let output = Command::new(&binary).output().expect("run the C program");
    let _ = std::fs::remove_dir_all(&dir);
    String::from_utf8_lossy(&output.stdout)
        .lines()
        .filter_map(|l| l.split_once(' '))
        .map(|(k, v)| (k.to_owned(), v.to_owned()))
        .collect()
}

#[test]
fn the_c_header_matches_the_rust_layout() {
    let c = c_layout();
    let n = |v: usize| v.to_string();
    let expected: Vec<(&str, String)> = vec![
        ("sensor.size", n(size_of::<SensorSample>())),
        ("sensor.align", n(align_of::<SensorSample>())),
        (
            "StandstillSensorSample.seq",
            n(offset_of!(SensorSample, seq)),
        ),
        (
            "StandstillSensorSample.stamp_ns",
            n(offset_of!(SensorSample, stamp_ns)),
        ),
        (
            "StandstillSensorSample.roll_rad",
            n(offset_of!(SensorSample, roll_rad)),
        ),
        (
            "StandstillSensorSample.roll_rate_rad_s",
            n(offset_of!(SensorSample, roll_rate_rad_s)),
        ),
        (
            "StandstillSensorSample.pendulum_angle_rad",
            n(offset_of!(SensorSample, pendulum_angle_rad)),
        ),
        (
            "StandstillSensorSample.pendulum_rate_rad_s",
            n(offset_of!(SensorSample, pendulum_rate_rad_s)),
        ),
        (
            "StandstillSensorSample.motor_current_a",
            n(offset_of!(SensorSample, motor_current_a)),
        ),
        (
            "StandstillSensorSample.status_flags",
            n(offset_of!(SensorSample, status_flags)),
        ),
        (
            "StandstillSensorSample.reserved",
            n(offset_of!(SensorSample, reserved)),
        ),
        ("command.size", n(size_of::<MotorCommand>())),
        ("command.align", n(align_of::<MotorCommand>())),
        (
            "StandstillMotorCommand.seq",
            n(offset_of!(MotorCommand, seq)),
        ),
        (
            "StandstillMotorCommand.stamp_ns",
            n(offset_of!(MotorCommand, stamp_ns)),
        ),
        (
            "StandstillMotorCommand.valid_until_ns",
            n(offset_of!(MotorCommand, valid_until_ns)),
        ),
        (
            "StandstillMotorCommand.voltage_v",
            n(offset_of!(MotorCommand, voltage_v)),
        ),
        (
            "StandstillMotorCommand.mode",
            n(offset_of!(MotorCommand, mode)),
        ),
        (
            "StandstillMotorCommand.reserved",
            n(offset_of!(MotorCommand, reserved)),
        ),
        ("raw.size", n(size_of::<RawSensorSample>())),
        ("raw.align", n(align_of::<RawSensorSample>())),
        (
            "StandstillRawSensorSample.seq",
            n(offset_of!(RawSensorSample, seq)),
        ),
        (
            "StandstillRawSensorSample.stamp_ns",
            n(offset_of!(RawSensorSample, stamp_ns)),
        ),
        (
            "StandstillRawSensorSample.imu_stamp_ns",
            n(offset_of!(RawSensorSample, imu_stamp_ns)),
        ),
        (
            "StandstillRawSensorSample.gyro_rad_s",
            n(offset_of!(RawSensorSample, gyro_rad_s)),
        ),
        (
            "StandstillRawSensorSample.accel_m_s2",
            n(offset_of!(RawSensorSample, accel_m_s2)),
        ),
        (
            "StandstillRawSensorSample.motor_current_a",
            n(offset_of!(RawSensorSample, motor_current_a)),
        ),
        (
            "StandstillRawSensorSample.encoder_count",
            n(offset_of!(RawSensorSample, encoder_count)),
        ),
        (
            "StandstillRawSensorSample.encoder_counts_per_rev",
            n(offset_of!(RawSensorSample, encoder_counts_per_rev)),
        ),
        (
            "StandstillRawSensorSample.status_flags",
            n(offset_of!(RawSensorSample, status_flags)),
        ),
        (
            "StandstillRawSensorSample.raw_flags",
            n(offset_of!(RawSensorSample, raw_flags)),
        ),
        (
            "StandstillRawSensorSample.reserved",
            n(offset_of!(RawSensorSample, reserved)),
        ),
        ("flag.raw_current", RAW_CURRENT_MEASURED.to_string()),
        ("suffix.raw", RAW.service_name("").to_string()),
        ("flag.sensor_fault", STATUS_SENSOR_FAULT.to_string()),
        ("flag.motor_fault", STATUS_MOTOR_FAULT.to_string()),
        ("flag.simulated", STATUS_SIMULATED.to_string()),
        ("flag.dead_man", STATUS_DEAD_MAN_ACTIVE.to_string()),
        ("flag.arm_switch", STATUS_ARM_SWITCH.to_string()),
        ("mode.off", COMMAND_MODE_OFF.to_string()),
        ("mode.voltage", COMMAND_MODE_VOLTAGE.to_string()),
        ("buffer", SUBSCRIBER_BUFFER_SIZE.to_string()),
        ("suffix.sensor", SENSOR.service_name("").to_string()),
        ("suffix.command", COMMAND.service_name("").to_string()),
    ];
    for (key, rust) in &expected {
        assert_eq!(
            c.get(*key),
            Some(rust),
            "{key}: C says {:?}, Rust {rust}",
            c.get(*key)
        );
    }
    // The type names iceoryx2 checks when a C driver opens the services.
    use iceoryx2::prelude::ZeroCopySend;
    // SAFETY: reading the type names only.
    let names = unsafe {
        (
            SensorSample::type_name(),
            MotorCommand::type_name(),
            RawSensorSample::type_name(),
        )
    };
    assert_eq!(c.get("name.sensor").map(String::as_str), Some(names.0));
    assert_eq!(c.get("name.command").map(String::as_str), Some(names.1));
    assert_eq!(c.get("name.raw").map(String::as_str), Some(names.2));
}
