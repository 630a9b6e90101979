//! The least-squares fit, on the `levenberg-marquardt` crate.
//!
//! Two nested problems. Inside, for given parameters, each segment's initial state
//! (five unknowns) is fitted to that segment alone. Outside, the parameters are fitted
//! to the residuals of every segment at its own best initial state (a variable
//! projection): the outer Jacobian is the parameters' Jacobian with the part the
//! initial states could absorb projected out, segment by segment, which is the exact
//! derivative of the inner optimum's residual to first order. So the outer problem
//! has 14 unknowns, not 14 plus 5 per segment, and its Jacobian is also the one whose
//! normal matrix is the parameters' information with the states marginalized.
//!
//! The crate is built on nalgebra 0.34 (`lm_nalgebra`); its vectors are converted
//! here and nowhere else.

use std::cell::RefCell;

use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use lm_nalgebra::{DMatrix as LmMatrix, DVector as LmVector, Dyn, storage::Owned};
use standstill_dynamics::nalgebra::DMatrix;

use crate::params::{self, N_THETA, Physical};
use crate::segments::{Segment, Simulator};

/// Finite-difference steps: in the logarithms (relative), and in the states.
const LOG_STEP: f64 = 1e-6;
const STATE_STEP: [f64; 5] = [1e-7, 1e-6, 1e-7, 1e-6, 1e-6];
const NUISANCE_STEP: f64 = 1e-7;

/// The fit's fixed inputs.
#[derive(Clone)]
pub struct Problem<'a> {
    /// The segments fitted.
    pub segments: Vec<&'a Segment>,
    /// The start, whose unfitted fields (gravity, the voltage limit) are kept.
    pub base: Physical,
    /// The start's parameter vector, the prior's centre.
    pub theta0: [f64; N_THETA],
    /// The prior's standard deviation on each logarithm (keeps the directions the data
    /// do not see where they started).
    pub prior_log_std: f64,
    /// The longest RK4 step, s.
    pub max_step_s: f64,
    /// One over each channel's noise.
    pub weights: [f64; 4],
}

/// The outcome of a fit.
pub struct Fitted {
    /// The parameter vector.
    pub theta: [f64; N_THETA],
    /// Each segment's initial state.
    pub x0: Vec<[f64; 5]>,
    /// The weighted data residuals, segment after segment.
    pub residuals: Vec<Vec<f64>>,
    /// The optimizer's evaluations.
    pub evaluations: usize,
    /// How it stopped.
    pub termination: String,
    /// Whether that counts as converged.
    pub converged: bool,
}

impl Problem<'_> {
    fn simulator(&self, theta: &[f64]) -> Simulator {
        Simulator::at(&self.base, theta, self.max_step_s, self.weights)
    }

    fn rows(&self, k: usize) -> usize {
        4 * self.segments[k].measured.len()
    }

    /// Each segment's best initial state at `theta`, from `x0` (updated in place), and
    /// its weighted residuals there.
    pub fn solve_states(&self, theta: &[f64; N_THETA], x0: &mut [[f64; 5]]) -> Vec<Vec<f64>> {
        let sim = self.simulator(theta);
        let mut residuals = Vec::with_capacity(self.segments.len());
        for (k, seg) in self.segments.iter().enumerate() {
            let fit = StateFit {
                sim: &sim,
                segment: seg,
                x: LmVector::from_column_slice(&x0[k]),
            };
            let (fit, _) = LevenbergMarquardt::new()
                .with_patience(20)
                .with_tol(1e-12)
                .minimize(fit);
            let x = fit.state();
            let mut r = vec![0.0; 4 * seg.measured.len()];
            sim.residuals(seg, &x, &mut r);
            x0[k] = x;
            residuals.push(r);
        }
        residuals
    }

    /// Fits from `theta`, each segment's state from `x0`.
    pub fn fit(&self, theta: [f64; N_THETA], x0: Vec<[f64; 5]>) -> Fitted {
        let mut outer = Outer {
            problem: self,
            theta: LmVector::from_column_slice(&theta),
            anchor: RefCell::new(x0.clone()),
            x0,
            residuals: Vec::new(),
        };
        outer.solve_states();
        // Tolerances of 1e-6: with thousands of residual rows, a relative change of the
        // sum of squares below that is far below one unit of chi-square, and a relative
        // step of the parameters below it far inside any interval; the inner solves'
        // own tolerance makes the objective no smoother than that anyway.
        let (outer, report) = LevenbergMarquardt::new()
            .with_ftol(1e-6)
            .with_xtol(1e-6)
            .with_patience(20)
            .minimize(outer);
        let mut theta = [0.0; N_THETA];
        theta.copy_from_slice(outer.theta.as_slice());
        Fitted {
            theta,
            x0: outer.x0,
            residuals: outer.residuals,
            evaluations: report.number_of_evaluations,
            termination: format!("{:?}", report.termination),
            converged: report.termination.was_successful(),
        }
    }

    /// The projected Jacobian of the data residuals at `theta`, `x0` (rows segment
    /// after segment, `N_THETA` columns): the parameters' sensitivity with what each
    /// segment's initial state can absorb removed.
    pub fn projected_jacobian(&self, theta: &[f64; N_THETA], x0: &[[f64; 5]]) -> DMatrix<f64> {
        let total: usize = (0..self.segments.len()).map(|k| self.rows(k)).sum();
        let mut out = DMatrix::zeros(total, N_THETA);
        let sim = self.simulator(theta);
        let mut row = 0;
        for (k, seg) in self.segments.iter().enumerate() {
            let n = self.rows(k);
            let mut r0 = vec![0.0; n];
            sim.residuals(seg, &x0[k], &mut r0);
            let jx = state_jacobian(&sim, seg, &x0[k], &r0);
            let mut jt = DMatrix::zeros(n, N_THETA);
            let mut r = vec![0.0; n];
            for j in 0..N_THETA {
                let step = if j < params::FITTED.len() {
                    LOG_STEP
                } else {
                    NUISANCE_STEP
                };
                let mut t = *theta;
                t[j] += step;
                self.simulator(&t).residuals(seg, &x0[k], &mut r);
                for i in 0..n {
                    jt[(i, j)] = (r[i] - r0[i]) / step;
                }
            }
            // Project out the initial state's columns: J_t - Q Q^T J_t.
            let q = jx.qr().q();
            let projected = &jt - &q * (q.transpose() * &jt);
            out.view_mut((row, 0), (n, N_THETA)).copy_from(&projected);
            row += n;
        }
        out
    }
}

