//! Linear model-predictive control with input and state boxes, as a condensed QP.
//!
//! Plant `x[k+1] = A x[k] + B u[k]`; over a horizon of `N` ticks the controller minimizes
//!
//! ```text
//! J = sum_{k=0}^{N-1} (x_k' Q x_k + u_k' R u_k) + x_N' S x_N
//! ```
//!
//! with `S` the stabilizing solution of the DARE of `(A, B, Q, R)`, subject to
//! `|u_k[j]| <= u_max[j]` and, for the chosen states, `|x_k[i]| <= limit_i` for
//! `k = 1..N`. With `S` as terminal weight the finite-horizon problem without active
//! constraints has the infinite-horizon LQR's solution, so the first move is `-K x`
//! (python-control's `dlqr` gain): that is what makes the unconstrained MPC testable
//! against [`crate::riccati::dlqr`].
//!
//! Condensed form: the decision variables are the `N * nu` inputs `U = [u_0; ...; u_{N-1}]`
//! and the predicted states are `X = Phi x0 + Gamma U` (`X = [x_1; ...; x_N]`). Then
//! `J = U' H U + 2 x0' F' U + x0' W x0` with `H = Gamma' Qbar Gamma + Rbar`,
//! `F = Gamma' Qbar Phi`, `W = Q + Phi' Qbar Phi`, `Qbar = diag(Q, ..., Q, S)`. The QP
//! given to clarabel is `min 1/2 U' (2H) U + (2 F x0)' U` subject to `G U + s = b`,
//! `s >= 0`; `H`, `F`, `G` and the solver (its factorization pattern and equilibration)
//! are built once in [`Mpc::new`], and each [`Mpc::control`] only rewrites the linear
//! term and the right-hand side in place.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, SupportedConeT,
};
use nalgebra::{DMatrix, DVector};

use crate::ControlError;
use crate::riccati::dlqr;

/// Largest horizon accepted: the condensed matrices grow as `(N nx)^2` and a horizon of
/// more than a thousand ticks is a mistake rather than a design.
const MAX_HORIZON: usize = 1000;

/// A box `|x[state_index]| <= limit` on one predicted state, for every predicted step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateBound {
    /// Which state (0-based, in the plant's state order).
    pub state_index: usize,
    /// The bound, in the state's unit (positive, finite).
    pub limit: f64,
}

/// The horizon and the limits of an [`Mpc`].
#[derive(Debug, Clone, PartialEq)]
pub struct MpcSettings {
    /// Number of predicted ticks `N` (at least 1).
    pub horizon: usize,
    /// `u_max`, one per input: `|u[j]| <= input_limit[j]` (positive, finite), e.g. the
    /// 30 V supply limit of the motor.
    pub input_limit: Vec<f64>,
    /// Boxes on predicted states (may be empty).
    pub state_bounds: Vec<StateBound>,
    /// Iteration cap of the interior-point solver (default 100).
    pub max_iterations: u32,
}

impl MpcSettings {
    /// A horizon and input limits, no state boxes, the default iteration cap.
    pub fn new(horizon: usize, input_limit: Vec<f64>) -> Self {
        Self {
            horizon,
            input_limit,
            state_bounds: Vec::new(),
            max_iterations: 100,
        }
    }
}

/// How one MPC solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum MpcStatus {
    /// Solved to the solver's full accuracy.
    Solved,
    /// Solved to the solver's reduced accuracy.
    AlmostSolved,
    /// The constraints cannot all be met from this state (only possible with state
    /// boxes: the input box alone is always feasible).
    Infeasible,
    /// The iteration cap (or a time limit) was reached.
    IterationLimit,
    /// The solver stopped on a numerical problem (or reported an outcome impossible for
    /// this convex QP, such as dual infeasibility).
    NumericalFailure,
}

impl MpcStatus {
    /// Whether the QP was solved (fully or to reduced accuracy), so that the plan is
    /// the constrained optimum.
    pub fn is_solved(self) -> bool {
        matches!(self, MpcStatus::Solved | MpcStatus::AlmostSolved)
    }

