//! Criterion benches of the hot paths: `f` of the motor model, one RK4 step, 10 s at
//! 1 kHz beside its floor (40 000 evaluations of `f`, independent and chained), 10 s of adaptive
//! Dormand-Prince with 1 kHz output (dense, and landing on every output time),
//! `linearize`, and `c2d` of the 5-state motor model linearized at upright.
//!
//! `cargo bench -p standstill-dynamics --bench dynamics -- --warm-up-time 1 --measurement-time 3`
#![allow(missing_docs)]

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{DMatrix, SVector, Vector1};
use standstill_dynamics::{
    BikeParams, DopriOptions, LateralBike, Model, WithMotor, builtin_preset, c2d, dopri5,
    linearize, rk4_step,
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

    // The floor of the 10 s RK4 run is its 40 000 evaluations of f. Two ways to state it:
    //
    // - independent: 40 000 calls on distinct states (none can be hoisted), their
    //   results summed, so that the CPU may overlap one call with the next. This is
    //   40 000 x the median of "f (lateral + motor)" measured as one batch.
    // - chained: each call on the state the previous one produced (an Euler step of
    //   dt / 4 in between, the update an RK4 stage does). A loop of one evaluation per
    //   iteration leaves the overlap to the CPU's reorder window, where RK4's straight
    //   four-stage step lets the compiler interleave the stages' independent parts (the
    //   next stage's angles depend on rates, not on the last accelerations), so RK4
    //   comes out below this one.
    c.bench_function(
        "40 000 independent f calls (the floor of 10 s of RK4: 40 000 x f)",
        |b| {
            b.iter(|| {
                let base = black_box(x);
                let step = black_box(SVector::<f64, 5>::from_element(1e-6));
                let mut sum = SVector::<f64, 5>::zeros();
                for k in 0..40_000 {
                    sum += model.f(&(base + step * f64::from(k)), &u);
                }
                sum
            })
        },
    );
    c.bench_function(
        "40 000 chained f calls (Euler steps of 0.25 ms, each on the previous result)",
        |b| {
            b.iter(|| {
                let mut s = black_box(x);
                for _ in 0..40_000 {
                    s += model.f(&s, &u) * 2.5e-4;
                }
                s
            })
        },
    );

    // The adaptive run (the one bench/compare.py times against solve_ivp): from
    // a small tilt under a constant 1 V, 10 s, rtol 1e-8, atol 1e-10, 10 001 outputs.
    let x0 = SVector::<f64, 5>::new(0.02, 0.1, 0.0, 0.0, 0.0);
    let grid: Vec<f64> = (0..=10_000).map(|k| k as f64 * 1e-3).collect();
    let dense = DopriOptions {
        rtol: 1e-8,
        atol: 1e-10,
        ..DopriOptions::default()
    };
    let landing = DopriOptions {
        land_on_grid: true,
        ..dense
    };
    for (label, options) in [("dense", &dense), ("landing", &landing)] {
        if let Ok((_, stats)) = dopri5(&model, &x0, |_, _| Vector1::new(1.0), &grid, options) {
            eprintln!("dopri5 10 s motor model, {label}: {stats:?}");
        }
    }
    c.bench_function("dopri5 10 s motor model, rtol 1e-8, 1 kHz output", |b| {
        b.iter(|| {
            dopri5(
                &model,
                black_box(&x0),
                |_, _| Vector1::new(1.0),
                black_box(&grid),
                &dense,
            )
        })
    });
    // The same steps with no output between the ends: what the 10 001 outputs cost.
    let ends = [0.0, 10.0];
    c.bench_function("dopri5 10 s motor model, rtol 1e-8, end time only", |b| {
        b.iter(|| {
            dopri5(
                &model,
                black_box(&x0),
                |_, _| Vector1::new(1.0),
                black_box(&ends),
                &dense,
            )
        })
    });
    c.bench_function(
        "dopri5 10 s motor model, rtol 1e-8, 1 kHz output, landing on every output time",
        |b| {
            b.iter(|| {
                dopri5(
                    &model,
                    black_box(&x0),
                    |_, _| Vector1::new(1.0),
                    black_box(&grid),
                    &landing,
                )
            })
        },
    );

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
