//! RK4 is fourth order: halving the step divides the global error by about 2^4 = 16.
//! The reference is a tight Dormand-Prince solution.
#![allow(clippy::unwrap_used)]

mod common;

use nalgebra::{SVector, Vector1, Vector4};
use standstill_dynamics::{DopriOptions, Model, dopri5, rk4_step};

fn rk4_to<M: Model<4, 1>>(model: &M, x0: Vector4<f64>, t_end: f64, steps: usize) -> Vector4<f64> {
    let dt = t_end / steps as f64;
    let mut x = x0;
    for _ in 0..steps {
        x = rk4_step(model, &x, &Vector1::new(0.3), dt);
    }
    x
}

fn check_order<M: Model<4, 1>>(model: &M, label: &str) {
    let x0 = Vector4::new(0.09, 0.5, 0.35, 1.7);
    let t_end = 1.0;
    let options = DopriOptions {
        rtol: 1e-14,
        atol: 1e-14,
        ..DopriOptions::default()
    };
    let (xs, _) = dopri5(
        model,
        &x0,
        |_, _| Vector1::new(0.3),
        &[0.0, t_end],
        &options,
    )
    .unwrap();
    let reference: SVector<f64, 4> = xs[1];
    let errors: Vec<f64> = [100usize, 200, 400]
        .iter()
        .map(|&n| (rk4_to(model, x0, t_end, n) - reference).abs().max())
        .collect();
    eprintln!("{label}: RK4 errors at 1 s with 100, 200, 400 steps: {errors:?}");
    for pair in errors.windows(2) {
        let ratio = pair[0] / pair[1];
        assert!(
            (13.0..19.0).contains(&ratio),
            "{label}: errors {errors:?}, ratio {ratio} not about 16"
        );
    }
}

#[test]
fn rk4_is_fourth_order_on_the_lateral_bike() {
    check_order(&common::lateral("small-bike-lateral"), "lateral");
}

#[test]
fn rk4_is_fourth_order_on_the_vertical_bike() {
    check_order(&common::vertical("small-bike-vertical"), "vertical");
}