/// The Jacobian of a segment's residuals in its initial state, by forward differences.
fn state_jacobian(sim: &Simulator, seg: &Segment, x0: &[f64; 5], r0: &[f64]) -> DMatrix<f64> {
    let n = r0.len();
    let mut j = DMatrix::zeros(n, 5);
    let mut r = vec![0.0; n];
    for c in 0..5 {
        let mut x = *x0;
        let step = STATE_STEP[c] * (1.0 + x[c].abs());
        x[c] += step;
        sim.residuals(seg, &x, &mut r);
        for i in 0..n {
            j[(i, c)] = (r[i] - r0[i]) / step;
        }
    }
    j
}

/// One segment's initial state, for given parameters.
struct StateFit<'a> {
    sim: &'a Simulator,
    segment: &'a Segment,
    x: LmVector<f64>,
}

impl StateFit<'_> {
    fn state(&self) -> [f64; 5] {
        std::array::from_fn(|i| self.x[i])
    }
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for StateFit<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, x: &LmVector<f64>) {
        self.x.copy_from(x);
    }

    fn params(&self) -> LmVector<f64> {
        self.x.clone()
    }

    fn residuals(&self) -> Option<LmVector<f64>> {
        let mut r = vec![0.0; 4 * self.segment.measured.len()];
        self.sim.residuals(self.segment, &self.state(), &mut r);
        r.iter()
            .all(|v| v.is_finite())
            .then(|| LmVector::from_vec(r))
    }

    fn jacobian(&self) -> Option<LmMatrix<f64>> {
        let mut r0 = vec![0.0; 4 * self.segment.measured.len()];
        self.sim.residuals(self.segment, &self.state(), &mut r0);
        let j = state_jacobian(self.sim, self.segment, &self.state(), &r0);
        j.iter()
            .all(|v| v.is_finite())
            .then(|| LmMatrix::from_column_slice(j.nrows(), 5, j.as_slice()))
    }
}

/// The parameters, with every segment's state solved inside.
struct Outer<'a, 'b> {
    problem: &'a Problem<'b>,
    theta: LmVector<f64>,
    x0: Vec<[f64; 5]>,
    /// The states at the last point the optimizer took a Jacobian at (a point it
    /// accepted): every trial's inner solves start there, not at the previous trial's
    /// states, which a rejected step may have sent far off, so that the objective at a
    /// point does not depend on the trials before it.
    anchor: RefCell<Vec<[f64; 5]>>,
    /// Each segment's weighted residuals at its best state.
    residuals: Vec<Vec<f64>>,
}

impl Outer<'_, '_> {
    fn solve_states(&mut self) {
        let mut theta = [0.0; N_THETA];
        theta.copy_from_slice(self.theta.as_slice());
        self.x0.clone_from(&self.anchor.borrow());
        self.residuals = self.problem.solve_states(&theta, &mut self.x0);
    }

    fn prior(&self, i: usize) -> f64 {
        (self.theta[i] - self.problem.theta0[i]) / self.problem.prior_log_std
    }
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for Outer<'_, '_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, theta: &LmVector<f64>) {
        self.theta.copy_from(theta);
        self.solve_states();
    }

    fn params(&self) -> LmVector<f64> {
        self.theta.clone()
    }

    fn residuals(&self) -> Option<LmVector<f64>> {
        let mut all: Vec<f64> = self.residuals.iter().flatten().copied().collect();
        all.extend((0..params::FITTED.len()).map(|i| self.prior(i)));
        all.iter()
            .all(|v| v.is_finite())
            .then(|| LmVector::from_vec(all))
    }

    fn jacobian(&self) -> Option<LmMatrix<f64>> {
        let mut theta = [0.0; N_THETA];
        theta.copy_from_slice(self.theta.as_slice());
        self.anchor.borrow_mut().clone_from(&self.x0);
        let data = self.problem.projected_jacobian(&theta, &self.x0);
        let rows = data.nrows() + params::FITTED.len();
        let mut j = LmMatrix::zeros(rows, N_THETA);
        for c in 0..N_THETA {
            for r in 0..data.nrows() {
                j[(r, c)] = data[(r, c)];
            }
        }
        for i in 0..params::FITTED.len() {
            j[(data.nrows() + i, i)] = 1.0 / self.problem.prior_log_std;
        }
        j.iter().all(|v| v.is_finite()).then_some(j)
    }
}
