//! Gain synthesis, estimator design and discretization with python-control's arguments
//! and return order.

use nalgebra::DMatrix;
use num_complex::Complex64;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::exceptions::PyTypeError;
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

/// Pole placement, as ``control.place``: the gain ``K`` with the eigenvalues of
/// ``A - B K`` at ``poles``.
///
/// One input: the unique gain, by the controller-Hessenberg form. Several inputs: the
/// gain whose closed-loop eigenvectors are well conditioned, by the robust eigenvector
/// iteration of Kautsky, Nichols and Van Dooren (method 0) with the defaults of
/// :func:`place_poles`, which also returns the eigenvectors and their condition number.
/// (python-control's ``place`` uses scipy's Tits-Yang method; with several inputs the
/// two gains differ, both placing the same poles.)
///
/// Parameters
/// ----------
/// A : array_like, shape (n, n)
/// B : array_like, shape (n, m)
/// poles : array_like of complex, shape (n,)
///     Desired eigenvalues of ``A - B K``, closed under complex conjugation; with several
///     inputs a pole may be repeated at most ``rank(B)`` times.
///
/// Returns
/// -------
/// K : numpy.ndarray, shape (m, n)
///
/// Raises
/// ------
/// ValueError
///     Shapes, non-finite entries, poles not conjugate-closed, a pole repeated more than
///     ``rank(B)`` times.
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
    let (a, b, poles) = place_args(A, B, poles)?;
    let k = py
        .detach(|| standstill_control::place(&a, &b, &poles))
        .map_err(control_error)?;
    Ok(matrix_to_py(py, &k))
}

/// `(A, B, poles)` of a placement, checked together.
fn place_args(
    a: &Bound<'_, PyAny>,
    b: &Bound<'_, PyAny>,
    poles: &Bound<'_, PyAny>,
) -> PyResult<(DMatrix<f64>, DMatrix<f64>, Vec<Complex64>)> {
    let (a, b) = system_args(a, b)?;
    let poles = complex_vector(poles, "poles")?;
    if poles.len() != a.nrows() {
        return Err(value_error(format!(
            "poles must have shape ({},) (one per state), got shape ({},)",
            a.nrows(),
            poles.len()
        )));
    }
    Ok((a, b, poles))
}

/// The result of :func:`place_poles`, with the attributes of scipy's
/// ``place_poles`` result and the condition number of the closed-loop eigenvectors.
#[pyclass(name = "PlacePolesResult", module = "standstill._core", frozen)]
pub struct PyPlacePolesResult {
    /// The gain ``K`` (m, n).
    #[pyo3(get)]
    gain_matrix: Py<PyArray2<f64>>,
    /// The eigenvalues of ``A - B K``, entry ``i`` the one achieved for
    /// ``requested_poles[i]``.
    #[pyo3(get)]
    computed_poles: Py<PyArray1<Complex64>>,
    /// The requested poles: real ones ascending, then the complex pairs (positive
    /// imaginary part first), in the order of the columns of ``X``.
    #[pyo3(get)]
    requested_poles: Py<PyArray1<Complex64>>,
    /// The closed-loop eigenvectors (n, n), unit columns:
    /// ``(A - B K) X = X diag(requested_poles)``.
    #[pyo3(get, name = "X")]
    x: Py<PyArray2<Complex64>>,
    /// The relative rise of ``|det X|`` in the last sweep (0 for one input).
    #[pyo3(get)]
    rtol: f64,
    /// Sweeps of the iteration (0 for one input, where the gain is unique).
    #[pyo3(get)]
    nb_iter: usize,
    /// The 2-norm condition number of ``X`` (``numpy.linalg.cond(X)``).
    #[pyo3(get)]
    condition_number: f64,
    /// Whether the iteration met ``rtol`` within ``maxiter`` sweeps.
    #[pyo3(get)]
    converged: bool,
}

#[pymethods]
impl PyPlacePolesResult {
    fn __repr__(&self) -> String {
        format!(
            "PlacePolesResult(nb_iter={}, condition_number={:.6e}, converged={})",
            self.nb_iter,
            self.condition_number,
            if self.converged { "True" } else { "False" }
        )
    }
}

