//! A certified inner estimate of the stabilizable set of a linear state feedback under
//! actuator saturation: the largest Lyapunov level set on which the feedback never
//! saturates.
//!
//! For `x[k+1] = A x[k] + B u[k]` under `u = -K x` with `|u_j| <= u_max_j`, let
//! `A_cl = A - B K` be Schur stable and `P` solve the Stein (discrete Lyapunov) equation
//! `A_cl' P A_cl - P + Q_p = 0` with `Q_p` positive definite. On the ellipsoid
//! `E = {x : x' P x <= c}` with
//!
//! ```text
//! c = min_j  u_max_j^2 / (k_j P^-1 k_j')        (k_j the j-th row of K)
//! ```
//!
//! every `|k_j x| <= u_max_j` (the largest `k_j x` over `E` is `sqrt(c k_j P^-1 k_j')`),
//! so the saturated loop equals the linear loop there; `x' P x` then strictly decreases
//! (by `x' Q_p x`), so `E` is invariant and every trajectory from it converges to the
//! origin without the actuator ever saturating. State boxes `|x_i| <= l_i` are included
//! the same way (`c <= l_i^2 / (P^-1)_ii`).
//!
//! Along a chosen direction the same argument gives a larger certified figure:
//! [`InvariantEllipsoid::admissible_extent_along`] steps the linear loop until it has
//! entered the ellipsoid and takes the largest `t` for which no step saturates (the
//! extent of the maximal output-admissible set along that direction).
//!
//! The certificate holds for the **linear** (linearized, discretized) plant. On the
//! nonlinear bicycle it is an estimate, checked by simulation in the tests.

use nalgebra::{Cholesky, DMatrix, DVector};

use crate::ControlError;
use crate::analysis::spectral_radius;
use crate::constrained::mpc::StateBound;
use crate::linalg::solve_stein as solve_stein_core;

/// Largest accepted relative residual of the Stein solution.
const STEIN_RESIDUAL_LIMIT: f64 = 1e-10;

/// The certified invariant ellipsoid `{x : x' P x <= level}` of a saturated linear loop.
#[derive(Debug, Clone, PartialEq)]
pub struct InvariantEllipsoid {
    /// The Lyapunov matrix `P` (symmetric positive definite).
    pub p: DMatrix<f64>,
    /// The level `c`.
    pub level: f64,
    /// Relative residual of the Stein equation
    /// `||A_cl' P A_cl - P + Q_p||_F / (||A_cl' P A_cl||_F + ||P||_F + ||Q_p||_F)`.
    pub lyapunov_residual: f64,
    /// Which limit fixes the level: `Some(j)` for input `j`, or `None` when a state box
    /// does (see [`InvariantEllipsoid::binding_state`]).
    pub binding_input: Option<usize>,
    /// The state whose box fixes the level, if one does.
    pub binding_state: Option<usize>,
    /// The closed loop `A - B K`.
    closed_loop: DMatrix<f64>,
    /// The limited outputs: the rows of `K`, then one unit row per state box, each
    /// divided by its limit (so that the linear region is `|rows x| <= 1`).
    scaled_rows: DMatrix<f64>,
}

impl InvariantEllipsoid {
    /// `x' P x`.
    ///
    /// # Errors
    /// [`ControlError::Shape`] if `x` has the wrong length.
    pub fn value(&self, x: &DVector<f64>) -> Result<f64, ControlError> {
        if x.len() != self.p.nrows() {
            return Err(ControlError::Shape {
                what: format!(
                    "state must have {} entries, got {}",
                    self.p.nrows(),
                    x.len()
                ),
            });
        }
        Ok(x.dot(&(&self.p * x)))
    }

    /// Whether `x` lies in the ellipsoid.
    ///
    /// # Errors
    /// [`ControlError::Shape`] if `x` has the wrong length.
    pub fn contains(&self, x: &DVector<f64>) -> Result<bool, ControlError> {
        Ok(self.value(x)? <= self.level)
    }

