//! The LMIs of the auxiliary-gain certificate, posed to clarabel as an SDP, solved, and
//! checked (see the crate docs for the argument).

use std::time::{Duration, Instant};

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::{Cholesky, DMatrix, DVector, SymmetricEigen};
use standstill_control::constrained::StateBound;
use standstill_dynamics::state;

use crate::CertifyError;

/// Settings of the SDP and of the check of its answer.
#[derive(Debug, Clone, PartialEq)]
pub struct CertifyOptions {
    /// The strictness margin `m` of the decrease LMIs: each vertex must satisfy
    /// `A_V' P A_V <= (1 - m) P`, a relative decrease of `x' P x` by at least `m` per
    /// step. In `[0, 1)`; default `1e-4`: well above the solver's accuracy, so that the
    /// strict decrease checked after the solve (factor below 1) survives its rounding,
    /// and small beside the decrease of a 1 ms loop with poles near -10/s (1 %).
    pub margin: f64,
    /// Tolerance of the check afterwards: the smallest eigenvalue of every LMI at the
    /// solver's answer, divided by the largest absolute eigenvalue (at least 1), must be
    /// at least `-tolerance`. Default `1e-6`.
    pub tolerance: f64,
    /// Iteration cap of clarabel's interior-point method (default 200).
    pub max_iterations: u32,
    /// The auxiliary gain `H`: free (the generalized sector condition, default) or tied
    /// to `K` (the linear-region ellipsoid, on which the law never saturates). Only
    /// [`certified_ellipsoid_with`] reads it; the gain-maximizing problem always frees
    /// `H`.
    pub auxiliary: Auxiliary,
    /// Boxes `|x_i| <= limit` the ellipsoid must lie in (`Q_ii <= limit^2`), default
    /// none. The certificate is for the linear plant; on a nonlinear plant it means
    /// something only where the linearization holds, which these bound.
    pub state_bounds: Vec<StateBound>,
}

/// The auxiliary gain `H` of the certificate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Auxiliary {
    /// `H` is a variable of the SDP (Hu and Lin's condition).
    #[default]
    Free,
    /// `H = K` (`Y = K Q`): the ellipsoid lies where `|K x| <= u_max`, the loop is
    /// linear on it.
    Gain,
}

impl CertifyOptions {
    /// The defaults, with the ellipsoid kept inside |roll| <= 10 deg and, for a state
    /// with a pendulum, |pendulum angle| <= 30 deg: where the linearization the
    /// certificate is for holds on the paper's bicycles (without them the small
    /// bicycle's ellipsoid reaches 77 deg of roll, from which the nonlinear model falls).
    pub fn within_linearization(pendulum: bool) -> Self {
        let mut state_bounds = vec![StateBound {
            state_index: state::ROLL,
            limit: 10f64.to_radians(),
        }];
        if pendulum {
            state_bounds.push(StateBound {
                state_index: state::PENDULUM_ANGLE,
                limit: 30f64.to_radians(),
            });
        }
        Self {
            state_bounds,
            ..Self::default()
        }
    }
}

impl Default for CertifyOptions {
    fn default() -> Self {
        Self {
            margin: 1e-4,
            tolerance: 1e-6,
            max_iterations: 200,
            auxiliary: Auxiliary::Free,
            state_bounds: Vec::new(),
        }
    }
}

/// How clarabel ended a solve that this crate accepted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SdpStatus {
    /// Solved to clarabel's full accuracy.
    Solved,
    /// Solved to clarabel's reduced accuracy (the check afterwards still applies).
    AlmostSolved,
}

