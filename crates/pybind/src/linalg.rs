//! Gain synthesis and discretization with python-control's arguments and return order.

use nalgebra::DMatrix;
use num_complex::Complex64;
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use standstill_control::{ControlError, LqrSolution, TimeDomain};

use crate::convert::{
    MatrixPair, complex_to_py, complex_vector, expect_shape, expect_square, matrix, matrix_to_py,
    positive_scalar, shape_text,
};
use crate::errors::{control_error, dynamics_error, value_error};

/// `A` (n, n) and `B` (n, m), checked together.
fn system_args(
    a: &Bound<'_, PyAny>,
    b: &Bound<'_, PyAny>,
) -> PyResult<(DMatrix<f64>, DMatrix<f64>)> {
    let a = matrix(a, "A")?;
    let n = expect_square(&a, "A")?;
    let b = matrix(b, "B")?;
    if b.nrows() != n || b.ncols() == 0 {
        return Err(value_error(format!(
            "B must have shape ({n}, m) with m >= 1 to match A of shape ({n}, {n}), got shape {}",
            shape_text(&[b.nrows(), b.ncols()])
        )));
    }
    Ok((a, b))
}

/// A solver of `standstill_control` with the `(A, B, Q, R, N)` arguments of a Riccati
/// problem.
type RiccatiSolver<T> = fn(
    &DMatrix<f64>,
    &DMatrix<f64>,
    &DMatrix<f64>,
    &DMatrix<f64>,
    Option<&DMatrix<f64>>,
) -> Result<T, ControlError>;

/// Checks `(A, B, Q, R, N)` together and runs `solver` on them without the GIL.
fn solve_riccati<T: Send>(
    py: Python<'_>,
    a: &Bound<'_, PyAny>,
    b: &Bound<'_, PyAny>,
    q: &Bound<'_, PyAny>,
    r: &Bound<'_, PyAny>,
    n: Option<&Bound<'_, PyAny>>,
    solver: RiccatiSolver<T>,
) -> PyResult<T> {
    let (a, b) = system_args(a, b)?;
    let (nx, nu) = (a.nrows(), b.ncols());
    let q = matrix(q, "Q")?;
    expect_shape(&q, "Q", nx, nx)?;
    let r = matrix(r, "R")?;
    expect_shape(&r, "R", nu, nu)?;
    let n = match n {
        Some(n) => {
            let n = matrix(n, "N")?;
            expect_shape(&n, "N", nx, nu)?;
            Some(n)
        }
        None => None,
    };
    py.detach(|| solver(&a, &b, &q, &r, n.as_ref()))
        .map_err(control_error)
}

type Gains<'py> = (
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray1<Complex64>>,
);

/// `(K, S, E)` in python-control's order.
fn gains_to_py<'py>(py: Python<'py>, solution: LqrSolution) -> Gains<'py> {
    (
        matrix_to_py(py, &solution.k),
        matrix_to_py(py, &solution.s),
        complex_to_py(py, solution.poles),
    )
}

/// Solves the discrete algebraic Riccati equation.
///
/// ``A' S A - S - (A' S B + N)(B' S B + R)^-1 (B' S A + N') + Q = 0`` for its
/// stabilizing solution ``S``. Like ``scipy.linalg.solve_discrete_are`` (and unlike
/// python-control's ``dare``, which also returns ``L`` and ``G``), only ``S`` is
/// returned; :func:`dlqr` gives the gain and the closed-loop poles.
///
/// Parameters
/// ----------
/// A : array_like, shape (n, n)
/// B : array_like, shape (n, m)
/// Q : array_like, shape (n, n)
///     State weight, symmetric positive semidefinite.
/// R : array_like, shape (m, m)
///     Input weight, symmetric positive definite (a scalar when m = 1).
/// N : array_like, shape (n, m), optional
///     Cross weight.
///
/// Returns
/// -------
/// S : numpy.ndarray, shape (n, n)
///
/// Raises
/// ------
/// ValueError
///     Shapes, non-finite entries, ``R`` not positive definite, ``Q - N R^-1 N'`` not
///     positive semidefinite.
/// SolverError
///     ``(A, B)`` not stabilizable, no convergence, or a residual check that failed.
#[pyfunction]
#[pyo3(signature = (A, B, Q, R, N=None))]
#[allow(non_snake_case)]
pub fn dare<'py>(
    py: Python<'py>,
    A: &Bound<'py, PyAny>,
    B: &Bound<'py, PyAny>,
    Q: &Bound<'py, PyAny>,
    R: &Bound<'py, PyAny>,
    N: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let solution = solve_riccati(py, A, B, Q, R, N, standstill_control::dare)?;
    Ok(matrix_to_py(py, &solution.s))
}

