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
//! the wall time each line gives each worker thread's CPU time (from
//! `/proc/self/task/*/stat`): on a machine shared with other work the wall-clock
//! speed-up is capped by the cores the other work leaves free, while the 1-thread CPU
//! time over the busiest worker's CPU time is the speed-up on free cores (what serial
//! parts, load imbalance and contention between the workers leave of it).
//!
//! `cargo run --release -p standstill-control --example batch_timing [map|map-near|ga|all]
//! [threads] [repeats]`

use std::process::ExitCode;
use std::time::Instant;

use nalgebra::SVector;
use standstill_control::ControlError;
use standstill_control::batch::{MapAxis, RunSummary, recovery_map};
use standstill_control::design::{
    DlqrDesignSettings, PoleDesignSettings, design_pendulum, dlqr_feedback,
};
use standstill_control::optimize::{GenerationStats, no_progress};
use standstill_control::recovery::RecoveryCriteria;
use standstill_control::simulation::{SimSettings, StateFeedback};
use standstill_dynamics::{LateralBike, LateralParams, WithMotor, builtin_preset, state};

/// The CPU time (user + system) of the threads of this process whose name starts with
/// `prefix`, s each, from `/proc/self/task/*/stat` (empty where that is not readable).
fn thread_cpu_s(prefix: &str) -> Vec<f64> {
    let Ok(tasks) = std::fs::read_dir("/proc/self/task") else {
        return Vec::new();
    };
    let mut times = Vec::new();
    for task in tasks.flatten() {
        let path = task.path();
        let Ok(name) = std::fs::read_to_string(path.join("comm")) else {
            continue;
        };
        if !name.trim_end().starts_with(prefix) {
            continue;
        }
        let Ok(stat) = std::fs::read_to_string(path.join("stat")) else {
            continue;
        };
        // The fields after the command name (in parentheses, which may hold spaces);
        // utime and stime are the 14th and 15th fields, the 12th and 13th after it.
        let Some((_, rest)) = stat.rsplit_once(')') else {
            continue;
        };
        let fields: Vec<&str> = rest.split_whitespace().collect();
        let tick = |i: usize| fields.get(i).and_then(|v| v.parse::<f64>().ok());
        if let (Some(user), Some(system)) = (tick(11), tick(12)) {
            // USER_HZ ticks, 100 per second on Linux.
            times.push((user + system) / 100.0);
        }
    }
    times
}

