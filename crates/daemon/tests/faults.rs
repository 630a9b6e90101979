//! Every fault the simulator injects moves the daemon to its safe state in the tick
//! the fault becomes visible in the samples, logged with its reason. The oracle for
//! "the tick it becomes visible" is computed here from the logged samples and the
//! configured limits, independently of the controller's code. The demo runs on raw
//! sensors (the dropout and the exit, and the raw NaN and stuck IMU) and on the exact
//! state (`--ideal`: the NaN, frozen and roll-limit checks of the step itself).

mod common;

use common::*;
use standstill_controller::config::LimitsConfig;
use standstill_log::read_log;

fn demo_with_fault(name: &str, fault: &str) -> standstill_log::LogContents {
    demo_with_fault_in(name, fault, &[])
}

fn ideal_demo_with_fault(name: &str, fault: &str) -> standstill_log::LogContents {
    demo_with_fault_in(name, fault, &["--ideal"])
}

fn demo_with_fault_in(name: &str, fault: &str, extra: &[&str]) -> standstill_log::LogContents {
    let dir = scratch_dir(name);
    let log_path = dir.join("fault.mcap");
    let mut args = vec!["--duration", "3", "--fault", fault];
    args.extend_from_slice(extra);
    let (output, summary) = run_demo(&log_path, &args);
    // The bicycle is not balanced after a fault that put the daemon in its safe state:
    // exit status 3, and the summary lists the fault.
    assert_eq!(output.status.code(), Some(3), "{summary}");
    assert_eq!(summary["balanced"], false);
    let kinds: Vec<&str> = summary["faults"]
        .as_array()
        .map(|a| a.iter().filter_map(|f| f["kind"].as_str()).collect())
        .unwrap_or_default();
    let injected = fault.split('@').next().unwrap_or("");
    assert!(kinds.contains(&injected), "{summary}");
    let log = read_log(&log_path).expect("the log reads back");
    let _ = std::fs::remove_dir_all(&dir);
    log
}

/// The first tick whose sample, by its own stamp, is older than `max_sample_age_ms` at
/// the tick's time.
fn first_stale_tick(log: &standstill_log::LogContents) -> usize {
    let limit_ns = (LimitsConfig::default().max_sample_age_ms * 1e6).round() as u64;
    let measured = ints(channel(log, "/sensor"), "stamp_ns");
    let now = tick_times_ns(log);
    let seq = ints(channel(log, "/sensor"), "seq");
    (0..now.len())
        .find(|&i| seq[i] != 0 && now[i].saturating_sub(measured[i]) > limit_ns)
        .expect("the samples never went stale")
}

#[test]
fn a_sensor_dropout_goes_safe_when_the_samples_are_stale() {
    let log = demo_with_fault("dropout", "dropout@1.0:0.5");
    assert_safe_at(&log, first_stale_tick(&log), "stale_sample");
}

#[test]
fn the_driver_exiting_goes_safe_when_the_samples_are_stale() {
    let log = demo_with_fault("exit", "exit@1.0");
    let index = first_stale_tick(&log);
    assert_safe_at(&log, index, "stale_sample");
    // And it stays safe: nothing new arrives after the driver is gone.
    assert!(modes(&log)[index..].iter().all(|&m| m == 2));
}

#[test]
fn a_nan_sample_goes_safe_in_its_own_tick() {
    let log = ideal_demo_with_fault("nan", "nan@1.0");
    let rate = floats(channel(&log, "/sensor"), "roll_rate_rad_s");
    let index = rate
        .iter()
        .position(|r| r.is_nan())
        .expect("the loop saw the NaN");
    assert_safe_at(&log, index, "non_finite");
}

#[test]
fn a_frozen_sensor_goes_safe_after_the_tolerated_repeats() {
    let log = ideal_demo_with_fault("freeze", "freeze@1.0:1.0");
    let limit = LimitsConfig::default().frozen_ticks;
    let s = samples(&log);
    let values = |i: usize| {
        [
            s[i].roll_rad.to_bits(),
            s[i].roll_rate_rad_s.to_bits(),
            s[i].pendulum_angle_rad.to_bits(),
            s[i].pendulum_rate_rad_s.to_bits(),
            s[i].motor_current_a.to_bits(),
        ]
    };
    // New sequence numbers with values identical to the previous new sample's, counted
    // from the first balancing tick (held still before the release, the simulated
    // bicycle repeats its values, and the controller does not count those).
    let first_balancing = modes(&log).iter().position(|&m| m == 1).expect("balancing");
    let mut repeats = 0;
    let mut index = None;
    for i in first_balancing + 1..s.len() {
        if s[i].seq != s[i - 1].seq {
            repeats = if values(i) == values(i - 1) {
                repeats + 1
            } else {
                0
            };
        }
        if repeats > limit {
            index = Some(i);
            break;
        }
    }
    let index = index.expect("the loop saw the frozen values");
    assert_safe_at(&log, index, "frozen_sensor");
}

#[test]
fn a_push_beyond_recovery_goes_safe_at_the_roll_limit() {
    let log = ideal_demo_with_fault("kick", "kick@1.0:200");
    let limit_rad = LimitsConfig::default().max_roll_deg.to_radians();
    let roll = floats(channel(&log, "/sensor"), "roll_rad");
    let index = roll
        .iter()
        .position(|r| r.abs() > limit_rad)
        .expect("the push tipped the bicycle past the limit");
    assert_safe_at(&log, index, "roll_limit");
}

