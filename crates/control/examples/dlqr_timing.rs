//! The time of one `dlqr` call on the two 5-state plants the benchmarks use, robust to
//! a shared machine: 100 blocks of 1000 calls each, and the fastest and the median
//! block per call.
//!
//! - the paper's printed discrete plant with its Q and R (the criterion bench's input);
//! - the motor model of `small-bike-lateral` linearized upright and discretized at
//!   0.01 s (zero-order hold), with the same Q and R (`bench/compare.py`'s input, on
//!   which the doubling algorithm's result is refined by one Newton step).
//!
//! On a machine whose load comes and goes, the criterion median of one build can be
//! 1.7x that of the same build a minute later; the fastest block is stable. To compare
//! two versions, build this example in both and run them alternately.
//!
//! `cargo run --release -p standstill-control --example dlqr_timing`

use std::hint::black_box;
use std::process::ExitCode;
use std::time::Instant;

use nalgebra::{DMatrix, DVector, SVector};
use standstill_control::ControlError;
use standstill_control::riccati::{dare, dlqr};
use standstill_dynamics::{BikeParams, LateralBike, WithMotor, builtin_preset, c2d, linearize};

/// A DLQR problem `(A, B, Q, R)`.
type Problem = (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>);

/// The two plants with the preset's DLQR weights.
fn problems() -> Result<Vec<(&'static str, Problem)>, String> {
    let preset = builtin_preset("small-bike-lateral").map_err(|e| e.to_string())?;
    let study = preset.dlqr.ok_or("the preset has no DLQR study")?;
    let q = DMatrix::from_diagonal(&DVector::from_row_slice(&study.q_diag));
    let r = DMatrix::from_element(1, 1, study.r);
    let printed = study
        .printed_plant
        .ok_or("the DLQR study has no printed plant")?;
    let a_printed = DMatrix::from_fn(5, 5, |i, j| printed.a[i][j]);
    let b_printed = DMatrix::from_column_slice(5, 1, &printed.b);
    let BikeParams::Lateral(params) = preset.bike else {
        return Err("small-bike-lateral is not a lateral-pendulum bike".into());
    };
    let motor = WithMotor::new(LateralBike::new(params), preset.motor);
    let (a, b) = linearize(&motor, &SVector::zeros(), &SVector::zeros());
    let (ad, bd) = c2d(
        &DMatrix::from_column_slice(5, 5, a.as_slice()),
        &DMatrix::from_column_slice(5, 1, b.as_slice()),
        0.01,
    )
    .map_err(|e| e.to_string())?;
    Ok(vec![
        (
            "the paper's printed plant",
            (a_printed, b_printed, q.clone(), r.clone()),
        ),
        ("the motor model, c2d at 0.01 s", (ad, bd, q, r)),
    ])
}

/// `(fastest, median)` time per call, us, over `blocks` blocks of `calls` calls.
fn time_dlqr(p: &Problem, blocks: usize, calls: usize) -> Result<(f64, f64), ControlError> {
    let (a, b, q, r) = p;
    let mut per_call = Vec::with_capacity(blocks);
    for _ in 0..blocks {
        let start = Instant::now();
        for _ in 0..calls {
            black_box(dlqr(
                black_box(a),
                black_box(b),
                black_box(q),
                black_box(r),
                None,
            )?);
        }
        per_call.push(start.elapsed().as_secs_f64() * 1e6 / calls as f64);
    }
    per_call.sort_by(f64::total_cmp);
    Ok((per_call[0], per_call[per_call.len() / 2]))
}

fn main() -> ExitCode {
    let problems = match problems() {
        Ok(p) => p,
        Err(e) => {
            eprintln!("dlqr_timing: {e}");
            return ExitCode::FAILURE;
        }
    };
    for (name, p) in &problems {
        let (a, b, q, r) = p;
        let report = dare(a, b, q, r, None).and_then(|s| {
            let (fastest, median) = time_dlqr(p, 100, 1000)?;
            Ok((s, fastest, median))
        });
        match report {
            Ok((s, fastest, median)) => println!(
                "{name}: fastest block {fastest:.2} us per call, median {median:.2} us \
                 ({} doubling steps, relative residual {:.1e})",
                s.iterations, s.residual
            ),
            Err(e) => {
                eprintln!("dlqr_timing: {name}: {e}");
                return ExitCode::FAILURE;
            }
        }
    }
    ExitCode::SUCCESS
}
