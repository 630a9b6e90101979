//! `include/standstill_driver.h` (and the operator records of `standstill_ipc.h`)
//! match the Rust definitions: a C program compiled with the system's compiler prints
//! every size, alignment, field offset and constant, each compared with Rust's.

use std::collections::BTreeMap;
use std::mem::{align_of, offset_of, size_of};
use std::process::Command;

use standstill_driver::contract::{ARM_ACTION_ARM, ARM_ACTION_DISARM, ArmRequest, DaemonStatus};
use standstill_driver::*;

/// For each (Rust type, C type, fields): the C lines that print the layout, and the
/// values Rust expects for them.
macro_rules! layouts {
    ($( $rust:ty => $c:literal { $($field:ident),* $(,)? } )*) => {{
        let mut c = String::new();
        let mut expected: Vec<(String, usize)> = Vec::new();
        $(
            c.push_str(&format!("printf(\"{0}.size %zu\\n\", sizeof({0}));\n", $c));
            c.push_str(&format!("printf(\"{0}.align %zu\\n\", _Alignof({0}));\n", $c));
            expected.push((format!("{}.size", $c), size_of::<$rust>()));
            expected.push((format!("{}.align", $c), align_of::<$rust>()));
            $(
                c.push_str(&format!(
                    "printf(\"{0}.{1} %zu\\n\", offsetof({0}, {1}));\n",
                    $c,
                    stringify!($field)
                ));
                expected.push((format!("{}.{}", $c, stringify!($field)), offset_of!($rust, $field)));
            )*
        )*
        (c, expected)
    }};
}

/// The C lines that print integer constants, and Rust's values.
macro_rules! constants {
    ($( $name:ident ),* $(,)?) => {{
        let mut c = String::new();
        let mut expected: Vec<(String, i64)> = Vec::new();
        $(
            c.push_str(&format!(
                "printf(\"{0} %lld\\n\", (long long)({0}));\n",
                stringify!($name)
            ));
            expected.push((stringify!($name).to_owned(), i64::from($name)));
        )*
        (c, expected)
    }};
}

/// Compiles and runs `body` inside `main` with both headers included; its output as
/// name-value pairs.
fn run_c(body: &str) -> BTreeMap<String, String> {
    let include = concat!(env!("CARGO_MANIFEST_DIR"), "/../../include");
    let dir = std::env::temp_dir().join(format!("standstill-driver-h-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let source = dir.join("layout.c");
    let binary = dir.join("layout");
    let program = format!(
        "#include <stddef.h>\n#include <stdio.h>\n#include \"standstill_driver.h\"\nint main(void) {{\n{body}return 0;\n}}\n"
    );
    std::fs::write(&source, program).expect("write the C program");
    let compiler = std::env::var("CC").unwrap_or_else(|_| "cc".to_owned());
    let status = Command::new(&compiler)
        .args([
            "-std=c11", "-Wall", "-Wextra", "-Werror", "-I", include, "-o",
        ])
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
fn the_driver_header_matches_the_rust_definitions() {
    let (layout_c, layout_expected) = layouts! {
        StandstillDriverOptions => "StandstillDriverOptions" {
            config_path, service_prefix, runtime_dir, sample_kind, reserved,
            voltage_limit_v, dead_man_s,
        }
        StandstillActuation => "StandstillActuation" {
            voltage_v, command_seq, command_stamp_ns, valid_until_ns, events, state,
        }
        ArmRequest => "StandstillArmRequest" { id, stamp_ns, action, pid, uid, reserved }
        DaemonStatus => "StandstillDaemonStatus" {
            tick, stamp_ns, last_request_id, safe_ticks, faults, missed_ticks,
            seq_regressions, dropped_records, log_errors, log_lost, mode, reason,
            last_request_result, driver_flags, dropped_samples, gyro_bias_std_rad_s,
            current_offset_std_a, estimator_converged, reserved,
        }
    };
    let (constants_c, constants_expected) = constants!(
        STANDSTILL_OK,
        STANDSTILL_ERR_NULL,
        STANDSTILL_ERR_SETTINGS,
        STANDSTILL_ERR_UNSAFE_RUNTIME,
        STANDSTILL_ERR_ALREADY_RUNNING,
        STANDSTILL_ERR_IPC,
        STANDSTILL_ERR_WRONG_KIND,
        STANDSTILL_ERR_OS,
        STANDSTILL_ERR_PANIC,
        STANDSTILL_SAMPLES_FROM_CONFIG,
        STANDSTILL_SAMPLES_STATE,
        STANDSTILL_SAMPLES_RAW,
        STANDSTILL_EVENT_COMMAND,
        STANDSTILL_EVENT_DEAD_MAN,
        STANDSTILL_EVENT_EXPIRED,
        STANDSTILL_EVENT_DEAD_MAN_CLEARED,
        STANDSTILL_MOTOR_DEAD_MAN,
        STANDSTILL_MOTOR_EXPIRED,
        STANDSTILL_MOTOR_NO_COMMAND,
    );
    let (arm_c, arm_expected) = {
        let c = "printf(\"STANDSTILL_ARM_ACTION_ARM %lld\\n\", (long long)STANDSTILL_ARM_ACTION_ARM);\nprintf(\"STANDSTILL_ARM_ACTION_DISARM %lld\\n\", (long long)STANDSTILL_ARM_ACTION_DISARM);\n";
        (
            c.to_owned(),
            vec![
                (
                    "STANDSTILL_ARM_ACTION_ARM".to_owned(),
                    i64::from(ARM_ACTION_ARM),
                ),
                (
                    "STANDSTILL_ARM_ACTION_DISARM".to_owned(),
                    i64::from(ARM_ACTION_DISARM),
                ),
            ],
        )
    };
    let c = run_c(&format!("{layout_c}{constants_c}{arm_c}"));
    let expected: Vec<(String, String)> = layout_expected
        .into_iter()
        .map(|(k, v)| (k, v.to_string()))
        .chain(
            constants_expected
                .into_iter()
                .chain(arm_expected)
                .map(|(k, v)| (k, v.to_string())),
        )
        .collect();
    assert!(expected.len() > 50, "{} checks", expected.len());
    for (key, value) in &expected {
        assert_eq!(
            c.get(key),
            Some(value),
            "{key}: C says {:?}, Rust {value}",
            c.get(key)
        );
    }
    assert_eq!(c.len(), expected.len(), "C printed more than Rust checks");
}