/// A certified invariant ellipsoid `E = {x : x' P x <= 1}` of the saturated loop
/// `x[k+1] = A x[k] + b sat(-K x[k])`, with the evidence of its certificate.
#[derive(Debug, Clone, PartialEq)]
pub struct CertifiedEllipsoid {
    /// `P = Q^-1` (symmetric positive definite): `E = {x : x' P x <= 1}`.
    pub p: DMatrix<f64>,
    /// `Q` (symmetric positive definite), the shape matrix of `E`.
    pub q: DMatrix<f64>,
    /// The gain `K` of the law `u = sat(-K x)` (1 x n): the one given to
    /// [`certified_ellipsoid`], or the one found by [`region_maximizing_gain`].
    pub gain: DMatrix<f64>,
    /// The auxiliary gain `H = Y Q^-1` (1 x n), with `|H x| <= u_max` on all of `E`.
    pub auxiliary_gain: DMatrix<f64>,
    /// The direction `d` the ellipsoid was maximized along, as given.
    pub direction: DVector<f64>,
    /// The largest `alpha` with `alpha d` in `E`, recomputed from `P`: `1 / sqrt(d' P d)`.
    pub alpha: f64,
    /// `alpha` as the solver returned it (equal to [`CertifiedEllipsoid::alpha`] up to
    /// the solver's tolerance).
    pub solver_alpha: f64,
    /// The largest roll alone in `E` (others zero), rad; `None` for a plant with fewer
    /// states than the bicycle's roll index needs.
    pub roll_extent: Option<f64>,
    /// The largest roll rate alone in `E` (others zero), rad/s; `None` for a plant with
    /// fewer than two states.
    pub roll_rate_extent: Option<f64>,
    /// The largest factor by which one step of either vertex system multiplies
    /// `x' P x` (`max_x V(A_V x) / V(x)`, a squared spectral norm), checked below 1.
    pub decrease_factor: f64,
    /// The smallest eigenvalue of the LMIs at the solver's answer, relative (see
    /// [`CertifyOptions::tolerance`]).
    pub min_lmi_eigenvalue: f64,
    /// How clarabel ended.
    pub status: SdpStatus,
    /// clarabel's interior-point iterations.
    pub iterations: u32,
    /// Wall time of the whole call: setting the SDP up, solving it and checking it.
    pub solve_time: Duration,
    /// clarabel's own solve time.
    pub solver_time: Duration,
}

impl CertifiedEllipsoid {
    /// `x' P x`.
    ///
    /// # Errors
    /// [`CertifyError::Shape`] if `x` has the wrong length.
    pub fn value(&self, x: &DVector<f64>) -> Result<f64, CertifyError> {
        if x.len() != self.p.nrows() {
            return Err(CertifyError::Shape {
                what: format!(
                    "state must have {} entries, got {}",
                    self.p.nrows(),
                    x.len()
                ),
            });
        }
        Ok(x.dot(&(&self.p * x)))
    }

    /// Whether `x` lies in the ellipsoid (`x' P x <= 1`).
    ///
    /// # Errors
    /// [`CertifyError::Shape`] if `x` has the wrong length.
    pub fn contains(&self, x: &DVector<f64>) -> Result<bool, CertifyError> {
        Ok(self.value(x)? <= 1.0)
    }

    /// The largest `t >= 0` with `t d` in the ellipsoid: `1 / sqrt(d' P d)`.
    ///
    /// # Errors
    /// [`CertifyError::Shape`] for a wrong length, [`CertifyError::InvalidArgument`] for
    /// a zero or non-finite direction.
    pub fn extent_along(&self, direction: &DVector<f64>) -> Result<f64, CertifyError> {
        let quad = self.value(direction)?;
        if !(quad.is_finite() && quad > 0.0) {
            return Err(CertifyError::InvalidArgument {
                what: "direction",
                reason: "must be finite and non-zero".into(),
            });
        }
        Ok(1.0 / quad.sqrt())
    }

    /// The largest value of state `index` alone (others zero) in the ellipsoid, in the
    /// state's unit: `1 / sqrt(P_ii)`.
    ///
    /// # Errors
    /// [`CertifyError::InvalidArgument`] if `index` is out of range.
    pub fn extent_along_state(&self, index: usize) -> Result<f64, CertifyError> {
        let n = self.p.nrows();
        if index >= n {
            return Err(CertifyError::InvalidArgument {
                what: "index",
                reason: format!("state index {index} out of range for {n} states"),
            });
        }
        Ok(1.0 / self.p[(index, index)].sqrt())
    }

    /// The point `Q^(1/2) w` of the ellipsoid for a `w` of the unit ball (`|w| = 1` on
    /// the boundary), with `Q^(1/2)` the Cholesky factor: every point of `E` is one of
    /// these, which is how the tests sample it.
    ///
    /// # Errors
    /// [`CertifyError::Shape`] if `w` has the wrong length, [`CertifyError::CheckFailed`]
    /// if `Q` has lost positive definiteness (it cannot, once certified).
    pub fn point(&self, w: &DVector<f64>) -> Result<DVector<f64>, CertifyError> {
        if w.len() != self.q.nrows() {
            return Err(CertifyError::Shape {
                what: format!("w must have {} entries, got {}", self.q.nrows(), w.len()),
            });
        }
        let chol = Cholesky::new(self.q.clone()).ok_or(CertifyError::CheckFailed {
            detail: "Q is not positive definite".into(),
        })?;
        Ok(chol.l() * w)
    }
}

