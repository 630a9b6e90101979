//! Steady-state Kalman filters (linear quadratic estimators), designed by duality on the
//! LQR solvers of [`crate::riccati`].
//!
//! For `x[n+1] = A x[n] + B u[n] + G w[n]`, `y[n] = C x[n] + D u[n] + v[n]` with white
//! noises of covariances `E{w w'} = QN`, `E{v v'} = RN`, `E{w v'} = NN`, the steady-state
//! a-priori error covariance `P` solves the DARE of the regulator problem
//! `(A', C', G QN G', RN, G NN)`, and the predictor gain `L` is the transpose of that
//! problem's LQR gain. The continuous-time case is the same on the CARE. No second
//! Riccati solver: [`dlqe`] calls [`dlqr`] and [`lqe`] calls [`lqr`], and only the
//! checks and the error messages are the estimator's own (the arguments are named as
//! python-control names them, and an unobservable unstable mode is
//! [`ControlError::NotDetectable`], the dual of not stabilizable).

use nalgebra::{Cholesky, DMatrix};

use crate::analysis::{TimeDomain, unstabilizable_mode};
use crate::linalg::{check_finite, check_shape, check_square, symmetric_eigenvalues, symmetrize};
use crate::riccati::{LqrSolution, dlqr, lqr};
use crate::{Complex64, ControlError};

/// A discrete-time steady-state Kalman filter: both forms of its gain, its covariances
/// and its poles.
///
/// With the innovation `e[n] = y[n] - C x^[n|n-1] - D u[n]`, the filter runs either as
///
/// - the **predictor** (one-step-ahead estimate; python-control's `dlqe` and MATLAB's
///   `dlqe` return this `L`):
///   `x^[n+1|n] = A x^[n|n-1] + B u[n] + L e[n]`, whose error covariance is `P`;
/// - or as the **current estimator** (measurement update, then time update; the form a
///   real-time estimator uses, since `x^[n|n]` already contains `y[n]`):
///   `x^[n|n] = x^[n|n-1] + M e[n]`, then
///   `x^[n+1|n] = A x^[n|n] + B u[n] + F e[n]`, with error covariance `P_updated` at
///   `x^[n|n]`.
///
/// The two are the same filter: `L = A M + F`. `F = G NN S^-1` (`S` the innovation
/// covariance) is the part of the next state's process noise that the innovation
/// predicts through the cross covariance; it is zero without `NN`.
#[derive(Debug, Clone, PartialEq)]
pub struct KalmanGain {
    /// The predictor gain `L = (A P C' + G NN)(C P C' + RN)^-1` (nx x ny),
    /// python-control's `L`.
    pub l: DMatrix<f64>,
    /// The measurement-update (filter) gain `M = P C' (C P C' + RN)^-1` (nx x ny).
    pub m: DMatrix<f64>,
    /// The time-update gain of the innovation `F = G NN (C P C' + RN)^-1` (nx x ny),
    /// zero without `NN`; `L = A M + F`.
    pub f: DMatrix<f64>,
    /// The steady-state a-priori error covariance `P = E{(x[n] - x^[n|n-1])(...)'}`, the
    /// stabilizing solution of
    /// `P = A P A' - (A P C' + G NN)(C P C' + RN)^-1 (C P A' + NN' G') + G QN G'`
    /// (python-control's `P`).
    pub p: DMatrix<f64>,
    /// The a-posteriori error covariance `E{(x[n] - x^[n|n])(...)'} = P - M (C P C' +
    /// RN) M'`.
    pub p_updated: DMatrix<f64>,
    /// The covariance of the innovation, `C P C' + RN` (ny x ny).
    pub innovation_covariance: DMatrix<f64>,
    /// The estimator's poles: the eigenvalues of `A - L C` (python-control's `E`), all
    /// inside the unit circle.
    pub poles: Vec<Complex64>,
    /// The relative residual of the Riccati equation at `P` (see [`crate::riccati::dare`]).
    pub residual: f64,
}

