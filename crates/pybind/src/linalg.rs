//! Gain synthesis, estimator design and discretization with python-control's arguments
//! and return order.

use nalgebra::DMatrix;
use num_complex::Complex64;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyUntypedArray};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::PyList;
use standstill_control::analysis::TimeDomain;
use standstill_control::riccati::LqrSolution;

use crate::convert::{
    MatrixPair, complex_to_py, complex_vector, expect_shape, expect_square, matrix, matrix_to_py,
    positive_scalar, shape_text,
};
use crate::errors::{argument_error, control_error, dimension_error, dynamics_error};

/// `A` (n, n) and `B` (n, m), checked together.
fn system_args(
    a: &Bound<'_, PyAny>,
    b: &Bound<'_, PyAny>,
) -> PyResult<(DMatrix<f64>, DMatrix<f64>)> {
    let a = matrix(a, "A")?;
    let n = expect_square(&a, "A")?;
    let b = matrix(b, "B")?;
    if b.nrows() != n || b.ncols() == 0 {
        return Err(dimension_error(format!(
            "B must have shape ({n}, m) with m >= 1 to match A of shape ({n}, {n}), got shape {}",
            shape_text(&[b.nrows(), b.ncols()])
        )));
    }
    Ok((a, b))
}

/// Whether `obj` is a state-space system for a regulator call: any object with `A` and
/// `B` attributes (e.g. `control.StateSpace`), as opposed to an array.
fn has_system_matrices(obj: &Bound<'_, PyAny>) -> PyResult<bool> {
    // An array or a list is never a system; asking it for `A` would raise and catch an
    // AttributeError, which costs more than the rest of a `c2d` call.
    if obj.cast::<PyUntypedArray>().is_ok() || obj.cast::<PyList>().is_ok() {
        return Ok(false);
    }
    Ok(obj.hasattr("A")? && obj.hasattr("B")?)
}

/// The system's sampling period: `None` when it has no `dt` or `dt is None`
/// (python-control's "unspecified"), `0` for continuous time; `True` counts as 1.
fn system_dt(sys: &Bound<'_, PyAny>) -> PyResult<Option<f64>> {
    match sys.getattr("dt") {
        Ok(dt) if !dt.is_none() => {
            Ok(Some(dt.extract().map_err(|_| {
                argument_error(format!("the system's dt must be a number, got {dt}"))
            })?))
        }
        _ => Ok(None),
    }
}

/// `(A, B)` of a system object, checked together (named `sys.A`, `sys.B`).
fn system_matrices(sys: &Bound<'_, PyAny>) -> PyResult<(DMatrix<f64>, DMatrix<f64>)> {
    let a = matrix(&sys.getattr("A")?, "sys.A")?;
    let n = expect_square(&a, "sys.A")?;
    let b = matrix(&sys.getattr("B")?, "sys.B")?;
    if b.nrows() != n || b.ncols() == 0 {
        return Err(dimension_error(format!(
            "sys.B must have shape ({n}, m) with m >= 1 to match sys.A of shape ({n}, {n}), \
             got shape {}",
            shape_text(&[b.nrows(), b.ncols()])
        )));
    }
    Ok((a, b))
}

/// A regulator problem `(A, B, Q, R, N)` of `lqr`/`dlqr`, converted, with the system's
/// `dt` (`None` for the array form or a system without one).
struct RegulatorArgs {
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    q: DMatrix<f64>,
    r: DMatrix<f64>,
    n: Option<DMatrix<f64>>,
    dt: Option<f64>,
}

