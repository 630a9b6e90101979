//! The clipped DLQR against the constrained MPC on the nonlinear motor-driven small bike
//! (`small-bike-lateral`), with the paper's weights and with Bryson's rule, and the
//! DLQR's certified invariant ellipsoid.
//!
//! `cargo run --release -p standstill-control --example mpc_vs_dlqr`

use std::time::Instant;

use standstill_control::constrained::{
    ClosedLoopRun, ComparisonSettings, StateBound, WeightRule, compare_mpc_dlqr,
};
use standstill_dynamics::{builtin_preset, state};

fn line(name: &str, run: &ClosedLoopRun) {
    println!(
        "  {name:<5} kick {:6.1} deg/s: peak roll {:6.2} deg, final roll {:7.4} deg, peak |V| {:5.1} V, \
         peak pendulum rate {:6.1} deg/s, {}{}",
        run.kick_rad_s.to_degrees(),
        run.peak_roll_rad.to_degrees(),
        run.final_roll_rad.to_degrees(),
        run.peak_voltage_v,
        run.peak_pendulum_rate_rad_s.to_degrees(),
        if run.recovered {
            "recovered"
        } else {
            "NOT recovered"
        },
        if run.fallback_ticks > 0 {
            format!(" ({} fallback ticks)", run.fallback_ticks)
        } else {
            String::new()
        },
    );
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let preset = builtin_preset("small-bike-lateral")?;
    // The MPC's prediction model is the upright linearization; a box on the pendulum
    // angle at 45 deg (where sin n / n = 0.90) keeps its plans where that model holds.
    // It is run as a second MPC variant, not as a tuning of the first.
    let pendulum_box = vec![StateBound {
        state_index: state::PENDULUM_ANGLE,
        limit: 45f64.to_radians(),
    }];
    for (label, rule, bounds, horizon_s) in [
        (
            "paper's DLQR weights, MPC with the voltage box",
            WeightRule::Paper,
            vec![],
        ),
        (
            "Bryson's rule (roll 5 deg, roll rate 30 deg/s, pendulum 90 deg, 330 deg/s, 6 N m, \
             30 V), MPC with the voltage box",
            WeightRule::bryson_from_paper_figures(),
            vec![],
        ),
        (
            "paper's DLQR weights, MPC with the voltage box and |pendulum angle| <= 45 deg",
            WeightRule::Paper,
            pendulum_box.clone(),
        ),
        (
            "Bryson's rule, MPC with the voltage box and |pendulum angle| <= 45 deg",
            WeightRule::bryson_from_paper_figures(),
            pendulum_box.clone(),
        ),
    ]
    .into_iter()
    .map(|(label, rule, bounds)| (label, rule, bounds, 5.0))
    .chain(std::iter::once((
        "paper's DLQR weights, MPC with the voltage box, 20 s horizon (its slow mode needs time \
         to settle)",
        WeightRule::Paper,
        vec![],
        20.0,
    ))) {
        let mut settings = ComparisonSettings::new(preset.clone(), rule);
        settings.mpc_state_bounds = bounds;
        settings.horizon_s = horizon_s;
        let started = Instant::now();
        let c = compare_mpc_dlqr(&settings)?;
        println!("== {label} ==");
        println!(
            "  DLQR gain K = {:?}",
            c.gain.iter().map(|v| format!("{v:.4}")).collect::<Vec<_>>()
        );
        println!("  study kick {:.1} deg/s:", c.study_kick_rad_s.to_degrees());
        line("DLQR", &c.dlqr.study_run);
        line("MPC", &c.mpc.study_run);
        for (name, cmp) in [("DLQR", &c.dlqr), ("MPC", &c.mpc)] {
            println!(
                "  {name:<5} largest recovered kick {:.1} deg/s (smallest failed {})",
                cmp.largest_recovered_kick_rad_s.to_degrees(),
                cmp.smallest_failed_kick_rad_s
                    .map(|v| format!("{:.1} deg/s", v.to_degrees()))
                    .unwrap_or_else(|| "none up to the search limit".into())
            );
            line(name, &cmp.largest_run);
            if let Some(failed) = &cmp.failed_run {
                line(name, failed);
                match failed.fell_at_s {
                    Some(t) => println!("        (fell at {t:.2} s)"),
                    None => println!(
                        "        (did not fall, but was not upright over the final window)"
                    ),
                }
            }
        }
        println!(
            "  certified (linearized plant, no saturation inside): roll rate alone {:.2} deg/s, \
             roll alone {:.3} deg, Lyapunov residual {:.1e}",
            c.certified_roll_rate_rad_s.to_degrees(),
            c.certified_roll_rad.to_degrees(),
            c.ellipsoid.lyapunov_residual
        );
        println!(
            "  certified (linearized plant): largest roll rate alone from which the loop never \
             saturates {:.2} deg/s",
            c.admissible_roll_rate_rad_s.to_degrees()
        );
        println!("  ({:.1} s)", started.elapsed().as_secs_f64());
    }
    Ok(())
}
