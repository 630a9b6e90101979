//! Closed-loop simulation speed: one nonlinear run of 5 s at a 1 ms RK4 step.
//!
//! `cargo bench -p standstill-control --bench closed_loop`. Target: under 1 ms per run.
//! The initial disturbance is small (1 deg/s) so that every run covers the whole 5 s.
#![allow(missing_docs)]
use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use standstill_control::design::{
    DlqrDesignSettings, PendulumMechanism, PoleDesignSettings, dlqr_feedback,
    pole_placement_feedback,
};
use standstill_control::recovery::simulate_judged;

fn closed_loop(c: &mut Criterion) {
    // The paper's poles and DLQR weights, from the preset (one source of truth).
    let Ok(preset) = standstill_dynamics::builtin_preset("small-bike-lateral") else {
        panic!("built-in preset")
    };
    let Ok(poles) = <[f64; 4]>::try_from(preset.design.poles.as_slice()) else {
        panic!("four poles")
    };
    let Some(study) = preset.dlqr else {
        panic!("the preset's DLQR study")
    };
    let Ok(q) = <[f64; 5]>::try_from(study.q_diag.as_slice()) else {
        panic!("five weights")
    };
    let Ok(mut s) = PoleDesignSettings::paper_lateral("small-bike-lateral") else {
        panic!("built-in preset")
    };
    s.initial_roll_rate_rad_s = 1.0_f64.to_radians();
    let bike = s.base.bike();
    let Ok(fb) = pole_placement_feedback(&bike, &poles) else {
        panic!("place")
    };
    let (x0, settings, criteria) = (s.initial_state(), s.sim_settings(), s.recovery);
    c.bench_function("simulate lateral, continuous feedback, 5 s at 1 ms", |b| {
        // Judged too (metrics and verdict), as every run of the design study is.
        b.iter(|| simulate_judged(black_box(&bike), &fb, black_box(&x0), &settings, &criteria))
    });

    let Ok(mut d) = DlqrDesignSettings::paper() else {
        panic!("built-in preset")
    };
    d.initial_roll_rate_rad_s = 1.0_f64.to_radians();
    let model = d.model();
    let Ok(fb) = dlqr_feedback(&model, &q, study.r, d.dt_s) else {
        panic!("dlqr")
    };
    let (x0, settings, criteria) = (d.initial_state(), d.sim_settings(), d.recovery);
    c.bench_function("simulate motor model, DLQR at 10 ms, 5 s at 1 ms", |b| {
        b.iter(|| simulate_judged(black_box(&model), &fb, black_box(&x0), &settings, &criteria))
    });
}

criterion_group!(benches, closed_loop);
criterion_main!(benches);