/// Sorts the arguments of `lqr`/`dlqr` into python-control's two call forms,
/// `(A, B, Q, R[, N])` and `(sys, Q, R[, N])`, and converts them. With a system the
/// positional weights arrive one slot early (`Q, R, N` in the slots of `B, Q, R`); given
/// by keyword they are where their names say. The weights' shapes are checked by
/// [`design`], against the size of the (possibly augmented) plant.
fn regulator_args(
    function: &str,
    a: &Bound<'_, PyAny>,
    b: Option<&Bound<'_, PyAny>>,
    q: Option<&Bound<'_, PyAny>>,
    r: Option<&Bound<'_, PyAny>>,
    n: Option<&Bound<'_, PyAny>>,
) -> PyResult<RegulatorArgs> {
    let usage = || {
        PyTypeError::new_err(format!(
            "{function}() needs Q and R: {function}(A, B, Q, R[, N]) or {function}(sys, Q, R[, N])"
        ))
    };
    let (a_m, b_m, [q, r, n], dt) = if has_system_matrices(a)? {
        let weights = match b {
            Some(shifted_q) => {
                if n.is_some() {
                    return Err(PyTypeError::new_err(format!(
                        "{function}(sys, Q, R[, N]) takes at most 4 positional arguments with \
                         a state-space system"
                    )));
                }
                [Some(shifted_q), q, r]
            }
            None => [q, r, n],
        };
        let (a_m, b_m) = system_matrices(a)?;
        (a_m, b_m, weights, system_dt(a)?)
    } else {
        let Some(b) = b else {
            return Err(usage());
        };
        let (a_m, b_m) = system_args(a, b)?;
        (a_m, b_m, [q, r, n], None)
    };
    let (Some(q), Some(r)) = (q, r) else {
        return Err(usage());
    };
    Ok(RegulatorArgs {
        a: a_m,
        b: b_m,
        q: matrix(q, "Q")?,
        r: matrix(r, "R")?,
        n: n.map(|n| matrix(n, "N")).transpose()?,
        dt,
    })
}

/// Augments the plant by `integral_action` (if given), checks the weights against the
/// plant's size and solves the regulator problem in `domain` without the GIL.
fn design<'py>(
    py: Python<'py>,
    mut args: RegulatorArgs,
    integral_action: Option<&Bound<'py, PyAny>>,
    domain: TimeDomain,
) -> PyResult<Gains<'py>> {
    let (nx, nu) = (args.a.nrows(), args.b.ncols());
    let mut integrators = 0;
    if let Some(c) = integral_action {
        let c = matrix(c, "integral_action")?;
        if c.nrows() == 0 || c.ncols() != nx {
            return Err(dimension_error(format!(
                "integral_action must have shape (p, {nx}) with p >= 1 (one row per \
                 integrated output) to match A of shape ({nx}, {nx}), got shape {}",
                shape_text(&[c.nrows(), c.ncols()])
            )));
        }
        integrators = c.nrows();
        (args.a, args.b) =
            standstill_control::riccati::integral_augmentation(&args.a, &args.b, &c, domain)
                .map_err(control_error)?;
    }
    let size = nx + integrators;
    if integrators > 0 && args.q.shape() != (size, size) {
        return Err(dimension_error(format!(
            "Q must have shape {} (the {nx} states and the {integrators} integral(s) of \
             integral_action), got shape {}",
            shape_text(&[size, size]),
            shape_text(&[args.q.nrows(), args.q.ncols()])
        )));
    }
    expect_shape(&args.q, "Q", size, size)?;
    expect_shape(&args.r, "R", nu, nu)?;
    if let Some(n) = &args.n {
        expect_shape(n, "N", size, nu)?;
    }
    let solver = match domain {
        TimeDomain::Discrete => standstill_control::riccati::dlqr,
        TimeDomain::Continuous => standstill_control::riccati::lqr,
    };
    let solution = py
        .detach(|| solver(&args.a, &args.b, &args.q, &args.r, args.n.as_ref()))
        .map_err(control_error)?;
    Ok(gains_to_py(py, solution))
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

