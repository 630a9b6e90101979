//! Criterion benches: gain synthesis (DLQR of the paper's 5-state motor plant, pole
//! placement on the 4-state lateral bike).
#![allow(missing_docs)]
use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::DMatrix;
use standstill_control::Complex64;
use standstill_control::analysis::{TimeDomain, eigenvalues, is_stabilizable};
use standstill_control::placement::place;
use standstill_control::riccati::dlqr;

/// The paper's DLQR study as the preset holds it: its printed discrete (A, B) of the
/// motor model (dt = 0.01 s) and its weights Q, R.
fn papers_dlqr_study() -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
    use standstill_dynamics::builtin_preset;
    let Some(study) = builtin_preset("small-bike-lateral")
        .ok()
        .and_then(|p| p.dlqr)
    else {
        panic!("the built-in preset small-bike-lateral has no DLQR study");
    };
    let Some(plant) = &study.printed_plant else {
        panic!("the preset's DLQR study has no printed plant");
    };
    let a = DMatrix::from_fn(5, 5, |i, j| plant.a[i][j]);
    let b = DMatrix::from_column_slice(5, 1, &plant.b);
    let q = DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&study.q_diag));
    (a, b, q, DMatrix::from_element(1, 1, study.r))
}

/// The small lateral bike linearized upright, from the dynamics crate.
fn lateral_bike() -> (DMatrix<f64>, DMatrix<f64>, Vec<Complex64>) {
    use standstill_dynamics::nalgebra::SVector;
    use standstill_dynamics::{BikeParams, LateralBike, builtin_preset, linearize};
    let Ok(preset) = builtin_preset("small-bike-lateral") else {
        panic!("the built-in preset small-bike-lateral is missing");
    };
    let BikeParams::Lateral(params) = preset.bike else {
        panic!("small-bike-lateral is not a lateral-pendulum bike");
    };
    let (a, b) = linearize(
        &LateralBike::new(params),
        &SVector::zeros(),
        &SVector::zeros(),
    );
    let poles = preset
        .design
        .poles
        .iter()
        .map(|&p| Complex64::new(p, 0.0))
        .collect();
    (
        DMatrix::from_column_slice(4, 4, a.as_slice()),
        DMatrix::from_column_slice(4, 1, b.as_slice()),
        poles,
    )
}

fn bench_dlqr(c: &mut Criterion) {
    let (a, b, q, r) = papers_dlqr_study();
    c.bench_function("dlqr 5 states 1 input (paper's printed plant)", |bench| {
        bench.iter(|| {
            dlqr(
                black_box(&a),
                black_box(&b),
                black_box(&q),
                black_box(&r),
                None,
            )
        })
    });
}

fn bench_place(c: &mut Criterion) {
    let (a, b, poles) = lateral_bike();
    c.bench_function(
        "place 4 states (small lateral bike, paper's poles)",
        |bench| bench.iter(|| place(black_box(&a), black_box(&b), black_box(&poles))),
    );
}

fn bench_checks(c: &mut Criterion) {
    let (a, b, _, _) = papers_dlqr_study();
    c.bench_function("eigenvalues 5x5 (paper's printed plant)", |bench| {
        bench.iter(|| eigenvalues(black_box(&a)))
    });
    c.bench_function("is_stabilizable 5x1 (paper's printed plant)", |bench| {
        bench.iter(|| is_stabilizable(black_box(&a), black_box(&b), TimeDomain::Discrete))
    });
}

criterion_group!(benches, bench_dlqr, bench_place, bench_checks);
criterion_main!(benches);