/// Discrete-time linear quadratic regulator, as ``control.dlqr``.
///
/// Minimizes ``sum x' Q x + u' R u + 2 x' N u`` subject to ``x[k+1] = A x[k] + B u[k]``
/// with the law ``u = -K x``.
///
/// Parameters
/// ----------
/// A : array_like, shape (n, n)
/// B : array_like, shape (n, m)
/// Q : array_like, shape (n, n)
/// R : array_like, shape (m, m)
/// N : array_like, shape (n, m), optional
///
/// Returns
/// -------
/// K : numpy.ndarray, shape (m, n)
///     The gain.
/// S : numpy.ndarray, shape (n, n)
///     The solution of the Riccati equation.
/// E : numpy.ndarray of complex, shape (n,)
///     The eigenvalues of ``A - B K``.
///
/// Raises
/// ------
/// ValueError
///     As :func:`dare`.
/// SolverError
///     As :func:`dare`.
#[pyfunction]
#[pyo3(signature = (A, B, Q, R, N=None))]
#[allow(non_snake_case)]
pub fn dlqr<'py>(
    py: Python<'py>,
    A: &Bound<'py, PyAny>,
    B: &Bound<'py, PyAny>,
    Q: &Bound<'py, PyAny>,
    R: &Bound<'py, PyAny>,
    N: Option<&Bound<'py, PyAny>>,
) -> PyResult<Gains<'py>> {
    let solution = solve_riccati(py, A, B, Q, R, N, standstill_control::dlqr)?;
    Ok(gains_to_py(py, solution))
}

/// Solves the continuous algebraic Riccati equation.
///
/// ``A' S + S A - (S B + N) R^-1 (B' S + N') + Q = 0`` for its stabilizing solution;
/// returns ``S`` only, like ``scipy.linalg.solve_continuous_are``.
///
/// Parameters
/// ----------
/// A : array_like, shape (n, n)
/// B : array_like, shape (n, m)
/// Q : array_like, shape (n, n)
/// R : array_like, shape (m, m)
/// N : array_like, shape (n, m), optional
///
/// Returns
/// -------
/// S : numpy.ndarray, shape (n, n)
///
/// Raises
/// ------
/// ValueError
///     As :func:`dare`.
/// SolverError
///     As :func:`dare`.
#[pyfunction]
#[pyo3(signature = (A, B, Q, R, N=None))]
#[allow(non_snake_case)]
pub fn care<'py>(
    py: Python<'py>,
    A: &Bound<'py, PyAny>,
    B: &Bound<'py, PyAny>,
    Q: &Bound<'py, PyAny>,
    R: &Bound<'py, PyAny>,
    N: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let solution = solve_riccati(py, A, B, Q, R, N, standstill_control::care)?;
    Ok(matrix_to_py(py, &solution.s))
}

/// Continuous-time linear quadratic regulator, as ``control.lqr``.
///
/// Parameters
/// ----------
/// A : array_like, shape (n, n)
/// B : array_like, shape (n, m)
/// Q : array_like, shape (n, n)
/// R : array_like, shape (m, m)
/// N : array_like, shape (n, m), optional
///
/// Returns
/// -------
/// K : numpy.ndarray, shape (m, n)
/// S : numpy.ndarray, shape (n, n)
/// E : numpy.ndarray of complex, shape (n,)
///     The eigenvalues of ``A - B K``.
///
/// Raises
/// ------
/// ValueError
///     As :func:`dare`.
/// SolverError
///     As :func:`dare`.
#[pyfunction]
#[pyo3(signature = (A, B, Q, R, N=None))]
#[allow(non_snake_case)]
pub fn lqr<'py>(
    py: Python<'py>,
    A: &Bound<'py, PyAny>,
    B: &Bound<'py, PyAny>,
    Q: &Bound<'py, PyAny>,
    R: &Bound<'py, PyAny>,
    N: Option<&Bound<'py, PyAny>>,
) -> PyResult<Gains<'py>> {
    let solution = solve_riccati(py, A, B, Q, R, N, standstill_control::lqr)?;
    Ok(gains_to_py(py, solution))
}