    /// The largest `t >= 0` with `t d` in the ellipsoid: `sqrt(c / d' P d)`.
    ///
    /// # Errors
    /// [`ControlError::Shape`] for a wrong length, [`ControlError::InvalidArgument`] for
    /// a zero or non-finite direction.
    pub fn extent_along(&self, direction: &DVector<f64>) -> Result<f64, ControlError> {
        let quad = self.value(direction)?;
        if !(quad.is_finite() && quad > 0.0) {
            return Err(ControlError::InvalidArgument {
                what: "direction",
                reason: "must be finite and non-zero".into(),
            });
        }
        Ok((self.level / quad).sqrt())
    }

    /// The largest `t >= 0` such that the **linear** loop `x[k+1] = (A - B K) x[k]` from
    /// `t d` never leaves the linear region (`|K x| <= u_max` and the state boxes) at any
    /// step: the extent along `d` of the maximal output-admissible set, which contains
    /// the ellipsoid and is certified the same way (on it the saturated loop is the
    /// linear loop, which converges).
    ///
    /// Computed by stepping the loop from `d`: with `M_k` the largest scaled output seen
    /// up to step `k`, `t = 1 / M_k` is the answer as soon as `t d` has been carried into
    /// the ellipsoid by step `k` (from there on no output can exceed its limit). Stops
    /// with an error after `max_steps` steps without that.
    ///
    /// # Errors
    /// As [`InvariantEllipsoid::extent_along`]; [`ControlError::NoConvergence`] if the
    /// trajectory has not entered the ellipsoid within `max_steps`.
    pub fn admissible_extent_along(
        &self,
        direction: &DVector<f64>,
        max_steps: usize,
    ) -> Result<f64, ControlError> {
        // Checks the length and that the direction is non-zero and finite.
        self.extent_along(direction)?;
        let mut x = direction.clone();
        let mut largest_output: f64 = 0.0;
        for _ in 0..=max_steps {
            let outputs = &self.scaled_rows * &x;
            largest_output = largest_output.max(outputs.amax());
            if largest_output > 0.0 {
                let t = 1.0 / largest_output;
                if t * t * x.dot(&(&self.p * &x)) <= self.level {
                    return Ok(t);
                }
            }
            x = &self.closed_loop * x;
        }
        Err(ControlError::NoConvergence {
            what: "admissible_extent_along",
            iterations: max_steps,
        })
    }

    /// The largest initial value of state `index` alone (others zero) inside the
    /// ellipsoid, in that state's unit: `sqrt(c / P_ii)`. For the bicycle,
    /// `extent_along_state(state::ROLL_RATE)` is the certified roll-rate kick.
    ///
    /// # Errors
    /// [`ControlError::InvalidArgument`] if `index` is out of range.
    pub fn extent_along_state(&self, index: usize) -> Result<f64, ControlError> {
        let n = self.p.nrows();
        if index >= n {
            return Err(ControlError::InvalidArgument {
                what: "index",
                reason: format!("state index {index} out of range for {n} states"),
            });
        }
        Ok((self.level / self.p[(index, index)]).sqrt())
    }
}

