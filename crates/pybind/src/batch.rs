//! Batches over the cores: `simulate_batch` (many initial states and gains through
//! `simulate::run`), `recovery_map` (a grid of two state axes through the closed loop)
//! and `max_recoverable_batch` (many gains). The GIL is released while rayon works; the
//! results are the same bits whatever the number of threads (`threads=`).

use nalgebra::{DMatrix, SMatrix, SVector};
use numpy::ndarray::Dimension;
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};
use rayon::prelude::*;
use standstill_control::batch::{MapAxis, RunSummary};
use standstill_control::metrics::Metrics;
use standstill_control::recovery::{RecoverableLimit, RecoverySearch};
use standstill_control::simulation::{ActuatorKind, StateFeedback, Trajectory};
use standstill_dynamics::DopriStats;

use crate::closed_loop::{loop_args, outcome_text, search_args, status_text};
use crate::convert::{matrix_to_py, positive_scalar, real_array, shape_text, vec_to_py, vector};
use crate::errors::{
    SolverError, argument_error, control_error, dimension_error, dynamics_error, value_error,
};
use crate::models::{PyModel, PyTrajectory, parse_method, sample_count};
use crate::plant::{pad, with_plant};
use crate::settings::overlay;
use crate::simulate::{self, Failure, Feedforward, Method, Request};

/// Most values (states and inputs over all runs and samples) one batch may return:
/// 2^28 float64, 2 GiB.
const MAX_BATCH_VALUES: usize = 1 << 28;

/// The pool the work runs in: rayon's global pool (`None`) or one of `threads` threads.
fn pool(threads: Option<i64>) -> PyResult<Option<rayon::ThreadPool>> {
    let Some(threads) = threads else {
        return Ok(None);
    };
    let n = usize::try_from(threads)
        .ok()
        .filter(|n| *n >= 1)
        .ok_or_else(|| argument_error(format!("threads must be >= 1 or None, got {threads}")))?;
    rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build()
        .map(Some)
        .map_err(|e| PyRuntimeError::new_err(format!("cannot start {n} threads: {e}")))
}

/// Runs `work` in `pool` (or the current one) without the GIL.
fn run_in<T: Send>(
    py: Python<'_>,
    pool: Option<&rayon::ThreadPool>,
    work: impl FnOnce() -> T + Send,
) -> T {
    py.detach(|| match pool {
        Some(pool) => pool.install(work),
        None => work(),
    })
}

/// `obj` as `(N, n)` finite rows.
fn rows_arg(obj: &Bound<'_, PyAny>, name: &str, n: usize) -> PyResult<Vec<Vec<f64>>> {
    let array = real_array(obj, name)?;
    let readonly = array.readonly();
    let view = readonly.as_array();
    let shape = view.shape().to_vec();
    match shape.as_slice() {
        [_, cols] if *cols == n => {}
        _ => {
            return Err(dimension_error(format!(
                "{name} must have shape (N, {n}), got shape {}",
                shape_text(&shape)
            )));
        }
    }
    if let Some((index, bad)) = view.indexed_iter().find(|(_, v)| !v.is_finite()) {
        let index: Vec<usize> = index.slice().to_vec();
        return Err(value_error(format!(
            "{name} must be finite, got {bad} at index {}",
            shape_text(&index)
        )));
    }
    Ok(view
        .rows()
        .into_iter()
        .map(|row| row.iter().copied().collect())
        .collect())
}

/// `obj` as `(N, nu, nx)` finite gains; `N` must be `expected` when given.
fn gains_arg(
    obj: &Bound<'_, PyAny>,
    name: &str,
    nu: usize,
    nx: usize,
    expected: Option<usize>,
) -> PyResult<Vec<DMatrix<f64>>> {
    let array = real_array(obj, name)?;
    let readonly = array.readonly();
    let view = readonly.as_array();
    let shape = view.shape().to_vec();
    let wanted = |n: String| format!("({n}, {nu}, {nx})");
    match shape.as_slice() {
        [count, rows, cols]
            if *rows == nu && *cols == nx && expected.is_none_or(|n| n == *count) => {}
        _ => {
            return Err(dimension_error(format!(
                "{name} must have shape {}, got shape {}",
                wanted(expected.map_or_else(|| "N".to_owned(), |n| n.to_string())),
                shape_text(&shape)
            )));
        }
    }
    if let Some((index, bad)) = view.indexed_iter().find(|(_, v)| !v.is_finite()) {
        let index: Vec<usize> = index.slice().to_vec();
        return Err(value_error(format!(
            "{name} must be finite, got {bad} at index {}",
            shape_text(&index)
        )));
    }
    Ok((0..shape[0])
        .map(|k| DMatrix::from_fn(nu, nx, |i, j| view[[k, i, j].as_slice()]))
        .collect())
}

/// The gain argument of `simulate_batch`: none, one `(nu, nx)` for every run, or one
/// per run `(N, nu, nx)`.
enum Gains {
    None,
    Shared(DMatrix<f64>),
    PerRun(Vec<DMatrix<f64>>),
}