    fn of(status: SolverStatus) -> Self {
        match status {
            SolverStatus::Solved => MpcStatus::Solved,
            SolverStatus::AlmostSolved => MpcStatus::AlmostSolved,
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                MpcStatus::Infeasible
            }
            SolverStatus::MaxIterations | SolverStatus::MaxTime => MpcStatus::IterationLimit,
            _ => MpcStatus::NumericalFailure,
        }
    }
}

/// The optimal plan of a solved step.
#[derive(Debug, Clone, PartialEq)]
pub struct MpcPlan {
    /// The planned inputs `[u_0; u_1; ...; u_{N-1}]`, stacked (`N * nu` entries).
    pub inputs: DVector<f64>,
    /// The predicted cost `J` of the plan from the measured state (including the
    /// `x_0' Q x_0` term), in the units of `Q` and `R`.
    pub cost: f64,
}

/// The outcome of one [`Mpc::control`] call.
#[derive(Debug, Clone, PartialEq)]
pub struct MpcStep {
    /// The input to apply now. When [`MpcStep::status`] is solved it is the plan's
    /// first move `u_0`; otherwise it is the fallback, the terminal LQR law `-K x`
    /// clipped to the input box, so that a caller in a control loop always has a
    /// bounded input.
    pub input: DVector<f64>,
    /// The plan, present exactly when the status is solved.
    pub plan: Option<MpcPlan>,
    /// How the solve ended.
    pub status: MpcStatus,
    /// Interior-point iterations used.
    pub iterations: u32,
}

/// A linear MPC with input boxes and optional state boxes, solved by clarabel.
///
/// # Example
/// ```
/// use nalgebra::{DMatrix, DVector};
/// use standstill_control::constrained::{Mpc, MpcSettings};
/// use standstill_control::riccati::dlqr;
/// // A discretized double integrator, dt = 0.1 s, input limited to |u| <= 1.
/// let a = DMatrix::from_row_slice(2, 2, &[1.0, 0.1, 0.0, 1.0]);
/// let b = DMatrix::from_row_slice(2, 1, &[0.005, 0.1]);
/// let (q, r) = (DMatrix::identity(2, 2), DMatrix::identity(1, 1));
/// let mut mpc = Mpc::new(&a, &b, &q, &r, &MpcSettings::new(10, vec![1.0]))?;
///
/// // Near the origin no limit is active: the first move is the DLQR law -K x.
/// let x = DVector::from_vec(vec![0.01, 0.0]);
/// let step = mpc.control(&x)?;
/// assert!(step.status.is_solved());
/// let lqr = dlqr(&a, &b, &q, &r, None)?;
/// assert!((step.input[0] + (&lqr.k * &x)[0]).abs() < 1e-6);
///
/// // Far away the input stays in its box.
/// let step = mpc.control(&DVector::from_vec(vec![10.0, 0.0]))?;
/// assert!(step.input[0].abs() <= 1.0 + 1e-9);
/// # Ok::<(), standstill_control::ControlError>(())
/// ```
pub struct Mpc {
    nx: usize,
    nu: usize,
    horizon: usize,
    input_limit: Vec<f64>,
    state_bounds: Vec<StateBound>,
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    /// Terminal weight `S` (DARE solution).
    s: DMatrix<f64>,
    /// Terminal (DLQR) gain `K`.
    k: DMatrix<f64>,
    /// `H = Gamma' Qbar Gamma + Rbar`.
    h: DMatrix<f64>,
    /// `2 F = 2 Gamma' Qbar Phi`, so that the QP's linear term is `2 F x0`.
    f2: DMatrix<f64>,
    /// `W = Q + Phi' Qbar Phi`, the plan-independent part of the cost.
    w: DMatrix<f64>,
    /// `Phi` (`N nx x nx`): predicted states from the initial state.
    phi: DMatrix<f64>,
    solver: DefaultSolver<f64>,
    /// The QP's linear term, rewritten per call.
    q_buf: Vec<f64>,
    /// The constraints' right-hand side, rewritten per call.
    b_buf: Vec<f64>,
    /// Scratch for `H U` (cost evaluation).
    hu_buf: DVector<f64>,
    /// Scratch for `W x` (cost evaluation).
    wx_buf: DVector<f64>,
}

