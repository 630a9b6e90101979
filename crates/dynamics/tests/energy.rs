//! Conservation of energy: unforced (`U = 0`), each bicycle's `KE + PE` is a first
//! integral of the equations of motion, so an accurate integration must keep it.
#![allow(clippy::unwrap_used)]

mod common;

use nalgebra::{SVector, Vector1, Vector4};
use standstill_dynamics::{DopriOptions, Model, dopri5, rk4_step};

/// Roll 5 deg, roll rate 30 deg/s, pendulum 20 deg, pendulum rate 100 deg/s.
fn far_from_upright() -> Vector4<f64> {
    Vector4::new(
        5f64.to_radians(),
        30f64.to_radians(),
        20f64.to_radians(),
        100f64.to_radians(),
    )
}

fn max_relative_drift<M: Model<NX, 1>, const NX: usize>(
    model: &M,
    states: &[SVector<f64, NX>],
) -> f64 {
    let e0 = model.energy(&states[0]);
    states
        .iter()
        .map(|x| ((model.energy(x) - e0) / e0).abs())
        .fold(0.0, f64::max)
}

fn dopri_drift<M: Model<NX, 1>, const NX: usize>(model: &M, x0: SVector<f64, NX>) -> f64 {
    let grid: Vec<f64> = (0..=1000).map(|i| i as f64 * 0.01).collect();
    let options = DopriOptions {
        rtol: 1e-12,
        atol: 1e-12,
        ..DopriOptions::default()
    };
    let (xs, _) = dopri5(model, &x0, |_, _| Vector1::new(0.0), &grid, &options).unwrap();
    // The motion is far from trivial: the bicycle falls over (no ground in the model).
    assert!(xs.iter().any(|x| x[0].abs() > 1.0));
    max_relative_drift(model, &xs)
}

fn rk4_drift<M: Model<NX, 1>, const NX: usize>(model: &M, x0: SVector<f64, NX>) -> f64 {
    let mut xs = vec![x0];
    let mut x = x0;
    for _ in 0..10_000 {
        x = rk4_step(model, &x, &Vector1::new(0.0), 1e-3);
        xs.push(x);
    }
    max_relative_drift(model, &xs)
}

fn motor_state(x: Vector4<f64>) -> SVector<f64, 5> {
    SVector::<f64, 5>::new(x[0], x[1], x[2], x[3], 0.0)
}

#[test]
fn lateral_bikes_conserve_energy_under_dopri5() {
    for name in ["small-bike-lateral", "large-bike-lateral"] {
        let drift = dopri_drift(&common::lateral(name), far_from_upright());
        eprintln!("{name}: dopri5 max |E(t) - E(0)| / |E(0)| over 10 s = {drift:e}");
        assert!(drift < 1e-8, "{name}: dopri5 energy drift {drift:e}");
    }
}

#[test]
fn lateral_bikes_conserve_energy_under_rk4_at_1_ms() {
    for name in ["small-bike-lateral", "large-bike-lateral"] {
        let drift = rk4_drift(&common::lateral(name), far_from_upright());
        eprintln!("{name}: RK4 1 ms max |E(t) - E(0)| / |E(0)| over 10 s = {drift:e}");
        assert!(drift < 1e-6, "{name}: RK4 energy drift {drift:e}");
    }
}

#[test]
fn vertical_bike_conserves_energy() {
    let bike = common::vertical("small-bike-vertical");
    let drift = dopri_drift(&bike, far_from_upright());
    eprintln!("small-bike-vertical: dopri5 max relative energy drift over 10 s = {drift:e}");
    assert!(drift < 1e-8, "dopri5 energy drift {drift:e}");
    let drift = rk4_drift(&bike, far_from_upright());
    eprintln!("small-bike-vertical: RK4 1 ms max relative energy drift over 10 s = {drift:e}");
    assert!(drift < 1e-6, "RK4 energy drift {drift:e}");
}

/// With zero voltage the motor is a damper: the bicycle's energy plus the inductor's
/// `1/2 L i^2` (`i = U / k_t`) changes at exactly `-R i^2`, the power burnt in the
/// armature. A check that `WithMotor` couples the torque state into the bicycle with the
/// right signs.
#[test]
fn a_shorted_motor_dissipates_exactly_its_resistive_power() {
    let model = common::lateral_motor("small-bike-lateral");
    let m = model.motor;
    let current = |x: &SVector<f64, 5>| x[4] / m.torque_constant_nm_per_a;
    let total = |x: &SVector<f64, 5>| model.energy(x) + 0.5 * m.inductance_h * current(x).powi(2);
    let mut x = motor_state(far_from_upright());
    x[4] = 2.0; // some torque, so that the inductor holds energy too
    let e0 = total(&x);
    let dt = 1e-4;
    let mut burnt = 0.0;
    for _ in 0..5000 {
        let p0 = m.resistance_ohm * current(&x).powi(2);
        x = rk4_step(&model, &x, &Vector1::new(0.0), dt);
        let p1 = m.resistance_ohm * current(&x).powi(2);
        burnt += 0.5 * (p0 + p1) * dt; // trapezoid: O(dt^2) error
    }
    let lost = e0 - total(&x);
    assert!(burnt > 1e-2, "no dissipation to check: {burnt}");
    assert!(
        ((lost - burnt) / burnt).abs() < 1e-5,
        "energy lost {lost} J, resistive loss {burnt} J"
    );
}
