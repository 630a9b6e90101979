//! `estimate`: a daemon log's raw samples through the deployed estimator again, the same
//! code the daemon runs (`standstill-controller`'s `reestimate`).

use std::path::{Path, PathBuf};

use numpy::IntoPyArray;
use numpy::ndarray::{Array1, Array2};
use pyo3::prelude::*;
use standstill_controller::{
    ControllerError, Reestimate, configured_estimator, logged_estimator, reestimate,
};

use crate::errors::controller_error;
use crate::log::log_path;

/// The result of :func:`estimate`: per tick of the log, what the estimator makes of its
/// raw samples, beside the estimate the log says the step used.
///
/// Attributes
/// ----------
/// stamp_ns : numpy.ndarray of uint64
///     The tick's time (its command's stamp less the tick's ``command_latency_ns``),
///     ``CLOCK_MONOTONIC`` ns.
/// state : numpy.ndarray of float64, shape (ticks, 5)
///     The estimate at the tick's time: roll, roll rate, pendulum angle, pendulum rate
///     (rad, rad/s), motor torque (N m).
/// gyro_bias_rad_s, current_offset_a : numpy.ndarray of float64
///     The gyro bias's and the current offset's estimates.
/// std : numpy.ndarray of float64, shape (ticks, 7)
///     The standard deviation of each estimated state (the five, the bias, the offset).
/// innovation : numpy.ndarray of float64, shape (ticks, 4)
///     The newest sample's innovation of the gyro, the accelerometer, the encoder and
///     the current (zeros in a tick without a sample).
/// normalized_innovation : numpy.ndarray of float64, shape (ticks, 4)
///     The same over its standard deviation (NaN where the sample had no such
///     measurement: the encoder between its edges, a tick without a sample).
/// nis, nis_average : numpy.ndarray of float64
///     The tick's mean normalized innovation squared and its running average.
/// converged : numpy.ndarray of bool
///     Whether the estimator had converged (an arm was allowed).
/// fault : numpy.ndarray of uint32
///     The estimator's fault code (0 none).
/// logged_state : numpy.ndarray of float64, shape (ticks, 5)
///     The state the log says the step used.
/// mismatches : int
///     Ticks whose estimate differs from the logged one, bit for bit: 0 when the log
///     is re-estimated with its own estimator.
/// first_mismatch : int or None
///     The index of the first such tick.
/// complete : bool
///     The log holds every raw sample the estimator was given.
/// source : str
///     ``"log"`` (the estimator the log records) or the configuration file.
#[pyclass(name = "EstimateResult", module = "standstill._core", frozen, get_all)]
pub struct PyEstimate {
    /// The tick's time, ns (uint64).
    stamp_ns: Py<PyAny>,
    /// The estimate at the tick's time (ticks x 5).
    state: Py<PyAny>,
    /// The gyro bias's estimate, rad/s.
    gyro_bias_rad_s: Py<PyAny>,
    /// The current offset's estimate, A.
    current_offset_a: Py<PyAny>,
    /// The standard deviations of the seven estimated states (ticks x 7).
    std: Py<PyAny>,
    /// The newest sample's innovations (ticks x 4).
    innovation: Py<PyAny>,
    /// The same, normalized (ticks x 4; NaN where not measured).
    normalized_innovation: Py<PyAny>,
    /// The tick's mean normalized innovation squared.
    nis: Py<PyAny>,
    /// Its running average.
    nis_average: Py<PyAny>,
    /// Whether the estimator had converged (bool).
    converged: Py<PyAny>,
    /// The estimator's fault code (uint32).
    fault: Py<PyAny>,
    /// The state the log says the step used (ticks x 5).
    logged_state: Py<PyAny>,
    /// Ticks whose estimate differs from the logged one, bit for bit.
    mismatches: usize,
    /// The index of the first such tick, or None.
    first_mismatch: Option<usize>,
    /// The log holds every raw sample the estimator was given.
    complete: bool,
    /// "log" or the configuration file.
    source: String,
}