impl Gains {
    fn of_run(&self, k: usize) -> Option<DMatrix<f64>> {
        match self {
            Gains::None => None,
            Gains::Shared(g) => Some(g.clone()),
            Gains::PerRun(gains) => gains.get(k).cloned(),
        }
    }
}

/// The result of :func:`simulate_batch`: ``N`` runs on one time grid.
///
/// Time is on the last axis, as in :class:`Trajectory`: ``t`` (n,), ``x`` (N, nx, n),
/// ``u`` (N, nu, n); ``batch[k]`` is run ``k`` as a :class:`Trajectory`.
#[pyclass(name = "BatchTrajectory", module = "standstill._core", frozen)]
pub struct PyBatchTrajectory {
    t: Py<PyArray1<f64>>,
    x: Py<PyArray3<f64>>,
    u: Py<PyArray3<f64>>,
    state_names: Vec<String>,
    input_names: Vec<String>,
    stats: Option<Vec<DopriStats>>,
}

#[pymethods]
impl PyBatchTrajectory {
    /// Sample times, s, shape (n,), shared by every run.
    #[getter]
    fn t(&self, py: Python<'_>) -> Py<PyArray1<f64>> {
        self.t.clone_ref(py)
    }

    /// States, shape (N, nx, n).
    #[getter]
    fn x(&self, py: Python<'_>) -> Py<PyArray3<f64>> {
        self.x.clone_ref(py)
    }

    /// Inputs, shape (N, nu, n).
    #[getter]
    fn u(&self, py: Python<'_>) -> Py<PyArray3<f64>> {
        self.u.clone_ref(py)
    }

    /// Names of the axis 1 of ``x``.
    #[getter]
    fn state_names(&self) -> Vec<String> {
        self.state_names.clone()
    }

    /// Names of the axis 1 of ``u``.
    #[getter]
    fn input_names(&self) -> Vec<String> {
        self.input_names.clone()
    }

    /// For ``dopri5``: a dict of int arrays (N,) ``accepted``, ``rejected`` and
    /// ``evaluations``; ``None`` for ``rk4``.
    #[getter]
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(stats) = &self.stats else {
            return Ok(None);
        };
        let dict = PyDict::new(py);
        let column = |f: fn(&DopriStats) -> usize| -> Vec<u64> {
            stats.iter().map(|s| f(s) as u64).collect()
        };
        dict.set_item("accepted", column(|s| s.accepted).into_pyarray(py))?;
        dict.set_item("rejected", column(|s| s.rejected).into_pyarray(py))?;
        dict.set_item("evaluations", column(|s| s.evaluations).into_pyarray(py))?;
        Ok(Some(dict))
    }

    /// Number of runs N.
    fn __len__(&self, py: Python<'_>) -> usize {
        self.x.bind(py).shape()[0]
    }

    /// Run ``k`` (negative counts from the end) as a :class:`Trajectory`.
    fn __getitem__(&self, py: Python<'_>, k: isize) -> PyResult<PyTrajectory> {
        let n_runs = self.__len__(py);
        let index = if k < 0 {
            k.checked_add_unsigned(n_runs)
        } else {
            Some(k)
        };
        let Some(index) = index
            .and_then(|i| usize::try_from(i).ok())
            .filter(|i| *i < n_runs)
        else {
            return Err(pyo3::exceptions::PyIndexError::new_err(format!(
                "run {k} out of range for a batch of {n_runs}"
            )));
        };
        let x = self.x.bind(py).readonly();
        let u = self.u.bind(py).readonly();
        let x = x
            .as_array()
            .index_axis(numpy::ndarray::Axis(0), index)
            .to_owned();
        let u = u
            .as_array()
            .index_axis(numpy::ndarray::Axis(0), index)
            .to_owned();
        Ok(PyTrajectory {
            t: self.t.clone_ref(py),
            x: x.into_pyarray(py).unbind(),
            u: u.into_pyarray(py).unbind(),
            state_names: self.state_names.clone(),
            input_names: self.input_names.clone(),
            stats: self
                .stats
                .as_ref()
                .and_then(|s| s.get(index))
                .map(|s| (s.accepted, s.rejected, s.evaluations)),
        })
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        let x = self.x.bind(py);
        let shape = x.shape();
        format!(
            "BatchTrajectory(N={}, nx={}, nu={}, n={})",
            shape[0],
            shape[1],
            self.input_names.len(),
            shape[2]
        )
    }
}

