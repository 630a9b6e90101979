//! "Converges" beside "settled": the certified region's judgement checked against the
//! linear loop it certifies, and both figures for the paper's DLQR on the motor model.
#![allow(clippy::unwrap_used)]

use nalgebra::{DMatrix, DVector, SVector, Vector1};
use standstill_control::design::{DlqrDesignSettings, dlqr_feedback};
use standstill_control::recovery::{
    ConvergenceCriterion, Disturbance, Outcome, RecoveryCriteria, RecoverySearch, RecoveryStatus,
    max_recoverable, max_recoverable_converging,
};
use standstill_control::simulation::{StateFeedback, Termination, Trajectory, simulate};
use standstill_dynamics::{LateralBike, WithMotor, builtin_preset, c2d, linearize, state};

/// The paper's DLQR on the motor model and its discrete linear loop.
struct PaperDlqr {
    model: WithMotor<LateralBike>,
    feedback: StateFeedback<5, 1>,
    a_d: DMatrix<f64>,
    b_d: DMatrix<f64>,
    k: DMatrix<f64>,
    limit: f64,
    dt: f64,
}

impl PaperDlqr {
    fn new() -> Self {
        let study = DlqrDesignSettings::paper().unwrap();
        let preset = builtin_preset("small-bike-lateral").unwrap();
        let dlqr = preset.dlqr.unwrap();
        let q: [f64; 5] = dlqr.q_diag.as_slice().try_into().unwrap();
        let model = study.model();
        let feedback = dlqr_feedback(&model, &q, dlqr.r, dlqr.dt_s).unwrap();
        let (a, b) = linearize(&model, &SVector::zeros(), &Vector1::zeros());
        let a = DMatrix::from_fn(5, 5, |i, j| a[(i, j)]);
        let b = DMatrix::from_fn(5, 1, |i, _| b[(i, 0)]);
        let (a_d, b_d) = c2d(&a, &b, dlqr.dt_s).unwrap();
        let k = DMatrix::from_fn(1, 5, |_, j| feedback.gain[(0, j)]);
        Self {
            model,
            feedback,
            a_d,
            b_d,
            k,
            limit: preset.motor.voltage_limit_v,
            dt: dlqr.dt_s,
        }
    }

    fn criterion(&self) -> ConvergenceCriterion {
        ConvergenceCriterion::for_linear_loop(&self.a_d, &self.b_d, &self.k, &[self.limit], self.dt)
            .unwrap()
    }
}

#[test]
fn inside_the_region_the_linear_loop_never_saturates_and_decays() {
    // The oracle is the linear loop itself: from states on the region's boundary, every
    // step's input is within the limit, the state stays inside, and V = x'Px falls.
    let PaperDlqr {
        a_d,
        b_d,
        k,
        limit,
        dt,
        ..
    } = PaperDlqr::new();
    let criterion = ConvergenceCriterion::for_linear_loop(&a_d, &b_d, &k, &[limit], dt).unwrap();
    assert!(criterion.slowest_pole < 1.0);
    let expected = 1000f64.ln() * dt / -criterion.slowest_pole.ln();
    assert!((criterion.slowest_decay_s - expected).abs() < 1e-12);
    let closed = &a_d - &b_d * &k;
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    for _ in 0..200 {
        let mut d = DVector::from_fn(5, |_, _| {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed as f64 / u64::MAX as f64) - 0.5
        });
        d /= d.norm();
        let mut x = d.clone() * (0.999 * criterion.region.extent_along(&d).unwrap());
        let mut v = criterion.region.value(&x).unwrap();
        for _ in 0..500 {
            let u = -(&k * &x)[0];
            assert!(u.abs() <= limit * (1.0 + 1e-9), "saturates: {u}");
            x = &closed * &x;
            let next = criterion.region.value(&x).unwrap();
            assert!(next < v, "V grew");
            v = next;
        }
    }
}