/// The largest certified ellipsoid of `u = sat(-K x)` on `x[k+1] = A x[k] + b u[k]`,
/// `|u| <= u_max`, maximized along `direction`, with the default [`CertifyOptions`].
///
/// See the crate docs for the LMIs and the check of the answer.
///
/// # Errors
/// See [`certified_ellipsoid_with`].
pub fn certified_ellipsoid(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    k: &DMatrix<f64>,
    u_max: f64,
    direction: &DVector<f64>,
) -> Result<CertifiedEllipsoid, CertifyError> {
    certified_ellipsoid_with(a, b, k, u_max, direction, &CertifyOptions::default())
}

/// [`certified_ellipsoid`] with explicit options.
///
/// # Errors
/// [`CertifyError::Shape`] (`a` n x n, `b` n x 1, `k` 1 x n, `direction` of n
/// entries), [`CertifyError::NonFinite`], [`CertifyError::InvalidArgument`] for a
/// non-positive `u_max`, a zero direction or options out of range;
/// [`CertifyError::NotSolved`] when clarabel does not solve the SDP (infeasible, for
/// instance when `A - b K` is not Schur stable, or unbounded, when the loop is globally
/// stable); [`CertifyError::CheckFailed`] when its answer fails the check.
pub fn certified_ellipsoid_with(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    k: &DMatrix<f64>,
    u_max: f64,
    direction: &DVector<f64>,
    options: &CertifyOptions,
) -> Result<CertifiedEllipsoid, CertifyError> {
    let n = check_inputs(a, b, u_max, direction, options)?;
    if k.shape() != (1, n) {
        return Err(CertifyError::Shape {
            what: format!("K must be 1 x {n}, got {:?}", k.shape()),
        });
    }
    if !k.iter().all(|v| v.is_finite()) {
        return Err(CertifyError::NonFinite { what: "K" });
    }
    solve(a, b, Some(k), u_max, direction, options)
}

/// The gain whose certified ellipsoid is largest along `direction`, with that ellipsoid,
/// with the default [`CertifyOptions`]: the LMIs of [`certified_ellipsoid`] with the
/// first vertex `W = -K Q` a free variable beside `Y`, and `K = -W Q^-1`.
///
/// The optimum is not unique in `K`: since `W = -Y` is always as good (it is the other
/// vertex), the largest ellipsoid is that of a loop that never saturates on it; the
/// interior-point method returns one maximizer, whose gain is in
/// [`CertifiedEllipsoid::gain`].
///
/// # Errors
/// See [`region_maximizing_gain_with`].
pub fn region_maximizing_gain(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    u_max: f64,
    direction: &DVector<f64>,
) -> Result<CertifiedEllipsoid, CertifyError> {
    region_maximizing_gain_with(a, b, u_max, direction, &CertifyOptions::default())
}

/// [`region_maximizing_gain`] with explicit options.
///
/// # Errors
/// As [`certified_ellipsoid_with`] (without `K`); [`CertifyError::NotSolved`] as
/// infeasible when `(A, b)` cannot be stabilized under the limit.
pub fn region_maximizing_gain_with(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    u_max: f64,
    direction: &DVector<f64>,
    options: &CertifyOptions,
) -> Result<CertifiedEllipsoid, CertifyError> {
    check_inputs(a, b, u_max, direction, options)?;
    solve(a, b, None, u_max, direction, options)
}

/// Checks the plant, the limit, the direction and the options; returns `n`.
fn check_inputs(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    u_max: f64,
    direction: &DVector<f64>,
    options: &CertifyOptions,
) -> Result<usize, CertifyError> {
    let n = a.nrows();
    if n == 0 || a.shape() != (n, n) || b.shape() != (n, 1) || direction.len() != n {
        return Err(CertifyError::Shape {
            what: format!(
                "need A n x n (n >= 1), b n x 1 and a direction of n entries; got A {:?}, \
                 b {:?}, direction of {}",
                a.shape(),
                b.shape(),
                direction.len()
            ),
        });
    }
    for (what, m) in [("A", a), ("b", b)] {
        if !m.iter().all(|v| v.is_finite()) {
            return Err(CertifyError::NonFinite { what });
        }
    }
    if !direction.iter().all(|v| v.is_finite()) {
        return Err(CertifyError::NonFinite { what: "direction" });
    }
    if direction.norm() == 0.0 {
        return Err(CertifyError::InvalidArgument {
            what: "direction",
            reason: "must be non-zero".into(),
        });
    }
    if !(u_max.is_finite() && u_max > 0.0) {
        return Err(CertifyError::InvalidArgument {
            what: "u_max",
            reason: format!("must be positive and finite, got {u_max}"),
        });
    }
    if !(options.margin.is_finite() && (0.0..1.0).contains(&options.margin)) {
        return Err(CertifyError::InvalidArgument {
            what: "margin",
            reason: format!("must be in [0, 1), got {}", options.margin),
        });
    }
    if !(options.tolerance.is_finite() && options.tolerance >= 0.0) {
        return Err(CertifyError::InvalidArgument {
            what: "tolerance",
            reason: format!("must be non-negative and finite, got {}", options.tolerance),
        });
    }
    if let Some(bad) = options
        .state_bounds
        .iter()
        .find(|bound| bound.state_index >= n || !(bound.limit.is_finite() && bound.limit > 0.0))
    {
        return Err(CertifyError::InvalidArgument {
            what: "state_bounds",
            reason: format!(
                "state {} with limit {}: the index must be below {n} and the limit positive \
                 and finite",
                bad.state_index, bad.limit
            ),
        });
    }
    if options.max_iterations == 0 {
        return Err(CertifyError::InvalidArgument {
            what: "max_iterations",
            reason: "must be at least 1".into(),
        });
    }
    Ok(n)
}