/// The median of `values` (sorted in place).
fn median(values: &mut [f64]) -> f64 {
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

/// Times `work` on pools of 1 and `threads` threads, `repeats` times each, alternating;
/// prints the medians and checks that every run gave the same result (compared by its
/// `Debug` text, made outside the timed part).
///
/// Beside the wall time, the CPU time of each worker thread: the 1-thread run's CPU
/// time over the busiest worker's CPU time in the `threads` run is the speed-up the
/// batch would have on free cores (the wall time includes the time other work on the
/// machine held a worker off its core; the CPU time does not). Between two runs the CPU
/// time of the same work varies with the machine's load (caches, clock), so the
/// balance within one run, the workers' mean CPU time over the busiest's, is the
/// steadier figure: the speed-up on free cores is `threads` times it, less what running
/// side by side costs each worker.
fn compare<T, F>(what: &str, threads: usize, repeats: usize, work: F) -> Result<(), String>
where
    T: std::fmt::Debug + Send,
    F: Fn() -> Result<T, ControlError> + Sync,
{
    let mut pools = Vec::new();
    for (k, n) in [1, threads].into_iter().enumerate() {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .thread_name(move |i| format!("bt{k}-{i}"))
            .build()
            .map_err(|e| e.to_string())?;
        // Every worker has started (and named itself) once it has run something.
        pool.broadcast(|_| ());
        pools.push(pool);
    }
    let mut wall = [Vec::new(), Vec::new()];
    let mut free_core_speedup = Vec::new();
    let mut balance = Vec::new();
    let mut first: Option<String> = None;
    for repeat in 0..repeats {
        let mut one_cpu = f64::NAN;
        for (k, pool) in pools.iter().enumerate() {
            let prefix = format!("bt{k}-");
            let cpu_before = thread_cpu_s(&prefix);
            let started = Instant::now();
            let result = pool.install(&work).map_err(|e| e.to_string())?;
            let t = started.elapsed().as_secs_f64();
            let cpu: Vec<f64> = thread_cpu_s(&prefix)
                .iter()
                .zip(&cpu_before)
                .map(|(after, before)| after - before)
                .collect();
            let total: f64 = cpu.iter().sum();
            let busiest = cpu.iter().copied().fold(0.0, f64::max);
            if k == 0 {
                one_cpu = total;
            } else if busiest > 0.0 {
                free_core_speedup.push(one_cpu / busiest);
                balance.push(total / (cpu.len() as f64 * busiest));
            }
            println!(
                "{what}: repeat {repeat}, {} thread(s): wall {t:.3} s, worker CPU {cpu:.2?} s \
                 (total {total:.2} s)",
                pool.current_num_threads()
            );
            wall[k].push(t);
            let fingerprint = format!("{result:?}");
            match &first {
                None => first = Some(fingerprint),
                Some(f) if *f == fingerprint => {}
                Some(_) => return Err(format!("{what}: results differ between runs")),
            }
        }
    }
    let one = median(&mut wall[0]);
    let many = median(&mut wall[1]);
    let median_or_nan = |v: &mut Vec<f64>| if v.is_empty() { f64::NAN } else { median(v) };
    let free = median_or_nan(&mut free_core_speedup);
    let balance = median_or_nan(&mut balance);
    println!(
        "{what}: median wall 1 thread {one:.3} s, {threads} threads {many:.3} s: parallel \
         efficiency (speed-up) {:.2} on the wall clock, {free:.2} from the workers' CPU \
         times; balance {balance:.3} (the workers' mean CPU time over the busiest's); \
         results bit-identical",
        one / many,
    );
    Ok(())
}

/// The paper's DLQR on the motor model and its study's simulation settings.
struct PaperDlqr {
    model: WithMotor<LateralBike>,
    feedback: StateFeedback<5, 1>,
    settings: SimSettings<5>,
    criteria: RecoveryCriteria,
}

impl PaperDlqr {
    fn new() -> Result<Self, ControlError> {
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
        Ok(Self {
            model,
            feedback,
            settings: study.sim_settings(),
            criteria: study.recovery,
        })
    }

    /// The 100 x 100 recovery map over roll +-`roll_deg` and roll rate +-`rate_deg_s`.
    fn map(&self, roll_deg: f64, rate_deg_s: f64) -> Result<Vec<RunSummary>, ControlError> {
        let axis = |state, half_range_deg: f64| MapAxis {
            state,
            values: (0..100)
                .map(|i| (half_range_deg * (2.0 * i as f64 / 99.0 - 1.0)).to_radians())
                .collect(),
        };
        let map = recovery_map(
            &self.model,
            &self.feedback,
            &SVector::zeros(),
            [
                axis(state::ROLL, roll_deg),
                axis(state::ROLL_RATE, rate_deg_s),
            ],
            &self.settings,
            &self.criteria,
        )?;
        Ok(map.cells)
    }
}

/// The paper-sized GA of design problem 1: its best design and history.
fn ga_work(
    settings: &PoleDesignSettings<LateralParams>,
) -> Result<(Vec<f64>, f64, Vec<GenerationStats>), ControlError> {
    let design = design_pendulum(settings, &mut no_progress)?;
    Ok((design.ga.x, design.ga.f, design.ga.history))
}

/// Runs the timings `which` names.
fn run(which: &str, threads: usize, repeats: usize) -> Result<(), String> {
    let paper = PaperDlqr::new().map_err(|e| e.to_string())?;
    if matches!(which, "map" | "all") {
        let recovered = paper
            .map(15.0, 120.0)
            .map_err(|e| e.to_string())?
            .iter()
            .filter(|c| c.outcome.is_recovered())
            .count();
        println!("map +-15 deg, +-120 deg/s: {recovered} of 10000 cells recover");
        compare("map +-15 deg, +-120 deg/s", threads, repeats, || {
            paper.map(15.0, 120.0)
        })?;
    }
    if matches!(which, "map-near" | "all") {
        let recovered = paper
            .map(0.3, 3.0)
            .map_err(|e| e.to_string())?
            .iter()
            .filter(|c| c.outcome.is_recovered())
            .count();
        println!("map +-0.3 deg, +-3 deg/s: {recovered} of 10000 cells recover");
        compare("map +-0.3 deg, +-3 deg/s", threads, repeats, || {
            paper.map(0.3, 3.0)
        })?;
    }
    if matches!(which, "ga" | "all") {
        let settings =
            PoleDesignSettings::paper_lateral("small-bike-lateral").map_err(|e| e.to_string())?;
        compare("GA 50 x 100", threads, repeats, || ga_work(&settings))?;
    }
    Ok(())
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let which = args.first().map_or("all", String::as_str);
    let threads = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(2usize);
    let repeats = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(3usize);
    match run(which, threads, repeats.max(1)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{e}");
            ExitCode::FAILURE
        }
    }
}