/// Simulates the model from every row of ``x0s`` at once, in parallel without the GIL.
///
/// Each run is exactly :meth:`Model.simulate` from that row, with the same arguments
/// (bit for bit: the same integrator, on the same grid). The runs are split over the
/// cores by rayon; the result is the same whatever the number of threads.
///
/// Parameters
/// ----------
/// model : Model
/// x0s : array_like, shape (N, nx)
///     One initial state per run.
/// t_final, dt, u, method, rtol, atol
///     As :meth:`Model.simulate` (``u`` is shared by every run).
/// K : array_like, shape (nu, nx) or (N, nu, nx), optional
///     One gain for every run, or one per run (the law is ``u - K x``).
/// threads : int, optional
///     Run on a pool of this many threads; rayon's default pool (one thread per core,
///     or ``RAYON_NUM_THREADS``) when omitted.
///
/// Returns
/// -------
/// BatchTrajectory
///     ``t`` (n,), ``x`` (N, nx, n), ``u`` (N, nu, n).
///
/// Raises
/// ------
/// ValueError
///     Bad shapes (naming the argument), non-finite values, a bad method, grid or
///     thread count.
/// SolverError
///     A run diverged or ``dopri5`` failed (the first such run, by index).
#[pyfunction]
#[pyo3(signature = (model, x0s, t_final, dt, u=None, K=None, method="rk4", rtol=1e-9,
    atol=1e-12, threads=None))]
#[allow(non_snake_case, clippy::too_many_arguments)]
pub fn simulate_batch(
    py: Python<'_>,
    model: &PyModel,
    x0s: &Bound<'_, PyAny>,
    t_final: f64,
    dt: f64,
    u: Option<&Bound<'_, PyAny>>,
    K: Option<&Bound<'_, PyAny>>,
    method: &str,
    rtol: f64,
    atol: f64,
    threads: Option<i64>,
) -> PyResult<PyBatchTrajectory> {
    let (nx, nu) = (model.nx, model.nu);
    let x0s = rows_arg(x0s, "x0s", nx)?;
    let n_runs = x0s.len();
    let method = parse_method(method)?;
    let n_samples = sample_count(t_final, dt)?;
    if method == Method::Dopri5 {
        positive_scalar(rtol, "rtol")?;
        positive_scalar(atol, "atol")?;
    }
    let feedforward = match u {
        None => Feedforward::Zero,
        Some(u) => model.feedforward_arg(u, n_samples)?,
    };
    let gains = match K {
        None => Gains::None,
        Some(k) => {
            let ndim = real_array(k, "K")?.ndim();
            if ndim == 3 {
                Gains::PerRun(gains_arg(k, "K", nu, nx, Some(n_runs))?)
            } else {
                let k = crate::convert::matrix(k, "K").map_err(|_| {
                    dimension_error(format!(
                        "K must have shape ({nu}, {nx}) or ({n_runs}, {nu}, {nx}), got {ndim} \
                         dimensions"
                    ))
                })?;
                crate::convert::expect_shape(&k, "K", nu, nx)?;
                Gains::Shared(k)
            }
        }
    };
    let (per_x, per_u) = (nx * n_samples, nu * n_samples);
    let total = n_runs
        .checked_mul(per_x + per_u)
        .filter(|t| *t <= MAX_BATCH_VALUES)
        .ok_or_else(|| {
            argument_error(format!(
                "{n_runs} runs of {n_samples} samples are more than the limit of \
                 {MAX_BATCH_VALUES} values"
            ))
        })?;
    debug_assert!(total <= MAX_BATCH_VALUES);
    let pool = pool(threads)?;
    let plant = &model.plant;
    let template = Request {
        x0: Vec::new(),
        n_samples,
        dt_s: dt,
        feedforward,
        gain: None,
        method,
        rtol,
        atol,
    };
    let mut xs = vec![0.0; n_runs * per_x];
    let mut us = vec![0.0; n_runs * per_u];
    let results: Vec<Result<Option<DopriStats>, Failure>> = run_in(py, pool.as_ref(), || {
        xs.par_chunks_mut(per_x.max(1))
            .zip(us.par_chunks_mut(per_u.max(1)))
            .enumerate()
            // A run is a whole simulation: small tasks leave no thread idle at the end.
            .with_max_len(4)
            .map(|(k, (x_out, u_out))| {
                let request = Request {
                    x0: x0s[k].clone(),
                    gain: gains.of_run(k),
                    ..template.clone()
                };
                let output = with_plant!(plant, |m, NX, NU| simulate::run::<_, NX, NU>(
                    m, nx, nu, &request
                ))?;
                for (slot, v) in x_out.iter_mut().zip(output.x.iter()) {
                    *slot = *v;
                }
                for (slot, v) in u_out.iter_mut().zip(output.u.iter()) {
                    *slot = *v;
                }
                Ok(output.stats)
            })
            .collect()
    });
    let mut stats = Vec::with_capacity(n_runs);
    for (k, result) in results.into_iter().enumerate() {
        match result {
            Ok(s) => stats.push(s),
            Err(Failure::Diverged { t_s }) => {
                return Err(SolverError::new_err(format!(
                    "run {k}: the simulation diverged: the state became non-finite at t = {t_s} s"
                )));
            }
            Err(Failure::Dynamics(e)) => {
                let err = dynamics_error(e);
                let text = format!("run {k}: {}", err.value(py));
                return Err(PyErr::from_type(err.get_type(py), text));
            }
        }
    }
    let stats = if method == Method::Dopri5 {
        Some(stats.into_iter().map(Option::unwrap_or_default).collect())
    } else {
        None
    };
    let shape_error = |e: numpy::ndarray::ShapeError| value_error(e.to_string());
    let x = Array3::from_shape_vec((n_runs, nx, n_samples), xs).map_err(shape_error)?;
    let u = Array3::from_shape_vec((n_runs, nu, n_samples), us).map_err(shape_error)?;
    let t: Vec<f64> = (0..n_samples).map(|k| k as f64 * dt).collect();
    Ok(PyBatchTrajectory {
        t: vec_to_py(py, t).unbind(),
        x: x.into_pyarray(py).unbind(),
        u: u.into_pyarray(py).unbind(),
        state_names: model.state_names.clone(),
        input_names: model.input_names.clone(),
        stats,
    })
}