/// The Riccati solution of `dare`/`care`: checks `(A, B, Q, R)`, the cross weight (as
/// python-control's `S` or this package's earlier `N`, not both) and the descriptor
/// matrix `E`, and solves without the GIL (by the descriptor solver only when `E` is
/// given).
#[allow(clippy::too_many_arguments)]
fn riccati_solution(
    py: Python<'_>,
    function: &str,
    a: &Bound<'_, PyAny>,
    b: &Bound<'_, PyAny>,
    q: &Bound<'_, PyAny>,
    r: Option<&Bound<'_, PyAny>>,
    s: Option<&Bound<'_, PyAny>>,
    e: Option<&Bound<'_, PyAny>>,
    n: Option<&Bound<'_, PyAny>>,
) -> PyResult<DMatrix<f64>> {
    let (a, b) = system_args(a, b)?;
    let (nx, nu) = (a.nrows(), b.ncols());
    let q = matrix(q, "Q")?;
    expect_shape(&q, "Q", nx, nx)?;
    let r = match r {
        Some(r) => matrix(r, "R")?,
        None => DMatrix::identity(nu, nu),
    };
    expect_shape(&r, "R", nu, nu)?;
    let cross = match (s, n) {
        (Some(_), Some(_)) => {
            return Err(PyTypeError::new_err(format!(
                "{function}() takes the cross weight once: S (python-control's name) or N"
            )));
        }
        (Some(s), None) => Some(("S", s)),
        (None, Some(n)) => Some(("N", n)),
        (None, None) => None,
    };
    let cross = match cross {
        Some((name, value)) => {
            let m = matrix(value, name)?;
            expect_shape(&m, name, nx, nu)?;
            Some(m)
        }
        None => None,
    };
    let e = match e {
        Some(e) => {
            let e = matrix(e, "E")?;
            expect_shape(&e, "E", nx, nx)?;
            Some(e)
        }
        None => None,
    };
    let discrete = function == "dare";
    py.detach(|| match (&e, discrete) {
        (None, true) => {
            standstill_control::riccati::dare(&a, &b, &q, &r, cross.as_ref()).map(|x| x.s)
        }
        (None, false) => {
            standstill_control::riccati::care(&a, &b, &q, &r, cross.as_ref()).map(|x| x.s)
        }
        (Some(e), true) => {
            standstill_control::riccati::dare_descriptor(&a, &b, &q, &r, cross.as_ref(), e)
                .map(|x| x.s)
        }
        (Some(e), false) => {
            standstill_control::riccati::care_descriptor(&a, &b, &q, &r, cross.as_ref(), e)
                .map(|x| x.s)
        }
    })
    .map_err(control_error)
}

/// Solves the discrete algebraic Riccati equation, with python-control's arguments.
///
/// ``A' X A - E' X E - (A' X B + S)(B' X B + R)^-1 (B' X A + S') + Q = 0`` for its
/// stabilizing solution ``X`` (``E = I`` when not given). Like
/// ``scipy.linalg.solve_discrete_are`` (and unlike python-control's ``dare``, which also
/// returns the closed-loop eigenvalues ``L`` and the gain ``G``), only ``X`` is
/// returned; :func:`dlqr` gives the gain and the closed-loop poles.
///
/// ``Q`` need not be positive semidefinite: as scipy and python-control do, an
/// indefinite ``Q`` (e.g. ``[[2, 1], [1, 0]]``) is solved whenever the stabilizing
/// solution exists, and raises :class:`SolverError` ("no stabilizing solution") when it
/// does not. A nonsingular ``E`` reduces to the standard equation in ``E^-1 A``,
/// ``E^-1 B`` (``X = E^-T Y E^-1``); a singular one raises ``ValueError``.
///
/// Parameters
/// ----------
/// A : array_like, shape (n, n)
/// B : array_like, shape (n, m)
/// Q : array_like, shape (n, n)
///     State weight, symmetric.
/// R : array_like, shape (m, m)
///     Input weight, symmetric positive semidefinite (a scalar when m = 1). A singular
///     ``R`` is solved as scipy solves it, when ``B' X B + R`` is definite at the
///     solution.
/// S : array_like, shape (n, m), optional
///     Cross weight (python-control's ``S``; also accepted as the keyword ``N``).
/// E : array_like, shape (n, n), optional
///     Descriptor matrix, nonsingular.
///
/// Returns
/// -------
/// X : numpy.ndarray, shape (n, n)
///
/// Raises
/// ------
/// ValueError
///     Shapes, non-finite entries, a weight that is not symmetric, ``R`` not positive
///     semidefinite, a singular ``E``.
/// SolverError
///     ``(A, B)`` not stabilizable, no stabilizing solution, no convergence, or a
///     residual check that failed.
/// TypeError
///     The cross weight given both as ``S`` and as ``N``.
#[pyfunction]
#[pyo3(signature = (A, B, Q, R, S=None, E=None, *, N=None))]
#[allow(non_snake_case, clippy::too_many_arguments)]
pub fn dare<'py>(
    py: Python<'py>,
    A: &Bound<'py, PyAny>,
    B: &Bound<'py, PyAny>,
    Q: &Bound<'py, PyAny>,
    R: &Bound<'py, PyAny>,
    S: Option<&Bound<'py, PyAny>>,
    E: Option<&Bound<'py, PyAny>>,
    N: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let x = riccati_solution(py, "dare", A, B, Q, Some(R), S, E, N)?;
    Ok(matrix_to_py(py, &x))
}

