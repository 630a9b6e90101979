//! Integrators. SKELETON: bodies filled in by issue 2.

use nalgebra::SVector;

use crate::{DynamicsError, Model};

/// One classical Runge-Kutta step of length `dt` with the input held constant (ZOH).
pub fn rk4_step<M, const NX: usize, const NU: usize>(
    model: &M,
    x: &SVector<f64, NX>,
    u: &SVector<f64, NU>,
    dt: f64,
) -> SVector<f64, NX>
where
    M: Model<NX, NU> + ?Sized,
{
    let _ = (model, x, u, dt);
    todo!()
}

/// Settings of [`dopri5`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DopriOptions {
    /// Relative tolerance (> 0).
    pub rtol: f64,
    /// Absolute tolerance (> 0).
    pub atol: f64,
    /// First step to try, s; `None` picks one.
    pub h_init: Option<f64>,
    /// Smallest step allowed, s; a smaller one is [`DynamicsError::StepTooSmall`].
    pub h_min: f64,
    /// Largest step allowed, s.
    pub h_max: f64,
    /// Step budget; past it, [`DynamicsError::TooManySteps`].
    pub max_steps: usize,
}

impl Default for DopriOptions {
    fn default() -> Self {
        Self {
            rtol: 1e-9,
            atol: 1e-12,
            h_init: None,
            h_min: 1e-12,
            h_max: f64::INFINITY,
            max_steps: 10_000_000,
        }
    }
}

/// What an adaptive integration cost.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DopriStats {
    /// Accepted steps.
    pub accepted: usize,
    /// Rejected steps.
    pub rejected: usize,
    /// Evaluations of `f`.
    pub evaluations: usize,
}

/// Adaptive Dormand-Prince 5(4) from `x0` at `t_grid[0]`, returning the state at every
/// time of `t_grid` (increasing). The input is `u(t, x)`, so it may be state feedback.
///
/// # Errors
/// Bad tolerances or grid, non-finite state, [`DynamicsError::StepTooSmall`],
/// [`DynamicsError::TooManySteps`].
pub fn dopri5<M, F, const NX: usize, const NU: usize>(
    model: &M,
    x0: &SVector<f64, NX>,
    u: F,
    t_grid: &[f64],
    options: &DopriOptions,
) -> Result<(Vec<SVector<f64, NX>>, DopriStats), DynamicsError>
where
    M: Model<NX, NU> + ?Sized,
    F: FnMut(f64, &SVector<f64, NX>) -> SVector<f64, NU>,
{
    let _ = (model, x0, u, t_grid, options);
    todo!()
}