/// The metrics of the cells as columns: name, then one value per cell (NaN for `None`).
fn metric_columns(cells: &[RunSummary]) -> Vec<(String, Vec<f64>)> {
    // The names are the fields of `Metrics`, read off any record (an empty run's).
    let any = Metrics::from_trajectory(&Trajectory::<1, 1>::default(), ActuatorKind::Torque);
    let mut columns: Vec<(String, Vec<f64>)> = match serde_json::to_value(any) {
        Ok(serde_json::Value::Object(map)) => map
            .keys()
            .map(|key| (key.clone(), Vec::with_capacity(cells.len())))
            .collect(),
        _ => Vec::new(),
    };
    for cell in cells {
        let map = match serde_json::to_value(cell.metrics) {
            Ok(serde_json::Value::Object(map)) => map,
            _ => serde_json::Map::new(),
        };
        for (name, column) in &mut columns {
            column.push(map.get(name).and_then(|v| v.as_f64()).unwrap_or(f64::NAN));
        }
    }
    columns
}

/// The result of :func:`recovery_map`: the verdict and metrics of the closed loop from
/// every cell of a grid of two initial-state axes.
///
/// Every array has shape ``(len(values[0]), len(values[1]))``; cell ``[i, j]`` starts at
/// ``values[0][i]`` along ``axes[0]`` and ``values[1][j]`` along ``axes[1]`` (numpy's
/// ``indexing="ij"``).
#[pyclass(name = "RecoveryMap", module = "standstill._core", frozen)]
pub struct PyRecoveryMap {
    axes: (String, String),
    values: (Py<PyArray1<f64>>, Py<PyArray1<f64>>),
    recovered: Py<PyAny>,
    outcome: Py<PyAny>,
    outcome_time_s: Py<PyArray2<f64>>,
    metrics: Py<PyDict>,
}

#[pymethods]
impl PyRecoveryMap {
    /// The names of the two state axes.
    #[getter]
    fn axes(&self) -> (String, String) {
        self.axes.clone()
    }

    /// The values of the two axes (1-D arrays), in the states' units.
    #[getter]
    fn values<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        PyTuple::new(
            py,
            [self.values.0.clone_ref(py), self.values.1.clone_ref(py)],
        )
    }

    /// Whether each cell recovered, bool array.
    #[getter]
    fn recovered(&self, py: Python<'_>) -> Py<PyAny> {
        self.recovered.clone_ref(py)
    }

    /// ``"recovered"``, ``"fell"``, ``"not_settled"`` or ``"diverged"`` per cell (str array).
    #[getter]
    fn outcome(&self, py: Python<'_>) -> Py<PyAny> {
        self.outcome.clone_ref(py)
    }

    /// When each cell fell or diverged, s; NaN where it did neither.
    #[getter]
    fn outcome_time_s(&self, py: Python<'_>) -> Py<PyArray2<f64>> {
        self.outcome_time_s.clone_ref(py)
    }

    /// The metrics of :attr:`ClosedLoopResult.metrics`, one float array per name (NaN
    /// where a metric is ``None``, e.g. ``settling_time_s`` of a run that did not settle).
    #[getter]
    fn metrics(&self, py: Python<'_>) -> Py<PyDict> {
        self.metrics.clone_ref(py)
    }

    /// Pickling: the axes and the arrays (a map crosses back from an executor's worker).
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let parts = PyTuple::new(
            py,
            [
                self.axes.clone().into_pyobject(py)?.into_any(),
                self.values.0.clone_ref(py).into_bound(py).into_any(),
                self.values.1.clone_ref(py).into_bound(py).into_any(),
                self.recovered.clone_ref(py).into_bound(py),
                self.outcome.clone_ref(py).into_bound(py),
                self.outcome_time_s.clone_ref(py).into_bound(py).into_any(),
                self.metrics.clone_ref(py).into_bound(py).into_any(),
            ],
        )?;
        PyTuple::new(
            py,
            [
                py.import("standstill._core")?
                    .getattr("_recovery_map_from_parts")?,
                parts.into_any(),
            ],
        )
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        let n0 = self.values.0.bind(py).len();
        let n1 = self.values.1.bind(py).len();
        format!(
            "RecoveryMap(axes=({:?}, {:?}), shape=({n0}, {n1}))",
            self.axes.0, self.axes.1
        )
    }
}

