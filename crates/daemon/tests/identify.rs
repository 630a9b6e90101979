//! `standstilld identify` on logs of simulated rides: a bicycle off the preset gives a
//! preset file that `check` accepts, and a still ride exits 6 with what to do; a demo's
//! log is fitted back to its preset, and a demo of a bicycle apart from its preset
//! (`demo --plant`) to that bicycle.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use common::{BIN, run_demo, scratch_dir};

use nalgebra::{SMatrix, SVector, Vector1, Vector5};
use standstill_control::digital::digital_lqr;
use standstill_dynamics::{BikeParams, LateralBike, Preset, WithMotor, builtin_preset};
use standstill_identify::{COMBINATIONS, Physical, RidePlan, simulate_ride, write_ride_log};

/// The preset's own DLQR gain, as the daemon would run it on the preset's bicycle.
fn gain(preset: &Preset) -> [f64; 5] {
    let BikeParams::Lateral(bike) = preset.bike else {
        panic!("lateral")
    };
    let model = WithMotor::new(LateralBike::new(bike), preset.motor);
    let dlqr = preset.dlqr.as_ref().expect("[dlqr]");
    let q = SMatrix::<f64, 5, 5>::from_diagonal(&SVector::from_column_slice(&dlqr.q_diag));
    let r = SMatrix::<f64, 1, 1>::new(dlqr.r);
    let k = digital_lqr(
        &model,
        &Vector5::zeros(),
        &Vector1::new(0.0),
        dlqr.dt_s,
        &q,
        &r,
    )
    .expect("dlqr")
    .k;
    std::array::from_fn(|i| k[(0, i)])
}

fn ride_log(dir: &Path, truth: &Preset, gain_of: &Preset, plan: &RidePlan) -> PathBuf {
    let ride = simulate_ride(truth, &gain(gain_of), plan).expect("ride");
    let path = dir.join("ride.mcap");
    write_ride_log(&ride, &path, plan.counts_per_rev, 1_000_000_000).expect("log");
    path
}

/// `standstilld identify ARGS -o OUT LOG`.
fn identify(args: &[&str], out: &Path, log: &Path) -> Output {
    Command::new(BIN)
        .arg("identify")
        .args(args)
        .arg("-o")
        .arg(out)
        .arg(log)
        .output()
        .expect("identify")
}

/// [`identify`] with `--json`, which must succeed: its report.
fn fitted(args: &[&str], out: &Path, log: &Path) -> serde_json::Value {
    let output = identify(&[args, &["--json"]].concat(), out, log);
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    serde_json::from_str(&stdout).expect("one JSON object")
}

/// Held by each test that runs a demo: two demos at once (four processes on a CI
/// machine's two cores) log a ride with late ticks, and the fit of it moves.
static ONE_DEMO_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// How far a combination fitted from a demo's log may be from the truth, relative:
/// 5 %, and its own interval's relative width more. The two processes' timing (the
/// sensors' delay, the stamps' jitter, when a command lands) is not in the fitted
/// model, and moves the least determined combinations by about their width from one
/// run to the next: the coupling came out 6.5 % off once on a loaded machine (its
/// interval 3-4 % wide), 1-2 % in other runs.
fn timing_tolerance(reported: &serde_json::Value) -> f64 {
    0.05 + reported["relative_width"].as_f64().unwrap_or(0.0)
}

/// The report's entry for the combination `name`.
fn reported<'a>(report: &'a serde_json::Value, name: &str) -> &'a serde_json::Value {
    report["identification"]["combinations"]
        .as_array()
        .expect("combinations")
        .iter()
        .find(|r| r["name"] == name)
        .unwrap_or_else(|| panic!("{name} reported"))
}

