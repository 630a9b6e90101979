//! `stability_margins` and `disk_margins` with python-control's signatures and results,
//! on the control crate's `margins`; and the bicycle's own loop at the plant input
//! (`loop_at_plant_input`), the loop `standstilld check` prints the margins of.

use std::path::PathBuf;

use nalgebra::DMatrix;
use numpy::{IntoPyArray, PyArray1, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyList, PyTuple};
use standstill_control::margins::{
    DiskMargin, LoopTransfer, StabilityMargins, disk_margins as disk_margins_at,
    stability_margins as margins_of,
};
use standstill_controller::config::{Config, ControllerKind, SensorMode};
use standstill_controller::estimator_design::design_estimator;
use standstill_controller::{MpcController, gains};

use crate::convert::{finite_scalar, matrix, matrix_to_py, shape_text, vector};
use crate::errors::{argument_error, control_error, controller_error, dimension_error};

/// The period of `dt`: `None` (continuous) for `None` or 0, as python-control's
/// `isctime()` takes them; `True` is 1.
fn period(dt: Option<&Bound<'_, PyAny>>, name: &str) -> PyResult<Option<f64>> {
    let Some(dt) = dt.filter(|dt| !dt.is_none()) else {
        return Ok(None);
    };
    let value: f64 = dt
        .extract()
        .map_err(|_| argument_error(format!("{name} must be a number or None, got {dt}")))?;
    if value == 0.0 {
        Ok(None)
    } else if value.is_finite() && value > 0.0 {
        Ok(Some(value))
    } else {
        Err(argument_error(format!(
            "{name} must be positive (discrete), 0 or None (continuous), got {value}"
        )))
    }
}

/// Checks the four matrices of a SISO system, named `{prefix}A` etc.
fn siso(
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    c: DMatrix<f64>,
    d: DMatrix<f64>,
    dt: Option<f64>,
    prefix: &str,
) -> PyResult<LoopTransfer> {
    let n = a.nrows();
    if a.ncols() != n {
        return Err(dimension_error(format!(
            "{prefix}A must be square, got shape {}",
            shape_text(&[a.nrows(), a.ncols()])
        )));
    }
    if b.ncols() != 1 || c.nrows() != 1 || d.shape() != (1, 1) {
        return Err(dimension_error(format!(
            "the margins are of a SISO loop: {prefix}B must have 1 column, {prefix}C 1 row and \
             {prefix}D shape (1, 1), got {}, {} and {}",
            shape_text(&[b.nrows(), b.ncols()]),
            shape_text(&[c.nrows(), c.ncols()]),
            shape_text(&[d.nrows(), d.ncols()])
        )));
    }
    if b.nrows() != n {
        return Err(dimension_error(format!(
            "{prefix}B must have shape ({n}, 1) to match {prefix}A, got shape {}",
            shape_text(&[b.nrows(), b.ncols()])
        )));
    }
    if c.ncols() != n {
        return Err(dimension_error(format!(
            "{prefix}C must have shape (1, {n}) to match {prefix}A, got shape {}",
            shape_text(&[c.nrows(), c.ncols()])
        )));
    }
    LoopTransfer::new(a, b, c, d[(0, 0)], dt).map_err(control_error)
}

/// A matrix that may have no entries (`A` of a static gain, `B` and `C` then): an
/// empty array is the `rows x cols` matrix (one of them 0).
fn maybe_empty(
    obj: &Bound<'_, PyAny>,
    name: &str,
    rows: usize,
    cols: usize,
) -> PyResult<DMatrix<f64>> {
    let empty = obj
        .cast::<PyUntypedArray>()
        .is_ok_and(|array| PyUntypedArrayMethods::len(array) == 0);
    if empty {
        return Ok(DMatrix::zeros(rows, cols));
    }
    matrix(obj, name)
}

