//! The design problems: scoring and the designs' controllers (the penalties, which are
//! private, are checked by the unit tests of `src/design.rs`).
#![allow(clippy::unwrap_used)]

use standstill_control::design::{
    DlqrDesignSettings, PendulumMechanism, PoleDesignSettings, design_dlqr, design_pendulum,
    evaluate_dlqr_weights, evaluate_pole_design, pole_placement_feedback,
};
use standstill_control::optimize::{GaSettings, PatternSettings, no_progress};
use standstill_control::recovery::Outcome;
use standstill_dynamics::linearize;
use standstill_dynamics::nalgebra::{Matrix4, SVector};

const PAPER_POLES: [f64; 4] = [-19.7726, -15.4665, -21.7665, -11.1548];

#[test]
fn placed_gain_puts_the_linear_poles_where_asked() {
    // Oracle: det(p I - (A - B K)) = 0 at every requested pole, relative to the scale
    // of the characteristic polynomial there.
    let s = PoleDesignSettings::paper_lateral("small-bike-lateral").unwrap();
    let bike = s.base.bike();
    let fb = pole_placement_feedback(&bike, &PAPER_POLES).unwrap();
    let (a, b) = linearize(
        &bike,
        &SVector::<f64, 4>::zeros(),
        &SVector::<f64, 1>::zeros(),
    );
    let closed = a - b * fb.gain;
    for p in PAPER_POLES {
        let m = Matrix4::<f64>::identity() * p - closed;
        let scale: f64 = PAPER_POLES.iter().map(|q| (p - q).abs().max(1.0)).product();
        assert!(
            m.determinant().abs() / scale < 1e-6,
            "pole {p}: det {}",
            m.determinant()
        );
    }
}

#[test]
fn small_disturbances_recover_under_the_papers_controllers() {
    // A linearly stable closed loop must recover from a small enough disturbance, so
    // the paper's pole sets and weights, 0.1 deg/s, recover in our nonlinear runs.
    let mut s = PoleDesignSettings::paper_lateral("small-bike-lateral").unwrap();
    s.initial_roll_rate_rad_s = 0.1_f64.to_radians();
    let e = evaluate_pole_design(
        &s,
        &[
            6.6,
            0.15,
            0.13,
            PAPER_POLES[0],
            PAPER_POLES[1],
            PAPER_POLES[2],
            PAPER_POLES[3],
        ],
    );
    let run = e.run.unwrap();
    assert_eq!(run.outcome, Outcome::Recovered);
    // A recovered design scores its first cost.
    assert_eq!(e.fitness, run.metrics.cost_area);

    let mut d = DlqrDesignSettings::paper().unwrap();
    d.initial_roll_rate_rad_s = 0.1_f64.to_radians();
    let e = evaluate_dlqr_weights(&d, &[5.9619e6, 2.4446, 3.4464, 7.8203e5, 9.7913e7], 2.2404);
    let run = e.run.unwrap();
    assert_eq!(run.outcome, Outcome::Recovered);
    assert_eq!(e.fitness, run.metrics.cost_dlqr);
}

#[test]
fn mechanism_changes_scale_the_inertia_as_m_l_squared() {
    let s = PoleDesignSettings::paper_lateral("small-bike-lateral").unwrap();
    let p = s.base;
    let q = p.with_mechanism([2.0 * p.pendulum_mass_kg, 3.0 * p.pendulum_length_m, 0.2]);
    assert!((q.pendulum_inertia_xx_kg_m2 / p.pendulum_inertia_xx_kg_m2 - 18.0).abs() < 1e-12);
    assert!((q.pendulum_inertia_zz_kg_m2 / p.pendulum_inertia_zz_kg_m2 - 18.0).abs() < 1e-12);
    assert_eq!(q.pendulum_hinge_height_m, 0.2);
    assert_eq!(q.bike_mass_kg, p.bike_mass_kg);
    let v = PoleDesignSettings::paper_vertical().unwrap().base;
    let w = v.with_mechanism([v.pendulum_mass_kg, 2.0 * v.pendulum_length_m, 0.1]);
    assert!((w.pendulum_inertia_kg_m2 / v.pendulum_inertia_kg_m2 - 4.0).abs() < 1e-12);
}

#[test]
fn small_design_runs_stay_in_bounds_and_report_their_best() {
    let mut s = PoleDesignSettings::paper_vertical().unwrap();
    s.duration_s = 2.0;
    s.ga = GaSettings {
        population: 8,
        generations: 3,
        elite_count: 1,
        seed: 3,
        ..GaSettings::default()
    };
    let d = design_pendulum(&s, &mut no_progress).unwrap();
    let bounds = s.bounds().unwrap();
    let m = d.params.mechanism();
    let x = [
        m[0], m[1], m[2], d.poles[0], d.poles[1], d.poles[2], d.poles[3],
    ];
    assert!(bounds.contains(&x), "{x:?}");
    // The reported evaluation is the GA's best, re-run.
    assert_eq!(d.evaluation.fitness, d.ga.f);
    assert_eq!(d.ga.history.len(), 3);

    let mut dl = DlqrDesignSettings::paper().unwrap();
    dl.duration_s = 2.0;
    dl.ga = s.ga.clone();
    dl.pattern = PatternSettings {
        max_evaluations: 24,
        ..PatternSettings::default()
    };
    let d = design_dlqr(&dl, &mut no_progress).unwrap();
    assert!(d.pattern.f <= d.ga.f);
    assert_eq!(d.evaluation.fitness, d.pattern.f);
    for q in d.q_diag.iter().chain([&d.r]) {
        assert!((1e-3..=1e9).contains(q), "{q}");
    }
}

#[test]
fn a_design_run_is_bit_identical_at_one_and_two_threads() {
    let mut s = PoleDesignSettings::paper_lateral("small-bike-lateral").unwrap();
    s.duration_s = 1.0;
    s.ga = GaSettings {
        population: 8,
        generations: 3,
        elite_count: 1,
        seed: 5,
        ..GaSettings::default()
    };
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| design_pendulum(&s, &mut no_progress).unwrap())
    };
    let (one, two) = (run(1), run(2));
    let bits = |d: &standstill_control::design::PoleDesign<_>| -> Vec<u64> {
        d.ga.x
            .iter()
            .chain(d.ga.history.iter().map(|h| &h.mean))
            .map(|v: &f64| v.to_bits())
            .collect()
    };
    assert_eq!(bits(&one), bits(&two));
    assert_eq!(one.ga.f.to_bits(), two.ga.f.to_bits());
}