/// Discrete-time linear quadratic regulator, as ``control.dlqr``.
///
/// Minimizes ``sum x' Q x + u' R u + 2 x' N u`` subject to ``x[k+1] = A x[k] + B u[k]``
/// with the law ``u = -K x``. Called as ``dlqr(A, B, Q, R[, N])`` or, like
/// python-control, as ``dlqr(sys, Q, R[, N])`` with a discrete-time state-space system
/// (any object with ``A`` and ``B`` attributes, e.g. ``control.StateSpace``; a system
/// with ``dt = 0`` is refused, ``dt = None`` accepted).
///
/// Parameters
/// ----------
/// A : array_like, shape (n, n)
/// B : array_like, shape (n, m)
/// Q : array_like, shape (n, n), or (n + p, n + p) with ``integral_action``
///     State weight, symmetric (it may be indefinite, see :func:`dare`).
/// R : array_like, shape (m, m)
/// N : array_like, shape (n, m) (or (n + p, m)), optional
/// integral_action : array_like, shape (p, n), optional
///     As python-control's: the state is augmented by the running sum
///     ``z[k+1] = z[k] + C x[k]`` of ``C = integral_action``, so the design is on
///     ``[[A, 0], [C, I]]``, ``[B; 0]``, and ``K``, ``S``, ``E`` are of that plant.
///
/// Returns
/// -------
/// K : numpy.ndarray, shape (m, n) (or (m, n + p))
///     The gain.
/// S : numpy.ndarray, shape (n, n) (or (n + p, n + p))
///     The solution of the Riccati equation.
/// E : numpy.ndarray of complex, shape (n,) (or (n + p,))
///     The eigenvalues of ``A - B K``.
///
/// Raises
/// ------
/// ValueError
///     As :func:`dare`, a continuous-time system, and shapes naming the argument
///     (``Q`` of the augmented size with ``integral_action``).
/// SolverError
///     As :func:`dare`.
/// TypeError
///     ``Q`` or ``R`` missing, too many arguments with a system.
#[pyfunction]
#[pyo3(signature = (A, B=None, Q=None, R=None, N=None, *, integral_action=None))]
#[allow(non_snake_case)]
pub fn dlqr<'py>(
    py: Python<'py>,
    A: &Bound<'py, PyAny>,
    B: Option<&Bound<'py, PyAny>>,
    Q: Option<&Bound<'py, PyAny>>,
    R: Option<&Bound<'py, PyAny>>,
    N: Option<&Bound<'py, PyAny>>,
    integral_action: Option<&Bound<'py, PyAny>>,
) -> PyResult<Gains<'py>> {
    let args = regulator_args("dlqr", A, B, Q, R, N)?;
    if args.dt == Some(0.0) {
        return Err(argument_error(
            "dlqr needs a discrete-time system, got one with dt = 0 (use lqr)",
        ));
    }
    design(py, args, integral_action, TimeDomain::Discrete)
}

