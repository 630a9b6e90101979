//! Shared pieces of the integration tests: the paper's plant, sampling inside an
//! ellipsoid, an independent check of a certificate, and the nonlinear closed loop.
#![allow(dead_code)]

use nalgebra::{DMatrix, DVector, SVector, SymmetricEigen};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use standstill_certify::{CertifiedEllipsoid, DiscretePlant, discrete_motor_plant, dlqr_gain};
use standstill_control::recovery::{RecoveryCriteria, simulate_judged};
use standstill_control::simulation::{FeedbackTiming, SimSettings, StateFeedback};
use standstill_dynamics::{builtin_preset, state};

/// The paper's study: `small-bike-lateral`'s motor model at its DLQR period, the DLQR
/// gain of the paper's weights.
pub fn paper_plant_and_dlqr() -> (DiscretePlant, DMatrix<f64>) {
    let preset = builtin_preset("small-bike-lateral").expect("built-in preset");
    let study = preset.dlqr.clone().expect("the paper's DLQR study");
    let plant = discrete_motor_plant(&preset, study.dt_s).expect("plant");
    let k = dlqr_gain(&plant.a, &plant.b, &study.q_diag, study.r).expect("dlqr");
    (plant, k)
}

/// The unit roll-rate direction of the 5-state model.
pub fn roll_rate_direction() -> DVector<f64> {
    let mut d = DVector::zeros(5);
    d[state::ROLL_RATE] = 1.0;
    d
}

/// A point uniformly distributed in the unit ball of `n` dimensions.
pub fn unit_ball_point(rng: &mut ChaCha8Rng, n: usize) -> DVector<f64> {
    // A Gaussian direction (Box-Muller) and a radius u^(1/n).
    let g = DVector::from_fn(n, |_, _| {
        let u1: f64 = rng.random::<f64>().max(1e-300);
        let u2: f64 = rng.random();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    });
    let r = rng.random::<f64>().powf(1.0 / n as f64);
    let norm = g.norm();
    g / norm * r
}

/// A point on the unit sphere.
pub fn unit_sphere_point(rng: &mut ChaCha8Rng, n: usize) -> DVector<f64> {
    let w = unit_ball_point(rng, n);
    &w / w.norm()
}

fn max_eigenvalue(m: &DMatrix<f64>) -> f64 {
    let sym = (m + m.transpose()) * 0.5;
    SymmetricEigen::new(sym).eigenvalues.max()
}

/// Checks a certificate from its matrices alone, not from the fields the crate reports:
/// `P` positive definite and the inverse of `Q`; `|H x| <= u_max` on the ellipsoid
/// (`H Q H' <= u_max^2`); both vertices `A - b K` and `A - b H` decrease `x' P x`
/// (`F' P F - P` negative definite); and, on `samples` random points of the ellipsoid,
/// the saturated linear step decreases `x' P x`. Panics with the numbers otherwise.
pub fn check_certificate(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    u_max: f64,
    e: &CertifiedEllipsoid,
    rng: &mut ChaCha8Rng,
    samples: usize,
) {
    let n = a.nrows();
    let p = &e.p;
    let q = &e.q;
    let identity_err = (p * q - DMatrix::<f64>::identity(n, n)).amax();
    assert!(
        identity_err < 1e-6,
        "P Q differs from I by {identity_err:e}"
    );
    let min_p = SymmetricEigen::new(p.clone()).eigenvalues.min();
    assert!(min_p > 0.0, "P has eigenvalue {min_p:e}");
    let h = &e.auxiliary_gain;
    let reach = (h * q * h.transpose())[(0, 0)];
    assert!(
        reach <= u_max * u_max * (1.0 + 1e-9),
        "H Q H' = {reach} above u_max^2 = {}",
        u_max * u_max
    );
    // max_x V(F x) / V(x) is the largest eigenvalue of L' F' P F L for Q = L L'
    // (L' P L = I): it must be below 1 for both vertices.
    let chol = nalgebra::Cholesky::new(q.clone()).expect("Q positive definite");
    let l = chol.l();
    for (name, f) in [("A - bK", a - b * &e.gain), ("A - bH", a - b * h)] {
        let m = l.transpose() * f.transpose() * p * &f * &l;
        let worst = max_eigenvalue(&m);
        assert!(worst < 1.0, "{name}: V grows by a factor up to {worst}");
    }
    for _ in 0..samples {
        let x = chol.l() * unit_ball_point(rng, n);
        let v = x.dot(&(p * &x));
        let u = (-(&e.gain * &x)[(0, 0)]).clamp(-u_max, u_max);
        let next = a * &x + b * u;
        let v_next = next.dot(&(p * &next));
        assert!(
            v_next < v || v == 0.0,
            "the saturated step does not decrease V: {v} -> {v_next} at {x:?}"
        );
    }
}

/// The motor model's nonlinear closed loop with `u = sat(-K x)` at the plant's period,
/// RK4 at 1 ms, judged by the default recovery criteria over `duration_s`.
pub fn recovers_nonlinear(
    plant: &DiscretePlant,
    k: &DMatrix<f64>,
    x0: &DVector<f64>,
    duration_s: f64,
) -> bool {
    let feedback = StateFeedback::<5, 1>::from_dmatrix(
        k,
        FeedbackTiming::Discrete {
            period_s: plant.dt_s,
        },
    )
    .expect("1 x 5 gain");
    let settings = SimSettings::<5>::motor_model(duration_s, plant.u_max);
    let x0 = SVector::<f64, 5>::from_column_slice(x0.as_slice());
    simulate_judged(
        &plant.model,
        &feedback,
        &x0,
        &settings,
        &RecoveryCriteria::default(),
    )
    .expect("simulation runs")
    .outcome
    .is_recovered()
}