/// Pole placement with the conditioning of the closed loop, as
/// ``scipy.signal.place_poles``: the gain, the closed-loop eigenvectors and their
/// condition number.
///
/// The gain is that of :func:`place`. With several inputs it comes from the robust
/// eigenvector iteration of Kautsky, Nichols and Van Dooren (method 0, scipy's
/// ``method="KNV0"``): each eigenvector in turn is moved, within the vectors it may be
/// for its pole, to make the eigenvector matrix as close to orthogonal as it can
/// (``|det X|`` with unit columns as large as possible); complex pairs are updated
/// together, so complex poles are supported. With one input the gain is unique and no
/// iteration runs.
///
/// Parameters
/// ----------
/// A : array_like, shape (n, n)
/// B : array_like, shape (n, m)
/// poles : array_like of complex, shape (n,)
///     Closed under complex conjugation; each pole at most ``rank(B)`` times when
///     ``rank(B) >= 2``.
/// method : str, optional
///     ``"KNV0"``, the one method implemented.
/// rtol : float, optional
///     Stop when a sweep raises ``|det X|`` by less than this fraction (scipy's default
///     ``1e-3``).
/// maxiter : int, optional
///     Most sweeps (scipy's default 30).
///
/// Returns
/// -------
/// PlacePolesResult
///     ``gain_matrix``, ``computed_poles``, ``requested_poles``, ``X``, ``rtol``,
///     ``nb_iter`` as scipy's, and ``condition_number``, ``converged``.
///
/// Raises
/// ------
/// ValueError
///     As :func:`place`; another ``method``; a negative ``rtol``.
/// SolverError
///     As :func:`place`.
#[pyfunction]
#[pyo3(signature = (A, B, poles, method="KNV0", rtol=1e-3, maxiter=30))]
#[allow(non_snake_case)]
pub fn place_poles(
    py: Python<'_>,
    A: &Bound<'_, PyAny>,
    B: &Bound<'_, PyAny>,
    poles: &Bound<'_, PyAny>,
    method: &str,
    rtol: f64,
    maxiter: usize,
) -> PyResult<PyPlacePolesResult> {
    if method != "KNV0" {
        return Err(value_error(format!(
            "method must be \"KNV0\" (the one implemented; scipy's \"YT\" is not), got {method:?}"
        )));
    }
    let (a, b, poles) = place_args(A, B, poles)?;
    let settings = standstill_control::PlaceSettings {
        max_iterations: maxiter,
        rtol,
    };
    let placed = py
        .detach(|| standstill_control::place_robust(&a, &b, &poles, &settings))
        .map_err(control_error)?;
    let x = &placed.eigenvectors;
    let x_py = Array2::from_shape_fn(x.shape(), |(i, j)| x[(i, j)]).into_pyarray(py);
    Ok(PyPlacePolesResult {
        gain_matrix: matrix_to_py(py, &placed.gain).unbind(),
        computed_poles: complex_to_py(py, placed.computed_poles).unbind(),
        requested_poles: complex_to_py(py, placed.poles).unbind(),
        x: x_py.unbind(),
        rtol: placed.last_change,
        nb_iter: placed.iterations,
        condition_number: placed.condition_number,
        converged: placed.converged,
    })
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

/// `(A, G, C, QN, RN, NN)` of an estimator call, from either of python-control's call
/// forms: `(A, G, C, QN, RN[, NN])`, or `(sys, QN, RN[, NN])` with a state-space system
/// (any object with `A`, `B` and `C` attributes, e.g. `control.StateSpace`), whose `B`
/// is taken as the noise input `G`. Returns the matrices and the system's `dt` (`None`
/// for the array form or a system without one).
struct EstimatorArgs {
    a: DMatrix<f64>,
    g: DMatrix<f64>,
    c: DMatrix<f64>,
    qn: DMatrix<f64>,
    rn: DMatrix<f64>,
    nn: Option<DMatrix<f64>>,
    /// The state-space system's sampling period (`0` continuous, `None` unspecified).
    dt: Option<f64>,
}

/// Whether `obj` is a state-space system rather than a matrix.
fn is_state_space(obj: &Bound<'_, PyAny>) -> PyResult<bool> {
    Ok(obj.hasattr("A")? && obj.hasattr("B")? && obj.hasattr("C")?)
}

/// The positional arguments of an estimator call, sorted into their call form and
/// checked together: every shape error names the argument by its python-control name.
#[allow(clippy::too_many_arguments)]
fn estimator_args(
    function: &str,
    a: &Bound<'_, PyAny>,
    g: &Bound<'_, PyAny>,
    c: &Bound<'_, PyAny>,
    qn: Option<&Bound<'_, PyAny>>,
    rn: Option<&Bound<'_, PyAny>>,
    nn: Option<&Bound<'_, PyAny>>,
) -> PyResult<EstimatorArgs> {
    // The system form shifts the arguments: (sys, QN, RN, NN) arrive as (A, G, C, QN).
    let (a, g, c, qn, rn, nn, dt) = if is_state_space(a)? {
        if rn.is_some() || nn.is_some() {
            return Err(PyTypeError::new_err(format!(
                "{function}(sys, QN, RN[, NN]) takes at most 4 positional arguments with a \
                 state-space system"
            )));
        }
        let dt: Option<f64> =
            match a.getattr("dt") {
                Ok(dt) if !dt.is_none() => Some(dt.extract().map_err(|_| {
                    value_error(format!("the system's dt must be a number, got {dt}"))
                })?),
                _ => None,
            };
        (
            matrix(&a.getattr("A")?, "sys.A")?,
            matrix(&a.getattr("B")?, "sys.B")?,
            matrix(&a.getattr("C")?, "sys.C")?,
            matrix(g, "QN")?,
            matrix(c, "RN")?,
            qn.map(|nn| matrix(nn, "NN")).transpose()?,
            dt,
        )
    } else {
        let (Some(qn), Some(rn)) = (qn, rn) else {
            return Err(PyTypeError::new_err(format!(
                "{function}() needs QN and RN: {function}(A, G, C, QN, RN[, NN]) or \
                 {function}(sys, QN, RN[, NN])"
            )));
        };
        (
            matrix(a, "A")?,
            matrix(g, "G")?,
            matrix(c, "C")?,
            matrix(qn, "QN")?,
            matrix(rn, "RN")?,
            nn.map(|nn| matrix(nn, "NN")).transpose()?,
            None,
        )
    };
    let nx = expect_square(&a, "A")?;
    if g.nrows() != nx || g.ncols() == 0 {
        return Err(value_error(format!(
            "G must have shape ({nx}, k) with k >= 1 to match A of shape ({nx}, {nx}), got \
             shape {}",
            shape_text(&[g.nrows(), g.ncols()])
        )));
    }
    if c.ncols() != nx || c.nrows() == 0 {
        return Err(value_error(format!(
            "C must have shape (p, {nx}) with p >= 1 to match A of shape ({nx}, {nx}), got \
             shape {}",
            shape_text(&[c.nrows(), c.ncols()])
        )));
    }
    let (nw, ny) = (g.ncols(), c.nrows());
    expect_shape(&qn, "QN", nw, nw)?;
    expect_shape(&rn, "RN", ny, ny)?;
    if let Some(nn) = &nn {
        expect_shape(nn, "NN", nw, ny)?;
    }
    Ok(EstimatorArgs {
        a,
        g,
        c,
        qn,
        rn,
        nn,
        dt,
    })
}

/// `(L, P, E)` in python-control's order.
type Estimator<'py> = Gains<'py>;

/// Runs `dlqe` without the GIL on checked arguments.
fn run_dlqe<'py>(py: Python<'py>, args: EstimatorArgs) -> PyResult<Estimator<'py>> {
    let kf = py
        .detach(|| {
            standstill_control::dlqe(
                &args.a,
                &args.g,
                &args.c,
                &args.qn,
                &args.rn,
                args.nn.as_ref(),
            )
        })
        .map_err(control_error)?;
    Ok((
        matrix_to_py(py, &kf.l),
        matrix_to_py(py, &kf.p),
        complex_to_py(py, kf.poles),
    ))
}