/// Pole placement for a single-input system, as ``control.place``.
///
/// Parameters
/// ----------
/// A : array_like, shape (n, n)
/// B : array_like, shape (n, 1)
/// poles : array_like of complex, shape (n,)
///     Desired eigenvalues of ``A - B K``, closed under complex conjugation.
///
/// Returns
/// -------
/// K : numpy.ndarray, shape (1, n)
///
/// Raises
/// ------
/// ValueError
///     Shapes, non-finite entries, more than one input, poles not conjugate-closed.
/// SolverError
///     ``(A, B)`` not controllable, or the achieved poles failed their check.
#[pyfunction]
#[allow(non_snake_case)]
pub fn place<'py>(
    py: Python<'py>,
    A: &Bound<'py, PyAny>,
    B: &Bound<'py, PyAny>,
    poles: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let (a, b) = system_args(A, B)?;
    if b.ncols() != 1 {
        return Err(value_error(format!(
            "place supports single-input systems: B must have shape ({}, 1), got shape {}",
            a.nrows(),
            shape_text(&[b.nrows(), b.ncols()])
        )));
    }
    let poles = complex_vector(poles, "poles")?;
    if poles.len() != a.nrows() {
        return Err(value_error(format!(
            "poles must have shape ({},) (one per state), got shape ({},)",
            a.nrows(),
            poles.len()
        )));
    }
    let k = py
        .detach(|| standstill_control::place(&a, &b, &poles))
        .map_err(control_error)?;
    Ok(matrix_to_py(py, &k))
}

/// Zero-order-hold discretization of ``x' = A x + B u`` with period ``dt``.
///
/// The same result as ``control.c2d(control.ss(A, B, C, D), dt, method="zoh")``
/// restricted to ``(A, B)``: the exponential of the augmented matrix
/// ``[[A, B], [0, 0]] dt``.
///
/// Parameters
/// ----------
/// A : array_like, shape (n, n)
/// B : array_like, shape (n, m)
/// dt : float
///     Sampling period, s (> 0).
///
/// Returns
/// -------
/// Ad : numpy.ndarray, shape (n, n)
/// Bd : numpy.ndarray, shape (n, m)
#[pyfunction]
#[allow(non_snake_case)]
pub fn c2d<'py>(
    py: Python<'py>,
    A: &Bound<'py, PyAny>,
    B: &Bound<'py, PyAny>,
    dt: f64,
) -> PyResult<MatrixPair<'py>> {
    let (a, b) = system_args(A, B)?;
    let dt = positive_scalar(dt, "dt")?;
    let (ad, bd) = standstill_dynamics::c2d(&a, &b, dt).map_err(dynamics_error)?;
    Ok((matrix_to_py(py, &ad), matrix_to_py(py, &bd)))
}

/// The matrix exponential ``exp(A)`` (Pade approximant with scaling and squaring), as
/// ``scipy.linalg.expm``.
///
/// Parameters
/// ----------
/// A : array_like, shape (n, n)
///
/// Returns
/// -------
/// numpy.ndarray, shape (n, n)
#[pyfunction]
#[allow(non_snake_case)]
pub fn expm<'py>(py: Python<'py>, A: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let a = matrix(A, "A")?;
    expect_square(&a, "A")?;
    let e = standstill_dynamics::expm(&a).map_err(dynamics_error)?;
    Ok(matrix_to_py(py, &e))
}

/// Eigenvalues of a square matrix.
///
/// Parameters
/// ----------
/// A : array_like, shape (n, n)
///
/// Returns
/// -------
/// numpy.ndarray of complex, shape (n,)
#[pyfunction]
#[allow(non_snake_case)]
pub fn eigvals<'py>(
    py: Python<'py>,
    A: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray1<Complex64>>> {
    let a = matrix(A, "A")?;
    expect_square(&a, "A")?;
    let values = standstill_control::eigenvalues(&a).map_err(control_error)?;
    Ok(complex_to_py(py, values))
}

/// Whether ``(A, B)`` is controllable.
///
/// Parameters
/// ----------
/// A : array_like, shape (n, n)
/// B : array_like, shape (n, m)
///
/// Returns
/// -------
/// bool
#[pyfunction]
#[allow(non_snake_case)]
pub fn is_controllable(A: &Bound<'_, PyAny>, B: &Bound<'_, PyAny>) -> PyResult<bool> {
    let (a, b) = system_args(A, B)?;
    standstill_control::is_controllable(&a, &b).map_err(control_error)
}

/// Whether every mode of ``(A, B)`` that is not stable is controllable.
///
/// Parameters
/// ----------
/// A : array_like, shape (n, n)
/// B : array_like, shape (n, m)
/// discrete : bool
///     Stability in discrete time (inside the unit circle) rather than continuous
///     (left half-plane).
///
/// Returns
/// -------
/// bool
#[pyfunction]
#[pyo3(signature = (A, B, discrete=false))]
#[allow(non_snake_case)]
pub fn is_stabilizable(
    A: &Bound<'_, PyAny>,
    B: &Bound<'_, PyAny>,
    discrete: bool,
) -> PyResult<bool> {
    let (a, b) = system_args(A, B)?;
    let domain = if discrete {
        TimeDomain::Discrete
    } else {
        TimeDomain::Continuous
    };
    standstill_control::is_stabilizable(&a, &b, domain).map_err(control_error)
}
