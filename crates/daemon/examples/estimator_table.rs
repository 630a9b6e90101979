//! The table of balancing on raw sensors: for each lateral preset, balancing on the
//! exact state and on the estimator at the datasheet noise and at three times it, what
//! the motor does at rest (the voltage's RMS, its peak to peak and the RMS of its change
//! from tick to tick, from 2 s after arming), the true roll at rest, the peak roll after
//! an arm at the first moment the daemon allows it, the largest recovered push, the
//! settling time of a 10 deg/s push, and the filter's consistency (mean normalized
//! innovation squared against its degrees of freedom, and the largest lag-1
//! autocorrelation of a normalized innovation).
//!
//! `cargo run --release -p standstill-daemon --example estimator_table [-- CONFIG.toml]`
//!
//! Every figure comes from the offline closed loop (`standstill_daemon::offline`): the
//! nonlinear plant, the simulated sensors, the estimator on every sample and the
//! deployed step, deterministic (seed `sim.seed`). "3x noise" multiplies the noise
//! figures of `[sensors]`, which the simulator draws from and the filter is designed
//! on.

use standstill_controller::config::SensorMode;
use standstill_daemon::config::DaemonConfig;
use standstill_daemon::offline::{
    Consistency, OfflineOptions, OfflineRun, consistency, run_offline, with_noise_scaled,
};

/// The variants of the table: (label, mode, noise factor).
const VARIANTS: [(&str, SensorMode, f64); 3] = [
    ("exact state", SensorMode::Ideal, 1.0),
    ("raw sensors, 1x noise", SensorMode::Raw, 1.0),
    ("raw sensors, 3x noise", SensorMode::Raw, 3.0),
];

const PRESETS: [&str; 2] = ["small-bike-lateral", "large-bike-lateral"];

fn run(loaded: &DaemonConfig, kick: f64, duration: f64) -> anyhow::Result<OfflineRun> {
    Ok(run_offline(
        loaded,
        &OfflineOptions {
            duration_s: duration,
            kick_deg_s: kick,
            ..OfflineOptions::default()
        },
    )?)
}

/// The largest kick (deg/s, to 0.25) the bicycle recovers from within 5 s
/// ([`OfflineRun::recovered`]), by bisection.
fn largest_recovered_kick(loaded: &DaemonConfig) -> anyhow::Result<f64> {
    let (mut good, mut bad) = (1.0, 80.0);
    if !run(loaded, good, 5.0)?.recovered() {
        return Ok(f64::NAN);
    }
    while bad - good > 0.25 {
        let mid = 0.5 * (good + bad);
        if run(loaded, mid, 5.0)?.recovered() {
            good = mid;
        } else {
            bad = mid;
        }
    }
    Ok(good)
}

fn main() -> anyhow::Result<()> {
    let path = std::env::args().nth(1);
    let base = DaemonConfig::load(path.as_deref().map(std::path::Path::new))?;
    println!(
        "| preset | balancing on | voltage RMS at rest (V) | peak to peak (V) | tick-to-tick RMS (V) | true roll RMS at rest (deg) | peak roll, arm when allowed (deg) | arm after (s) | largest recovered kick (deg/s) | settling, 10 deg/s (s) | mean NIS / dof [95 % band], 60 s at rest | the same, 60 s from a 10 deg/s push | largest lag-1 autocorrelation |"
    );
    println!("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    for preset in PRESETS {
        for (label, mode, factor) in VARIANTS {
            let mut loaded = with_noise_scaled(&base, factor);
            loaded.controller.config.preset = preset.to_owned();
            loaded.controller.config.sensors.mode = mode;
            let rest = run(&loaded, 0.0, 60.0)?;
            let voltage = rest.command_at_rest(2.0);
            let first = run_offline(
                &loaded,
                &OfflineOptions {
                    duration_s: 5.0,
                    kick_deg_s: 0.0,
                    hold_s: 0.0,
                    arm_when_allowed: true,
                    ..OfflineOptions::default()
                },
            )?;
            let kick = largest_recovered_kick(&loaded)?;
            // Settling as before this table measured it: a 5 s run, within 2 % of the
            // peak roll or three times the RMS roll at rest, whichever is wider.
            let settle = run(&loaded, 10.0, 5.0)?;
            let pushed = run(&loaded, 10.0, 60.0)?;
            let rest_rms = rest.rms_from(2.0, |t| t.truth[0]);
            let band = (0.02 * settle.peak(|t| t.truth[0].abs())).max(3.0 * rest_rms);
            let nis = |c: Option<Consistency>| {
                c.map_or("-".to_string(), |c| {
                    format!(
                        "{:.3} / {:.3} [{:.3}, {:.3}]{}",
                        c.mean_nis,
                        c.mean_dof,
                        c.band.0,
                        c.band.1,
                        if c.in_band() { "" } else { " (outside)" }
                    )
                })
            };
            let rest_c = consistency(&rest, 0.0);
            let push_c = consistency(&pushed, 0.0);
            println!(
                "| {preset} | {label} | {:.3} | {:.3} | {:.3} | {:.4} | {:.3} | {:.2} | {} | {} | {} | {} | {} |",
                voltage.rms_v,
                voltage.peak_to_peak_v,
                voltage.tick_to_tick_rms_v,
                rest_rms.to_degrees(),
                first.peak(|t| t.truth[0].abs()).to_degrees(),
                first.armed_after_s,
                if kick.is_nan() {
                    "none".to_string()
                } else {
                    format!("{kick:.2}")
                },
                settle
                    .settling_time_within(band)
                    .map_or_else(|| "not settled".to_string(), |t| format!("{t:.2}")),
                nis(rest_c),
                nis(push_c),
                match (rest_c, push_c) {
                    (Some(a), Some(b)) => format!("{:.3}", a.worst_lag1().max(b.worst_lag1())),
                    _ => "-".to_string(),
                },
            );
            for (what, r) in [("rest", &rest), ("push", &pushed), ("first arm", &first)] {
                if let Some((t, reason)) = r.safe_reason() {
                    println!("| ({preset}, {label}, {what}: safe at {t:.2} s: {reason}) |");
                }
            }
        }
    }
    Ok(())
}