/// The tick (its index in the log) that took the raw sample at `sample` of
/// `/raw_samples`: the one at the same log time.
fn tick_of_raw_sample(log: &standstill_log::LogContents, sample: usize) -> usize {
    let at = channel(log, "/raw_samples").log_time_ns[sample];
    channel(log, "/timing")
        .log_time_ns
        .iter()
        .position(|&t| t == at)
        .expect("the sample's tick is logged")
}

#[test]
fn a_nan_from_the_imu_goes_safe_in_its_own_tick() {
    let log = demo_with_fault("raw-nan", "nan@1.0");
    // Every raw sample the estimator was given, in its tick (a loaded machine's late
    // tick takes more than ten, and the newest of them may be past the NaN).
    let gyro = floats(channel(&log, "/raw_samples"), "gyro_x_rad_s");
    let sample = gyro
        .iter()
        .position(|r| r.is_nan())
        .expect("the loop saw the NaN");
    assert_safe_at(&log, tick_of_raw_sample(&log, sample), "raw_non_finite");
}

#[test]
fn a_stuck_imu_goes_safe_after_the_tolerated_repeats() {
    // Once the push has settled: frozen readings of a bicycle in full recovery would
    // also make the estimator's innovation diverge within a tick or two, and the test
    // is of the stuck check. The oracle counts the repeats on every raw sample the
    // estimator was given (`/raw_samples`), and finds the tick that took the one that
    // made the count.
    let log = demo_with_fault("raw-freeze", "freeze@2.5:0.4");
    let limit = standstill_controller::config::SensorsConfig::default().imu_stuck_samples;
    let raw = channel(&log, "/raw_samples");
    let imu: Vec<[u64; 6]> = (0..raw.len())
        .map(|i| {
            [
                "gyro_x_rad_s",
                "gyro_y_rad_s",
                "gyro_z_rad_s",
                "accel_x_m_s2",
                "accel_y_m_s2",
                "accel_z_m_s2",
            ]
            .map(|f| floats(raw, f)[i].to_bits())
        })
        .collect();
    let seq = ints(raw, "seq");
    // New raw samples whose six IMU readings equal the previous new sample's: the IMU
    // is stuck once `limit` samples in a row read the same (`limit - 1` repeats).
    let mut repeats = 0;
    let mut index = None;
    for i in 1..imu.len() {
        if seq[i] != seq[i - 1] {
            repeats = if imu[i] == imu[i - 1] { repeats + 1 } else { 0 };
        }
        if repeats + 1 >= limit {
            index = Some(i);
            break;
        }
    }
    let index = tick_of_raw_sample(&log, index.expect("the loop saw the stuck IMU"));
    // The balancing bicycle's rates move by several standard deviations of the gyro's
    // noise a tick, so frozen readings make the innovation diverge first (within two
    // ticks, measured): the safe state starts no later than the stuck check's tick, for
    // one of the two reasons, and the stuck check itself fires in exactly its tick
    // (the latched state names the new kind of condition).
    let ticks = ints(channel(&log, "/controller"), "tick");
    let first_safe = modes(&log).iter().position(|&m| m == 2).expect("went safe");
    assert!(
        first_safe <= index,
        "safe at {first_safe}, stuck at {index}"
    );
    assert_eq!(modes(&log)[first_safe - 1], 1, "balancing before the fault");
    let events = mode_events(&log);
    let first = events
        .iter()
        .find(|e| e["to"] == "safe")
        .expect("a safe event");
    assert!(
        ["imu_stuck", "estimator_diverged"].contains(&first["reason_kind"].as_str().unwrap_or("")),
        "{first}"
    );
    let stuck = events
        .iter()
        .find(|e| e["reason_kind"] == "imu_stuck")
        .unwrap_or_else(|| panic!("no imu_stuck event in {events:?}"));
    assert_eq!(stuck["tick"].as_u64(), Some(ticks[index]), "{stuck}");
    let command = channel(&log, "/command");
    assert!(
        floats(command, "voltage_v")[first_safe..]
            .iter()
            .all(|&v| v == 0.0)
    );
}

#[test]
fn a_push_within_reach_is_recovered_without_a_safe_transition() {
    let dir = scratch_dir("small-kick");
    let log_path = dir.join("kick.mcap");
    // On the exact state: the test reads the push off the logged roll rate, and on raw
    // sensors the estimate's tick-to-tick noise (about 0.5 deg/s) would hide the
    // comparison it makes.
    let (output, summary) = run_demo(
        &log_path,
        &["--duration", "4", "--fault", "kick@1.0:5", "--ideal"],
    );
    assert!(output.status.success(), "{summary}");
    assert_eq!(summary["balanced"], true, "{summary}");
    let log = read_log(&log_path).expect("the log reads back");
    assert!(mode_events(&log).iter().all(|e| e["to"] != "safe"));
    // The push shows in the logged roll rate: around t = 1 s after the release (about
    // 100 ticks after balancing starts) one tick-to-tick jump of about 5 deg/s, far
    // larger than any jump once the bicycle has settled again.
    let rate = floats(channel(&log, "/sensor"), "roll_rate_rad_s");
    let start = modes(&log).iter().position(|&m| m == 1).expect("balancing");
    let largest_jump = |from: usize, to: usize| {
        rate[from..to]
            .windows(2)
            .map(|w| (w[1] - w[0]).abs().to_degrees())
            .fold(0.0, f64::max)
    };
    let at_kick = largest_jump(start + 50, start + 150);
    let settled = largest_jump(start + 300, rate.len());
    assert!(at_kick > 4.0, "largest jump near the kick {at_kick} deg/s");
    assert!(
        at_kick > 10.0 * settled,
        "kick {at_kick}, settled {settled} deg/s"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
