//! The table of balancing on raw sensors: for the exact state and each estimator, at
//! the default noise and at 3x, the largest recovered kick, the settling time and peak
//! voltage of a 10 deg/s kick, the RMS roll at rest, and the roll estimate's error.
//!
//! `cargo run --release -p standstill-daemon --example estimator_table [-- CONFIG.toml]`
//!
//! Every figure comes from the offline closed loop (`standstill_daemon::offline`):
//! the nonlinear plant, the simulated sensors with the configuration's noise, the
//! estimator and the deployed step, deterministic (seed `sim.seed`).

use standstill_controller::config::{EstimatorKind, SensorMode};
use standstill_daemon::config::DaemonConfig;
use standstill_daemon::offline::{OfflineOptions, OfflineRun, run_offline};

/// The variants of the table: (label, mode, estimator, noise scale).
const VARIANTS: [(&str, SensorMode, EstimatorKind, f64); 5] = [
    ("exact state", SensorMode::Ideal, EstimatorKind::Kalman, 1.0),
    (
        "Kalman, 1x noise",
        SensorMode::Raw,
        EstimatorKind::Kalman,
        1.0,
    ),
    (
        "Kalman, 3x noise",
        SensorMode::Raw,
        EstimatorKind::Kalman,
        3.0,
    ),
    (
        "complementary, 1x noise",
        SensorMode::Raw,
        EstimatorKind::Complementary,
        1.0,
    ),
    (
        "complementary, 3x noise",
        SensorMode::Raw,
        EstimatorKind::Complementary,
        3.0,
    ),
];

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
/// ([`OfflineRun::recovered`]), by bisection between one it does and one it does not
/// (NaN when it does not even recover from 1 deg/s: its roll at rest wobbles beyond
/// the criterion).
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
        "| state | largest recovered kick (deg/s) | settling time, 10 deg/s kick (s) | peak voltage, 10 deg/s kick (V) | RMS roll at rest (deg) | roll error RMS / max, 10 deg/s kick (deg) | roll error RMS / max at rest (deg) |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|");
    for (label, mode, kind, scale) in VARIANTS {
        let mut loaded = base.clone();
        loaded.controller.config.sensors.mode = mode;
        loaded.controller.config.sensors.estimator = kind;
        loaded.sim.noise_scale = scale;
        let kick = largest_recovered_kick(&loaded)?;
        let pushed = run(&loaded, 10.0, 5.0)?;
        // "At rest": a touch (0.5 deg/s), then 20 s; the RMS from 5 s on.
        let rest = run(&loaded, 0.5, 20.0)?;
        let rest_rms = rest.rms_from(5.0, |t| t.truth[0]);
        // Settled: within 2 % of the peak roll, or within three times the RMS roll at
        // rest when the noise keeps it wider than that.
        let band = (0.02 * pushed.peak(|t| t.truth[0].abs())).max(3.0 * rest_rms);
        let (err_rms, err_max) = pushed.roll_error_from(0.0);
        let (rest_err_rms, rest_err_max) = rest.roll_error_from(5.0);
        println!(
            "| {label} | {} | {} | {:.2} | {:.4} | {:.3} / {:.3} | {:.4} / {:.4} |",
            if kick.is_nan() {
                "none (not even 1 deg/s)".to_string()
            } else {
                format!("{kick:.2}")
            },
            pushed
                .settling_time_within(band)
                .map_or_else(|| "not settled".to_string(), |t| format!("{t:.2}")),
            pushed.peak(|t| t.voltage_v.abs()),
            rest_rms.to_degrees(),
            err_rms.to_degrees(),
            err_max.to_degrees(),
            rest_err_rms.to_degrees(),
            rest_err_max.to_degrees(),
        );
        if let Some((t, reason)) = pushed.safe_reason() {
            println!("|   ({label}: safe at {t:.2} s: {reason}) | | | | | | |");
        }
    }
    Ok(())
}