/// Solves the Stein (discrete Lyapunov) equation `A' P A - P + Q = 0` for a Schur-stable
/// `A` (spectral radius below 1), by its Kronecker form for small `A` and the doubling
/// Smith iteration above, and returns `P` (symmetrized) with its relative residual
/// `||A'PA - P + Q||_F / (||A'PA||_F + ||P||_F + ||Q||_F)`.
///
/// # Example
/// ```
/// use nalgebra::DMatrix;
/// use standstill_control::constrained::solve_stein;
/// // Scalar: a^2 p - p + q = 0, p = q / (1 - a^2).
/// let (p, residual) = solve_stein(&DMatrix::from_element(1, 1, 0.5), &DMatrix::from_element(1, 1, 3.0))?;
/// assert!((p[(0, 0)] - 4.0).abs() < 1e-12 && residual < 1e-14);
/// # Ok::<(), standstill_control::ControlError>(())
/// ```
///
/// # Errors
/// [`ControlError::Shape`], [`ControlError::NonFinite`],
/// [`ControlError::InvalidArgument`] for an `A` that is not Schur stable, [`ControlError::Inaccurate`] if the solve fails or its residual exceeds
/// `1e-10`.
pub fn solve_stein(
    a: &DMatrix<f64>,
    q: &DMatrix<f64>,
) -> Result<(DMatrix<f64>, f64), ControlError> {
    let n = a.nrows();
    if a.shape() != (n, n) || q.shape() != (n, n) || n == 0 {
        return Err(ControlError::Shape {
            what: format!(
                "A and Q must be square of the same non-zero size, got {:?} and {:?}",
                a.shape(),
                q.shape()
            ),
        });
    }
    if !a.iter().all(|v| v.is_finite()) {
        return Err(ControlError::NonFinite { what: "A" });
    }
    if !q.iter().all(|v| v.is_finite()) {
        return Err(ControlError::NonFinite { what: "Q" });
    }
    let rho = spectral_radius(a)?;
    if rho >= 1.0 {
        return Err(ControlError::InvalidArgument {
            what: "A",
            reason: format!("must be Schur stable, spectral radius is {rho}"),
        });
    }
    // The crate's one Stein solver (Kronecker form for small n, doubling above); the
    // residual below is this function's own check of its answer.
    let p = solve_stein_core(a, q).ok_or(ControlError::Inaccurate {
        what: "solve_stein",
        detail: "the Stein equation could not be solved (singular or divergent)".into(),
    })?;
    let at = a.transpose();
    let apa = &at * &p * a;
    let scale = apa.norm() + p.norm() + q.norm();
    let residual = if scale > 0.0 {
        (&apa - &p + q).norm() / scale
    } else {
        0.0
    };
    // NaN fails the check too.
    if residual.is_nan() || residual > STEIN_RESIDUAL_LIMIT {
        return Err(ControlError::Inaccurate {
            what: "solve_stein",
            detail: format!("relative residual {residual:e} exceeds {STEIN_RESIDUAL_LIMIT:e}"),
        });
    }
    Ok((p, residual))
}