/// A continuous-time steady-state Kalman(-Bucy) filter
/// `x^' = A x^ + B u + L (y - C x^ - D u)`.
#[derive(Debug, Clone, PartialEq)]
pub struct LqeSolution {
    /// The gain `L = (P C' + G NN) RN^-1` (nx x ny), python-control's `L`.
    pub l: DMatrix<f64>,
    /// The steady-state error covariance, the stabilizing solution of
    /// `A P + P A' - (P C' + G NN) RN^-1 (C P + NN' G') + G QN G' = 0`.
    pub p: DMatrix<f64>,
    /// The estimator's poles: the eigenvalues of `A - L C`, all in the open left
    /// half-plane.
    pub poles: Vec<Complex64>,
    /// The relative residual of the Riccati equation at `P` (see [`crate::riccati::care`]).
    pub residual: f64,
}

/// The estimator problem, checked, as the regulator problem it is dual to.
struct DualProblem {
    /// `A'`.
    a: DMatrix<f64>,
    /// `C'`.
    b: DMatrix<f64>,
    /// `G QN G'`.
    q: DMatrix<f64>,
    /// `RN`, symmetrized.
    r: DMatrix<f64>,
    /// `G NN`, when a cross covariance is given.
    n: Option<DMatrix<f64>>,
}

/// How close to the stability boundary an estimator pole may come (relative: to the
/// unit circle in discrete time, to the imaginary axis on the scale of `||A||` in
/// continuous time) before it counts as on it. A mode of `A` on the boundary that no
/// process noise excites keeps its eigenvalue in `A - L C` (its gain is zero), and the
/// Riccati solver sees it only up to rounding, e.g. at `1 - 1e-15`; a real filter pole
/// that close would need a process-to-measurement noise ratio below `1e-20`.
const BOUNDARY_MARGIN: f64 = 1e-10;

fn invalid(what: &'static str, reason: String) -> ControlError {
    ControlError::InvalidArgument { what, reason }
}

/// `Err(InvalidArgument)` unless `m` is symmetric to a relative `1e-10`, naming `what`.
fn check_covariance_symmetric(m: &DMatrix<f64>, what: &'static str) -> Result<(), ControlError> {
    let asym = (m - m.transpose()).amax();
    if asym > 1e-10 * m.amax() {
        return Err(invalid(
            what,
            format!("a covariance must be symmetric (largest |m - m'| entry {asym:e})"),
        ));
    }
    Ok(())
}

/// The smallest eigenvalue of the symmetric `m` if it is negative beyond the rounding
/// of a matrix of norm `scale` (`None` when `m` is positive semidefinite).
fn indefinite(
    m: &DMatrix<f64>,
    scale: f64,
    what: &'static str,
) -> Result<Option<f64>, ControlError> {
    if Cholesky::new(m.clone()).is_some() {
        return Ok(None);
    }
    let min = symmetric_eigenvalues(m, what)?
        .first()
        .copied()
        .unwrap_or(0.0);
    let tolerance = 100.0 * m.nrows() as f64 * f64::EPSILON * scale;
    Ok((min < -tolerance).then_some(min))
}