/// A `RecoveryMap` from its parts, as pickled by `RecoveryMap.__reduce__`.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
pub fn _recovery_map_from_parts(
    axes: (String, String),
    values0: Bound<'_, PyArray1<f64>>,
    values1: Bound<'_, PyArray1<f64>>,
    recovered: Bound<'_, PyAny>,
    outcome: Bound<'_, PyAny>,
    outcome_time_s: Bound<'_, PyArray2<f64>>,
    metrics: Bound<'_, PyDict>,
) -> PyRecoveryMap {
    PyRecoveryMap {
        axes,
        values: (values0.unbind(), values1.unbind()),
        recovered: recovered.unbind(),
        outcome: outcome.unbind(),
        outcome_time_s: outcome_time_s.unbind(),
        metrics: metrics.unbind(),
    }
}

/// The maps of consecutive slices of axis 0, joined along it.
fn join_maps(py: Python<'_>, maps: &[Bound<'_, PyAny>]) -> PyResult<PyRecoveryMap> {
    let numpy = py.import("numpy")?;
    let parts: Vec<PyRef<'_, PyRecoveryMap>> = maps
        .iter()
        .map(|m| m.extract::<PyRef<'_, PyRecoveryMap>>().map_err(PyErr::from))
        .collect::<PyResult<_>>()?;
    let Some(first) = parts.first() else {
        return Err(value_error("no chunk to join"));
    };
    let join = |pick: &dyn Fn(&PyRecoveryMap) -> Py<PyAny>| -> PyResult<Bound<'_, PyAny>> {
        let list = PyList::new(py, parts.iter().map(|p| pick(p)))?;
        numpy.call_method1("concatenate", (list,))
    };
    let metrics = PyDict::new(py);
    for key in first.metrics.bind(py).keys() {
        let list = PyList::new(
            py,
            parts
                .iter()
                .map(|p| p.metrics.bind(py).get_item(&key))
                .collect::<PyResult<Vec<_>>>()?,
        )?;
        metrics.set_item(&key, numpy.call_method1("concatenate", (list,))?)?;
    }
    Ok(PyRecoveryMap {
        axes: first.axes.clone(),
        values: (
            join(&|p| p.values.0.clone_ref(py).into_any())?
                .cast_into::<PyArray1<f64>>()?
                .unbind(),
            first.values.1.clone_ref(py),
        ),
        recovered: join(&|p| p.recovered.clone_ref(py))?.unbind(),
        outcome: join(&|p| p.outcome.clone_ref(py))?.unbind(),
        outcome_time_s: join(&|p| p.outcome_time_s.clone_ref(py).into_any())?
            .cast_into::<PyArray2<f64>>()?
            .unbind(),
        metrics: metrics.unbind(),
    })
}

/// A state axis named by its state name (or index).
fn axis_index(model: &PyModel, key: &Bound<'_, PyAny>) -> PyResult<(usize, String)> {
    if let Ok(name) = key.extract::<String>() {
        return model
            .state_names
            .iter()
            .position(|s| *s == name)
            .map(|i| (i, name.clone()))
            .ok_or_else(|| {
                argument_error(format!(
                    "grid: unknown state {name:?}; the model's states are {}",
                    model.state_names.join(", ")
                ))
            });
    }
    if let Ok(i) = key.extract::<usize>()
        && i < model.nx
    {
        return Ok((i, model.state_names[i].clone()));
    }
    Err(argument_error(format!(
        "grid: keys must be state names ({}) or indices below {}",
        model.state_names.join(", "),
        model.nx
    )))
}

/// The recovery map of a design: the closed loop of :func:`closed_loop`, run and judged
/// from every initial state of a grid of two state axes at once, in parallel without
/// the GIL.
///
/// Each cell is exactly the run :func:`closed_loop` makes from its initial state (the
/// two axes' states set to the cell's values, every other state from ``base``); a cell
/// at ``base + m`` along ``direction`` is the probe :func:`max_recoverable` makes at
/// magnitude ``m``. The result is the same whatever the number of threads.
///
/// Parameters
/// ----------
/// model : Model
///     A bicycle from :func:`model`.
/// K : array_like, shape (nu, nx)
///     The gain.
/// grid : dict
///     Two entries ``{state: values}``: a state name (``"roll"``, ``"roll_rate"``, ...)
///     or index, and the initial values of that state (1-D, rad or rad/s). The first
///     entry is axis 0 of the result.
/// base : array_like, shape (nx,), optional
///     The other states' initial values; zero by default.
/// dt, duration, internal_step, output_period, input_limit, noise_std, noise_seed,
/// delay_ticks, max_roll_deg, max_pendulum_angle_deg, recovery
///     As :func:`closed_loop`.
/// threads : int, optional
///     As :func:`simulate_batch`.
/// executor : concurrent.futures.Executor, optional
///     Runs the map on the executor instead (threads, processes, or a Dask cluster:
///     ``dask.distributed.Client`` is one): axis 0 is split into ``chunks`` slices, each
///     submitted as this same call, and the maps are joined in order. Every cell is a
///     pure function of its initial state, so the result is the in-process one bit for
///     bit. The model and the map are pickled to cross to other processes.
/// chunks : int, optional
///     How many slices (default: one per value of axis 0, at most 32).
///
/// Returns
/// -------
/// RecoveryMap
///
/// Raises
/// ------
/// ValueError
///     A grid that is not two distinct states with 1-D finite values, bad shapes or
///     settings (naming the argument).
#[pyfunction]
#[pyo3(signature = (model, K, grid, base=None, dt=None, duration=5.0, internal_step=1e-3,
    output_period=None, input_limit=None, noise_std=None, noise_seed=0, delay_ticks=0,
    max_roll_deg=Some(45.0), max_pendulum_angle_deg=None, recovery=None, threads=None,
    executor=None, chunks=None))]
