//! `identify`: a grey-box fit of the bicycle's model to logged rides (the
//! `standstill-identify` crate's, as `standstilld identify` runs it), and a simulated
//! ride's log to try it on.

use std::path::PathBuf;

use pyo3::prelude::*;
use pyo3::types::PyDict;
use standstill_control::digital::digital_lqr;
use standstill_dynamics::nalgebra::{SMatrix, SVector, Vector1, Vector5};
use standstill_identify::{
    IdentifyError, IdentifyOptions, Physical, RidePlan, fitted_preset, identify_logs, load_preset,
    preset_toml, simulate_ride, write_ride_log,
};

use crate::errors::{identify_error, value_error};

/// Fits the bicycle's model to logged rides.
///
/// A grey-box output-error fit of the lateral-pendulum bicycle with its motor to the
/// rides' raw samples (gyro, lateral specific force, encoder, current) from their
/// logged voltages, in segments of half a second each from its own initial state, by
/// Levenberg-Marquardt. It reports which combinations of the physical parameters the
/// rides determine, with 95 % intervals, the directions they do not see (a bicycle
/// balanced upright cannot tell its mass from its centre-of-mass height), and each
/// channel's residual. The GIL is released meanwhile.
///
/// Parameters
/// ----------
/// logs : str, os.PathLike, or a list of them
///     ``standstilld`` logs of rides on raw sensors (``sensors.mode = "raw"``).
/// preset : str, optional
///     The preset to start from, a built-in name or a ``.toml`` path; by default the
///     one the first log records.
/// imu_height_m : float, optional
///     The IMU's height above the ground line; by default the logs' configuration's.
///
/// Returns
/// -------
/// dict
///     ``parameters`` and ``combinations`` (each a list of dicts: ``name``, ``start``,
///     ``value``, ``identifiable``, ``interval``, and for a combination
///     ``description`` and ``relative_width``), ``unidentifiable`` (each a dict with
///     ``components``: pairs of parameter and exponent), ``residuals`` (``channel``,
///     ``unit``, ``rms``), ``segments_used``, ``segments_dropped``, ``rows``,
///     ``variance_factor``, ``gyro_bias_rad_s``, ``current_offset_a``,
///     ``evaluations``, ``termination``; ``start`` (the preset's name), ``preset_toml``
///     (the fitted preset's file, which ``standstilld check`` and ``run`` accept) and
///     ``text`` (the report as ``standstilld identify`` prints it).
///
/// Raises
/// ------
/// OSError
///     A log cannot be read.
/// ValueError
///     No log, a log that is not a raw ride, an unknown preset, a ride that does not
///     excite the bicycle enough (the message says what to do), each named.
#[pyfunction]
#[pyo3(signature = (logs, preset=None, imu_height_m=None))]
pub fn identify<'py>(
    py: Python<'py>,
    logs: &Bound<'py, PyAny>,
    preset: Option<String>,
    imu_height_m: Option<f64>,
) -> PyResult<Bound<'py, PyAny>> {
    let paths: Vec<PathBuf> = match logs.extract::<PathBuf>() {
        Ok(one) => vec![one],
        Err(_) => logs.extract::<Vec<PathBuf>>().map_err(|_| {
            value_error("logs: must be a path or a list of paths of standstilld logs")
        })?,
    };
    if let Some(h) = imu_height_m
        && !(h.is_finite() && h >= 0.0)
    {
        return Err(value_error(format!("imu_height_m: {h} is not a height")));
    }
    let (start, fit) = py
        .detach(|| {
            identify_logs(
                &paths,
                preset.as_deref(),
                imu_height_m,
                &IdentifyOptions::default(),
            )
        })
        .map_err(identify_error)?;
    let text =
        preset_toml(&fitted_preset(&start, &fit, "identified"), &fit).map_err(identify_error)?;
    let json = serde_json::to_string(&fit).map_err(|e| value_error(e.to_string()))?;
    let out = py.import("json")?.call_method1("loads", (json,))?;
    let dict = out.cast::<PyDict>()?;
    dict.set_item("start", start.name)?;
    dict.set_item("preset_toml", text)?;
    dict.set_item("text", fit.text())?;
    Ok(out)
}

/// Writes the log of a simulated ride (for trying :func:`identify`): the bicycle of
/// ``truth`` (a preset's name or ``.toml`` path) balanced by the DLQR gain of
/// ``gains_from``'s ``[dlqr]`` on ``gains_from``'s bicycle, pushed sideways every two
/// seconds, sampled with noise at 1 kHz, the IMU 0.5 m up.
#[pyfunction]
#[pyo3(signature = (path, truth, gains_from, duration_s=20.0, push_deg_s=10.0, seed=1))]
pub fn _simulated_ride_log(
    py: Python<'_>,
    path: PathBuf,
    truth: String,
    gains_from: String,
    duration_s: f64,
    push_deg_s: f64,
    seed: u64,
) -> PyResult<()> {
    py.detach(|| -> Result<(), IdentifyError> {
        let truth = load_preset(&truth)?;
        let nominal = load_preset(&gains_from)?;
        let dlqr = nominal
            .dlqr
            .as_ref()
            .ok_or_else(|| IdentifyError::input("gains_from", "has no [dlqr]"))?;
        let model = Physical::of(&nominal)?.model();
        let q = SMatrix::<f64, 5, 5>::from_diagonal(&SVector::from_column_slice(&dlqr.q_diag));
        let r = SMatrix::<f64, 1, 1>::new(dlqr.r);
        let k = digital_lqr(
            &model,
            &Vector5::zeros(),
            &Vector1::new(0.0),
            dlqr.dt_s,
            &q,
            &r,
        )
        .map_err(|e| IdentifyError::input("gains_from", e.to_string()))?
        .k;
        let plan = RidePlan {
            duration_s,
            push_deg_s,
            seed,
            ..RidePlan::default()
        };
        let ride = simulate_ride(&truth, &std::array::from_fn(|i| k[(0, i)]), &plan)?;
        write_ride_log(&ride, &path, plan.counts_per_rev, 1_000_000_000)
    })
    .map_err(identify_error)
}
