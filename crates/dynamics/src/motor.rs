//! A bicycle driven by the DC motor. SKELETON: bodies filled in by issue 2.

use nalgebra::{SMatrix, SVector};

use crate::{Model, MotorParams};

/// Bicycle `B` (a 4-state torque-input model) driven by the paper's DC motor:
/// state `[roll, roll_rate, pendulum_angle, pendulum_rate, motor_torque]`, input the
/// motor voltage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WithMotor<B> {
    /// The bicycle.
    pub bike: B,
    /// The motor.
    pub motor: MotorParams,
}

impl<B> WithMotor<B> {
    /// The bicycle `bike` driven by `motor`.
    pub fn new(bike: B, motor: MotorParams) -> Self {
        Self { bike, motor }
    }
}

impl<B: Model<4, 1>> Model<5, 1> for WithMotor<B> {
    fn f(&self, x: &SVector<f64, 5>, u: &SVector<f64, 1>) -> SVector<f64, 5> {
        let _ = (x, u);
        todo!()
    }
    fn jacobians(
        &self,
        x: &SVector<f64, 5>,
        u: &SVector<f64, 1>,
    ) -> (SMatrix<f64, 5, 5>, SMatrix<f64, 5, 1>) {
        let _ = (x, u);
        todo!()
    }
    fn energy(&self, x: &SVector<f64, 5>) -> f64 {
        let _ = x;
        todo!()
    }
    fn state_names(&self) -> [&'static str; 5] {
        [
            "roll",
            "roll_rate",
            "pendulum_angle",
            "pendulum_rate",
            "motor_torque",
        ]
    }
    fn input_names(&self) -> [&'static str; 1] {
        ["voltage"]
    }
}