/// The loop of a margins call: a state-space object (`A`, `B`, `C`, `D`, `dt`, as
/// python-control's `StateSpace`), a python-control `TransferFunction` (converted by
/// `control.ss`), or a tuple `(A, B, C, D[, dt])` of arrays.
fn loop_of(sys: &Bound<'_, PyAny>, name: &str) -> PyResult<LoopTransfer> {
    let py = sys.py();
    let is_sequence = sys.cast::<PyTuple>().is_ok() || sys.cast::<PyList>().is_ok();
    if is_sequence {
        let items: Vec<Bound<'_, PyAny>> = sys.try_iter()?.collect::<PyResult<_>>()?;
        if !(items.len() == 4 || items.len() == 5) {
            return Err(dimension_error(format!(
                "{name} as a sequence must be (A, B, C, D) or (A, B, C, D, dt), got {} items",
                items.len()
            )));
        }
        let a = maybe_empty(&items[0], "A", 0, 0)?;
        let n = a.nrows();
        let b = maybe_empty(&items[1], "B", n, 1)?;
        let c = maybe_empty(&items[2], "C", 1, n)?;
        let d = matrix(&items[3], "D")?;
        let dt = period(items.get(4), "dt")?;
        return siso(a, b, c, d, dt, "");
    }
    if sys.cast::<PyUntypedArray>().is_err() {
        if ["A", "B", "C", "D"]
            .iter()
            .map(|m| sys.hasattr(*m))
            .collect::<PyResult<Vec<bool>>>()?
            .into_iter()
            .all(|has| has)
        {
            let a = maybe_empty(&sys.getattr("A")?, &format!("{name}.A"), 0, 0)?;
            let n = a.nrows();
            let b = maybe_empty(&sys.getattr("B")?, &format!("{name}.B"), n, 1)?;
            let c = maybe_empty(&sys.getattr("C")?, &format!("{name}.C"), 1, n)?;
            let d = matrix(&sys.getattr("D")?, &format!("{name}.D"))?;
            let dt = match sys.getattr("dt") {
                Ok(dt) => period(Some(&dt), &format!("{name}.dt"))?,
                Err(_) => None,
            };
            return siso(a, b, c, d, dt, &format!("{name}."));
        }
        if sys.hasattr("num")? && sys.hasattr("den")? {
            // A transfer function: python-control made it, and converts it. Only looked
            // up, never imported: standstill does not import python-control.
            let control = py
                .import("sys")?
                .getattr("modules")?
                .get_item("control")
                .map_err(|_| {
                    PyTypeError::new_err(format!(
                        "{name} has `num` and `den` but python-control, which converts a \
                         transfer function, is not imported"
                    ))
                })?;
            let state_space = control.call_method1("ss", (sys,))?;
            return loop_of(&state_space, name);
        }
    }
    Err(PyTypeError::new_err(format!(
        "{name} must be a state-space system (A, B, C, D, dt attributes, as control.StateSpace), \
         a control.TransferFunction or a tuple (A, B, C, D[, dt]), got {}",
        sys.get_type().name()?
    )))
}

/// The six arrays of python-control's `returnall=True`.
type AllMargins<'py> = (
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
);

fn all_margins<'py>(py: Python<'py>, m: &StabilityMargins) -> AllMargins<'py> {
    let array = |v: Vec<f64>| v.into_pyarray(py);
    (
        array(m.gain_crossings.iter().map(|g| g.gain_margin).collect()),
        array(
            m.phase_crossings
                .iter()
                .map(|p| p.phase_margin_deg)
                .collect(),
        ),
        array(m.stability_minima.iter().map(|s| s.distance).collect()),
        array(m.gain_crossings.iter().map(|g| g.frequency).collect()),
        array(m.phase_crossings.iter().map(|p| p.frequency).collect()),
        array(m.stability_minima.iter().map(|s| s.frequency).collect()),
    )
}