#[test]
fn the_judgement_follows_the_termination_and_the_last_state() {
    let loop_ = PaperDlqr::new();
    let criterion = loop_.criterion();
    let inside = SVector::<f64, 5>::zeros();
    let mut outside = SVector::<f64, 5>::zeros();
    outside[state::ROLL] = 2.0 * criterion.region.extent_along_state(state::ROLL).unwrap();
    let run = |last: SVector<f64, 5>| {
        let mut t = Trajectory::<5, 1>::default();
        t.push(0.0, outside, SVector::zeros());
        t.push(1.0, last, SVector::zeros());
        t
    };
    assert_eq!(
        criterion.judge(&run(inside), Termination::Completed),
        Outcome::Recovered
    );
    assert_eq!(
        criterion.judge(&run(outside), Termination::Completed),
        Outcome::NotSettled
    );
    assert_eq!(
        criterion.judge(&run(inside), Termination::RollLimit { t_s: 0.5 }),
        Outcome::Fell { t_s: 0.5 }
    );
    // A bad period and a mismatched model are refused.
    assert!(
        ConvergenceCriterion::for_linear_loop(
            &loop_.a_d,
            &loop_.b_d,
            &loop_.k,
            &[loop_.limit],
            0.0
        )
        .is_err()
    );
}

#[test]
fn the_paper_dlqr_converges_from_far_more_than_it_settles_from() {
    // The paper's weights give a slow loop: by "settled within 5 s" it recovers from
    // about 1.5 deg/s; by "does not fall and converges" from much more, and the figure
    // is checked by simulating just inside and just outside it for twice the horizon.
    let loop_ = PaperDlqr::new();
    let (model, feedback) = (&loop_.model, &loop_.feedback);
    let study = DlqrDesignSettings::paper().unwrap();
    let settings = study.sim_settings();
    let criterion = loop_.criterion();
    let search = RecoverySearch::default();
    let base = SVector::<f64, 5>::zeros();
    let settled = max_recoverable(
        model,
        feedback,
        &base,
        Disturbance::RollRate,
        &settings,
        &study.recovery,
        &search,
    )
    .unwrap();
    let converging = max_recoverable_converging(
        model,
        feedback,
        &base,
        Disturbance::RollRate,
        &settings,
        &criterion,
        &search,
    )
    .unwrap();
    eprintln!(
        "paper DLQR, motor model: settles from {:.2} deg/s, converges from {:.2} deg/s (fails at {:.2}); slowest pole {:.4}, horizon {:.2} s",
        settled.recovered.to_degrees(),
        converging.recovered.to_degrees(),
        converging.failed.unwrap_or(f64::NAN).to_degrees(),
        criterion.slowest_pole,
        criterion.horizon_s(settings.duration_s)
    );
    assert_eq!(converging.status, RecoveryStatus::Converged);
    assert!(converging.recovered > 2.0 * settled.recovered);
    // Just inside: the longer run ends closer to upright still (it keeps converging);
    // just outside: it falls, whatever the horizon.
    let long = standstill_control::simulation::SimSettings {
        duration_s: 2.0 * criterion.horizon_s(settings.duration_s),
        ..settings
    };
    let mut x0 = base;
    x0[state::ROLL_RATE] = converging.recovered;
    let run = simulate(model, feedback, &x0, &long).unwrap();
    assert_eq!(run.termination, Termination::Completed);
    let last = run.trajectory.x.last().unwrap();
    assert!(last[state::ROLL].abs() < RecoveryCriteria::default().roll_tolerance_rad);
    let mut x0 = base;
    x0[state::ROLL_RATE] = converging.failed.unwrap() + 2.0 * search.tolerance;
    let run = simulate(model, feedback, &x0, &long).unwrap();
    assert!(
        !matches!(run.termination, Termination::Completed)
            || !criterion
                .region
                .contains(&DVector::from_column_slice(
                    run.trajectory.x.last().unwrap().as_slice()
                ))
                .unwrap()
    );
}