/// Discrete-time linear quadratic estimator (steady-state Kalman filter), as
/// ``control.dlqe``.
///
/// For ``x[n+1] = A x[n] + B u[n] + G w[n]``, ``y[n] = C x[n] + D u[n] + v[n]`` with
/// white noises of covariances ``E{w w'} = QN``, ``E{v v'} = RN`` and ``E{w v'} = NN``,
/// returns the gain ``L`` of the *predictor*
/// ``x_e[n+1] = A x_e[n] + B u[n] + L (y[n] - C x_e[n] - D u[n])`` (python-control's
/// and MATLAB's convention), the steady-state a-priori error covariance ``P`` and the
/// estimator poles ``E``. The gain of the measurement update
/// ``x_e[n|n] = x_e[n|n-1] + M (y[n] - C x_e[n|n-1] - D u[n])`` is
/// ``M = P C' (C P C' + RN)^-1`` (and ``L = A M + G NN (C P C' + RN)^-1``).
///
/// Called as ``dlqe(A, G, C, QN, RN[, NN])`` or, like python-control, as
/// ``dlqe(sys, QN, RN[, NN])`` with a discrete-time state-space system (anything with
/// ``A``, ``B``, ``C`` attributes, e.g. ``control.StateSpace``), whose ``B`` is taken as
/// ``G``. Unlike python-control, the cross covariance ``NN`` is supported.
///
/// Parameters
/// ----------
/// A : array_like, shape (n, n)
/// G : array_like, shape (n, k)
///     Process noise input.
/// C : array_like, shape (p, n)
///     Measurement matrix.
/// QN : array_like, shape (k, k)
///     Process noise covariance, symmetric positive semidefinite (a scalar when k = 1).
/// RN : array_like, shape (p, p)
///     Measurement noise covariance, symmetric positive definite.
/// NN : array_like, shape (k, p), optional
///     Cross covariance ``E{w v'}``; ``[[QN, NN], [NN', RN]]`` must be positive
///     semidefinite.
///
/// Returns
/// -------
/// L : numpy.ndarray, shape (n, p)
///     The predictor gain.
/// P : numpy.ndarray, shape (n, n)
///     The stabilizing solution of
///     ``P = A P A' - (A P C' + G NN)(C P C' + RN)^-1 (C P A' + NN' G') + G QN G'``.
/// E : numpy.ndarray of complex, shape (n,)
///     The eigenvalues of ``A - L C``.
///
/// Raises
/// ------
/// ValueError
///     Shapes (naming the argument), non-finite entries, a covariance that is not
///     symmetric, ``RN`` not positive definite, ``QN`` or the joint covariance not
///     positive semidefinite, a continuous-time system.
/// SolverError
///     ``(A, C)`` not detectable, a mode on the unit circle that the process noise
///     does not excite (python-control returns a filter with ``|E| = 1`` there), no
///     convergence, or a failed residual check.
/// TypeError
///     ``QN`` or ``RN`` missing.
#[pyfunction]
#[pyo3(signature = (A, G, C, QN=None, RN=None, NN=None))]
#[allow(non_snake_case)]
pub fn dlqe<'py>(
    py: Python<'py>,
    A: &Bound<'py, PyAny>,
    G: &Bound<'py, PyAny>,
    C: &Bound<'py, PyAny>,
    QN: Option<&Bound<'py, PyAny>>,
    RN: Option<&Bound<'py, PyAny>>,
    NN: Option<&Bound<'py, PyAny>>,
) -> PyResult<Estimator<'py>> {
    let args = estimator_args("dlqe", A, G, C, QN, RN, NN)?;
    if args.dt == Some(0.0) {
        return Err(value_error(
            "dlqe needs a discrete-time system, got one with dt = 0 (use lqe)",
        ));
    }
    run_dlqe(py, args)
}