/// Checks `(A, G, C, QN, RN, NN)` (shapes, finiteness, symmetry, definiteness,
/// detectability) and forms the dual regulator problem.
fn prepare(
    a: &DMatrix<f64>,
    g: &DMatrix<f64>,
    c: &DMatrix<f64>,
    qn: &DMatrix<f64>,
    rn: &DMatrix<f64>,
    nn: Option<&DMatrix<f64>>,
    domain: TimeDomain,
) -> Result<DualProblem, ControlError> {
    let nx = check_square(a, "A")?;
    let nw = g.ncols();
    let ny = c.nrows();
    if nw == 0 {
        return Err(ControlError::Shape {
            what: "G must have at least one column (one noise input)".into(),
        });
    }
    check_shape(g, "G", nx, nw)?;
    if ny == 0 {
        return Err(ControlError::Shape {
            what: "C must have at least one row (one measurement)".into(),
        });
    }
    check_shape(c, "C", ny, nx)?;
    check_shape(qn, "QN", nw, nw)?;
    check_shape(rn, "RN", ny, ny)?;
    if let Some(nn) = nn {
        check_shape(nn, "NN", nw, ny)?;
    }
    check_finite(a, "A")?;
    check_finite(g, "G")?;
    check_finite(c, "C")?;
    check_finite(qn, "QN")?;
    check_finite(rn, "RN")?;
    if let Some(nn) = nn {
        check_finite(nn, "NN")?;
    }
    check_covariance_symmetric(qn, "QN")?;
    check_covariance_symmetric(rn, "RN")?;
    let qn = symmetrize(qn);
    let rn = symmetrize(rn);
    let Some(rn_chol) = Cholesky::new(rn.clone()) else {
        return Err(invalid(
            "RN",
            "the measurement noise covariance must be positive definite (every \
             measurement needs some noise)"
                .into(),
        ));
    };
    if let Some(min) = indefinite(&qn, qn.norm(), "symmetric eigenvalues of QN")? {
        return Err(invalid(
            "QN",
            format!(
                "the process noise covariance must be positive semidefinite (smallest \
                 eigenvalue {min:e})"
            ),
        ));
    }
    // The joint covariance [[QN, NN], [NN', RN]] is PSD iff its Schur complement
    // QN - NN RN^-1 NN' is (RN being definite).
    if let Some(nn) = nn {
        let complement = symmetrize(&(&qn - nn * rn_chol.solve(&nn.transpose())));
        let scale = qn.norm() + (&qn - &complement).norm();
        if let Some(min) = indefinite(
            &complement,
            scale,
            "symmetric eigenvalues of QN - NN RN^-1 NN'",
        )? {
            return Err(invalid(
                "NN",
                format!(
                    "the joint noise covariance [[QN, NN], [NN', RN]] must be positive \
                     semidefinite, but QN - NN RN^-1 NN' has the eigenvalue {min:e}"
                ),
            ));
        }
    }
    let a_dual = a.transpose();
    let c_dual = c.transpose();
    if let Some(mode) = unstabilizable_mode(&a_dual, &c_dual, domain)? {
        return Err(ControlError::NotDetectable {
            mode: crate::riccati::format_complex(mode),
        });
    }
    Ok(DualProblem {
        q: symmetrize(&(g * &qn * g.transpose())),
        a: a_dual,
        b: c_dual,
        r: rn,
        n: nn.map(|nn| g * nn),
    })
}

/// `Err(Inaccurate)` when a pole lies within [`BOUNDARY_MARGIN`] of the stability
/// boundary (or beyond it).
fn check_poles_stable(
    poles: &[Complex64],
    a: &DMatrix<f64>,
    domain: TimeDomain,
    what: &'static str,
) -> Result<(), ControlError> {
    let (worst, limit, boundary) = match domain {
        TimeDomain::Discrete => (
            poles.iter().map(|z| z.norm()).fold(0.0, f64::max),
            1.0 - BOUNDARY_MARGIN,
            "the unit circle",
        ),
        TimeDomain::Continuous => (
            poles.iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max),
            -BOUNDARY_MARGIN * a.norm().max(1.0),
            "the imaginary axis",
        ),
    };
    if worst >= limit {
        let figure = match domain {
            TimeDomain::Discrete => "spectral radius",
            TimeDomain::Continuous => "largest real part",
        };
        return Err(ControlError::Inaccurate {
            what,
            detail: format!(
                "no stabilizing solution: estimator {figure} {worst} (on {boundary} to \
                 within {BOUNDARY_MARGIN:e}); every mode of A on {boundary} must be excited \
                 by the process noise G w"
            ),
        });
    }
    Ok(())
}

/// Restates an error of the dual regulator problem in the estimator's terms.
fn dual_error(error: ControlError, what: &'static str, boundary: &str) -> ControlError {
    match error {
        // Detectability was checked before solving: what the solver reports now is a
        // Riccati equation without a stabilizing solution.
        ControlError::NotStabilizable { mode } => ControlError::Inaccurate {
            what,
            detail: format!(
                "no stabilizing solution {mode}; every mode of A on {boundary} must be \
                 excited by the process noise G w"
            ),
        },
        ControlError::RNotPositiveDefinite => invalid(
            "RN",
            "the measurement noise covariance must be positive definite".into(),
        ),
        ControlError::QNotPositiveSemidefinite { min_eigenvalue } => invalid(
            "NN",
            format!(
                "G (QN - NN RN^-1 NN') G' must be positive semidefinite (smallest \
                 eigenvalue {min_eigenvalue:e})"
            ),
        ),
        // The dual's "unobservable mode on the boundary" is the estimator's unexcited
        // one; a failed residual check stays what it is.
        ControlError::Inaccurate { detail, .. } if detail.contains("no stabilizing") => {
            ControlError::Inaccurate {
                what,
                detail: format!(
                    "{detail}; in the estimator's terms: every mode of A on {boundary} must \
                     be excited by the process noise G w"
                ),
            }
        }
        ControlError::Inaccurate { detail, .. } => ControlError::Inaccurate {
            what,
            detail: format!("the dual Riccati equation: {detail}"),
        },
        other => other,
    }
}