/// Solves the continuous algebraic Riccati equation, with python-control's arguments.
///
/// ``A' X E + E' X A - (E' X B + S) R^-1 (B' X E + S') + Q = 0`` for its stabilizing
/// solution (``E = I`` when not given, ``R = I`` too, as in python-control); returns
/// ``X`` only, like ``scipy.linalg.solve_continuous_are`` (python-control's ``care``
/// also returns ``L`` and ``G``: see :func:`lqr`). ``Q`` may be indefinite and ``E``
/// must be nonsingular, as for :func:`dare`.
///
/// Parameters
/// ----------
/// A : array_like, shape (n, n)
/// B : array_like, shape (n, m)
/// Q : array_like, shape (n, n)
/// R : array_like, shape (m, m), optional
/// S : array_like, shape (n, m), optional
///     Cross weight (also accepted as the keyword ``N``).
/// E : array_like, shape (n, n), optional
///
/// Returns
/// -------
/// X : numpy.ndarray, shape (n, n)
///
/// Raises
/// ------
/// ValueError
///     As :func:`dare`.
/// SolverError
///     As :func:`dare` (with an indefinite ``Q``, also a Hamiltonian eigenvalue on the
///     imaginary axis).
/// TypeError
///     As :func:`dare`.
#[pyfunction]
#[pyo3(signature = (A, B, Q, R=None, S=None, E=None, *, N=None))]
#[allow(non_snake_case, clippy::too_many_arguments)]
pub fn care<'py>(
    py: Python<'py>,
    A: &Bound<'py, PyAny>,
    B: &Bound<'py, PyAny>,
    Q: &Bound<'py, PyAny>,
    R: Option<&Bound<'py, PyAny>>,
    S: Option<&Bound<'py, PyAny>>,
    E: Option<&Bound<'py, PyAny>>,
    N: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let x = riccati_solution(py, "care", A, B, Q, R, S, E, N)?;
    Ok(matrix_to_py(py, &x))
}