#[allow(non_snake_case, clippy::too_many_arguments)]
pub fn recovery_map(
    py: Python<'_>,
    model: &Bound<'_, PyModel>,
    K: &Bound<'_, PyAny>,
    grid: &Bound<'_, PyDict>,
    base: Option<&Bound<'_, PyAny>>,
    dt: Option<f64>,
    duration: f64,
    internal_step: f64,
    output_period: Option<f64>,
    input_limit: Option<f64>,
    noise_std: Option<&Bound<'_, PyAny>>,
    noise_seed: u64,
    delay_ticks: usize,
    max_roll_deg: Option<f64>,
    max_pendulum_angle_deg: Option<f64>,
    recovery: Option<&Bound<'_, PyDict>>,
    threads: Option<i64>,
    executor: Option<&Bound<'_, PyAny>>,
    chunks: Option<i64>,
) -> PyResult<PyRecoveryMap> {
    let model_object = model;
    let model_ref = model_object.borrow();
    let model: &PyModel = &model_ref;
    let args = loop_args(
        model,
        K,
        dt,
        duration,
        internal_step,
        output_period,
        input_limit,
        noise_std,
        noise_seed,
        delay_ticks,
        max_roll_deg,
        max_pendulum_angle_deg,
        recovery,
    )?;
    if grid.len() != 2 {
        return Err(argument_error(format!(
            "grid must have two entries {{state: values}}, got {}",
            grid.len()
        )));
    }
    let mut axes = Vec::with_capacity(2);
    let mut names = Vec::with_capacity(2);
    for (key, values) in grid.iter() {
        let (state, name) = axis_index(model, &key)?;
        let values = vector(&values, &format!("grid[{name:?}]"), None)?;
        axes.push(MapAxis { state, values });
        names.push(name);
    }
    let (Some(axis1), Some(axis0)) = (axes.pop(), axes.pop()) else {
        return Err(argument_error("grid must have two entries"));
    };
    if axis0.state == axis1.state {
        return Err(argument_error(format!(
            "grid must name two different states, got {:?} twice",
            names[0]
        )));
    }
    let (n0, n1) = (axis0.values.len(), axis1.values.len());
    let values = (axis0.values.clone(), axis1.values.clone());
    let base_values = match base {
        Some(b) => vector(b, "base", Some(model.nx))?,
        None => vec![0.0; model.nx],
    };
    if let Some(executor) = executor {
        // Checked above, in this process; now the same call on slices of axis 0.
        let keys: Vec<Bound<'_, PyAny>> = grid.keys().iter().collect();
        let kwargs = PyDict::new(py);
        kwargs.set_item("base", base)?;
        kwargs.set_item("dt", dt)?;
        kwargs.set_item("duration", duration)?;
        kwargs.set_item("internal_step", internal_step)?;
        kwargs.set_item("output_period", output_period)?;
        kwargs.set_item("input_limit", input_limit)?;
        kwargs.set_item("noise_std", noise_std)?;
        kwargs.set_item("noise_seed", noise_seed)?;
        kwargs.set_item("delay_ticks", delay_ticks)?;
        kwargs.set_item("max_roll_deg", max_roll_deg)?;
        kwargs.set_item("max_pendulum_angle_deg", max_pendulum_angle_deg)?;
        kwargs.set_item("recovery", recovery)?;
        kwargs.set_item("threads", threads)?;
        let axis1_values = Array1::from(values.1.clone()).into_pyarray(py);
        let calls = crate::executor::split(n0, crate::executor::chunk_count(chunks, n0)?)
            .into_iter()
            .map(|range| {
                let chunk = PyDict::new(py);
                let slice = Array1::from(values.0[range].to_vec()).into_pyarray(py);
                chunk.set_item(&keys[0], slice)?;
                chunk.set_item(&keys[1], &axis1_values)?;
                let args = PyTuple::new(py, [model_object.as_any(), K, chunk.as_any()])?;
                Ok((args, kwargs.copy()?))
            })
            .collect::<PyResult<Vec<_>>>()?;
        let maps = crate::executor::run_chunks(executor, "recovery_map", calls)?;
        return join_maps(py, &maps);
    }
    let base = base_values;
    let pool = pool(threads)?;
    let plant = &model.plant;
    let map = run_in(py, pool.as_ref(), || {
        with_plant!(plant, |m, NX, NU| {
            standstill_control::batch::recovery_map(
                m,
                &args.feedback::<NX, NU>(),
                &pad::<NX>(&base),
                [axis0, axis1],
                &args.settings::<NX>(),
                &args.recovery,
            )
            .map(|map| {
                let columns = metric_columns(&map.cells);
                (map.cells, columns)
            })
        })
    })
    .map_err(control_error)?;
    let (cells, columns) = map;
    let grid_array = |v: Vec<f64>| -> PyResult<Array2<f64>> {
        Array2::from_shape_vec((n0, n1), v).map_err(|e| value_error(e.to_string()))
    };
    let recovered: Vec<bool> = cells.iter().map(|c| c.outcome.is_recovered()).collect();
    let recovered = Array2::from_shape_vec((n0, n1), recovered)
        .map_err(|e| value_error(e.to_string()))?
        .into_pyarray(py);
    let numpy = py.import("numpy")?;
    let outcome = numpy
        .call_method1(
            "asarray",
            (PyList::new(
                py,
                cells.iter().map(|c| outcome_text(&c.outcome).0),
            )?,),
        )?
        .call_method1("reshape", ((n0, n1),))?;
    let times = grid_array(
        cells
            .iter()
            .map(|c| outcome_text(&c.outcome).1.unwrap_or(f64::NAN))
            .collect(),
    )?;
    let metrics = PyDict::new(py);
    for (name, column) in columns {
        metrics.set_item(name, grid_array(column)?.into_pyarray(py))?;
    }
    let mut names = names.into_iter();
    Ok(PyRecoveryMap {
        axes: (
            names.next().unwrap_or_default(),
            names.next().unwrap_or_default(),
        ),
        values: (
            Array1::from(values.0).into_pyarray(py).unbind(),
            Array1::from(values.1).into_pyarray(py).unbind(),
        ),
        recovered: recovered.into_any().unbind(),
        outcome: outcome.unbind(),
        outcome_time_s: times.into_pyarray(py).unbind(),
        metrics: metrics.unbind(),
    })
}