/// One LMI `M(x) = constant + sum_i x_i terms_i >= 0`, dense.
struct Lmi {
    constant: DMatrix<f64>,
    /// `(variable index, coefficient matrix)`, each symmetric.
    terms: Vec<(usize, DMatrix<f64>)>,
}

impl Lmi {
    fn dim(&self) -> usize {
        self.constant.nrows()
    }

    fn at(&self, x: &[f64]) -> DMatrix<f64> {
        let mut m = self.constant.clone();
        for (var, coeff) in &self.terms {
            m += coeff * x[*var];
        }
        m
    }
}

/// Where the variables sit in clarabel's vector: the upper triangle of `Q` column by
/// column, then `Y`, then `W` (the free gain only), then `alpha`.
struct Layout {
    n: usize,
    free_gain: bool,
}

impl Layout {
    fn nq(&self) -> usize {
        self.n * (self.n + 1) / 2
    }
    /// The variable of `Q[(i, j)]`, `i <= j`.
    fn q(&self, i: usize, j: usize) -> usize {
        j * (j + 1) / 2 + i
    }
    fn y(&self, j: usize) -> usize {
        self.nq() + j
    }
    fn w(&self, j: usize) -> usize {
        self.nq() + self.n + j
    }
    fn alpha(&self) -> usize {
        self.nq() + self.n * if self.free_gain { 2 } else { 1 }
    }
    fn count(&self) -> usize {
        self.alpha() + 1
    }
    /// The symmetric basis matrix of `Q[(i, j)]`.
    fn basis(&self, i: usize, j: usize) -> DMatrix<f64> {
        let mut e = DMatrix::zeros(self.n, self.n);
        e[(i, j)] = 1.0;
        e[(j, i)] = 1.0;
        e
    }
    fn q_pairs(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        (0..self.n).flat_map(|j| (0..=j).map(move |i| (i, j)))
    }
}

/// `[[(1 - m) E, (F E)'], [F E, E]]` for a `Q` basis matrix `E`.
fn decrease_q_term(e: &DMatrix<f64>, f: &DMatrix<f64>, margin: f64) -> DMatrix<f64> {
    let n = e.nrows();
    let fe = f * e;
    let mut m = DMatrix::zeros(2 * n, 2 * n);
    m.view_mut((0, 0), (n, n)).copy_from(&(e * (1.0 - margin)));
    m.view_mut((n, 0), (n, n)).copy_from(&fe);
    m.view_mut((0, n), (n, n)).copy_from(&fe.transpose());
    m.view_mut((n, n), (n, n)).copy_from(e);
    m
}

/// The term of one entry `j` of a row variable `V` (1 x n) entering `b V` in the lower
/// left block of a decrease LMI, scaled by `sign`.
fn decrease_row_term(b: &DMatrix<f64>, j: usize, sign: f64) -> DMatrix<f64> {
    let n = b.nrows();
    let mut m = DMatrix::zeros(2 * n, 2 * n);
    for i in 0..n {
        m[(n + i, j)] = sign * b[(i, 0)];
        m[(j, n + i)] = sign * b[(i, 0)];
    }
    m
}

