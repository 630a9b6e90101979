//! Every fault the simulator injects moves the daemon to its safe state in the tick
//! the fault becomes visible in the samples, logged with its reason. The oracle for
//! "the tick it becomes visible" is computed here from the logged samples and the
//! configured limits, independently of the controller's code.

mod common;

use common::*;
use standstill_controller::config::LimitsConfig;
use standstill_log::read_log;

fn demo_with_fault(name: &str, fault: &str) -> standstill_log::LogContents {
    let dir = scratch_dir(name);
    let log_path = dir.join("fault.mcap");
    let (output, summary) = run_demo(&log_path, &["--duration", "3", "--fault", fault]);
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
/// the tick's time (the command's stamp).
fn first_stale_tick(log: &standstill_log::LogContents) -> usize {
    let limit_ns = (LimitsConfig::default().max_sample_age_ms * 1e6).round() as u64;
    let measured = ints(channel(log, "/sensor"), "stamp_ns");
    let now = ints(channel(log, "/command"), "stamp_ns");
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
    let log = demo_with_fault("nan", "nan@1.0");
    let rate = floats(channel(&log, "/sensor"), "roll_rate_rad_s");
    let index = rate
        .iter()
        .position(|r| r.is_nan())
        .expect("the loop saw the NaN");
    assert_safe_at(&log, index, "non_finite");
}

#[test]
fn a_frozen_sensor_goes_safe_after_the_tolerated_repeats() {
    let log = demo_with_fault("freeze", "freeze@1.0:1.0");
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
    let log = demo_with_fault("kick", "kick@1.0:200");
    let limit_rad = LimitsConfig::default().max_roll_deg.to_radians();
    let roll = floats(channel(&log, "/sensor"), "roll_rad");
    let index = roll
        .iter()
        .position(|r| r.abs() > limit_rad)
        .expect("the push tipped the bicycle past the limit");
    assert_safe_at(&log, index, "roll_limit");
}

#[test]
fn a_push_within_reach_is_recovered_without_a_safe_transition() {
    let dir = scratch_dir("small-kick");
    let log_path = dir.join("kick.mcap");
    let (output, summary) = run_demo(&log_path, &["--duration", "4", "--fault", "kick@1.0:5"]);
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