/// Gain, phase and stability margins of a SISO loop, as python-control computes them.
///
/// The loop ``L`` is closed by negative unit feedback. Every crossing of -180 degrees
/// (the frequency 0 included when ``L(0) <= 0``; a discrete loop's Nyquist frequency
/// not, as in python-control) gives a gain margin ``1/|L|``; every crossing of unit gain
/// a phase margin ``arg L + 180`` in ``[-180, 180)`` degrees; the local minima of
/// ``|1 + L|`` are the stability margins (for a continuous loop only those above
/// frequency 0, as python-control reports them). Frequencies are in rad/s, for a
/// discrete loop too (``angle(z) / dt``). The crossings are found on the state-space
/// frequency response (on a logarithmic grid of 500 points a decade over the loop's time
/// scales, each refined by bisection), not on transfer-function polynomials; a pair of
/// crossings closer than the grid's spacing may be missed.
///
/// Parameters
/// ----------
/// sys : control.StateSpace, control.TransferFunction or tuple
///     The SISO loop: an object with ``A``, ``B``, ``C``, ``D`` (and ``dt``: 0 or
///     ``None`` continuous, a period in s discrete), a python-control transfer function,
///     or ``(A, B, C, D)`` / ``(A, B, C, D, dt)`` of arrays.
/// returnall : bool, optional
///     All crossings instead of the one of each kind python-control picks.
/// epsw : float, optional
///     Crossings below this frequency are ignored (python-control's ``epsw``).
///
/// Returns
/// -------
/// gm, pm, sm, wpc, wgc, wms : float, or numpy.ndarray with ``returnall``
///     As python-control: the gain margin nearest to 1 (least ``|log gm|``), the phase
///     margin of least magnitude (degrees), the least ``|1 + L|``, and their
///     frequencies; ``inf`` (frequency ``nan``) when there is no crossing.
///
/// Raises
/// ------
/// ValueError
///     Shapes that do not fit (``DimensionError``, naming the argument) or a MIMO loop;
///     a non-finite entry; a bad ``dt``.
/// TypeError
///     ``sys`` of another kind.
#[pyfunction]
#[pyo3(signature = (sys, returnall=false, epsw=0.0))]
pub fn stability_margins<'py>(
    py: Python<'py>,
    sys: &Bound<'py, PyAny>,
    returnall: bool,
    epsw: f64,
) -> PyResult<Bound<'py, PyAny>> {
    let l = loop_of(sys, "sys")?;
    finite_scalar(epsw, "epsw")?;
    let margins = py
        .detach(|| margins_of(&l))
        .map_err(control_error)?
        .above(epsw, l.dt.is_some());
    if returnall {
        return Ok(all_margins(py, &margins).into_pyobject(py)?.into_any());
    }
    let s = margins.summary();
    Ok((
        s.gain_margin,
        s.phase_margin_deg,
        s.stability_margin,
        s.phase_crossover_frequency,
        s.gain_crossover_frequency,
        s.stability_margin_frequency,
    )
        .into_pyobject(py)?
        .into_any())
}

