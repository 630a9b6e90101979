//! The distribution of one MPC solve as the daemon's loop runs it
//! (`MpcController::solve`, horizon 50 unless the configuration says otherwise): 10,000
//! solves from the states of a recovery on the nonlinear plant (a 15 deg/s push under
//! the MPC itself, so the voltage box is active in a part of them and inactive in the
//! rest), each timed alone; the median, p99, p99.9 and maximum. Criterion's bench
//! (`crates/control/benches/mpc.rs`) gives one fixed state's time; this gives the tail
//! over a trajectory.
//!
//! `cargo run --release -p standstill-controller --example mpc_timing [-- CONFIG.toml]`

use std::time::Instant;

use nalgebra::{SVector, Vector1};
use standstill_controller::config::{Config, ControllerKind, LoadedConfig};
use standstill_controller::contract::SensorSample;
use standstill_controller::{MpcController, gains};
use standstill_dynamics::rk4_step;

/// Solves timed per variant.
const SOLVES: usize = 10_000;

/// The `q`-quantile of sorted `values`.
fn quantile(sorted: &[u64], q: f64) -> u64 {
    let i = ((sorted.len() as f64 - 1.0) * q).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

/// The samples of a 5 s recovery from a 15 deg/s push under `mpc`, one per tick (RK4
/// at 1 ms, the voltage held over the tick and clipped to the limit).
fn recovery(loaded: &LoadedConfig, mpc: &mut MpcController) -> anyhow::Result<Vec<SensorSample>> {
    let synthesis = gains::synthesize(loaded)?;
    let model = gains::plant(&synthesis.preset, &loaded.origin)?;
    let kt = synthesis.torque_constant_nm_per_a();
    let limit = synthesis.voltage_limit_v();
    let substeps = (synthesis.dt_s / 1e-3).round().max(1.0) as usize;
    let h = synthesis.dt_s / substeps as f64;
    let mut x = SVector::<f64, 5>::zeros();
    x[1] = 15f64.to_radians();
    let mut samples = Vec::new();
    for _ in 0..(5.0 / synthesis.dt_s).round() as usize {
        let sample = SensorSample {
            roll_rad: x[0],
            roll_rate_rad_s: x[1],
            pendulum_angle_rad: x[2],
            pendulum_rate_rad_s: x[3],
            motor_current_a: x[4] / kt,
            ..SensorSample::default()
        };
        samples.push(sample);
        let u = Vector1::new(mpc.solve(&sample).unwrap_or(0.0).clamp(-limit, limit));
        for _ in 0..substeps {
            x = rk4_step(&model, &x, &u, h);
        }
    }
    Ok(samples)
}

fn main() -> anyhow::Result<()> {
    let path = std::env::args().nth(1);
    let base = Config::load(path.as_deref().map(std::path::Path::new))?;
    println!("| MPC | solves | not solved | median (us) | p99 (us) | p99.9 (us) | max (us) |");
    println!("| --- | --- | --- | --- | --- | --- | --- |");
    for boxed in [false, true] {
        let mut loaded = LoadedConfig {
            config: base.config.clone(),
            origin: base.origin.clone(),
            base_dir: base.base_dir.clone(),
        };
        loaded.config.controller = ControllerKind::Mpc;
        loaded.config.mpc.max_pendulum_angle_deg =
            boxed.then_some(loaded.config.limits.max_pendulum_angle_deg);
        loaded.config.validate(&loaded.origin)?;
        let synthesis = gains::synthesize(&loaded)?;
        let mut mpc = MpcController::new(&loaded, &synthesis)?;
        let states = recovery(&loaded, &mut mpc)?;
        let mut times = Vec::with_capacity(SOLVES);
        let mut not_solved = 0usize;
        for i in 0..SOLVES {
            let sample = &states[i % states.len()];
            let start = Instant::now();
            let v = mpc.solve(std::hint::black_box(sample));
            times.push(start.elapsed().as_nanos() as u64);
            not_solved += usize::from(v.is_none());
        }
        times.sort_unstable();
        let us = |ns: u64| ns as f64 / 1e3;
        println!(
            "| N={}, {} | {SOLVES} | {not_solved} | {:.0} | {:.0} | {:.0} | {:.0} |",
            mpc.horizon(),
            if boxed {
                "voltage + pendulum box (at limits.max_pendulum_angle_deg)"
            } else {
                "voltage box"
            },
            us(quantile(&times, 0.5)),
            us(quantile(&times, 0.99)),
            us(quantile(&times, 0.999)),
            us(times[times.len() - 1]),
        );
    }
    Ok(())
}
