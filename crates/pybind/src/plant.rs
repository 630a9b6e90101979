//! The models a Python `Model` can wrap, dispatched at run time over fixed-size types.
//!
//! The four bicycles keep their own fixed sizes (4 or 5 states, 1 input). A linear model
//! `x' = A x + B u` of any size up to [`LINEAR_MAX_STATES`] x [`LINEAR_MAX_INPUTS`] is
//! embedded in one fixed size by padding with zero rows and columns: the padding states
//! start at zero and have zero derivative, so they stay zero and add no error to the
//! adaptive integrator, and one monomorphised copy of the integrators serves every size.

use nalgebra::{SMatrix, SVector};
use standstill_dynamics::{LateralBike, Model, VerticalBike, WithMotor};

/// Most states a linear model may have.
pub const LINEAR_MAX_STATES: usize = 16;
/// Most inputs a linear model may have.
pub const LINEAR_MAX_INPUTS: usize = 8;

const LINEAR_STATE_NAMES: [&str; LINEAR_MAX_STATES] = [
    "x0", "x1", "x2", "x3", "x4", "x5", "x6", "x7", "x8", "x9", "x10", "x11", "x12", "x13", "x14",
    "x15",
];
const LINEAR_INPUT_NAMES: [&str; LINEAR_MAX_INPUTS] =
    ["u0", "u1", "u2", "u3", "u4", "u5", "u6", "u7"];

/// `x' = A x + B u`, zero-padded to the fixed size.
#[derive(Debug, Clone, PartialEq)]
pub struct PaddedLinear {
    /// `A`, padded.
    pub a: SMatrix<f64, LINEAR_MAX_STATES, LINEAR_MAX_STATES>,
    /// `B`, padded.
    pub b: SMatrix<f64, LINEAR_MAX_STATES, LINEAR_MAX_INPUTS>,
}

impl Model<LINEAR_MAX_STATES, LINEAR_MAX_INPUTS> for PaddedLinear {
    fn f(
        &self,
        x: &SVector<f64, LINEAR_MAX_STATES>,
        u: &SVector<f64, LINEAR_MAX_INPUTS>,
    ) -> SVector<f64, LINEAR_MAX_STATES> {
        self.a * x + self.b * u
    }

    fn jacobians(
        &self,
        _x: &SVector<f64, LINEAR_MAX_STATES>,
        _u: &SVector<f64, LINEAR_MAX_INPUTS>,
    ) -> (
        SMatrix<f64, LINEAR_MAX_STATES, LINEAR_MAX_STATES>,
        SMatrix<f64, LINEAR_MAX_STATES, LINEAR_MAX_INPUTS>,
    ) {
        (self.a, self.b)
    }

    /// A linear model has no mechanical energy; the Python layer refuses to ask.
    fn energy(&self, _x: &SVector<f64, LINEAR_MAX_STATES>) -> f64 {
        f64::NAN
    }

    fn state_names(&self) -> [&'static str; LINEAR_MAX_STATES] {
        LINEAR_STATE_NAMES
    }

    fn input_names(&self) -> [&'static str; LINEAR_MAX_INPUTS] {
        LINEAR_INPUT_NAMES
    }
}

/// One of the models, as the Python `Model` holds it.
#[derive(Debug, Clone, PartialEq)]
pub enum Plant {
    /// Lateral-pendulum bicycle, torque input.
    Lateral(LateralBike),
    /// Vertical-pendulum bicycle, torque input.
    Vertical(VerticalBike),
    /// Lateral-pendulum bicycle with the DC motor, voltage input.
    LateralMotor(WithMotor<LateralBike>),
    /// Vertical-pendulum bicycle with the DC motor, voltage input.
    VerticalMotor(WithMotor<VerticalBike>),
    /// A linear model, padded (boxed: it is large next to the bicycles).
    Linear(Box<PaddedLinear>),
}

/// Runs `$body` with `$m` bound to the concrete model and `$nx`/`$nu` to its fixed
/// (for a linear model: padded) dimensions as constants.
macro_rules! with_plant {
    ($plant:expr, |$m:ident, $nx:ident, $nu:ident| $body:expr) => {
        match $plant {
            $crate::plant::Plant::Lateral($m) => {
                #[allow(dead_code)]
                const $nx: usize = 4;
                #[allow(dead_code)]
                const $nu: usize = 1;
                $body
            }
            $crate::plant::Plant::Vertical($m) => {
                #[allow(dead_code)]
                const $nx: usize = 4;
                #[allow(dead_code)]
                const $nu: usize = 1;
                $body
            }
            $crate::plant::Plant::LateralMotor($m) => {
                #[allow(dead_code)]
                const $nx: usize = 5;
                #[allow(dead_code)]
                const $nu: usize = 1;
                $body
            }
            $crate::plant::Plant::VerticalMotor($m) => {
                #[allow(dead_code)]
                const $nx: usize = 5;
                #[allow(dead_code)]
                const $nu: usize = 1;
                $body
            }
            $crate::plant::Plant::Linear(boxed) => {
                #[allow(dead_code)]
                const $nx: usize = $crate::plant::LINEAR_MAX_STATES;
                #[allow(dead_code)]
                const $nu: usize = $crate::plant::LINEAR_MAX_INPUTS;
                let $m: &$crate::plant::PaddedLinear = boxed;
                $body
            }
        }
    };
}
pub(crate) use with_plant;

/// `values` (at most `N` of them) as a fixed-size vector, zero-padded.
pub fn pad<const N: usize>(values: &[f64]) -> SVector<f64, N> {
    let mut v = SVector::<f64, N>::zeros();
    for (slot, value) in v.iter_mut().zip(values) {
        *slot = *value;
    }
    v
}