/// The discrete-time steady-state Kalman filter, as python-control's `dlqe(A, G, C, QN,
/// RN, NN)`: for
///
/// ```text
/// x[n+1] = A x[n] + B u[n] + G w[n],    E{w w'} = QN,
/// y[n]   = C x[n] + D u[n] + v[n],      E{v v'} = RN,   E{w v'} = NN,
/// ```
///
/// `L` ([`KalmanGain::l`]) is the **predictor** gain of
/// `x^[n+1] = A x^[n] + B u[n] + L (y[n] - C x^[n] - D u[n])`, `P` ([`KalmanGain::p`])
/// the a-priori (one-step-prediction) error covariance and `E` ([`KalmanGain::poles`])
/// the eigenvalues of `A - L C`, exactly python-control's `(L, P, E)` (which has no
/// `NN`; here `NN` is supported). The measurement-update gain `M = P C' (C P C' + RN)^-1`
/// of the current estimator, which python-control does not return, is
/// [`KalmanGain::m`]; see [`KalmanGain`] for both forms.
///
/// `P` is the stabilizing solution of the DARE of the dual regulator problem
/// `(A', C', G QN G', RN, G NN)`, from [`dlqr`], and `L` is the transpose of its gain.
/// `B` and `D` do not enter the gain.
///
/// # Example
/// ```
/// use standstill_control::estimation::dlqe;
/// use nalgebra::DMatrix;
/// // A random walk measured directly: x[n+1] = x[n] + w[n], y[n] = x[n] + v[n].
/// let one = DMatrix::from_element(1, 1, 1.0);
/// let (q, r) = (DMatrix::from_element(1, 1, 0.01), DMatrix::from_element(1, 1, 1.0));
/// let kf = dlqe(&one, &one, &one, &q, &r, None)?;
/// // The scalar DARE P^2 - q P - q r = 0 has the root P = (q + sqrt(q^2 + 4 q r)) / 2.
/// let p = (0.01 + (0.01f64.powi(2) + 4.0 * 0.01).sqrt()) / 2.0;
/// assert!((kf.p[(0, 0)] - p).abs() < 1e-14);
/// assert!((kf.m[(0, 0)] - p / (p + 1.0)).abs() < 1e-14); // the filter gain
/// assert!((kf.l[(0, 0)] - kf.m[(0, 0)]).abs() < 1e-14); // A = 1: both gains agree
/// assert!(kf.poles[0].norm() < 1.0);
/// # Ok::<(), standstill_control::ControlError>(())
/// ```
///
/// # Errors
/// [`ControlError::Shape`] naming `A`, `G`, `C`, `QN`, `RN` or `NN`,
/// [`ControlError::NonFinite`], [`ControlError::InvalidArgument`] for a covariance that
/// is not symmetric, an `RN` that is not positive definite, a `QN` or a joint covariance
/// `[[QN, NN], [NN', RN]]` that is not positive semidefinite,
/// [`ControlError::NotDetectable`] when a mode of `A` on or outside the unit circle is
/// not observable through `C`, and the solver's [`ControlError::NoConvergence`] and
/// [`ControlError::Inaccurate`], the latter also when a mode of `A` on the unit circle
/// is not excited by the process noise, so that no stabilizing solution exists (a pole
/// of `A - L C` within `1e-10` of the unit circle counts as on it; python-control
/// returns such a marginal filter, with `|E| = 1`, without complaint).
pub fn dlqe(
    a: &DMatrix<f64>,
    g: &DMatrix<f64>,
    c: &DMatrix<f64>,
    qn: &DMatrix<f64>,
    rn: &DMatrix<f64>,
    nn: Option<&DMatrix<f64>>,
) -> Result<KalmanGain, ControlError> {
    let dual = prepare(a, g, c, qn, rn, nn, TimeDomain::Discrete)?;
    let LqrSolution {
        k,
        s: p,
        poles,
        residual,
    } = dlqr(&dual.a, &dual.b, &dual.q, &dual.r, dual.n.as_ref())
        .map_err(|e| dual_error(e, "dlqe", "the unit circle"))?;
    check_poles_stable(&poles, a, TimeDomain::Discrete, "dlqe")?;
    let innovation_covariance = symmetrize(&(c * &p * c.transpose() + &dual.r));
    let chol = Cholesky::new(innovation_covariance.clone()).ok_or(ControlError::Inaccurate {
        what: "dlqe",
        detail: "C P C' + RN is not positive definite at the computed P".into(),
    })?;
    // M' = S^-1 C P and F' = S^-1 NN' G', by the symmetry of P and S.
    let m = chol.solve(&(c * &p)).transpose();
    let f = match &dual.n {
        Some(g_nn) => chol.solve(&g_nn.transpose()).transpose(),
        None => DMatrix::zeros(p.nrows(), c.nrows()),
    };
    let p_updated = symmetrize(&(&p - &m * &innovation_covariance * m.transpose()));
    Ok(KalmanGain {
        l: k.transpose(),
        m,
        f,
        p,
        p_updated,
        innovation_covariance,
        poles,
        residual,
    })
}

