//! `replay`: a daemon log's samples through the deployed controller's step, the same
//! code the daemon runs (`standstill-controller`).

use std::path::{Path, PathBuf};

use numpy::IntoPyArray;
use numpy::ndarray::Array1;
use pyo3::prelude::*;
use standstill_controller::config::Config;
use standstill_controller::{ControllerError, ControllerParams, Replay, gains, logged_params};

use crate::errors::controller_error;
use crate::log::log_path;

/// The result of :func:`replay`: per tick, what the controller commands beside what the
/// log says was commanded.
///
/// Attributes
/// ----------
/// tick : numpy.ndarray of uint64
///     The tick numbers.
/// voltage_v : numpy.ndarray of float64
///     The commanded (saturated) voltage, V.
/// voltage_unsaturated_v : numpy.ndarray of float64
///     The voltage before saturation, V (0 when not balancing).
/// command_mode : numpy.ndarray of uint32
///     The command mode: 0 motor off, 1 voltage.
/// mode : numpy.ndarray of uint32
///     The controller's safety mode: 0 waiting, 1 balancing, 2 safe.
/// logged_voltage_v, logged_command_mode : numpy.ndarray
///     The commands the log holds.
/// mismatches : int
///     Ticks whose command differs from the logged one (voltage compared bit for bit,
///     or another mode): 0 when the log is replayed with its own controller.
/// first_mismatch : int or None
///     The index of the first such tick.
/// params : dict
///     The controller that was run: ``gains``, ``torque_constant_nm_per_a``,
///     ``voltage_limit_v`` and the safety ``limits`` (SI units).
/// source : str
///     ``"log"`` (the parameters the log records) or the configuration file.
#[pyclass(name = "ReplayResult", module = "standstill._core", frozen, get_all)]
pub struct PyReplay {
    /// The tick numbers (uint64).
    tick: Py<PyAny>,
    /// The commanded (saturated) voltage, V (float64).
    voltage_v: Py<PyAny>,
    /// The voltage before saturation, V (float64; 0 when not balancing).
    voltage_unsaturated_v: Py<PyAny>,
    /// The command mode: 0 motor off, 1 voltage (uint32).
    command_mode: Py<PyAny>,
    /// The controller's safety mode: 0 waiting, 1 balancing, 2 safe (uint32).
    mode: Py<PyAny>,
    /// The voltage the log holds, V (float64).
    logged_voltage_v: Py<PyAny>,
    /// The command mode the log holds (uint32).
    logged_command_mode: Py<PyAny>,
    /// Ticks whose command differs from the logged one (voltage bit for bit, or mode).
    mismatches: usize,
    /// The index of the first such tick, or None.
    first_mismatch: Option<usize>,
    /// The controller that was run: gains, torque constant, voltage limit, limits (SI).
    params: Py<PyAny>,
    /// "log" (the parameters the log records) or the configuration file.
    source: String,
}

#[pymethods]
impl PyReplay {
    fn __repr__(&self) -> String {
        format!(
            "ReplayResult(source={:?}, mismatches={}, first_mismatch={:?})",
            self.source, self.mismatches, self.first_mismatch
        )
    }
}

impl PyReplay {
    fn new(
        py: Python<'_>,
        run: Replay,
        params: &ControllerParams,
        source: String,
    ) -> PyResult<Self> {
        let array_f = |v: Vec<f64>| Array1::from_vec(v).into_pyarray(py).into_any().unbind();
        let array_u32 = |v: Vec<u32>| Array1::from_vec(v).into_pyarray(py).into_any().unbind();
        let json = serde_json::to_value(params).map_err(|e| {
            pyo3::exceptions::PyRuntimeError::new_err(format!("controller parameters: {e}"))
        })?;
        Ok(Self {
            tick: Array1::from_vec(run.tick)
                .into_pyarray(py)
                .into_any()
                .unbind(),
            voltage_v: array_f(run.voltage_v),
            voltage_unsaturated_v: array_f(run.voltage_unsaturated_v),
            command_mode: array_u32(run.command_mode),
            mode: array_u32(run.mode),
            logged_voltage_v: array_f(run.logged_voltage_v),
            logged_command_mode: array_u32(run.logged_command_mode),
            mismatches: run.mismatches,
            first_mismatch: run.first_mismatch,
            params: crate::convert::json_to_py(py, &json)?.unbind(),
            source,
        })
    }
}

/// The replay in Rust, without the GIL.
fn run(
    log: &Path,
    config: Option<&Path>,
) -> Result<(Replay, ControllerParams, String), ControllerError> {
    let contents = standstill_log::read_log(log)?;
    let (params, source) = match config {
        None => (logged_params(&contents)?, "log".to_owned()),
        Some(path) => {
            let loaded = Config::load(Some(path))?;
            let params = gains::synthesize(&loaded)?.controller_params(&loaded);
            (params, loaded.origin)
        }
    };
    let run = standstill_controller::replay(&contents, &params)?;
    Ok((run, params, source))
}

/// Replays a ``standstilld`` log through the deployed controller's step.
///
/// Every tick's logged sensor sample, tick number, skipped deadlines and time go
/// through the same pure step the daemon runs, from its start state. Without
/// ``config`` the controller is the one that wrote the log (its gains, motor and
/// limits, recorded in the log's start-up event), and the commands match the logged
/// ones bit for bit (``mismatches == 0``). With ``config`` the gains are synthesized
/// from that configuration and its preset, as ``standstilld check`` does, and the
/// result shows what that controller would have commanded on the same samples (open
/// loop: the recorded bicycle does not react to them). The GIL is released meanwhile.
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
/// ReplayResult
///
/// Raises
/// ------
/// OSError
///     The log or the configuration cannot be read.
/// ValueError
///     The log is not a ``standstilld`` log, lacks a channel or its controller's
///     parameters (give ``config``), or the configuration is invalid (the message names
///     the file and the key).
/// SolverError
///     The configuration's gains do not stabilize its plant.
#[pyfunction]
#[pyo3(signature = (log, config=None))]
pub fn replay(
    py: Python<'_>,
    log: &Bound<'_, PyAny>,
    config: Option<PathBuf>,
) -> PyResult<PyReplay> {
    let path = log_path(log)?;
    let (run, params, source) = py
        .detach(|| run(&path, config.as_deref()))
        .map_err(controller_error)?;
    PyReplay::new(py, run, &params, source)
}