/// :func:`max_recoverable` of many gains at once, in parallel without the GIL (one
/// search per gain; the searches are split over the cores).
///
/// Each entry is exactly what :func:`max_recoverable` returns for that gain; the result
/// is the same whatever the number of threads.
///
/// Parameters
/// ----------
/// model : Model
/// Ks : array_like, shape (N, nu, nx)
///     The gains.
/// direction, base, dt, duration, internal_step, output_period, input_limit, noise_std,
/// noise_seed, delay_ticks, max_roll_deg, max_pendulum_angle_deg, recovery, search
///     As :func:`max_recoverable`.
/// threads : int, optional
///     As :func:`simulate_batch`.
/// executor : concurrent.futures.Executor, optional
///     As :func:`recovery_map`: the gains split into ``chunks`` slices, each submitted
///     as this same call, the results joined in order, bit for bit the in-process ones.
/// chunks : int, optional
///     How many slices (default: one per gain, at most 32).
///
/// Returns
/// -------
/// dict
///     Arrays (N,): ``recovered``, ``failed`` (NaN where none failed), ``simulations``
///     (int), and ``status``, a list of N strings.
#[pyfunction]
#[pyo3(signature = (model, Ks, direction="roll_rate", base=None, dt=None, duration=5.0,
    internal_step=1e-3, output_period=None, input_limit=None, noise_std=None, noise_seed=0,
    delay_ticks=0, max_roll_deg=Some(45.0), max_pendulum_angle_deg=None, recovery=None,
    search=None, threads=None, executor=None, chunks=None))]