/// The continuous-time steady-state Kalman-Bucy filter, as python-control's `lqe(A, G,
/// C, QN, RN, NN)`: for `x' = A x + B u + G w`, `y = C x + D u + v` with white noises of
/// intensities `E{w w'} = QN`, `E{v v'} = RN`, `E{w v'} = NN`, the gain `L` of
/// `x^' = A x^ + B u + L (y - C x^ - D u)`, the error covariance `P` and the eigenvalues
/// `E` of `A - L C` (python-control's `(L, P, E)`; it has no `NN`, here it is supported).
///
/// `P` is the stabilizing solution of the CARE of the dual regulator problem
/// `(A', C', G QN G', RN, G NN)`, from [`lqr`], and `L` the transpose of its gain.
///
/// # Example
/// ```
/// use standstill_control::estimation::lqe;
/// use nalgebra::DMatrix;
/// // x' = a x + w, y = x + v: P = a r + sqrt(a^2 r^2 + q r), L = P / r, and the pole
/// // a - L = -sqrt(a^2 + q / r).
/// let (a, q, r) = (0.5, 4.0, 1.0);
/// let m = |x: f64| DMatrix::from_element(1, 1, x);
/// let kb = lqe(&m(a), &m(1.0), &m(1.0), &m(q), &m(r), None)?;
/// let p = a * r + (a * a * r * r + q * r).sqrt();
/// assert!((kb.p[(0, 0)] - p).abs() < 1e-12);
/// assert!((kb.l[(0, 0)] - p / r).abs() < 1e-12);
/// assert!((kb.poles[0].re + (a * a + q / r).sqrt()).abs() < 1e-12);
/// # Ok::<(), standstill_control::ControlError>(())
/// ```
///
/// # Errors
/// As [`dlqe`], with "the imaginary axis" and "the closed right half-plane" in place of
/// "the unit circle" and "on or outside the unit circle".
pub fn lqe(
    a: &DMatrix<f64>,
    g: &DMatrix<f64>,
    c: &DMatrix<f64>,
    qn: &DMatrix<f64>,
    rn: &DMatrix<f64>,
    nn: Option<&DMatrix<f64>>,
) -> Result<LqeSolution, ControlError> {
    let dual = prepare(a, g, c, qn, rn, nn, TimeDomain::Continuous)?;
    let LqrSolution {
        k,
        s: p,
        poles,
        residual,
    } = lqr(&dual.a, &dual.b, &dual.q, &dual.r, dual.n.as_ref())
        .map_err(|e| dual_error(e, "lqe", "the imaginary axis"))?;
    check_poles_stable(&poles, a, TimeDomain::Continuous, "lqe")?;
    Ok(LqeSolution {
        l: k.transpose(),
        p,
        poles,
        residual,
    })
}