/// The certified invariant ellipsoid of `u = -K x` on `x[k+1] = A x[k] + B u[k]` under
/// `|u_j| <= input_limit[j]` and the given state boxes, with the Lyapunov matrix of
/// `A_cl = A - B K` for the weight `qp` (see the module docs for the argument).
///
/// With `qp = Q + K' R K` of a DLQR design, `P` is the design's DARE solution `S`.
///
/// # Example
/// ```
/// use nalgebra::{DMatrix, DVector};
/// use standstill_control::constrained::invariant_ellipsoid;
/// use standstill_control::riccati::dlqr;
/// let a = DMatrix::from_row_slice(2, 2, &[1.0, 0.1, 0.0, 1.0]);
/// let b = DMatrix::from_row_slice(2, 1, &[0.005, 0.1]);
/// let (q, r) = (DMatrix::identity(2, 2), DMatrix::identity(1, 1));
/// let design = dlqr(&a, &b, &q, &r, None)?;
/// let qp = &q + design.k.transpose() * &r * &design.k;
/// let set = invariant_ellipsoid(&a, &b, &design.k, &qp, &[1.0], &[])?;
/// // The largest position alone from which |u| <= 1 holds ever after.
/// let x = DVector::from_vec(vec![set.extent_along_state(0)?, 0.0]);
/// assert!((&design.k * &x)[0].abs() <= 1.0 + 1e-9);
/// # Ok::<(), standstill_control::ControlError>(())
/// ```
///
/// # Errors
/// [`ControlError::Shape`] for mismatched sizes, [`ControlError::NonFinite`],
/// [`ControlError::InvalidArgument`] for non-positive limits, out-of-range state
/// indices, an unstable closed loop or a `qp` that does not give a positive definite
/// `P`; what [`solve_stein`] returns.
pub fn invariant_ellipsoid(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    k: &DMatrix<f64>,
    qp: &DMatrix<f64>,
    input_limit: &[f64],
    state_bounds: &[StateBound],
) -> Result<InvariantEllipsoid, ControlError> {
    let n = a.nrows();
    let m = b.ncols();
    if a.shape() != (n, n) || b.nrows() != n || k.shape() != (m, n) || qp.shape() != (n, n) {
        return Err(ControlError::Shape {
            what: format!(
                "need A n x n, B n x m, K m x n, Q_p n x n; got A {:?}, B {:?}, K {:?}, Q_p {:?}",
                a.shape(),
                b.shape(),
                k.shape(),
                qp.shape()
            ),
        });
    }
    for (what, mat) in [("A", a), ("B", b), ("K", k), ("Q_p", qp)] {
        if !mat.iter().all(|v| v.is_finite()) {
            return Err(ControlError::NonFinite { what });
        }
    }
    if input_limit.len() != m {
        return Err(ControlError::Shape {
            what: format!(
                "input_limit must have one entry per input ({m}), got {}",
                input_limit.len()
            ),
        });
    }
    if let Some(bad) = input_limit.iter().find(|l| !(l.is_finite() && **l > 0.0)) {
        return Err(ControlError::InvalidArgument {
            what: "input_limit",
            reason: format!("every limit must be positive and finite, got {bad}"),
        });
    }
    for bound in state_bounds {
        if bound.state_index >= n || !(bound.limit.is_finite() && bound.limit > 0.0) {
            return Err(ControlError::InvalidArgument {
                what: "state_bounds",
                reason: format!(
                    "state {} with limit {}: the index must be below {n} and the limit \
                     positive and finite",
                    bound.state_index, bound.limit
                ),
            });
        }
    }
    let acl = a - b * k;
    let (p, lyapunov_residual) = solve_stein(&acl, qp)?;
    let p_inv = Cholesky::new(p.clone())
        .ok_or(ControlError::InvalidArgument {
            what: "Q_p",
            reason: "the Lyapunov matrix P is not positive definite (Q_p must be positive \
                     definite)"
                .into(),
        })?
        .inverse();

    let mut level = f64::INFINITY;
    let mut binding_input = None;
    let mut binding_state = None;
    for (j, limit) in input_limit.iter().enumerate() {
        let row = k.row(j);
        let gain_norm = (row * &p_inv * row.transpose())[(0, 0)];
        if gain_norm > 0.0 {
            let c = limit * limit / gain_norm;
            if c < level {
                level = c;
                binding_input = Some(j);
                binding_state = None;
            }
        }
    }
    for bound in state_bounds {
        let c = bound.limit * bound.limit / p_inv[(bound.state_index, bound.state_index)];
        if c < level {
            level = c;
            binding_input = None;
            binding_state = Some(bound.state_index);
        }
    }
    if !level.is_finite() {
        return Err(ControlError::InvalidArgument {
            what: "K",
            reason: "a zero gain with no state box leaves the ellipsoid unbounded".into(),
        });
    }
    let mut scaled_rows = DMatrix::zeros(m + state_bounds.len(), n);
    for (j, limit) in input_limit.iter().enumerate() {
        scaled_rows.set_row(j, &(k.row(j) / *limit));
    }
    for (i, bound) in state_bounds.iter().enumerate() {
        scaled_rows[(m + i, bound.state_index)] = 1.0 / bound.limit;
    }
    Ok(InvariantEllipsoid {
        p,
        level,
        lyapunov_residual,
        binding_input,
        binding_state,
        closed_loop: acl,
        scaled_rows,
    })
}