#[pymethods]
impl PyEstimate {
    fn __repr__(&self) -> String {
        format!(
            "EstimateResult(source={:?}, mismatches={}, complete={})",
            self.source, self.mismatches, self.complete
        )
    }
}

/// Rows of fixed-size arrays as a 2-D array.
fn rows<const N: usize>(py: Python<'_>, rows: &[[f64; N]]) -> Py<PyAny> {
    Array2::from_shape_fn((rows.len(), N), |(i, j)| rows[i][j])
        .into_pyarray(py)
        .into_any()
        .unbind()
}

/// A column as a 1-D array, taking over the buffer.
fn column<T: numpy::Element>(py: Python<'_>, values: Vec<T>) -> Py<PyAny> {
    Array1::from_vec(values)
        .into_pyarray(py)
        .into_any()
        .unbind()
}

impl PyEstimate {
    fn new(py: Python<'_>, run: Reestimate, source: String) -> Self {
        Self {
            stamp_ns: column(py, run.stamp_ns),
            state: rows(py, &run.state),
            gyro_bias_rad_s: column(py, run.gyro_bias_rad_s),
            current_offset_a: column(py, run.current_offset_a),
            std: rows(py, &run.std),
            innovation: rows(py, &run.innovation),
            normalized_innovation: rows(py, &run.normalized_innovation),
            nis: column(py, run.nis),
            nis_average: column(py, run.nis_average),
            converged: column(py, run.converged),
            fault: column(py, run.fault),
            logged_state: rows(py, &run.logged_state),
            mismatches: run.mismatches,
            first_mismatch: run.first_mismatch,
            complete: run.complete,
            source,
        }
    }
}

/// The re-estimate in Rust, without the GIL.
fn run(log: &Path, config: Option<&Path>) -> Result<(Reestimate, String), ControllerError> {
    let contents = standstill_log::read_log(log)?;
    let (params, model, source) = match config {
        None => {
            let (params, model) = logged_estimator(&contents)?;
            (params, model, "log".to_owned())
        }
        Some(path) => configured_estimator(path)?,
    };
    Ok((reestimate(&contents, &params, &model)?, source))
}

/// Runs a raw-mode ``standstilld`` log's raw samples through the deployed estimator
/// again.
///
/// Every raw sample the estimator was given, in the tick that took it, and every
/// command, go through the same estimator the daemon runs, from its start state.
/// Without ``config`` the estimator is the one that wrote the log (its parameters and
/// plant, recorded in the log's start-up event), and the estimates match the logged
/// ones bit for bit (``mismatches == 0``). With ``config`` the estimator is designed
/// from that configuration (on raw sensors) and its preset, and the result shows what
/// it would have estimated from the same ride. The GIL is released meanwhile.
///
/// Parameters
/// ----------
/// log : str, os.PathLike or Log
///     The log (a :class:`Log` is read again from its ``path``).
/// config : str or os.PathLike, optional
///     A ``standstilld`` configuration file (TOML).
///
/// Returns
/// -------
/// EstimateResult
///
/// Raises
/// ------
/// OSError
///     The log or the configuration cannot be read.
/// ValueError
///     The log is not a raw-mode ``standstilld`` log with every raw sample (an
///     ideal-mode log, or one older than its ``/raw_samples`` channel), or the
///     configuration is invalid (the message names the file and the key).
/// SolverError
///     The configuration's gains or estimator cannot be designed.
#[pyfunction]
#[pyo3(signature = (log, config=None))]
pub fn estimate(
    py: Python<'_>,
    log: &Bound<'_, PyAny>,
    config: Option<PathBuf>,
) -> PyResult<PyEstimate> {
    let path = log_path(log)?;
    let (run, source) = py
        .detach(|| run(&path, config.as_deref()))
        .map_err(controller_error)?;
    Ok(PyEstimate::new(py, run, source))
}