/// Disk-based stability margins of a SISO loop, as python-control's ``disk_margins``.
///
/// At each frequency the disk margin is ``alpha = 1 / |S + (skew - 1)/2|`` with the
/// sensitivity ``S = 1 / (1 + L)``; the disk's real-axis ends give its gain margin (dB)
/// and its crossing of the unit circle its phase margin (degrees), ``inf`` where the disk
/// reaches past them.
///
/// Parameters
/// ----------
/// L : control.StateSpace, control.TransferFunction or tuple
///     The SISO loop, as for :func:`stability_margins`.
/// omega : array_like
///     Frequencies, rad/s, not negative (a discrete loop is evaluated at
///     ``exp(1j omega dt)``).
/// skew : float, optional
///     0 balanced, 1 the sensitivity ``S``, -1 the complementary sensitivity ``T``.
/// returnall : bool, optional
///     The margins at every frequency instead of the worst.
///
/// Returns
/// -------
/// DM, DGM, DPM : float, or numpy.ndarray with ``returnall``
///     The disk margin, its gain margin (dB) and phase margin (degrees); without
///     ``returnall`` the least of each over ``omega``.
///
/// Raises
/// ------
/// ValueError
///     As :func:`stability_margins`; a negative or non-finite frequency or skew.
/// TypeError
///     ``L`` of another kind.
#[pyfunction]
#[pyo3(signature = (L, omega, skew=0.0, returnall=false))]
#[allow(non_snake_case)]
pub fn disk_margins<'py>(
    py: Python<'py>,
    L: &Bound<'py, PyAny>,
    omega: &Bound<'py, PyAny>,
    skew: f64,
    returnall: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let l = loop_of(L, "L")?;
    let omega = vector(omega, "omega", None)?;
    let margins = disk_margins_at(&l, &omega, skew).map_err(control_error)?;
    if returnall {
        let array =
            |f: fn(&DiskMargin) -> f64| margins.iter().map(f).collect::<Vec<_>>().into_pyarray(py);
        return Ok((
            array(|m| m.alpha),
            array(|m| m.gain_margin_db),
            array(|m| m.phase_margin_deg),
        )
            .into_pyobject(py)?
            .into_any());
    }
    let worst = DiskMargin::worst(&margins);
    Ok((worst.alpha, worst.gain_margin_db, worst.phase_margin_deg)
        .into_pyobject(py)?
        .into_any())
}

/// The loop ``standstilld check`` prints the margins of: the configuration's law (the
/// DLQR's gain, or the MPC's unconstrained law near upright) broken at the plant input,
/// the motor voltage, over one tick of the loop's period.
///
/// With ``sensors="ideal"`` the law sees the state: ``L(z) = K (zI - A)^-1 B`` on the
/// discrete plant (5 states). With ``sensors="raw"`` it sees the steady-state Kalman
/// filter's estimate from the raw samples of a tick (the plant's 5 states and the
/// estimator's 7), whatever the configuration's ``sensors.mode``.
///
/// Parameters
/// ----------
/// config : str or os.PathLike, optional
///     A ``standstilld`` configuration file (TOML); the built-in default without.
/// sensors : {"raw", "ideal"}, optional
///
/// Returns
/// -------
/// A, B, C, D : numpy.ndarray
///     The loop's state space, SISO.
/// dt : float
///     Its period, s.
///
/// Raises
/// ------
/// OSError
///     The configuration cannot be read.
/// ValueError
///     The configuration is invalid (naming the file and the key), or ``sensors``.
/// SolverError
///     Its gains do not stabilize its plant, or the estimator's design fails.
#[pyfunction]
#[pyo3(signature = (config=None, sensors="raw"))]
pub fn loop_at_plant_input<'py>(
    py: Python<'py>,
    config: Option<PathBuf>,
    sensors: &str,
) -> PyResult<Bound<'py, PyTuple>> {
    let raw = match sensors {
        "raw" => true,
        "ideal" => false,
        other => {
            return Err(argument_error(format!(
                "sensors must be \"raw\" or \"ideal\", got {other:?}"
            )));
        }
    };
    let l = py
        .detach(|| {
            let mut loaded = Config::load(config.as_deref())?;
            let synthesis = gains::synthesize(&loaded)?;
            let law = if loaded.config.controller == ControllerKind::Mpc {
                MpcController::new(&loaded, &synthesis)?.unconstrained_gains()
            } else {
                synthesis.gains
            };
            if raw {
                loaded.config.sensors.mode = SensorMode::Raw;
                design_estimator(&loaded, &synthesis)?.input_loop(&law)
            } else {
                synthesis.state_feedback_loop(&law)
            }
        })
        .map_err(controller_error)?;
    let d = DMatrix::from_element(1, 1, l.d);
    PyTuple::new(
        py,
        [
            matrix_to_py(py, &l.a).into_any(),
            matrix_to_py(py, &l.b).into_any(),
            matrix_to_py(py, &l.c).into_any(),
            matrix_to_py(py, &d).into_any(),
            l.dt.unwrap_or(0.0).into_pyobject(py)?.into_any(),
        ],
    )
}
