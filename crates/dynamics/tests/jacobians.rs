//! The analytic Jacobians against central finite differences of `f`, at 100 random
//! states and inputs per model.
#![allow(clippy::unwrap_used)]

mod common;

use nalgebra::SVector;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use standstill_dynamics::{Model, linearize};

const TOLERANCE: f64 = 1e-6;

fn random_point<const NX: usize>(rng: &mut ChaCha8Rng) -> (SVector<f64, NX>, SVector<f64, 1>) {
    let mut x = SVector::<f64, NX>::zeros();
    x[0] = rng.random_range(-0.8..0.8);
    x[1] = rng.random_range(-4.0..4.0);
    x[2] = rng.random_range(-1.5..1.5);
    x[3] = rng.random_range(-8.0..8.0);
    if NX == 5 {
        x[4] = rng.random_range(-6.0..6.0);
    }
    (x, SVector::<f64, 1>::new(rng.random_range(-30.0..30.0)))
}

/// Largest column-wise relative error `||J_col - FD_col||_inf / ||FD_col||_inf` (a
/// column that is zero is compared absolutely).
fn column_error<const R: usize, const C: usize>(
    analytic: &nalgebra::SMatrix<f64, R, C>,
    numeric: &nalgebra::SMatrix<f64, R, C>,
) -> f64 {
    (0..C)
        .map(|j| {
            let diff = (analytic.column(j) - numeric.column(j)).abs().max();
            diff / numeric.column(j).abs().max().max(1.0e-3)
        })
        .fold(0.0, f64::max)
}

fn check<M: Model<NX, 1>, const NX: usize>(model: &M, label: &str, seed: u64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for point in 0..100 {
        let (x, u) = random_point::<NX>(&mut rng);
        let (a, b) = model.jacobians(&x, &u);
        let mut a_fd = nalgebra::SMatrix::<f64, NX, NX>::zeros();
        for j in 0..NX {
            let h = 1e-5 * x[j].abs().max(1.0);
            let mut xp = x;
            let mut xm = x;
            xp[j] += h;
            xm[j] -= h;
            a_fd.set_column(j, &((model.f(&xp, &u) - model.f(&xm, &u)) / (2.0 * h)));
        }
        let h = 1e-5 * u[0].abs().max(1.0);
        let up = SVector::<f64, 1>::new(u[0] + h);
        let um = SVector::<f64, 1>::new(u[0] - h);
        let b_fd = (model.f(&x, &up) - model.f(&x, &um)) / (2.0 * h);
        let err_a = column_error(&a, &a_fd);
        let err_b = column_error(&b, &nalgebra::SMatrix::<f64, NX, 1>::from(b_fd));
        assert!(
            err_a < TOLERANCE && err_b < TOLERANCE,
            "{label}, point {point} x = {x:?}: df/dx error {err_a:e}, df/du error {err_b:e}\nA = {a}\nA_fd = {a_fd}"
        );
        // linearize is the Jacobians.
        assert_eq!(linearize(model, &x, &u), (a, b));
    }
}

#[test]
fn lateral_jacobians_match_finite_differences() {
    check(&common::lateral("small-bike-lateral"), "small lateral", 1);
    check(&common::lateral("large-bike-lateral"), "large lateral", 2);
}

#[test]
fn lateral_motor_jacobians_match_finite_differences() {
    check(
        &common::lateral_motor("small-bike-lateral"),
        "small lateral + motor",
        3,
    );
}

#[test]
fn vertical_jacobians_match_finite_differences() {
    check(&common::vertical("small-bike-vertical"), "vertical", 4);
}

#[test]
fn vertical_motor_jacobians_match_finite_differences() {
    check(
        &common::vertical_motor("small-bike-vertical"),
        "vertical + motor",
        5,
    );
}