#[allow(non_snake_case, clippy::too_many_arguments)]
pub fn max_recoverable_batch<'py>(
    py: Python<'py>,
    model: &Bound<'py, PyModel>,
    Ks: &Bound<'py, PyAny>,
    direction: &str,
    base: Option<&Bound<'py, PyAny>>,
    dt: Option<f64>,
    duration: f64,
    internal_step: f64,
    output_period: Option<f64>,
    input_limit: Option<f64>,
    noise_std: Option<&Bound<'py, PyAny>>,
    noise_seed: u64,
    delay_ticks: usize,
    max_roll_deg: Option<f64>,
    max_pendulum_angle_deg: Option<f64>,
    recovery: Option<&Bound<'py, PyDict>>,
    search: Option<&Bound<'py, PyDict>>,
    threads: Option<i64>,
    executor: Option<&Bound<'py, PyAny>>,
    chunks: Option<i64>,
) -> PyResult<Bound<'py, PyDict>> {
    let model_object = model;
    let model_ref = model_object.borrow();
    let model: &PyModel = &model_ref;
    let gains = gains_arg(Ks, "Ks", model.nu, model.nx, None)?;
    // The shared checks, with a placeholder gain: the gains are checked above.
    let placeholder = matrix_to_py(py, &DMatrix::zeros(model.nu, model.nx));
    let args = loop_args(
        model,
        placeholder.as_any(),
        dt,
        duration,
        internal_step,
        output_period,
        input_limit,
        noise_std,
        noise_seed,
        delay_ticks,
        max_roll_deg,
        max_pendulum_angle_deg,
        recovery,
    )?;
    let direction_text = direction;
    let base_object = base;
    let search_object = search;
    let (direction, base) = search_args(model, direction, base)?;
    let search = overlay(RecoverySearch::default(), search, "search")?;
    if let Some(executor) = executor {
        // Checked above, in this process; now the same call on slices of the gains.
        let kwargs = PyDict::new(py);
        kwargs.set_item("direction", direction_text)?;
        kwargs.set_item("base", base_object)?;
        kwargs.set_item("dt", dt)?;
        kwargs.set_item("duration", duration)?;
        kwargs.set_item("internal_step", internal_step)?;
        kwargs.set_item("output_period", output_period)?;
        kwargs.set_item("input_limit", input_limit)?;
        kwargs.set_item("noise_std", noise_std)?;
        kwargs.set_item("noise_seed", noise_seed)?;
        kwargs.set_item("delay_ticks", delay_ticks)?;
        kwargs.set_item("max_roll_deg", max_roll_deg)?;
        kwargs.set_item("max_pendulum_angle_deg", max_pendulum_angle_deg)?;
        kwargs.set_item("recovery", recovery)?;
        kwargs.set_item("search", search_object)?;
        kwargs.set_item("threads", threads)?;
        let n = gains.len();
        let calls = crate::executor::split(n, crate::executor::chunk_count(chunks, n)?)
            .into_iter()
            .map(|range| {
                let mut stacked = Array3::<f64>::zeros((range.len(), model.nu, model.nx));
                for (row, k) in gains[range].iter().enumerate() {
                    for i in 0..model.nu {
                        for j in 0..model.nx {
                            stacked[(row, i, j)] = k[(i, j)];
                        }
                    }
                }
                let args = PyTuple::new(
                    py,
                    [
                        model_object.as_any().clone(),
                        stacked.into_pyarray(py).into_any(),
                    ],
                )?;
                Ok((args, kwargs.copy()?))
            })
            .collect::<PyResult<Vec<_>>>()?;
        let parts = crate::executor::run_chunks(executor, "max_recoverable_batch", calls)?;
        let numpy = py.import("numpy")?;
        let dict = PyDict::new(py);
        for key in ["recovered", "failed", "simulations"] {
            let list = PyList::new(
                py,
                parts
                    .iter()
                    .map(|p| p.get_item(key))
                    .collect::<PyResult<Vec<_>>>()?,
            )?;
            dict.set_item(key, numpy.call_method1("concatenate", (list,))?)?;
        }
        let status = PyList::empty(py);
        for part in &parts {
            for s in part.get_item("status")?.try_iter()? {
                status.append(s?)?;
            }
        }
        dict.set_item("status", status)?;
        return Ok(dict);
    }
    let pool = pool(threads)?;
    let plant = &model.plant;
    let limits: Vec<RecoverableLimit> = run_in(py, pool.as_ref(), || {
        with_plant!(plant, |m, NX, NU| {
            let timing = args.feedback::<NX, NU>().timing;
            let feedbacks: Vec<StateFeedback<NX, NU>> = gains
                .iter()
                .map(|k| StateFeedback {
                    gain: SMatrix::from_fn(|i, j| k[(i, j)]),
                    timing,
                })
                .collect();
            let base: SVector<f64, NX> = pad(&base);
            standstill_control::batch::max_recoverable_batch(
                m,
                &feedbacks,
                &base,
                direction,
                &args.settings::<NX>(),
                &args.recovery,
                &search,
            )
        })
    })
    .map_err(control_error)?;
    let dict = PyDict::new(py);
    let recovered: Vec<f64> = limits.iter().map(|l| l.recovered).collect();
    let failed: Vec<f64> = limits
        .iter()
        .map(|l| l.failed.unwrap_or(f64::NAN))
        .collect();
    let simulations: Vec<i64> = limits
        .iter()
        .map(|l| i64::try_from(l.simulations).unwrap_or(i64::MAX))
        .collect();
    let status: Vec<&str> = limits.iter().map(|l| status_text(l.status)).collect();
    dict.set_item("recovered", vec_to_py(py, recovered))?;
    dict.set_item("failed", vec_to_py(py, failed))?;
    dict.set_item("status", PyList::new(py, status)?)?;
    dict.set_item("simulations", simulations.into_pyarray(py))?;
    Ok(dict)
}