/// The LMIs of the certificate (fixed `K`) or of the gain-maximizing problem (`None`).
fn build_lmis(
    layout: &Layout,
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    k: Option<&DMatrix<f64>>,
    u_max: f64,
    d: &DVector<f64>,
    margin: f64,
) -> Vec<Lmi> {
    let n = layout.n;
    let mut lmis = Vec::with_capacity(4);
    // First vertex: (A - b K) Q for a fixed K, A Q + b W for a free gain.
    let first_f = match k {
        Some(k) => a - b * k,
        None => a.clone(),
    };
    let mut first = Lmi {
        constant: DMatrix::zeros(2 * n, 2 * n),
        terms: Vec::new(),
    };
    let mut second = Lmi {
        constant: DMatrix::zeros(2 * n, 2 * n),
        terms: Vec::new(),
    };
    for (i, j) in layout.q_pairs() {
        let e = layout.basis(i, j);
        first
            .terms
            .push((layout.q(i, j), decrease_q_term(&e, &first_f, margin)));
        second
            .terms
            .push((layout.q(i, j), decrease_q_term(&e, a, margin)));
    }
    for j in 0..n {
        if k.is_none() {
            first
                .terms
                .push((layout.w(j), decrease_row_term(b, j, 1.0)));
        }
        // Second vertex: A Q - b Y.
        second
            .terms
            .push((layout.y(j), decrease_row_term(b, j, -1.0)));
    }
    lmis.push(first);
    lmis.push(second);

    // [[u_max^2, Y], [Y', Q]] and [[1, alpha d'], [alpha d, Q]].
    let bordered = |corner: f64| {
        let mut constant = DMatrix::zeros(n + 1, n + 1);
        constant[(0, 0)] = corner;
        let mut terms = Vec::new();
        for (i, j) in layout.q_pairs() {
            let mut m = DMatrix::zeros(n + 1, n + 1);
            m[(1 + i, 1 + j)] = 1.0;
            m[(1 + j, 1 + i)] = 1.0;
            terms.push((layout.q(i, j), m));
        }
        Lmi { constant, terms }
    };
    let mut input = bordered(u_max * u_max);
    for j in 0..n {
        let mut m = DMatrix::zeros(n + 1, n + 1);
        m[(0, 1 + j)] = 1.0;
        m[(1 + j, 0)] = 1.0;
        input.terms.push((layout.y(j), m));
    }
    lmis.push(input);
    let mut along = bordered(1.0);
    let mut m = DMatrix::zeros(n + 1, n + 1);
    for i in 0..n {
        m[(0, 1 + i)] = d[i];
        m[(1 + i, 0)] = d[i];
    }
    along.terms.push((layout.alpha(), m));
    lmis.push(along);
    lmis
}

/// clarabel's form of the equalities and the LMIs: `A x + s = b`, `s` in the PSD cones, each `s` the
/// scaled upper triangle of its matrix taken column by column (`M[(0,0)]`,
/// `sqrt(2) M[(0,1)]`, `M[(1,1)]`, `sqrt(2) M[(0,2)]`, ...). With
/// `M(x) = M0 + sum x_i M_i`: `b = svec(M0)` and column `i` of `A` is `-svec(M_i)`.
fn conic_form(
    lmis: &[Lmi],
    equalities: &[Vec<(usize, f64)>],
    n_vars: usize,
) -> (CscMatrix<f64>, Vec<f64>, Vec<SupportedConeT<f64>>) {
    let sqrt2 = std::f64::consts::SQRT_2;
    let mut columns: Vec<Vec<(usize, f64)>> = vec![Vec::new(); n_vars];
    let mut rhs = Vec::new();
    let mut cones = Vec::with_capacity(lmis.len() + 1);
    let mut offset = 0;
    // `sum c_v x_v = 0` as `A x + s = 0` with `s` in the zero cone.
    if !equalities.is_empty() {
        for (row, terms) in equalities.iter().enumerate() {
            for &(var, c) in terms {
                columns[var].push((row, c));
            }
            rhs.push(0.0);
        }
        cones.push(SupportedConeT::ZeroConeT(equalities.len()));
        offset = equalities.len();
    }
    for lmi in lmis {
        let dim = lmi.dim();
        let svec_index = |row: usize, col: usize| offset + col * (col + 1) / 2 + row;
        for col in 0..dim {
            for row in 0..=col {
                let scale = if row == col { 1.0 } else { sqrt2 };
                rhs.push(scale * lmi.constant[(row, col)]);
            }
        }
        for (var, coeff) in &lmi.terms {
            for col in 0..dim {
                for row in 0..=col {
                    let v = coeff[(row, col)];
                    if v != 0.0 {
                        let scale = if row == col { 1.0 } else { sqrt2 };
                        columns[*var].push((svec_index(row, col), -scale * v));
                    }
                }
            }
        }
        cones.push(SupportedConeT::PSDTriangleConeT(dim));
        offset += dim * (dim + 1) / 2;
    }
    let mut colptr = Vec::with_capacity(n_vars + 1);
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    colptr.push(0);
    for mut column in columns {
        column.sort_by_key(|&(row, _)| row);
        // Merge repeated rows (a variable may appear twice in one LMI entry).
        let mut last: Option<usize> = None;
        for (row, v) in column {
            if last == Some(row) {
                if let Some(prev) = nzval.last_mut() {
                    *prev += v;
                }
            } else {
                rowval.push(row);
                nzval.push(v);
                last = Some(row);
            }
        }
        colptr.push(rowval.len());
    }
    (
        CscMatrix::new(offset, n_vars, colptr, rowval, nzval),
        rhs,
        cones,
    )
}

