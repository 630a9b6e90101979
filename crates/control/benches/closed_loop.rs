//! Closed-loop simulation speed: one nonlinear run of 5 s at a 1 ms RK4 step.
//!
//! `cargo bench -p standstill-control --bench closed_loop`. Target: under 1 ms per run.
//! The initial disturbance is small (1 deg/s) so that every run covers the whole 5 s.
#![allow(missing_docs)]
use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use standstill_control::{
    DlqrDesignSettings, PendulumMechanism, PoleDesignSettings, dlqr_feedback,
    pole_placement_feedback, simulate,
};

const PAPER_POLES: [f64; 4] = [-19.7726, -15.4665, -21.7665, -11.1548];
const PAPER_Q: [f64; 5] = [5.9619e6, 2.4446, 3.4464, 7.8203e5, 9.7913e7];

fn closed_loop(c: &mut Criterion) {
    let Ok(mut s) = PoleDesignSettings::paper_lateral("small-bike-lateral") else {
        panic!("built-in preset")
    };
    s.initial_roll_rate_rad_s = 1.0_f64.to_radians();
    let bike = s.base.bike();
    let Ok(fb) = pole_placement_feedback(&bike, &PAPER_POLES) else {
        panic!("place")
    };
    let (x0, settings) = (s.initial_state(), s.sim_settings());
    c.bench_function("simulate lateral, continuous feedback, 5 s at 1 ms", |b| {
        b.iter(|| simulate(black_box(&bike), &fb, black_box(&x0), &settings))
    });

    let Ok(mut d) = DlqrDesignSettings::paper() else {
        panic!("built-in preset")
    };
    d.initial_roll_rate_rad_s = 1.0_f64.to_radians();
    let model = d.model();
    let Ok(fb) = dlqr_feedback(&model, &PAPER_Q, 2.2404, d.dt_s) else {
        panic!("dlqr")
    };
    let (x0, settings) = (d.initial_state(), d.sim_settings());
    c.bench_function("simulate motor model, DLQR at 10 ms, 5 s at 1 ms", |b| {
        b.iter(|| simulate(black_box(&model), &fb, black_box(&x0), &settings))
    });
}

criterion_group!(benches, closed_loop);
criterion_main!(benches);