/// Continuous-time linear quadratic regulator, as ``control.lqr``.
///
/// Minimizes ``int x' Q x + u' R u + 2 x' N u dt`` subject to ``x' = A x + B u``. Called
/// as ``lqr(A, B, Q, R[, N])`` or as ``lqr(sys, Q, R[, N])`` with a state-space system
/// (any object with ``A`` and ``B`` attributes); a discrete-time system (``dt`` neither
/// 0 nor None) is designed by :func:`dlqr`, as python-control does.
///
/// Parameters
/// ----------
/// A : array_like, shape (n, n)
/// B : array_like, shape (n, m)
/// Q : array_like, shape (n, n), or (n + p, n + p) with ``integral_action``
/// R : array_like, shape (m, m)
/// N : array_like, shape (n, m) (or (n + p, m)), optional
/// integral_action : array_like, shape (p, n), optional
///     As python-control's: the state is augmented by the integral ``z' = C x`` of
///     ``C = integral_action``, so the design is on ``[[A, 0], [C, 0]]``, ``[B; 0]``,
///     and ``K``, ``S``, ``E`` are of that plant.
///
/// Returns
/// -------
/// K : numpy.ndarray, shape (m, n) (or (m, n + p))
/// S : numpy.ndarray, shape (n, n) (or (n + p, n + p))
/// E : numpy.ndarray of complex, shape (n,) (or (n + p,))
///     The eigenvalues of ``A - B K``.
///
/// Raises
/// ------
/// ValueError
///     As :func:`dlqr`.
/// SolverError
///     As :func:`care`.
/// TypeError
///     As :func:`dlqr`.
#[pyfunction]
#[pyo3(signature = (A, B=None, Q=None, R=None, N=None, *, integral_action=None))]
#[allow(non_snake_case)]
pub fn lqr<'py>(
    py: Python<'py>,
    A: &Bound<'py, PyAny>,
    B: Option<&Bound<'py, PyAny>>,
    Q: Option<&Bound<'py, PyAny>>,
    R: Option<&Bound<'py, PyAny>>,
    N: Option<&Bound<'py, PyAny>>,
    integral_action: Option<&Bound<'py, PyAny>>,
) -> PyResult<Gains<'py>> {
    let args = regulator_args("lqr", A, B, Q, R, N)?;
    let domain = if args.dt.is_some_and(|dt| dt != 0.0) {
        TimeDomain::Discrete
    } else {
        TimeDomain::Continuous
    };
    design(py, args, integral_action, domain)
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
        .detach(|| standstill_control::placement::place(&a, &b, &poles))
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
        return Err(dimension_error(format!(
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
        return Err(argument_error(format!(
            "method must be \"KNV0\" (the one implemented; scipy's \"YT\" is not), got {method:?}"
        )));
    }
    let (a, b, poles) = place_args(A, B, poles)?;
    let settings = standstill_control::placement::PlaceSettings {
        max_iterations: maxiter,
        rtol,
    };
    let placed = py
        .detach(|| standstill_control::placement::place_robust(&a, &b, &poles, &settings))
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
/// ``[[A, B], [0, 0]] dt``. Called as ``c2d(A, B, dt)`` or, like python-control, as
/// ``c2d(sys, Ts)`` with a continuous-time state-space system (any object with ``A`` and
/// ``B`` attributes, ``dt`` 0 or None); either way the discrete pair ``(Ad, Bd)`` is
/// returned, not a system.
///
/// Parameters
/// ----------
/// A : array_like, shape (n, n)
/// B : array_like, shape (n, m)
/// dt : float
///     Sampling period, s (> 0); also accepted as python-control's keyword ``Ts``.
/// method : str
///     ``"zoh"``, the only method.
///
/// Returns
/// -------
/// Ad : numpy.ndarray, shape (n, n)
/// Bd : numpy.ndarray, shape (n, m)
///
/// Raises
/// ------
/// ValueError
///     Shapes, non-finite entries, a period that is not positive, a discrete-time
///     system, another method.
/// TypeError
///     No period, or it given twice.
#[pyfunction]
#[pyo3(signature = (A, B=None, dt=None, method="zoh", *, Ts=None))]
#[allow(non_snake_case)]
pub fn c2d<'py>(
    py: Python<'py>,
    A: &Bound<'py, PyAny>,
    B: Option<&Bound<'py, PyAny>>,
    dt: Option<&Bound<'py, PyAny>>,
    method: &str,
    Ts: Option<&Bound<'py, PyAny>>,
) -> PyResult<MatrixPair<'py>> {
    if method != "zoh" {
        return Err(argument_error(format!(
            "c2d supports method=\"zoh\" only, got {method:?}"
        )));
    }
    // The system form shifts the period into B's slot.
    let (a, b, period) = if has_system_matrices(A)? {
        if let Some(sys_dt) = system_dt(A)?
            && sys_dt != 0.0
        {
            return Err(argument_error(format!(
                "c2d needs a continuous-time system, got one with dt = {sys_dt}"
            )));
        }
        if B.is_some() && dt.is_some() {
            return Err(PyTypeError::new_err(
                "c2d(sys, Ts) takes 2 positional arguments with a state-space system",
            ));
        }
        let (a, b) = system_matrices(A)?;
        (a, b, B.or(dt))
    } else {
        let Some(B) = B else {
            return Err(PyTypeError::new_err(
                "c2d() needs B and dt: c2d(A, B, dt) or c2d(sys, Ts)",
            ));
        };
        let (a, b) = system_args(A, B)?;
        (a, b, dt)
    };
    let period = match (period, Ts) {
        (Some(_), Some(_)) => {
            return Err(PyTypeError::new_err(
                "c2d() takes the period once: dt or Ts",
            ));
        }
        (Some(p), None) | (None, Some(p)) => p,
        (None, None) => {
            return Err(PyTypeError::new_err(
                "c2d() needs the sampling period dt (or Ts)",
            ));
        }
    };
    let period: f64 = period
        .extract()
        .map_err(|_| argument_error(format!("dt must be a number, got {period}")))?;
    let dt = positive_scalar(period, "dt")?;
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
    let values = standstill_control::analysis::eigenvalues(&a).map_err(control_error)?;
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
    standstill_control::analysis::is_controllable(&a, &b).map_err(control_error)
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
    standstill_control::analysis::is_stabilizable(&a, &b, domain).map_err(control_error)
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
        let dt: Option<f64> = match a.getattr("dt") {
            Ok(dt) if !dt.is_none() => Some(dt.extract().map_err(|_| {
                argument_error(format!("the system's dt must be a number, got {dt}"))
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
        return Err(dimension_error(format!(
            "G must have shape ({nx}, k) with k >= 1 to match A of shape ({nx}, {nx}), got \
             shape {}",
            shape_text(&[g.nrows(), g.ncols()])
        )));
    }
    if c.ncols() != nx || c.nrows() == 0 {
        return Err(dimension_error(format!(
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
            standstill_control::estimation::dlqe(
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
        return Err(argument_error(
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
            standstill_control::estimation::lqe(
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
