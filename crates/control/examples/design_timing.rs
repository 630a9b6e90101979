//! Times the paper-sized genetic algorithm of design problem 1 (population 50,
//! 100 generations, one 5 s nonlinear simulation at 1 ms per individual) and prints the
//! median of three runs.
//!
//! `cargo run --release -p standstill-control --example design_timing`

use std::process::ExitCode;
use std::time::Instant;

use standstill_control::design::{PoleDesignSettings, design_pendulum};
use standstill_control::optimize::no_progress;

fn main() -> ExitCode {
    let settings = match PoleDesignSettings::paper_lateral("small-bike-lateral") {
        Ok(s) => s,
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::FAILURE;
        }
    };
    println!(
        "GA: population {}, {} generations, {} s at {} s steps, {} rayon threads",
        settings.ga.population,
        settings.ga.generations,
        settings.duration_s,
        settings.internal_step_s,
        rayon::current_num_threads()
    );
    let mut times = Vec::new();
    for run in 0..3 {
        let started = Instant::now();
        let design = match design_pendulum(&settings, &mut no_progress) {
            Ok(d) => d,
            Err(e) => {
                eprintln!("{e}");
                return ExitCode::FAILURE;
            }
        };
        let t = started.elapsed().as_secs_f64();
        println!(
            "run {run}: {t:.2} s, {} evaluations, best fitness {:.4}",
            design.ga.evaluations, design.ga.f
        );
        times.push(t);
    }
    times.sort_by(f64::total_cmp);
    println!("median {:.2} s", times[1]);
    ExitCode::SUCCESS
}