/// The smallest eigenvalue of a symmetric matrix over its largest absolute one (at
/// least 1).
fn relative_min_eigenvalue(m: &DMatrix<f64>) -> f64 {
    let sym = (m + m.transpose()) * 0.5;
    let eig = SymmetricEigen::new(sym).eigenvalues;
    let scale = eig.amax().max(1.0);
    eig.min() / scale
}

/// The diagonal state scaling `x = T z` the SDP is posed in: `t_i` the extent of state
/// `i` over a provisional ellipsoid (the closed-form Lyapunov ellipsoid of `K`, or of a
/// DLQR gain with unit weights when `K` is a variable), so that every state is of order
/// one in `z` and the solver's tolerance means the same along every axis. Ones when
/// the provisional ellipsoid cannot be made (the SDP then reports what is wrong).
fn provisional_scaling(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    k: Option<&DMatrix<f64>>,
    u_max: f64,
) -> DVector<f64> {
    let n = a.nrows();
    let ones = DVector::from_element(n, 1.0);
    let identity = DMatrix::<f64>::identity(n, n);
    let gain = match k {
        Some(k) => k.clone(),
        None => {
            match standstill_control::riccati::dlqr(a, b, &identity, &DMatrix::identity(1, 1), None)
            {
                Ok(design) => design.k,
                Err(_) => return ones,
            }
        }
    };
    let Ok(set) =
        standstill_control::constrained::invariant_ellipsoid(a, b, &gain, &identity, &[u_max], &[])
    else {
        return ones;
    };
    let Some(chol) = Cholesky::new(set.p.clone()) else {
        return ones;
    };
    let shape = chol.inverse() * set.level;
    scaling_of(&shape).unwrap_or(ones)
}

/// `sqrt(diag(Q))`, if every entry is positive and finite.
fn scaling_of(q: &DMatrix<f64>) -> Option<DVector<f64>> {
    let t = q.diagonal().map(f64::sqrt);
    t.iter().all(|v| v.is_finite() && *v > 0.0).then_some(t)
}

/// The problem in the coordinates the SDP is posed in: `x = T z` with `T = diag(t)`,
/// and the input in units of its limit, `u = u_max v`, so that `|v| <= 1`.
struct Scaled {
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    k: Option<DMatrix<f64>>,
    d: DVector<f64>,
}

impl Scaled {
    fn new(
        a: &DMatrix<f64>,
        b: &DMatrix<f64>,
        k: Option<&DMatrix<f64>>,
        u_max: f64,
        d: &DVector<f64>,
        t: &DVector<f64>,
    ) -> Self {
        let t_inv = t.map(|v| 1.0 / v);
        let t_mat = DMatrix::from_diagonal(t);
        let t_inv_mat = DMatrix::from_diagonal(&t_inv);
        Self {
            a: &t_inv_mat * a * &t_mat,
            b: &t_inv_mat * b * u_max,
            k: k.map(|k| k * &t_mat / u_max),
            // alpha d in E_x  <=>  alpha T^-1 d in E_z: alpha is the same in both.
            d: t_inv.component_mul(d),
        }
    }
}

/// What a solve in one scaling gave: the certificate, or the error with the scaling of
/// the solver's answer (to retry in) when the answer failed its check.
enum Attempt {
    Done(CertifiedEllipsoid),
    Failed(CertifyError, Option<DVector<f64>>),
}

/// Solves in the provisional scaling and, if the answer fails its check, once more in
/// the scaling of that answer: a badly guessed scaling can leave the solver's answer
/// inaccurate along an axis, which a second solve in the answer's own scaling repairs.
/// The check itself is never relaxed.
fn solve(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    k: Option<&DMatrix<f64>>,
    u_max: f64,
    d: &DVector<f64>,
    options: &CertifyOptions,
) -> Result<CertifiedEllipsoid, CertifyError> {
    let start = Instant::now();
    let t = provisional_scaling(a, b, k, u_max);
    let result = match solve_scaled(a, b, k, u_max, d, options, &t) {
        Attempt::Done(e) => Ok(e),
        Attempt::Failed(err, None) => Err(err),
        Attempt::Failed(_, Some(refined)) => {
            match solve_scaled(a, b, k, u_max, d, options, &refined) {
                Attempt::Done(e) => Ok(e),
                Attempt::Failed(err, _) => Err(err),
            }
        }
    };
    result.map(|mut e| {
        e.solve_time = start.elapsed();
        e
    })
}

