//! How much more the MPC recovers than the clipped DLQR with the pendulum-angle limit
//! active: the largest push (initial roll rate) each recovers from, on the offline
//! closed loop (the nonlinear plant, the deployed step and its safety machine, exact
//! state delayed as the simulated driver delays it), bisected to 0.25 deg/s.
//!
//! `cargo run --release -p standstill-daemon --example mpc_recovery [-- CONFIG.toml]`
//!
//! For each pendulum-angle limit (`limits.max_pendulum_angle_deg`: the default 90 deg,
//! and a tighter 45 deg at which the pendulum's swing, not the roll, ends a recovery)
//! it runs the DLQR, the MPC with the voltage box alone, and the MPC with the voltage
//! box and `|pendulum angle| <= limit` on every predicted tick. For the smallest failed
//! push it says what ended the run (the safe state's reason, or no settling), how long
//! the voltage sat at its limit and how far the pendulum swung: the evidence for why
//! one law does or does not recover more.

use standstill_control::recovery::RecoverySearch;
use standstill_controller::config::{Config, ControllerKind, SensorMode};
use standstill_controller::{Law, Mode};
use standstill_daemon::config::DaemonConfig;
use standstill_daemon::offline::{
    OfflineOptions, OfflineRun, OfflineTick, largest_recovered_kick, run_offline,
};

/// The pendulum-angle limits compared, deg.
const PENDULUM_LIMITS_DEG: [f64; 2] = [90.0, 45.0];

/// One law of the table: its label, the controller, and whether the MPC boxes the
/// pendulum angle at the safety limit.
const LAWS: [(&str, ControllerKind, bool); 3] = [
    (
        "DLQR, clipped at the voltage limit",
        ControllerKind::Dlqr,
        false,
    ),
    ("MPC N=50, voltage box", ControllerKind::Mpc, false),
    (
        "MPC N=50, voltage box + pendulum box at the limit",
        ControllerKind::Mpc,
        true,
    ),
];

/// What one failed run shows.
fn failure(run: &OfflineRun, voltage_limit_v: f64) -> String {
    let end = match run.safe_reason() {
        Some((t, kind)) => format!("safe ({kind}) at {t:.2} s"),
        None if run.fell => "fell".to_owned(),
        None => "did not settle".to_owned(),
    };
    // Up to the safe state (after it the motor is off and the bicycle falls).
    let live: Vec<_> = run
        .ticks
        .iter()
        .take_while(|t| !matches!(t.mode, Mode::Safe(_)))
        .collect();
    // The MPC's interior-point solution stops a hair inside its box.
    let saturated = live
        .iter()
        .filter(|t| t.voltage_v.abs() >= voltage_limit_v * (1.0 - 1e-3))
        .count();
    let fallbacks = live
        .iter()
        .filter(|t| matches!(t.law, Law::Fallback(_)))
        .count();
    let peak = |f: fn(&&OfflineTick) -> f64| live.iter().map(f).fold(0.0, f64::max);
    format!(
        "{end}; until then |V| at its limit {:.2} s, peak |pendulum| {:.1} deg, peak |roll| {:.1} deg, {fallbacks} fallback ticks",
        saturated as f64 * 0.01,
        peak(|t| t.truth[2].abs()).to_degrees(),
        peak(|t| t.truth[0].abs()).to_degrees(),
    )
}

fn main() -> anyhow::Result<()> {
    let path = std::env::args().nth(1);
    let base = Config::load(path.as_deref().map(std::path::Path::new))?;
    let search = RecoverySearch {
        initial_guess: 10.0,
        max_magnitude: 200.0,
        min_magnitude: 0.5,
        tolerance: 0.25,
        max_simulations: 60,
    };
    let options = OfflineOptions {
        mode: Some(SensorMode::Ideal),
        ..OfflineOptions::default()
    };
    println!(
        "| pendulum limit | law | largest recovered push (deg/s) | smallest failed push: what ended it |"
    );
    println!("| --- | --- | --- | --- |");
    for limit_deg in PENDULUM_LIMITS_DEG {
        for (label, kind, boxed) in LAWS {
            let mut daemon = DaemonConfig::with_controller(base.clone());
            let loaded = &mut daemon.controller;
            let c = &mut loaded.config;
            c.limits.max_pendulum_angle_deg = limit_deg;
            c.controller = kind;
            c.mpc.horizon = 50;
            c.mpc.max_pendulum_angle_deg = boxed.then_some(limit_deg);
            c.validate(&loaded.origin)?;
            let voltage_limit_v =
                standstill_controller::gains::synthesize(loaded)?.voltage_limit_v();
            let started = std::time::Instant::now();
            let limit = largest_recovered_kick(&daemon, &options, &search)?;
            let why = match limit.failed {
                Some(kick) => {
                    let run = run_offline(
                        &daemon,
                        &OfflineOptions {
                            kick_deg_s: kick,
                            ..options.clone()
                        },
                    )?;
                    format!("{kick:.2} deg/s: {}", failure(&run, voltage_limit_v))
                }
                None => "none up to the search's limit".to_owned(),
            };
            println!(
                "| {limit_deg} deg | {label} | {:.2} | {why} | ({} runs, {:.1} s)",
                limit.recovered,
                limit.simulations,
                started.elapsed().as_secs_f64()
            );
        }
    }
    Ok(())
}
