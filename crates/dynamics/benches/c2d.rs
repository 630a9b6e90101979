//! Criterion bench: zero-order-hold discretization of a 5-state, 1-input plant.
#![allow(missing_docs)]
use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use standstill_dynamics::c2d;
use standstill_dynamics::nalgebra::DMatrix;

/// A fixed 5-state, 1-input plant of the size and shape of the lateral bike with its DC
/// motor (roll, roll rate, pendulum angle, pendulum rate, motor torque): one unstable
/// mode, the fast electrical pole near -15 1/s.
fn motor_sized_plant() -> (DMatrix<f64>, DMatrix<f64>) {
    let a = DMatrix::from_row_slice(
        5,
        5,
        &[
            0.0, 1.0, 0.0, 0.0, 0.0, //
            22.3, 0.11, -51.7, -0.37, 2.11, //
            0.0, 0.0, 0.0, 1.0, 0.0, //
            -101.5, -0.5, -1.0, -0.06, 34.9, //
            0.0, 0.0, 0.0, -31.3, -15.1,
        ],
    );
    let b = DMatrix::from_row_slice(5, 1, &[0.0, 0.0, 0.0, 0.0, 5.7]);
    (a, b)
}

fn bench_c2d(c: &mut Criterion) {
    let (a, b) = motor_sized_plant();
    c.bench_function("c2d 5x5/5x1 dt=0.01", |bench| {
        bench.iter(|| c2d(black_box(&a), black_box(&b), black_box(0.01)))
    });
}

criterion_group!(benches, bench_c2d);
criterion_main!(benches);
