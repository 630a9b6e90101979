//! Parallel efficiency of the batches: the wall time on a pool of 1 thread over the wall
//! time on a pool of `threads` (default 2) for
//!
//! - `map`: a 100 x 100 (roll, roll-rate) recovery map (10,000 closed-loop runs, 5 s at
//!   1 ms) of the paper's DLQR on the 5-state motor model (roll +-15 deg, roll rate
//!   +-120 deg/s, 30 V): on our model most of these runs fall within a second;
//! - `map-near`: the same around the recoverable region (roll +-0.3 deg, roll rate
//!   +-3 deg/s), where most runs last the whole 5 s: the costly map;
//! - `ga`: the paper-sized genetic algorithm of design problem 1 (population 50, 100
//!   generations, as `design_timing`).
//!
//! Each is run `repeats` times (default 3) per thread count, alternating, and the medians
//! are printed, with the results checked bit-identical across the thread counts. Beside
//! the wall time each line gives the process's CPU time over the wall time (the cores
//! the run kept busy, from `/proc/self/stat`): on a machine shared with other work, a
//! 2-thread run that keeps fewer than 2 cores busy was held back by the other work, not
//! by the batch.
//!
//! `cargo run --release -p standstill-control --example batch_timing [map|map-near|ga|all]
//! [threads] [repeats]`

use std::process::ExitCode;
use std::time::Instant;

use nalgebra::SVector;
use standstill_control::{
    ControlError, DlqrDesignSettings, MapAxis, PoleDesignSettings, design_pendulum, dlqr_feedback,
    no_progress, recovery_map,
};
use standstill_dynamics::{builtin_preset, state};

/// The CPU time (user + system) of this process so far, s, from `/proc/self/stat`;
/// `None` where that is not readable.
fn cpu_time_s() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // The fields after the command name (in parentheses, which may hold spaces).
    let rest = stat.rsplit_once(')')?.1;
    let fields: Vec<&str> = rest.split_whitespace().collect();
    // utime and stime are the 14th and 15th fields, 12th and 13th after the name.
    let ticks: f64 = fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?;
    // The kernel reports USER_HZ ticks, 100 per second on Linux.
    Some(ticks / 100.0)
}

/// The median of `times` (sorted in place).
fn median(times: &mut [f64]) -> f64 {
    times.sort_by(f64::total_cmp);
    times[times.len() / 2]
}

/// Times `work` on pools of 1 and `threads` threads, `repeats` times each, alternating;
/// returns the medians and checks that every run gave the same fingerprint.
fn compare<F>(what: &str, threads: usize, repeats: usize, work: F) -> Result<(), String>
where
    F: Fn() -> Result<String, ControlError> + Sync,
{
    let pools = [1, threads].map(|n| rayon::ThreadPoolBuilder::new().num_threads(n).build());
    let mut times = [Vec::new(), Vec::new()];
    let mut first: Option<String> = None;
    for repeat in 0..repeats {
        for (k, pool) in pools.iter().enumerate() {
            let pool = pool.as_ref().map_err(|e| e.to_string())?;
            let cpu_before = cpu_time_s();
            let started = Instant::now();
            let fingerprint = pool.install(&work).map_err(|e| e.to_string())?;
            let t = started.elapsed().as_secs_f64();
            let busy = match (cpu_before, cpu_time_s()) {
                (Some(a), Some(b)) => format!(", {:.2} cores busy", (b - a) / t),
                _ => String::new(),
            };
            println!(
                "{what}: repeat {repeat}, {} thread(s): {t:.3} s{busy}",
                pool.current_num_threads()
            );
            times[k].push(t);
            match &first {
                None => first = Some(fingerprint),
                Some(f) if *f == fingerprint => {}
                Some(_) => return Err(format!("{what}: results differ between runs")),
            }
        }
    }
    let one = median(&mut times[0]);
    let many = median(&mut times[1]);
    println!(
        "{what}: median 1 thread {one:.3} s, {threads} threads {many:.3} s, \
         parallel efficiency (speed-up) {:.2}, per core {:.2}; results bit-identical",
        one / many,
        one / many / threads as f64
    );
    Ok(())
}

/// The 10,000-run recovery map over roll +-`roll_deg` and roll rate +-`rate_deg_s`; its
/// fingerprint is every cell's verdict and metrics.
fn map_work(roll_deg: f64, rate_deg_s: f64) -> Result<String, ControlError> {
    let study = DlqrDesignSettings::paper()?;
    let preset = builtin_preset("small-bike-lateral")?;
    let Some(dlqr) = preset.dlqr else {
        return Err(ControlError::InvalidArgument {
            what: "preset",
            reason: "no [dlqr] study".into(),
        });
    };
    let q: [f64; 5] = std::array::from_fn(|i| dlqr.q_diag.get(i).copied().unwrap_or(0.0));
    let model = study.model();
    let feedback = dlqr_feedback(&model, &q, dlqr.r, dlqr.dt_s)?;
    let axis = |state, half_range_deg: f64| MapAxis {
        state,
        values: (0..100)
            .map(|i| (half_range_deg * (2.0 * i as f64 / 99.0 - 1.0)).to_radians())
            .collect(),
    };
    let map = recovery_map(
        &model,
        &feedback,
        &SVector::zeros(),
        [
            axis(state::ROLL, roll_deg),
            axis(state::ROLL_RATE, rate_deg_s),
        ],
        &study.sim_settings(),
        &study.recovery,
    )?;
    let recovered = map
        .cells
        .iter()
        .filter(|c| c.outcome.is_recovered())
        .count();
    Ok(format!("{recovered} recovered {:?}", map.cells))
}

/// The paper-sized GA of design problem 1; its fingerprint is the best design and history.
fn ga_work() -> Result<String, ControlError> {
    let settings = PoleDesignSettings::paper_lateral("small-bike-lateral")?;
    let design = design_pendulum(&settings, &mut no_progress)?;
    Ok(format!(
        "{:?} {} {:?}",
        design.ga.x, design.ga.f, design.ga.history
    ))
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let which = args.first().map_or("all", String::as_str);
    let threads = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(2usize);
    let repeats = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(3usize);
    let mut result = Ok(());
    if matches!(which, "map" | "all") {
        result = result.and_then(|()| {
            compare(
                "map 100x100 +-15 deg, +-120 deg/s",
                threads,
                repeats,
                || map_work(15.0, 120.0),
            )
        });
    }
    if matches!(which, "map-near" | "all") {
        result = result.and_then(|()| {
            compare("map 100x100 +-0.3 deg, +-3 deg/s", threads, repeats, || {
                map_work(0.3, 3.0)
            })
        });
    }
    if matches!(which, "ga" | "all") {
        result = result.and_then(|()| compare("GA 50x100", threads, repeats, ga_work));
    }
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{e}");
            ExitCode::FAILURE
        }
    }
}
