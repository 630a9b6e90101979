//! Criterion benches: gain synthesis (DLQR of the paper's 5-state motor plant, pole
//! placement on the 4-state lateral bike).
#![allow(missing_docs)]
use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::DMatrix;
use standstill_control::{Complex64, TimeDomain, dlqr, eigenvalues, is_stabilizable, place};

/// The discrete (A, B) printed in the paper's implementation section (motor model,
/// dt = 0.01 s), entry for entry as printed ("-0.0000" as 0).
fn papers_printed_plant() -> (DMatrix<f64>, DMatrix<f64>) {
    let a = DMatrix::from_row_slice(
        5,
        5,
        &[
            1.0000, 0.0010, 0.0, 0.0, 0.0001, //
            0.0223, 1.0011, -0.0517, -0.0037, 0.0211, //
            -0.0051, 0.0, 1.0000, 0.0098, 0.0018, //
            -1.0151, -0.0051, -0.0101, 0.9994, 0.3495, //
            0.1528, 0.0005, 0.0149, -0.2851, 0.8060,
        ],
    );
    let b = DMatrix::from_row_slice(5, 1, &[0.0, 0.0006, 0.0, 0.0103, 0.0518]);
    (a, b)
}

/// The paper's DLQR weights.
fn papers_weights() -> (DMatrix<f64>, DMatrix<f64>) {
    let q = DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&[
        5.9619e6, 2.4446, 3.4464, 7.8203e5, 9.7913e7,
    ]));
    (q, DMatrix::from_element(1, 1, 2.2404))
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
    let (a, b) = papers_printed_plant();
    let (q, r) = papers_weights();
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
    let (a, b) = papers_printed_plant();
    c.bench_function("eigenvalues 5x5 (paper's printed plant)", |bench| {
        bench.iter(|| eigenvalues(black_box(&a)))
    });
    c.bench_function("is_stabilizable 5x1 (paper's printed plant)", |bench| {
        bench.iter(|| is_stabilizable(black_box(&a), black_box(&b), TimeDomain::Discrete))
    });
}

criterion_group!(benches, bench_dlqr, bench_place, bench_checks);
criterion_main!(benches);
