//! The lateral-pendulum bicycle. SKELETON: bodies filled in by issue 2.

use nalgebra::{SMatrix, SVector};

use crate::{LateralParams, Model};

/// The lateral-pendulum bicycle, torque input (4 states, 1 input).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LateralBike {
    /// Its parameters.
    pub params: LateralParams,
}

impl LateralBike {
    /// A model with these parameters.
    pub fn new(params: LateralParams) -> Self {
        Self { params }
    }
}

impl Model<4, 1> for LateralBike {
    fn f(&self, x: &SVector<f64, 4>, u: &SVector<f64, 1>) -> SVector<f64, 4> {
        let _ = (x, u);
        todo!()
    }
    fn jacobians(
        &self,
        x: &SVector<f64, 4>,
        u: &SVector<f64, 1>,
    ) -> (SMatrix<f64, 4, 4>, SMatrix<f64, 4, 1>) {
        let _ = (x, u);
        todo!()
    }
    fn energy(&self, x: &SVector<f64, 4>) -> f64 {
        let _ = x;
        todo!()
    }
    fn state_names(&self) -> [&'static str; 4] {
        ["roll", "roll_rate", "pendulum_angle", "pendulum_rate"]
    }
    fn input_names(&self) -> [&'static str; 1] {
        ["motor_torque"]
    }
}