impl std::fmt::Debug for Mpc {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Mpc")
            .field("nx", &self.nx)
            .field("nu", &self.nu)
            .field("horizon", &self.horizon)
            .field("input_limit", &self.input_limit)
            .field("state_bounds", &self.state_bounds)
            .field("k", &self.k)
            .finish_non_exhaustive()
    }
}

fn check_finite(m: &DMatrix<f64>, what: &'static str) -> Result<(), ControlError> {
    if m.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(ControlError::NonFinite { what })
    }
}

fn check_shape(m: &DMatrix<f64>, what: &str, rows: usize, cols: usize) -> Result<(), ControlError> {
    if m.shape() == (rows, cols) {
        Ok(())
    } else {
        Err(ControlError::Shape {
            what: format!(
                "{what} must be {rows}x{cols}, got {}x{}",
                m.nrows(),
                m.ncols()
            ),
        })
    }
}

/// Upper triangle of a dense symmetric matrix, every entry kept (also zeros, so that
/// the pattern never depends on the values).
fn upper_triangle_csc(m: &DMatrix<f64>) -> CscMatrix<f64> {
    let n = m.ncols();
    let mut colptr = Vec::with_capacity(n + 1);
    let mut rowval = Vec::with_capacity(n * (n + 1) / 2);
    let mut nzval = Vec::with_capacity(n * (n + 1) / 2);
    colptr.push(0);
    for j in 0..n {
        for i in 0..=j {
            rowval.push(i);
            nzval.push(m[(i, j)]);
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(n, n, colptr, rowval, nzval)
}

impl Mpc {
    /// Builds the controller: checks the data, solves the DARE for the terminal weight,
    /// forms the prediction and condensed matrices and sets up the solver.
    ///
    /// `a` is `nx x nx`, `b` is `nx x nu`, `q` (`nx x nx`, symmetric positive
    /// semidefinite) and `r` (`nu x nu`, symmetric positive definite) the stage weights.
    ///
    /// # Errors
    /// [`ControlError::Shape`] for mismatched matrices or limits,
    /// [`ControlError::NonFinite`], [`ControlError::InvalidArgument`] for a horizon
    /// outside `1..=1000`, a non-positive or non-finite limit, or a state index out of
    /// range, and whatever [`crate::riccati::dare`] returns for the weights (for example
    /// [`ControlError::RNotPositiveDefinite`]) or a plant that is not stabilizable;
    /// [`ControlError::Inaccurate`] if the solver cannot be set up.
    pub fn new(
        a: &DMatrix<f64>,
        b: &DMatrix<f64>,
        q: &DMatrix<f64>,
        r: &DMatrix<f64>,
        settings: &MpcSettings,
    ) -> Result<Self, ControlError> {
        let nx = a.nrows();
        let nu = b.ncols();
        if nx == 0 || nu == 0 {
            return Err(ControlError::Shape {
                what: format!(
                    "A and B must be non-empty, got A {nx}x{}, B {}x{nu}",
                    a.ncols(),
                    b.nrows()
                ),
            });
        }
        check_shape(a, "A", nx, nx)?;
        check_shape(b, "B", nx, nu)?;
        check_shape(q, "Q", nx, nx)?;
        check_shape(r, "R", nu, nu)?;
        check_finite(a, "A")?;
        check_finite(b, "B")?;
        check_finite(q, "Q")?;
        check_finite(r, "R")?;
        let n_steps = settings.horizon;
        if !(1..=MAX_HORIZON).contains(&n_steps) {
            return Err(ControlError::InvalidArgument {
                what: "horizon",
                reason: format!("must be between 1 and {MAX_HORIZON} ticks, got {n_steps}"),
            });
        }
        if settings.input_limit.len() != nu {
            return Err(ControlError::Shape {
                what: format!(
                    "input_limit must have one entry per input ({nu}), got {}",
                    settings.input_limit.len()
                ),
            });
        }
        for &limit in &settings.input_limit {
            if !(limit.is_finite() && limit > 0.0) {
                return Err(ControlError::InvalidArgument {
                    what: "input_limit",
                    reason: format!("every limit must be positive and finite, got {limit}"),
                });
            }
        }
        for bound in &settings.state_bounds {
            if bound.state_index >= nx {
                return Err(ControlError::InvalidArgument {
                    what: "state_bounds.state_index",
                    reason: format!(
                        "state index {} is out of range for {nx} states",
                        bound.state_index
                    ),
                });
            }
            if !(bound.limit.is_finite() && bound.limit > 0.0) {
                return Err(ControlError::InvalidArgument {
                    what: "state_bounds.limit",
                    reason: format!(
                        "the limit on state {} must be positive and finite, got {}",
                        bound.state_index, bound.limit
                    ),
                });
            }
        }
        if settings.max_iterations == 0 {
            return Err(ControlError::InvalidArgument {
                what: "max_iterations",
                reason: "must be at least 1".into(),
            });
        }

        // Terminal weight and fallback gain: the DLQR of the same weights.
        let lqr = dlqr(a, b, q, r, None)?;
        let s = lqr.s;

        // Prediction matrices: block row k (0-based, state x_{k+1}) of Phi is A^{k+1};
        // block (k, j) of Gamma is A^{k-j} B for j <= k.
        let nxn = n_steps * nx;
        let nun = n_steps * nu;
        let mut phi = DMatrix::zeros(nxn, nx);
        let mut gamma = DMatrix::zeros(nxn, nun);
        // powers_b[d] = A^d B
        let mut powers_b = Vec::with_capacity(n_steps);
        let mut a_pow = a.clone();
        let mut apb = b.clone();
        for k in 0..n_steps {
            phi.view_mut((k * nx, 0), (nx, nx)).copy_from(&a_pow);
            powers_b.push(apb.clone());
            a_pow = a * &a_pow;
            apb = a * &apb;
        }
        for k in 0..n_steps {
            for j in 0..=k {
                gamma
                    .view_mut((k * nx, j * nu), (nx, nu))
                    .copy_from(&powers_b[k - j]);
            }
        }
        // Qbar Gamma and Qbar Phi, block by block (Qbar is block diagonal).
        let mut qbar_gamma = DMatrix::zeros(nxn, nun);
        let mut qbar_phi = DMatrix::zeros(nxn, nx);
        for k in 0..n_steps {
            let weight = if k + 1 == n_steps { &s } else { q };
            let rows = k * nx;
            qbar_gamma
                .view_mut((rows, 0), (nx, nun))
                .copy_from(&(weight * gamma.view((rows, 0), (nx, nun))));
            qbar_phi
                .view_mut((rows, 0), (nx, nx))
                .copy_from(&(weight * phi.view((rows, 0), (nx, nx))));
        }
        let mut h = gamma.transpose() * &qbar_gamma;
        for k in 0..n_steps {
            let mut block = h.view_mut((k * nu, k * nu), (nu, nu));
            block += r;
        }
        // Exact symmetry, so that the upper triangle describes the same matrix.
        let h = (&h + h.transpose()) * 0.5;
        let f2 = gamma.transpose() * &qbar_phi * 2.0;
        let w = q + phi.transpose() * &qbar_phi;
        let w = (&w + w.transpose()) * 0.5;

        // Constraints G U + s = b, s >= 0: input box (upper, lower), then per predicted
        // step and state bound (upper, lower).
        let n_bounds = settings.state_bounds.len();
        let m_rows = 2 * nun + 2 * n_steps * n_bounds;
        let mut colptr = Vec::with_capacity(nun + 1);
        let mut rowval = Vec::new();
        let mut nzval = Vec::new();
        colptr.push(0);
        for col in 0..nun {
            rowval.push(col);
            nzval.push(1.0);
            rowval.push(nun + col);
            nzval.push(-1.0);
            // Input u_j (j = col / nu) reaches the states x_{k+1} for k >= j.
            let j = col / nu;
            for k in j..n_steps {
                for (bi, bound) in settings.state_bounds.iter().enumerate() {
                    let g = gamma[(k * nx + bound.state_index, col)];
                    let row = 2 * nun + 2 * (k * n_bounds + bi);
                    rowval.push(row);
                    nzval.push(g);
                    rowval.push(row + 1);
                    nzval.push(-g);
                }
            }
            colptr.push(rowval.len());
        }
        let g_csc = CscMatrix::new(m_rows, nun, colptr, rowval, nzval);
        let p_csc = upper_triangle_csc(&(&h * 2.0));

        let mut b_buf = vec![0.0; m_rows];
        for (col, limit) in (0..nun).map(|c| (c, settings.input_limit[c % nu])) {
            b_buf[col] = limit;
            b_buf[nun + col] = limit;
        }
        for k in 0..n_steps {
            for (bi, bound) in settings.state_bounds.iter().enumerate() {
                let row = 2 * nun + 2 * (k * n_bounds + bi);
                b_buf[row] = bound.limit;
                b_buf[row + 1] = bound.limit;
            }
        }
        let q_buf = vec![0.0; nun];
        let cones: [SupportedConeT<f64>; 1] = [NonnegativeConeT(m_rows)];
        // Presolve and zero dropping would change the problem's structure and forbid
        // the in-place updates each tick relies on.
        let solver_settings = DefaultSettings {
            verbose: false,
            presolve_enable: false,
            input_sparse_dropzeros: false,
            max_iter: settings.max_iterations,
            ..DefaultSettings::default()
        };
        let solver = DefaultSolver::new(&p_csc, &q_buf, &g_csc, &b_buf, &cones, solver_settings)
            .map_err(|e| ControlError::Inaccurate {
                what: "mpc",
                detail: format!("the QP solver could not be set up: {e}"),
            })?;

        Ok(Self {
            nx,
            nu,
            horizon: n_steps,
            input_limit: settings.input_limit.clone(),
            state_bounds: settings.state_bounds.clone(),
            a: a.clone(),
            b: b.clone(),
            s,
            k: lqr.k,
            h,
            f2,
            w,
            phi,
            solver,
            q_buf,
            b_buf,
            hu_buf: DVector::zeros(nun),
            wx_buf: DVector::zeros(nx),
        })
    }

    /// Solves the QP from the measured state `x` and returns the input to apply now.
    ///
    /// A solve that does not succeed (infeasible state boxes, iteration cap, numerical
    /// trouble) is not an error: it is reported in [`MpcStep::status`], with the
    /// clipped terminal LQR law as [`MpcStep::input`].
    ///
    /// # Errors
    /// [`ControlError::Shape`] if `x` does not have `nx` entries,
    /// [`ControlError::NonFinite`] if it holds NaN or infinity,
    /// [`ControlError::Inaccurate`] if the solver refuses the per-tick data update
    /// (it cannot, as the solver is set up without presolve).
    pub fn control(&mut self, x: &DVector<f64>) -> Result<MpcStep, ControlError> {
        if x.len() != self.nx {
            return Err(ControlError::Shape {
                what: format!("state must have {} entries, got {}", self.nx, x.len()),
            });
        }
        if !x.iter().all(|v| v.is_finite()) {
            return Err(ControlError::NonFinite { what: "x" });
        }
        let nun = self.horizon * self.nu;
        // Linear term 2 F x0, written in place.
        for (i, qi) in self.q_buf.iter_mut().enumerate() {
            *qi = (0..self.nx).map(|j| self.f2[(i, j)] * x[j]).sum();
        }
        // State boxes: Gamma_row U <= limit - Phi_row x0 and -Gamma_row U <= limit + Phi_row x0.
        let n_bounds = self.state_bounds.len();
        for k in 0..self.horizon {
            for (bi, bound) in self.state_bounds.iter().enumerate() {
                let phi_row = k * self.nx + bound.state_index;
                let free: f64 = (0..self.nx).map(|j| self.phi[(phi_row, j)] * x[j]).sum();
                let row = 2 * nun + 2 * (k * n_bounds + bi);
                self.b_buf[row] = bound.limit - free;
                self.b_buf[row + 1] = bound.limit + free;
            }
        }
        let update = |e: clarabel::solver::DataUpdateError| ControlError::Inaccurate {
            what: "mpc",
            detail: format!("the QP solver refused the data update: {e}"),
        };
        self.solver.update_q(&self.q_buf).map_err(update)?;
        if n_bounds > 0 {
            self.solver.update_b(&self.b_buf).map_err(update)?;
        }
        self.solver.solve();
        let solution = &self.solver.solution;
        let status = MpcStatus::of(solution.status);
        let iterations = solution.iterations;
        if status.is_solved() && solution.x.iter().all(|v| v.is_finite()) {
            let inputs = DVector::from_column_slice(&solution.x);
            let cost = self.cost(x, &inputs);
            let input = inputs.rows(0, self.nu).into_owned();
            Ok(MpcStep {
                input,
                plan: Some(MpcPlan { inputs, cost }),
                status,
                iterations,
            })
        } else {
            let status = if status.is_solved() {
                MpcStatus::NumericalFailure
            } else {
                status
            };
            Ok(MpcStep {
                input: self.fallback(x),
                plan: None,
                status,
                iterations,
            })
        }
    }

    /// The clipped terminal law `clip(-K x)`.
    fn fallback(&self, x: &DVector<f64>) -> DVector<f64> {
        let mut u = -(&self.k * x);
        for (ui, limit) in u.iter_mut().zip(&self.input_limit) {
            *ui = ui.clamp(-limit, *limit);
        }
        u
    }

    /// `J = U' H U + 2 x0' F' U + x0' W x0`, with `2 F x0` the linear term already in
    /// `q_buf` and the products written into scratch vectors (no allocation).
    fn cost(&mut self, x: &DVector<f64>, inputs: &DVector<f64>) -> f64 {
        self.hu_buf.gemv(1.0, &self.h, inputs, 0.0);
        self.wx_buf.gemv(1.0, &self.w, x, 0.0);
        let linear: f64 = self
            .q_buf
            .iter()
            .zip(inputs.iter())
            .map(|(q, u)| q * u)
            .sum();
        inputs.dot(&self.hu_buf) + linear + x.dot(&self.wx_buf)
    }

    /// The predicted states `[x_0, x_1, ..., x_N]` (columns of an `nx x (N+1)` matrix)
    /// from `x0` under the stacked inputs `inputs` (`N * nu` entries), by stepping the
    /// plant (independently of the condensed matrices).
    ///
    /// # Errors
    /// [`ControlError::Shape`] for wrong lengths.
    pub fn predict(
        &self,
        x0: &DVector<f64>,
        inputs: &DVector<f64>,
    ) -> Result<DMatrix<f64>, ControlError> {
        if x0.len() != self.nx || inputs.len() != self.horizon * self.nu {
            return Err(ControlError::Shape {
                what: format!(
                    "predict needs a state of {} and {} stacked inputs, got {} and {}",
                    self.nx,
                    self.horizon * self.nu,
                    x0.len(),
                    inputs.len()
                ),
            });
        }
        let mut states = DMatrix::zeros(self.nx, self.horizon + 1);
        states.set_column(0, x0);
        for k in 0..self.horizon {
            let u = inputs.rows(k * self.nu, self.nu);
            let next = &self.a * states.column(k) + &self.b * u;
            states.set_column(k + 1, &next);
        }
        Ok(states)
    }

    /// The horizon `N`, ticks.
    pub fn horizon(&self) -> usize {
        self.horizon
    }

    /// The input limits `u_max`.
    pub fn input_limit(&self) -> &[f64] {
        &self.input_limit
    }

    /// The state boxes.
    pub fn state_bounds(&self) -> &[StateBound] {
        &self.state_bounds
    }

    /// The terminal weight `S`, the DARE solution of the stage weights.
    pub fn terminal_weight(&self) -> &DMatrix<f64> {
        &self.s
    }

    /// The DLQR gain `K` of the stage weights (the unconstrained first move is `-K x`,
    /// and the clipped `-K x` is the fallback input).
    pub fn terminal_gain(&self) -> &DMatrix<f64> {
        &self.k
    }

    /// The condensed Hessian `H` (`J = U' H U + ...`), symmetric positive definite.
    pub fn hessian(&self) -> &DMatrix<f64> {
        &self.h
    }

    /// The linear term of the QP for a state: `2 F x0` (`J = U' H U + (2 F x0)' U + ...`).
    ///
    /// # Errors
    /// [`ControlError::Shape`] if `x0` does not have `nx` entries.
    pub fn linear_term(&self, x0: &DVector<f64>) -> Result<DVector<f64>, ControlError> {
        if x0.len() != self.nx {
            return Err(ControlError::Shape {
                what: format!("state must have {} entries, got {}", self.nx, x0.len()),
            });
        }
        Ok(&self.f2 * x0)
    }
}
