//! `f` and the energy against the formulation they had before their sine and cosine
//! became the crate's inline `sin_cos` (commit 4e2b1f6): the same equations written out
//! here from the parameters, on the C library's `f64::sin_cos`, at random states. They
//! must agree to rounding (normwise relative, 1e-13).
#![allow(clippy::unwrap_used)]

mod common;

use nalgebra::{SVector, Vector1};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use standstill_dynamics::{LateralParams, Model, MotorParams, VerticalParams};

const TOLERANCE: f64 = 1e-13;

/// Normwise relative difference `max |a - b| / max |b|`: an entry that is small by
/// cancellation among large terms is held to the scale of the vector, not to itself.
fn max_rel_err(actual: &[f64], expected: &[f64]) -> f64 {
    let scale = expected
        .iter()
        .fold(f64::MIN_POSITIVE, |m, v| m.max(v.abs()));
    let diff = actual
        .iter()
        .zip(expected)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    diff / scale
}

/// The lateral bike's `[roll'', pendulum'']` and energy as `lateral.rs` had them, with
/// the size of the energy's terms.
fn lateral_oracle(p: &LateralParams, x: &SVector<f64, 4>, torque: f64) -> ([f64; 2], [f64; 2]) {
    let ml = p.pendulum_mass_kg * p.pendulum_length_m;
    let ml2 = ml * p.pendulum_length_m;
    let ir2 = p.bike_roll_inertia_kg_m2 + p.pendulum_mass_kg * p.pendulum_hinge_height_m.powi(2);
    let ixx2 = p.pendulum_inertia_xx_kg_m2 + ml2;
    let iyy = p.pendulum_inertia_yy_kg_m2;
    let izz2 = p.pendulum_inertia_zz_kg_m2 + ml2;
    let mlh = ml * p.pendulum_hinge_height_m;
    let mhg = p.gravity_m_s2
        * (p.bike_mass_kg * p.bike_com_height_m + p.pendulum_mass_kg * p.pendulum_hinge_height_m);
    let mgl = ml * p.gravity_m_s2;
    let (sin_roll, cos_roll) = x[0].sin_cos();
    let (sin_n, cos_n) = x[2].sin_cos();
    let (roll_rate, n_rate) = (x[1], x[3]);
    let d = ixx2 - iyy;
    let sin_2n = 2.0 * sin_n * cos_n;
    let m11 = ixx2 * sin_n * sin_n + iyy * cos_n * cos_n + ir2;
    let m12 = -mlh * cos_n;
    let m22 = izz2;
    let rhs1 = -d * sin_2n * roll_rate * n_rate - mlh * sin_n * n_rate * n_rate + mhg * sin_roll
        - mgl * sin_n * cos_roll;
    let rhs2 = torque + 0.5 * d * sin_2n * roll_rate * roll_rate - mgl * cos_n * sin_roll;
    let det = m11 * m22 - m12 * m12;
    let acc = [
        (m22 * rhs1 - m12 * rhs2) / det,
        (m11 * rhs2 - m12 * rhs1) / det,
    ];
    let kinetic = 0.5
        * (m11 * roll_rate * roll_rate + 2.0 * m12 * roll_rate * n_rate + izz2 * n_rate * n_rate);
    (
        acc,
        [
            kinetic + mhg * cos_roll + mgl * sin_n * sin_roll,
            kinetic + mhg + mgl,
        ],
    )
}

/// The vertical bike's `[theta1'', theta2'']` and energy as `vertical.rs` had them, with
/// the size of the energy's terms.
fn vertical_oracle(p: &VerticalParams, x: &SVector<f64, 4>, torque: f64) -> ([f64; 2], [f64; 2]) {
    let (m1, lg1, m2, l1, lg2) = (
        p.bike_mass_kg,
        p.bike_com_height_m,
        p.pendulum_mass_kg,
        p.pendulum_hinge_height_m,
        p.pendulum_length_m,
    );
    let a = m1 * lg1 * lg1 + p.bike_inertia_com_kg_m2 + m2 * l1 * l1;
    let b = m2 * l1 * lg2;
    let j = m2 * lg2 * lg2 + p.pendulum_inertia_kg_m2;
    let k1 = (m1 * lg1 + m2 * l1) * p.gravity_m_s2;
    let k2 = m2 * lg2 * p.gravity_m_s2;
    let (s1, c1) = x[0].sin_cos();
    let (s2, c2) = x[2].sin_cos();
    let s12 = (x[0] + x[2]).sin();
    let c12 = (x[0] + x[2]).cos();
    let (w1, w2) = (x[1], x[3]);
    let m12 = j + b * c2;
    let m11 = a + j + 2.0 * b * c2;
    let rhs1 = b * w2 * (2.0 * w1 + w2) * s2 + k1 * s1 + k2 * s12;
    let rhs2 = torque - b * w1 * w1 * s2 + k2 * s12;
    let det = m11 * j - m12 * m12;
    let acc = [
        (j * rhs1 - m12 * rhs2) / det,
        (m11 * rhs2 - m12 * rhs1) / det,
    ];
    let kinetic = 0.5 * (m11 * w1 * w1 + 2.0 * m12 * w1 * w2 + j * w2 * w2);
    (acc, [kinetic + k1 * c1 + k2 * c12, kinetic + k1 + k2])
}

