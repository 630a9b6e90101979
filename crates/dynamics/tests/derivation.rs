//! The models against the Euler-Lagrange derivation of `scripts/derive_models.py`
//! (sympy, 40-digit arithmetic; lateral bike from KE (4) and the corrected PE, vertical
//! bike from its two-link geometry). Regenerate the fixture with
//! `python3 scripts/derive_models.py`; `--check` says whether it is stale.
#![allow(clippy::unwrap_used)]

mod common;

use common::max_rel_err;
use nalgebra::{SMatrix, SVector};
use serde_json::Value;
use standstill_dynamics::Model;

const FIXTURE: &str = include_str!("fixtures/euler_lagrange.json");
const TOLERANCE: f64 = 1e-10;

fn floats(v: &Value) -> Vec<f64> {
    match v {
        Value::Array(items) => items.iter().flat_map(floats).collect(),
        Value::Number(n) => vec![n.as_f64().unwrap()],
        other => panic!("not a number: {other}"),
    }
}

/// Holds `model` to every point of one fixture case; returns the number of points.
fn check_case<M: Model<NX, 1>, const NX: usize>(model: &M, case: &Value) -> usize {
    let label = format!("{} / {}", case["preset"], case["model"]);
    let points = case["points"].as_array().unwrap();
    for (i, point) in points.iter().enumerate() {
        let x = SVector::<f64, NX>::from_column_slice(&floats(&point["x"]));
        let u = SVector::<f64, 1>::from_column_slice(&floats(&point["u"]));
        let f = model.f(&x, &u);
        let (a, b) = model.jacobians(&x, &u);
        // The fixture stores df/dx row by row.
        let a_rows: Vec<f64> = a.transpose().iter().copied().collect();
        let checks = [
            ("f", f.as_slice().to_vec(), floats(&point["f"])),
            ("df/dx", a_rows, floats(&point["dfdx"])),
            ("df/du", b.as_slice().to_vec(), floats(&point["dfdu"])),
            ("energy", vec![model.energy(&x)], floats(&point["energy"])),
        ];
        for (what, actual, expected) in checks {
            let err = max_rel_err(&actual, &expected);
            assert!(
                err < TOLERANCE,
                "{label}, point {i}, {what}: relative error {err:e}\n model   {actual:?}\n derived {expected:?}"
            );
        }
    }
    points.len()
}

/// The fixture was derived with the presets as they are now (else rerun the script).
#[test]
fn the_fixture_was_derived_from_the_current_presets() {
    let fixture: Value = serde_json::from_str(FIXTURE).unwrap();
    for case in fixture["cases"].as_array().unwrap() {
        let name = case["preset"].as_str().unwrap();
        let preset = standstill_dynamics::builtin_preset(name).unwrap();
        let mut current = match serde_json::to_value(preset.bike).unwrap() {
            Value::Object(map) => map,
            other => panic!("{other}"),
        };
        current.remove("kind");
        if case["model"].as_str().unwrap().ends_with("+motor") {
            let Value::Object(motor) = serde_json::to_value(preset.motor).unwrap() else {
                panic!()
            };
            for (k, v) in motor {
                current.insert(format!("motor.{k}"), v);
            }
        }
        assert_eq!(
            Value::Object(current),
            case["parameters"],
            "{name}: the fixture is stale; run `python3 scripts/derive_models.py`"
        );
    }
}

#[test]
fn every_model_and_preset_matches_the_euler_lagrange_derivation() {
    let fixture: Value = serde_json::from_str(FIXTURE).unwrap();
    let mut seen = Vec::new();
    let mut points = 0;
    for case in fixture["cases"].as_array().unwrap() {
        let preset = case["preset"].as_str().unwrap();
        let model = case["model"].as_str().unwrap();
        points += match model {
            "lateral" => check_case(&common::lateral(preset), case),
            "lateral+motor" => check_case(&common::lateral_motor(preset), case),
            "vertical" => check_case(&common::vertical(preset), case),
            "vertical+motor" => check_case(&common::vertical_motor(preset), case),
            other => panic!("unknown model {other} in the fixture"),
        };
        seen.push(format!("{preset}/{model}"));
    }
    // Every preset with and without the motor, so that a shrunken fixture cannot pass.
    seen.sort();
    let mut expected: Vec<String> = [
        "large-bike-lateral/lateral",
        "large-bike-lateral/lateral+motor",
        "small-bike-lateral/lateral",
        "small-bike-lateral/lateral+motor",
        "small-bike-vertical/vertical",
        "small-bike-vertical/vertical+motor",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    expected.sort();
    assert_eq!(seen, expected);
    assert!(points >= 30);
}

/// The vertical model's mass matrix is the Hessian of its kinetic energy in the
/// velocities, computed from the energy by second differences (exact for a quadratic).
#[test]
fn vertical_mass_matrix_is_the_hessian_of_the_energy() {
    let bike = common::vertical("small-bike-vertical");
    for th2 in [-1.0, -0.3, 0.0, 0.4, 1.3] {
        let x0 = SVector::<f64, 4>::new(0.2, 0.0, th2, 0.0);
        let m = bike.mass_matrix(&x0);
        let e = |w1: f64, w2: f64| bike.energy(&SVector::<f64, 4>::new(0.2, w1, th2, w2));
        let h = 0.5;
        let h11 = (e(h, 0.0) - 2.0 * e(0.0, 0.0) + e(-h, 0.0)) / (h * h);
        let h22 = (e(0.0, h) - 2.0 * e(0.0, 0.0) + e(0.0, -h)) / (h * h);
        let h12 = (e(h, h) - e(h, -h) - e(-h, h) + e(-h, -h)) / (4.0 * h * h);
        let hessian = SMatrix::<f64, 2, 2>::new(h11, h12, h12, h22);
        assert!(
            (hessian - m).abs().max() < 1e-9 * m.abs().max(),
            "th2 = {th2}: M = {m}, Hessian of KE = {hessian}"
        );
    }
}

/// The paper prints `M12 = a + b cos th2`; the derivation gives `g + b cos th2`. With the
/// printed entry the matrix of the paper's own bike is indefinite (so it is no kinetic
/// energy), while the derived one is positive definite; and the model uses the derived.
#[test]
fn vertical_printed_off_diagonal_is_wrong_and_the_model_uses_the_derived_one() {
    let p = common::vertical_params("small-bike-vertical");
    let a = p.bike_mass_kg * p.bike_com_height_m.powi(2)
        + p.bike_inertia_com_kg_m2
        + p.pendulum_mass_kg * p.pendulum_hinge_height_m.powi(2);
    let b = p.pendulum_mass_kg * p.pendulum_hinge_height_m * p.pendulum_length_m;
    let g = p.pendulum_mass_kg * p.pendulum_length_m.powi(2) + p.pendulum_inertia_kg_m2;
    let bike = common::vertical("small-bike-vertical");
    for th2 in [-1.0f64, 0.0, 0.7] {
        let c = th2.cos();
        let printed = SMatrix::<f64, 2, 2>::new(a + g + 2.0 * b * c, a + b * c, a + b * c, g);
        assert!(
            printed.determinant() < 0.0,
            "printed M at th2 = {th2} should be indefinite: det {}",
            printed.determinant()
        );
        let derived = SMatrix::<f64, 2, 2>::new(a + g + 2.0 * b * c, g + b * c, g + b * c, g);
        assert!(derived.determinant() > 0.0);
        let m = bike.mass_matrix(&SVector::<f64, 4>::new(0.0, 0.0, th2, 0.0));
        assert!((m - derived).abs().max() < 1e-14 * derived.abs().max());
    }
}