#[test]
fn a_ride_off_the_preset_gives_a_preset_that_check_accepts() {
    let dir = scratch_dir("fit");
    let nominal = builtin_preset("small-bike-lateral").expect("preset");
    let mut truth = nominal.clone();
    let BikeParams::Lateral(b) = &mut truth.bike else {
        panic!("lateral")
    };
    b.bike_com_height_m *= 0.9;
    b.pendulum_mass_kg *= 0.88;
    truth.motor.resistance_ohm *= 1.12;
    let plan = RidePlan {
        duration_s: 16.0,
        push_deg_s: 6.0,
        ..RidePlan::default()
    };
    let log = ride_log(&dir, &truth, &nominal, &plan);
    let out = dir.join("bike.toml");
    let given = ["--preset", "small-bike-lateral", "--imu-height-m", "0.5"];
    let report = fitted(&given, &out, &log);
    reported(&report, "unstable_pole_locked_1_s");
    // The file is a preset the configuration can name, and `check` accepts it.
    let config = dir.join("standstilld.toml");
    std::fs::write(&config, "preset = \"bike.toml\"\n").expect("config");
    let check = Command::new(BIN)
        .args(["check", "--config"])
        .arg(&config)
        .output()
        .expect("check");
    assert!(
        check.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&check.stdout),
        String::from_utf8_lossy(&check.stderr)
    );
    // Never over a file.
    let again = identify(&given, &out, &log);
    assert_eq!(again.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&again.stderr).contains("exists"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_still_ride_exits_6_saying_to_push() {
    let dir = scratch_dir("still");
    let nominal = builtin_preset("small-bike-lateral").expect("preset");
    let plan = RidePlan {
        duration_s: 4.0,
        push_deg_s: 0.0,
        ..RidePlan::default()
    };
    let log = ride_log(&dir, &nominal, &nominal, &plan);
    let output = identify(
        &["--preset", "small-bike-lateral", "--imu-height-m", "0.5"],
        &dir.join("bike.toml"),
        &log,
    );
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(6), "{stderr}");
    assert!(
        stderr.contains("do not excite") && stderr.contains("push"),
        "{stderr}"
    );
    assert!(!dir.join("bike.toml").exists());
    // A log without a height and no configuration recorded: the option is named.
    let output = identify(
        &["--preset", "small-bike-lateral"],
        &dir.join("bike.toml"),
        &log,
    );
    assert_eq!(output.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&output.stderr).contains("imu_height_m"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// The real chain: `standstilld demo`'s log (the simulated driver's raw samples through
/// its sensor chain, the daemon's commands, its start-up event) read with the preset
/// and the IMU height the log records. The demo's bicycle is its preset, so the fit
/// must land on the preset's own combinations: within 5 % and the interval's own width
/// ([`timing_tolerance`]), not within the intervals: the simulated driver's sensor
/// delay and stamp jitter are not in the fitted model.
#[test]
fn a_demo_log_is_fitted_with_the_preset_and_height_it_records() {
    let _one = ONE_DEMO_AT_A_TIME
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let dir = scratch_dir("identify-demo");
    let log = dir.join("demo.mcap");
    let (output, summary) = run_demo(&log, &["--duration", "10", "--kick", "10"]);
    assert!(output.status.success(), "{summary}");
    let out = dir.join("bike.toml");
    let report = fitted(&[], &out, &log);
    assert_eq!(report["start"], "small-bike-lateral");
    let truth =
        Physical::of(&builtin_preset("small-bike-lateral").expect("preset")).expect("lateral");
    for c in COMBINATIONS {
        let reported = reported(&report, c.name);
        let value = reported["value"].as_f64().expect("value");
        let true_value = (c.value)(&truth);
        let tolerance = timing_tolerance(reported);
        assert!(
            (value / true_value - 1.0).abs() < tolerance,
            "{}: {value} against the demo's own {true_value} (tolerance {tolerance})",
            c.name
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The whole chain on a bicycle that is not its preset: `standstilld demo --plant` (the
/// simulated driver's bicycle 10-15 % off `small-bike-lateral` in four parameters, the
/// daemon balancing it with the preset's gains) and `standstilld identify` on its log,
/// from the preset. Every combination comes back within 5 % of the *plant's* value (and
/// its interval's width, [`timing_tolerance`]); those the plant changed by more than 3 % are told
/// apart from the preset's (closer to the plant's than to the preset's). Not that each
/// true value is inside its 95 % interval: the simulated driver's sensor delay and stamp
/// jitter are not in the fitted model, and one or two of the ten fall just outside
/// (the identify crate's own coverage test is on rides without them), nor the
/// intervals' widths, which a loaded machine's log (ticks late, samples dropped)
/// widens beyond the 5 % of the crate's own test.
#[test]
fn a_demo_of_a_bicycle_off_its_preset_is_fitted_back_to_that_bicycle() {
    let _one = ONE_DEMO_AT_A_TIME
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let dir = scratch_dir("identify-plant");
    let plant = dir.join("plant.toml");
    let preset = builtin_preset("small-bike-lateral").expect("preset");
    let mut true_preset = preset.clone();
    let BikeParams::Lateral(b) = &mut true_preset.bike else {
        panic!("lateral")
    };
    b.bike_mass_kg *= 0.9;
    b.bike_roll_inertia_kg_m2 *= 1.15;
    true_preset.motor.torque_constant_nm_per_a *= 1.1;
    true_preset.motor.resistance_ohm *= 1.1;
    std::fs::write(
        &plant,
        format!(
            "bike = {{ bike_mass_kg = {}, bike_roll_inertia_kg_m2 = {} }}\nmotor = {{ torque_constant_nm_per_a = {}, resistance_ohm = {} }}\n",
            b.bike_mass_kg,
            b.bike_roll_inertia_kg_m2,
            true_preset.motor.torque_constant_nm_per_a,
            true_preset.motor.resistance_ohm
        ),
    )
    .expect("plant");
    let log = dir.join("demo.mcap");
    let plant_arg = plant.display().to_string();
    let (output, summary) = run_demo(
        &log,
        &["--duration", "12", "--kick", "10", "--plant", &plant_arg],
    );
    assert!(output.status.success(), "{summary}");
    let report = fitted(&[], &dir.join("bike.toml"), &log);
    let truth = Physical::of(&true_preset).expect("lateral");
    let start = Physical::of(&preset).expect("lateral");
    for c in COMBINATIONS {
        let reported = reported(&report, c.name);
        let value = reported["value"].as_f64().expect("value");
        let interval = &reported["interval"];
        let (lo, hi) = (
            interval[0].as_f64().expect("an interval"),
            interval[1].as_f64().expect("an interval"),
        );
        let (true_value, start_value) = ((c.value)(&truth), (c.value)(&start));
        eprintln!(
            "{}: fitted {value:.6} in [{lo:.6}, {hi:.6}], the plant's {true_value:.6}, the preset's {start_value:.6}",
            c.name
        );
        let tolerance = timing_tolerance(reported);
        assert!(
            (value / true_value - 1.0).abs() < tolerance,
            "{}: {value} against the plant's {true_value} (tolerance {tolerance})",
            c.name
        );
        if (true_value / start_value - 1.0).abs() > 0.03 {
            assert!(
                (value - true_value).abs() < (value - start_value).abs(),
                "{}: {value} is nearer the preset's {start_value} than the plant's {true_value}",
                c.name
            );
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
