//! Criterion benches of the hot paths: `f` of the motor model, one RK4 step, 10 s at
//! 1 kHz, `linearize`, and `c2d` of the 5-state motor model linearized at upright.
//!
//! `cargo bench -p standstill-dynamics --bench dynamics -- --warm-up-time 1 --measurement-time 3`
#![allow(missing_docs)]

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{DMatrix, SVector, Vector1};
use standstill_dynamics::{
    BikeParams, LateralBike, Model, WithMotor, builtin_preset, c2d, linearize, rk4_step,
};

fn motor_model() -> WithMotor<LateralBike> {
    let Ok(preset) = builtin_preset("small-bike-lateral") else {
        panic!("the built-in preset loads")
    };
    let BikeParams::Lateral(bike) = preset.bike else {
        panic!("small-bike-lateral is a lateral bike")
    };
    WithMotor::new(LateralBike::new(bike), preset.motor)
}

/// A state away from upright, so that no term vanishes.
fn state() -> SVector<f64, 5> {
    SVector::<f64, 5>::new(0.08, 0.5, 0.3, 1.5, 0.7)
}

fn benches(c: &mut Criterion) {
    let model = motor_model();
    let x = state();
    let u = Vector1::new(4.0);

    c.bench_function("f (lateral + motor)", |b| {
        b.iter(|| black_box(&model).f(black_box(&x), black_box(&u)))
    });

    c.bench_function("rk4_step (lateral + motor)", |b| {
        b.iter(|| rk4_step(black_box(&model), black_box(&x), black_box(&u), 1e-3))
    });

    c.bench_function("10 s at 1 kHz (10 000 RK4 steps, lateral + motor)", |b| {
        b.iter(|| {
            let mut s = black_box(x);
            // A constant input: the loop measures the model and the integrator only.
            for _ in 0..10_000 {
                s = rk4_step(&model, &s, &u, 1e-3);
            }
            s
        })
    });

    c.bench_function("linearize (lateral + motor)", |b| {
        b.iter(|| linearize(black_box(&model), black_box(&x), black_box(&u)))
    });

    let (a, bm) = linearize(&model, &SVector::zeros(), &Vector1::new(0.0));
    let a = DMatrix::from_column_slice(5, 5, a.as_slice());
    let bm = DMatrix::from_column_slice(5, 1, bm.as_slice());
    c.bench_function("c2d (5-state motor model at upright, dt 0.01)", |b| {
        b.iter(|| c2d(black_box(&a), black_box(&bm), black_box(0.01)))
    });
}

criterion_group!(dynamics, benches);
criterion_main!(dynamics);
