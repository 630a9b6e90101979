//! Helpers shared by the integration tests: the models of the built-in presets.
#![allow(dead_code, clippy::unwrap_used)]

use standstill_dynamics::{
    BikeParams, LateralBike, LateralParams, MotorParams, VerticalBike, VerticalParams, WithMotor,
    builtin_preset,
};

pub fn lateral(name: &str) -> LateralBike {
    let BikeParams::Lateral(p) = builtin_preset(name).unwrap().bike else {
        panic!("{name} is not a lateral bike")
    };
    LateralBike::new(p)
}

pub fn lateral_params(name: &str) -> LateralParams {
    lateral(name).params
}

pub fn vertical(name: &str) -> VerticalBike {
    let BikeParams::Vertical(p) = builtin_preset(name).unwrap().bike else {
        panic!("{name} is not a vertical bike")
    };
    VerticalBike::new(p)
}

pub fn vertical_params(name: &str) -> VerticalParams {
    vertical(name).params
}

pub fn motor(name: &str) -> MotorParams {
    builtin_preset(name).unwrap().motor
}

pub fn lateral_motor(name: &str) -> WithMotor<LateralBike> {
    WithMotor::new(lateral(name), motor(name))
}

pub fn vertical_motor(name: &str) -> WithMotor<VerticalBike> {
    WithMotor::new(vertical(name), motor(name))
}

/// Largest relative difference `|a - b| / max(|b|, floor)` over paired entries, where
/// `floor` is `1e-6` of the largest `|b|`: entries that are tiny by cancellation are
/// held to the scale of the quantity they belong to.
pub fn max_rel_err(actual: &[f64], expected: &[f64]) -> f64 {
    assert_eq!(actual.len(), expected.len());
    let scale = expected.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let floor = (1e-6 * scale).max(1e-300);
    actual
        .iter()
        .zip(expected)
        .map(|(a, b)| (a - b).abs() / b.abs().max(floor))
        .fold(0.0, f64::max)
}
