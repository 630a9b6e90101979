//! Riccati equations and LQR gains. SKELETON: filled in by the linear-algebra work.

use nalgebra::DMatrix;

use crate::{Complex64, ControlError};

/// A stabilizing solution of a Riccati equation, with its own check.
#[derive(Debug, Clone, PartialEq)]
pub struct RiccatiSolution {
    /// The symmetric solution `S`.
    pub s: DMatrix<f64>,
    /// Relative residual `||Ric(S)||_F / (||Q||_F + ||A' S A||_F ...)` (see the docs of
    /// each solver).
    pub residual: f64,
    /// Iterations the main method used.
    pub iterations: usize,
}

/// An LQR design: gain, Riccati solution and closed-loop eigenvalues.
#[derive(Debug, Clone, PartialEq)]
pub struct LqrSolution {
    /// The gain `K` (nu x nx); the control law is `u = -K x`.
    pub k: DMatrix<f64>,
    /// The Riccati solution `S`.
    pub s: DMatrix<f64>,
    /// Eigenvalues of `A - B K`.
    pub poles: Vec<Complex64>,
    /// The relative residual of `S`.
    pub residual: f64,
}

/// Solves the discrete algebraic Riccati equation
/// `A'SA - S - (A'SB + N)(B'SB + R)^-1(B'SA + N') + Q = 0`.
///
/// # Errors
/// See [`ControlError`].
pub fn dare(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n: Option<&DMatrix<f64>>,
) -> Result<RiccatiSolution, ControlError> {
    let _ = (a, b, q, r, n);
    todo!()
}

/// Discrete LQR: `K = (B'SB + R)^-1 (B'SA + N')`.
///
/// # Errors
/// See [`dare`].
pub fn dlqr(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n: Option<&DMatrix<f64>>,
) -> Result<LqrSolution, ControlError> {
    let _ = (a, b, q, r, n);
    todo!()
}

/// Solves the continuous algebraic Riccati equation
/// `A'S + SA - (SB + N) R^-1 (B'S + N') + Q = 0`.
///
/// # Errors
/// See [`ControlError`].
pub fn care(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n: Option<&DMatrix<f64>>,
) -> Result<RiccatiSolution, ControlError> {
    let _ = (a, b, q, r, n);
    todo!()
}

/// Continuous LQR: `K = R^-1 (B'S + N')`.
///
/// # Errors
/// See [`care`].
pub fn lqr(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n: Option<&DMatrix<f64>>,
) -> Result<LqrSolution, ControlError> {
    let _ = (a, b, q, r, n);
    todo!()
}