/// The motor law as `motor.rs` has it: `U' = -(R/L) U + (k_t/L) V - (k_t^2/L) n'`.
fn torque_rate(m: &MotorParams, x: &SVector<f64, 5>, volts: f64) -> f64 {
    let kt = m.torque_constant_nm_per_a;
    (-m.resistance_ohm * x[4] + kt * volts - kt * kt * x[3]) / m.inductance_h
}

/// A random state: angles over several turns (every quadrant of the reduction),
/// rates and torques over what a falling bicycle reaches.
fn random_state(rng: &mut ChaCha8Rng) -> (SVector<f64, 5>, f64) {
    let x = SVector::<f64, 5>::new(
        rng.random_range(-20.0..20.0),
        rng.random_range(-10.0..10.0),
        rng.random_range(-20.0..20.0),
        rng.random_range(-20.0..20.0),
        rng.random_range(-6.0..6.0),
    );
    (x, rng.random_range(-30.0..30.0))
}

fn bike_part(x: &SVector<f64, 5>) -> SVector<f64, 4> {
    SVector::<f64, 4>::new(x[0], x[1], x[2], x[3])
}

fn check<B: Model<4, 1> + Copy>(
    label: &str,
    bike: &B,
    motor: &MotorParams,
    oracle: impl Fn(&SVector<f64, 4>, f64) -> ([f64; 2], [f64; 2]),
) {
    let with_motor = standstill_dynamics::WithMotor::new(*bike, *motor);
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let mut worst = (0.0f64, 0.0f64);
    for _ in 0..2000 {
        let (x, u) = random_state(&mut rng);
        let x4 = bike_part(&x);
        // The torque-input bike, driven by u as a torque.
        let ([acc1, acc2], [energy, energy_scale]) = oracle(&x4, u);
        let expected = [x4[1], acc1, x4[3], acc2];
        let f = bike.f(&x4, &Vector1::new(u));
        let e = max_rel_err(f.as_slice(), &expected);
        // The energy against the size of its terms (it may cancel to near zero).
        let e_energy = (bike.energy(&x4) - energy).abs() / energy_scale;
        // The motor model, driven by u as a voltage: its torque state drives the bike.
        let ([acc1, acc2], _) = oracle(&x4, x[4]);
        let expected = [x[1], acc1, x[3], acc2, torque_rate(motor, &x, u)];
        let f = with_motor.f(&x, &Vector1::new(u));
        let e_motor = max_rel_err(f.as_slice(), &expected);
        worst = (worst.0.max(e).max(e_motor), worst.1.max(e_energy));
    }
    eprintln!(
        "{label}: largest relative difference of f {:e}, of the energy {:e}",
        worst.0, worst.1
    );
    assert!(
        worst.0 < TOLERANCE && worst.1 < TOLERANCE,
        "{label}: {worst:?}"
    );
}

#[test]
fn the_lateral_bike_matches_its_previous_formulation() {
    for name in ["small-bike-lateral", "large-bike-lateral"] {
        let bike = common::lateral(name);
        let p = bike.params;
        check(name, &bike, &common::motor(name), |x, u| {
            lateral_oracle(&p, x, u)
        });
    }
}

#[test]
fn the_vertical_bike_matches_its_previous_formulation() {
    let name = "small-bike-vertical";
    let bike = common::vertical(name);
    let p = bike.params;
    check(name, &bike, &common::motor(name), |x, u| {
        vertical_oracle(&p, x, u)
    });
}
