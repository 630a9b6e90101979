//! Criterion benches: one constrained MPC step (N = 20 ticks, and N = 50, the daemon's
//! default for `controller = "mpc"`; the 5-state motor-driven small bike, |V| <= 30 V),
//! which must fit well inside the 10 ms controller tick (the daemon's target: p99 under
//! 2 ms at N = 50); and the MPC's set-up.
#![allow(missing_docs)]
use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{DMatrix, DVector, Vector1, Vector5};
use standstill_control::constrained::{Mpc, MpcSettings, StateBound};
use standstill_dynamics::{BikeParams, LateralBike, WithMotor, builtin_preset, c2d, linearize};

/// `(A, B, Q, R)` of a discrete design problem.
type Problem = (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>);

/// The small bike with motor, linearized upright, at 0.01 s; the paper's weights.
fn plant() -> Option<Problem> {
    let preset = builtin_preset("small-bike-lateral").ok()?;
    let BikeParams::Lateral(params) = preset.bike else {
        return None;
    };
    let model = WithMotor::new(LateralBike::new(params), preset.motor);
    let (a, b) = linearize(&model, &Vector5::zeros(), &Vector1::new(0.0));
    let (ad, bd) = c2d(
        &DMatrix::from_column_slice(5, 5, a.as_slice()),
        &DMatrix::from_column_slice(5, 1, b.as_slice()),
        0.01,
    )
    .ok()?;
    let study = preset.dlqr?;
    let q = DMatrix::from_diagonal(&DVector::from_vec(study.q_diag));
    let r = DMatrix::from_element(1, 1, study.r);
    Some((ad, bd, q, r))
}

fn bench_mpc(c: &mut Criterion) {
    let Some((ad, bd, q, r)) = plant() else {
        eprintln!("small-bike-lateral preset unavailable; skipping the MPC benches");
        return;
    };
    // A small state (no constraint active) and a 15 deg/s kick (the voltage saturates).
    let small = DVector::from_vec(vec![0.0, 0.5f64.to_radians(), 0.0, 0.0, 0.0]);
    let kick = DVector::from_vec(vec![0.0, 15f64.to_radians(), 0.0, 0.0, 0.0]);
    for horizon in [20, 50] {
        let voltage_box = MpcSettings::new(horizon, vec![30.0]);
        let mut with_box = voltage_box.clone();
        with_box.state_bounds = vec![StateBound {
            state_index: 2,
            limit: 45f64.to_radians(),
        }];
        for (name, settings) in [
            ("voltage box", &voltage_box),
            ("voltage + pendulum box", &with_box),
        ] {
            let Ok(mut mpc) = Mpc::new(&ad, &bd, &q, &r, settings) else {
                eprintln!("MPC set-up failed; skipping");
                return;
            };
            for (label, x) in [("inactive", &small), ("saturating kick", &kick)] {
                c.bench_function(&format!("mpc step N={horizon}, {name}, {label}"), |bench| {
                    bench.iter(|| black_box(mpc.control(black_box(x))))
                });
            }
        }
    }
    let voltage_box = MpcSettings::new(20, vec![30.0]);
    c.bench_function("mpc set-up N=20, voltage box", |bench| {
        bench.iter(|| black_box(Mpc::new(&ad, &bd, &q, &r, black_box(&voltage_box))))
    });
}

criterion_group!(benches, bench_mpc);
criterion_main!(benches);