/// The symmetric matrix of the `Q` variables.
fn q_of(layout: &Layout, x: &[f64]) -> DMatrix<f64> {
    let n = layout.n;
    let mut q = DMatrix::zeros(n, n);
    for (i, j) in layout.q_pairs() {
        q[(i, j)] = x[layout.q(i, j)];
        q[(j, i)] = x[layout.q(i, j)];
    }
    q
}

/// A row variable (`Y` or `W`) as a 1 x n matrix.
fn row_of(n: usize, x: &[f64], index: impl Fn(usize) -> usize) -> DMatrix<f64> {
    DMatrix::from_fn(1, n, |_, j| x[index(j)])
}

/// `max_x V(F x) / V(x)` for `V(x) = x' Q^-1 x`, `Q = L L'`: `||L^-1 F L||_2^2`.
fn decrease_factor(l: &DMatrix<f64>, l_inv: &DMatrix<f64>, f: &DMatrix<f64>) -> f64 {
    let m = l_inv * f * l;
    let s = m.singular_values();
    let top = s.max();
    top * top
}

#[allow(clippy::too_many_arguments)]
fn solve_scaled(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    k: Option<&DMatrix<f64>>,
    u_max: f64,
    d: &DVector<f64>,
    options: &CertifyOptions,
    t: &DVector<f64>,
) -> Attempt {
    let n = a.nrows();
    let sc = Scaled::new(a, b, k, u_max, d, t);
    let layout = Layout {
        n,
        free_gain: k.is_none(),
    };
    let n_vars = layout.count();
    let mut lmis = build_lmis(
        &layout,
        &sc.a,
        &sc.b,
        sc.k.as_ref(),
        1.0,
        &sc.d,
        options.margin,
    );
    // |z_i| <= limit / t_i on E: the 1 x 1 LMI limit_z^2 - Q_ii >= 0.
    for bound in &options.state_bounds {
        let i = bound.state_index;
        let limit_z = bound.limit / t[i];
        lmis.push(Lmi {
            constant: DMatrix::from_element(1, 1, limit_z * limit_z),
            terms: vec![(layout.q(i, i), DMatrix::from_element(1, 1, -1.0))],
        });
    }
    // With the auxiliary gain tied to K, Y = K Q holds as n equalities (clarabel's zero
    // cone, placed before the PSD cones).
    let equalities: Vec<Vec<(usize, f64)>> = match (&sc.k, options.auxiliary) {
        (Some(kz), Auxiliary::Gain) => (0..n)
            .map(|j| {
                let mut row = vec![(layout.y(j), 1.0)];
                for i in 0..n {
                    row.push((layout.q(i.min(j), i.max(j)), -kz[(0, i)]));
                }
                row
            })
            .collect(),
        _ => Vec::new(),
    };
    let (a_conic, rhs, cones) = conic_form(&lmis, &equalities, n_vars);
    let p_zero = CscMatrix::zeros((n_vars, n_vars));
    let mut q_obj = vec![0.0; n_vars];
    q_obj[layout.alpha()] = -1.0;
    let settings = DefaultSettings {
        max_iter: options.max_iterations,
        verbose: false,
        ..DefaultSettings::default()
    };
    let mut solver = match DefaultSolver::new(&p_zero, &q_obj, &a_conic, &rhs, &cones, settings) {
        Ok(s) => s,
        Err(e) => {
            return Attempt::Failed(
                CertifyError::Setup {
                    detail: e.to_string(),
                },
                None,
            );
        }
    };
    solver.solve();
    let sol = &solver.solution;
    let status = match sol.status {
        SolverStatus::Solved => SdpStatus::Solved,
        SolverStatus::AlmostSolved => SdpStatus::AlmostSolved,
        other => {
            return Attempt::Failed(
                CertifyError::NotSolved {
                    status: format!("{other:?}"),
                },
                None,
            );
        }
    };
    let x = sol.x.clone();
    if !x.iter().all(|v| v.is_finite()) {
        return Attempt::Failed(
            CertifyError::CheckFailed {
                detail: "the solver returned a non-finite variable".into(),
            },
            None,
        );
    }
    let qz = q_of(&layout, &x);
    let refined = scaling_of(&qz).map(|s| s.component_mul(t));
    let fail =
        |detail: String| Attempt::Failed(CertifyError::CheckFailed { detail }, refined.clone());

    // 1. Every LMI (and equality) at the solver's answer.
    let min_lmi_eigenvalue = lmis
        .iter()
        .map(|lmi| relative_min_eigenvalue(&lmi.at(&x)))
        .fold(f64::INFINITY, f64::min);
    // NaN fails too.
    if min_lmi_eigenvalue.is_nan() || min_lmi_eigenvalue < -options.tolerance {
        return fail(format!(
            "an LMI has relative eigenvalue {min_lmi_eigenvalue:e} below -{:e}",
            options.tolerance
        ));
    }
    for row in &equalities {
        let residual: f64 = row.iter().map(|(v, c)| c * x[*v]).sum();
        if residual.is_nan() || residual.abs() > options.tolerance {
            return fail(format!("Y = K Q is off by {residual:e}"));
        }
    }

    // 2. The ellipsoid rebuilt from Q alone (in the scaled coordinates, where it is well
    // conditioned; every quantity below is invariant under the scaling).
    let Some(chol) = Cholesky::new(qz.clone()) else {
        return fail("Q is not positive definite".into());
    };
    let yz = row_of(n, &x, |j| layout.y(j));
    let pz = chol.inverse();
    let hz = &yz * &pz;
    let kz = match &sc.k {
        Some(kz) => kz.clone(),
        None => -(row_of(n, &x, |j| layout.w(j)) * &pz),
    };
    // |H z| <= 1 on E holds iff H Q H' <= 1; shrink Q if the solver's rounding left it
    // a hair above (it can only be a hair, the LMI check above has passed).
    // The same for the state boxes, Q_ii <= limit_z^2.
    let reach = (&hz * &qz * hz.transpose())[(0, 0)];
    let shrink = options
        .state_bounds
        .iter()
        .map(|bound| {
            let limit_z = bound.limit / t[bound.state_index];
            limit_z * limit_z / qz[(bound.state_index, bound.state_index)]
        })
        .fold(1.0 / reach, f64::min)
        .min(1.0);
    let qz = qz * shrink;
    let Some(chol) = Cholesky::new(qz.clone()) else {
        return fail("the shrunk Q is not positive definite".into());
    };
    let l = chol.l();
    let Some(l_inv) = l.clone().try_inverse() else {
        return fail("the Cholesky factor of Q is singular".into());
    };
    let factor = [&sc.a - &sc.b * &kz, &sc.a - &sc.b * &hz]
        .iter()
        .map(|f| decrease_factor(&l, &l_inv, f))
        .fold(0.0, f64::max);
    if factor.is_nan() || factor >= 1.0 {
        return fail(format!(
            "a vertex multiplies x' P x by up to {factor}, not below 1"
        ));
    }

    // 3. Back to the plant's units: Q_x = T Q_z T, gains K_x = u_max K_z T^-1.
    let t_mat = DMatrix::from_diagonal(t);
    let t_inv_mat = DMatrix::from_diagonal(&t.map(|v| 1.0 / v));
    let q = &t_mat * &qz * &t_mat;
    let q = (&q + q.transpose()) * 0.5;
    let Some(chol_x) = Cholesky::new(q.clone()) else {
        return fail("Q in the plant's units is not positive definite".into());
    };
    let p = chol_x.inverse();
    let p = (&p + p.transpose()) * 0.5;
    let gain = match k {
        Some(k) => k.clone(),
        None => &kz * &t_inv_mat * u_max,
    };
    let auxiliary_gain = &hz * &t_inv_mat * u_max;
    let quad = d.dot(&(&p * d));
    if !(quad.is_finite() && quad > 0.0) {
        return fail(format!("d' P d = {quad}"));
    }
    let extent = |i: usize| (i < n).then(|| 1.0 / p[(i, i)].sqrt());
    Attempt::Done(CertifiedEllipsoid {
        alpha: 1.0 / quad.sqrt(),
        solver_alpha: x[layout.alpha()],
        roll_extent: extent(state::ROLL),
        roll_rate_extent: extent(state::ROLL_RATE),
        p,
        q,
        gain,
        auxiliary_gain,
        direction: d.clone(),
        decrease_factor: factor,
        min_lmi_eigenvalue,
        status,
        iterations: sol.iterations,
        solve_time: Duration::ZERO,
        solver_time: Duration::from_secs_f64(sol.solve_time.max(0.0)),
    })
}