/// Continuous-time linear quadratic estimator (steady-state Kalman-Bucy filter), as
/// ``control.lqe``.
///
/// For ``dx/dt = A x + B u + G w``, ``y = C x + D u + v`` with white noises of
/// intensities ``E{w w'} = QN``, ``E{v v'} = RN`` and ``E{w v'} = NN``, returns the gain
/// ``L`` of ``dx_e/dt = A x_e + B u + L (y - C x_e - D u)``, the steady-state error
/// covariance ``P`` and the estimator poles ``E``.
///
/// Called as ``lqe(A, G, C, QN, RN[, NN])`` or as ``lqe(sys, QN, RN[, NN])`` with a
/// state-space system whose ``B`` is taken as ``G``; a discrete-time system (``dt``
/// neither 0 nor None) is passed to :func:`dlqe`, as python-control does. Unlike
/// python-control, the cross covariance ``NN`` is supported.
///
/// Parameters
/// ----------
/// A : array_like, shape (n, n)
/// G : array_like, shape (n, k)
/// C : array_like, shape (p, n)
/// QN : array_like, shape (k, k)
/// RN : array_like, shape (p, p)
/// NN : array_like, shape (k, p), optional
///
/// Returns
/// -------
/// L : numpy.ndarray, shape (n, p)
///     The gain ``(P C' + G NN) RN^-1``.
/// P : numpy.ndarray, shape (n, n)
///     The stabilizing solution of
///     ``A P + P A' - (P C' + G NN) RN^-1 (C P + NN' G') + G QN G' = 0``.
/// E : numpy.ndarray of complex, shape (n,)
///     The eigenvalues of ``A - L C``.
///
/// Raises
/// ------
/// ValueError
///     As :func:`dlqe`.
/// SolverError
///     As :func:`dlqe`, with the imaginary axis in place of the unit circle.
/// TypeError
///     As :func:`dlqe`.
#[pyfunction]
#[pyo3(signature = (A, G, C, QN=None, RN=None, NN=None))]
#[allow(non_snake_case)]
pub fn lqe<'py>(
    py: Python<'py>,
    A: &Bound<'py, PyAny>,
    G: &Bound<'py, PyAny>,
    C: &Bound<'py, PyAny>,
    QN: Option<&Bound<'py, PyAny>>,
    RN: Option<&Bound<'py, PyAny>>,
    NN: Option<&Bound<'py, PyAny>>,
) -> PyResult<Estimator<'py>> {
    let args = estimator_args("lqe", A, G, C, QN, RN, NN)?;
    if args.dt.is_some_and(|dt| dt != 0.0) {
        return run_dlqe(py, args);
    }
    let kb = py
        .detach(|| {
            standstill_control::lqe(
                &args.a,
                &args.g,
                &args.c,
                &args.qn,
                &args.rn,
                args.nn.as_ref(),
            )
        })
        .map_err(control_error)?;
    Ok((
        matrix_to_py(py, &kb.l),
        matrix_to_py(py, &kb.p),
        complex_to_py(py, kb.poles),
    ))
}
