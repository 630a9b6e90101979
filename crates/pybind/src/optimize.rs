//! The optimizers (GA, pattern search, the paper's hybrid), the paper's design problems
//! as objectives that run without the GIL, and the claims report.

use std::ops::ControlFlow;
use std::sync::Mutex;

use numpy::{PyArray1, PyArrayMethods};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use standstill_control::ControlError;
use standstill_control::design::{
    DlqrDesignSettings, PoleDesignSettings, evaluate_dlqr_design, evaluate_pole_design,
};
use standstill_control::optimize::{
    Bounds, GaSettings, GenerationStats, OptimResult, PatternSettings, StopReason,
};
use standstill_control::simulation::StateFeedback;
use standstill_dynamics::{LateralParams, VerticalParams, builtin_preset};
use standstill_paper::ClaimsSettings;

use crate::closed_loop::{PyClosedLoop, run_data};
use crate::convert::{VectorPair, json_to_py, positive_scalar, vec_to_py, vector};
use crate::errors::{argument_error, control_error, value_error};
use crate::models::PyModel;
use crate::settings::{overlay, to_dict};

/// Which design problem.
#[derive(Debug, Clone)]
enum Problem {
    LateralPoles(Box<PoleDesignSettings<LateralParams>>),
    VerticalPoles(Box<PoleDesignSettings<VerticalParams>>),
    Dlqr(Box<DlqrDesignSettings>),
}

impl Problem {
    fn fitness(&self, x: &[f64]) -> f64 {
        match self {
            Problem::LateralPoles(s) => evaluate_pole_design(s, x).fitness,
            Problem::VerticalPoles(s) => evaluate_pole_design(s, x).fitness,
            Problem::Dlqr(s) => evaluate_dlqr_design(s, x).fitness,
        }
    }

    fn bounds(&self) -> Result<Bounds, ControlError> {
        match self {
            Problem::LateralPoles(s) => s.bounds(),
            Problem::VerticalPoles(s) => s.bounds(),
            Problem::Dlqr(s) => Bounds::uniform(6, s.log10_bounds[0], s.log10_bounds[1]),
        }
    }
}

/// One of the paper's design problems as an objective for :func:`ga`,
/// :func:`pattern_search` and :func:`hybrid`; evaluated in Rust, in parallel, without
/// the GIL.
///
/// Made by :func:`pole_design_problem` or :func:`dlqr_design_problem`. Calling it on a
/// design vector returns its fitness (lower is better; a fallen or infeasible design
/// gets a large penalty).
#[pyclass(name = "DesignProblem", module = "standstill._core", frozen)]
pub struct PyDesignProblem {
    problem: Problem,
    preset: String,
    motor: bool,
}

#[pymethods]
impl PyDesignProblem {
    /// Names of the entries of a design vector.
    #[getter]
    fn variables(&self) -> Vec<&'static str> {
        match self.problem {
            Problem::Dlqr(_) => vec![
                "log10_q_roll",
                "log10_q_roll_rate",
                "log10_q_pendulum_angle",
                "log10_q_pendulum_rate",
                "log10_q_motor_torque",
                "log10_r",
            ],
            _ => vec![
                "pendulum_mass_kg",
                "pendulum_length_m",
                "pendulum_hinge_height_m",
                "pole_1_per_s",
                "pole_2_per_s",
                "pole_3_per_s",
                "pole_4_per_s",
            ],
        }
    }

    /// The search box ``(lower, upper)``.
    #[getter]
    fn bounds<'py>(&self, py: Python<'py>) -> PyResult<VectorPair<'py>> {
        let b = self.problem.bounds().map_err(control_error)?;
        Ok((vec_to_py(py, b.lower), vec_to_py(py, b.upper)))
    }

    /// The paper's own design vector (its mechanism and poles, or log10 of its weights).
    #[getter]
    fn paper_design<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let preset = builtin_preset(&self.preset).map_err(crate::errors::dynamics_error)?;
        let x: Vec<f64> = match &self.problem {
            Problem::Dlqr(_) => {
                let d = preset
                    .dlqr
                    .ok_or_else(|| argument_error("the preset has no DLQR study"))?;
                d.q_diag
                    .iter()
                    .chain(std::iter::once(&d.r))
                    .map(|v| v.log10())
                    .collect()
            }
            Problem::LateralPoles(s) => {
                let mut x = vec![
                    s.base.pendulum_mass_kg,
                    s.base.pendulum_length_m,
                    s.base.pendulum_hinge_height_m,
                ];
                x.extend(&preset.design.poles);
                x
            }
            Problem::VerticalPoles(s) => {
                let mut x = vec![
                    s.base.pendulum_mass_kg,
                    s.base.pendulum_length_m,
                    s.base.pendulum_hinge_height_m,
                ];
                x.extend(&preset.design.poles);
                x
            }
        };
        Ok(vec_to_py(py, x))
    }

    /// The fitness of design ``x`` (lower is better).
    fn __call__(&self, py: Python<'_>, x: &Bound<'_, PyAny>) -> PyResult<f64> {
        let x = vector(x, "x", Some(self.variables().len()))?;
        Ok(py.detach(|| self.problem.fitness(&x)))
    }

    /// Scores design ``x`` in full.
    ///
    /// Returns
    /// -------
    /// dict
    ///     ``fitness``; ``K`` (the gain, or ``None`` if no controller exists);
    ///     ``result`` (a :class:`ClosedLoopResult`, or ``None``); ``infeasible`` (why no
    ///     controller exists, or ``None``).
    fn evaluate<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let x = vector(x, "x", Some(self.variables().len()))?;
        let dict = PyDict::new(py);
        let (fitness, gain, data, infeasible, model) = match &self.problem {
            Problem::LateralPoles(s) => {
                let e = py.detach(|| evaluate_pole_design(s.as_ref(), &x));
                let p = s.base.with_mech(&x);
                (
                    e.fitness,
                    e.feedback.as_ref().map(gain_row),
                    e.run.as_ref().map(run_data),
                    e.infeasible,
                    self.model_with(standstill_dynamics::BikeParams::Lateral(p))?,
                )
            }
            Problem::VerticalPoles(s) => {
                let e = py.detach(|| evaluate_pole_design(s.as_ref(), &x));
                let p = s.base.with_mech(&x);
                (
                    e.fitness,
                    e.feedback.as_ref().map(gain_row),
                    e.run.as_ref().map(run_data),
                    e.infeasible,
                    self.model_with(standstill_dynamics::BikeParams::Vertical(p))?,
                )
            }
            Problem::Dlqr(s) => {
                let e = py.detach(|| evaluate_dlqr_design(s.as_ref(), &x));
                (
                    e.fitness,
                    e.feedback.as_ref().map(gain_row),
                    e.run.as_ref().map(run_data),
                    e.infeasible,
                    self.model_plain()?,
                )
            }
        };
        dict.set_item("fitness", fitness)?;
        match gain {
            Some(k) => {
                let n = k.len();
                let k = vec_to_py(py, k).reshape([1, n])?;
                dict.set_item("K", k)?;
            }
            None => dict.set_item("K", py.None())?,
        }
        match data {
            Some(data) => dict.set_item("result", PyClosedLoop::from_data(py, &model, data)?)?,
            None => dict.set_item("result", py.None())?,
        }
        dict.set_item("infeasible", infeasible)?;
        Ok(dict)
    }

    fn __repr__(&self) -> String {
        let kind = match self.problem {
            Problem::Dlqr(_) => "dlqr",
            _ => "poles",
        };
        format!("DesignProblem({kind}, preset={:?})", self.preset)
    }
}

/// Mechanism overrides of a design vector (the first three entries).
trait WithMech: Sized {
    fn with_mech(&self, x: &[f64]) -> Self;
}

impl<P: standstill_control::design::PendulumMechanism> WithMech for P {
    fn with_mech(&self, x: &[f64]) -> Self {
        self.with_mechanism([x[0], x[1], x[2]])
    }
}

/// A single-input gain as a plain row, for the evaluation's dict.
fn gain_row<const NX: usize>(feedback: &StateFeedback<NX, 1>) -> Vec<f64> {
    feedback.gain.iter().copied().collect()
}

impl PyDesignProblem {
    fn model_plain(&self) -> PyResult<PyModel> {
        let preset = builtin_preset(&self.preset).map_err(crate::errors::dynamics_error)?;
        Ok(PyModel::from_preset(preset, self.motor))
    }

    fn model_with(&self, bike: standstill_dynamics::BikeParams) -> PyResult<PyModel> {
        let mut preset = builtin_preset(&self.preset).map_err(crate::errors::dynamics_error)?;
        preset.bike = bike;
        Ok(PyModel::from_preset(preset, self.motor))
    }
}

/// The paper's genetic pole placement (its design problems 1 and 2) on a preset.
///
/// The design vector is ``[pendulum mass kg, length m, hinge height m, p1..p4 (1/s)]``;
/// the fitness is the paper's first cost (area under |roll| and |pendulum rate|) of the
/// nonlinear run from the preset's initial condition under its torque limit with
/// continuous pole-placement feedback, plus a penalty when it falls or does not settle.
///
/// Parameters
/// ----------
/// preset : str
///     ``"small-bike-lateral"``, ``"large-bike-lateral"`` or ``"small-bike-vertical"``.
/// duration : float
///     Horizon of each run, s.
/// internal_step : float
///     RK4 step, s.
///
/// Returns
/// -------
/// DesignProblem
#[pyfunction]
#[pyo3(signature = (preset="small-bike-lateral", duration=5.0, internal_step=1e-3))]
pub fn pole_design_problem(
    preset: &str,
    duration: f64,
    internal_step: f64,
) -> PyResult<PyDesignProblem> {
    let duration = positive_scalar(duration, "duration")?;
    let internal_step = positive_scalar(internal_step, "internal_step")?;
    let loaded = builtin_preset(preset).map_err(crate::errors::dynamics_error)?;
    let problem = match loaded.bike {
        standstill_dynamics::BikeParams::Lateral(_) => {
            let mut s = PoleDesignSettings::paper_lateral(preset).map_err(control_error)?;
            s.duration_s = duration;
            s.internal_step_s = internal_step;
            Problem::LateralPoles(Box::new(s))
        }
        standstill_dynamics::BikeParams::Vertical(_) => {
            let mut s = PoleDesignSettings::paper_vertical().map_err(control_error)?;
            s.duration_s = duration;
            s.internal_step_s = internal_step;
            Problem::VerticalPoles(Box::new(s))
        }
    };
    Ok(PyDesignProblem {
        problem,
        preset: preset.to_owned(),
        motor: false,
    })
}

/// The paper's DLQR tuning (its design problem 3) on the small bike with the motor.
///
/// The design vector is ``log10`` of ``[q1..q5, r]`` (``Q = diag(q)``); the fitness is
/// the paper's second cost of the nonlinear run from 20 deg/s under the digital LQR at
/// 0.01 s with the voltage saturated at 30 V, plus the penalties.
///
/// Parameters
/// ----------
/// duration : float
///     Horizon of each run, s.
/// internal_step : float
///     RK4 step, s.
///
/// Returns
/// -------
/// DesignProblem
#[pyfunction]
#[pyo3(signature = (duration=5.0, internal_step=1e-3))]
pub fn dlqr_design_problem(duration: f64, internal_step: f64) -> PyResult<PyDesignProblem> {
    let mut s = DlqrDesignSettings::paper().map_err(control_error)?;
    s.duration_s = positive_scalar(duration, "duration")?;
    s.internal_step_s = positive_scalar(internal_step, "internal_step")?;
    Ok(PyDesignProblem {
        problem: Problem::Dlqr(Box::new(s)),
        preset: "small-bike-lateral".to_owned(),
        motor: true,
    })
}

/// An objective: a Rust design problem (no GIL) or a Python callable (GIL per call).
enum Objective {
    Problem(Problem),
    Callable(Py<PyAny>),
}

/// The objective, bounds and error slot of one optimizer call.
struct Run {
    objective: Objective,
    bounds: Bounds,
    /// The first exception a Python callable raised; the optimizer is then stopped.
    error: Mutex<Option<PyErr>>,
}

impl Run {
    fn value(&self, x: &[f64]) -> f64 {
        match &self.objective {
            Objective::Problem(p) => p.fitness(x),
            Objective::Callable(f) => Python::attach(|py| {
                let arg = vec_to_py(py, x.to_vec());
                match f.bind(py).call1((arg,)).and_then(|v| v.extract::<f64>()) {
                    Ok(v) => v,
                    Err(e) => {
                        if let Ok(mut slot) = self.error.lock()
                            && slot.is_none()
                        {
                            *slot = Some(e);
                        }
                        f64::NAN
                    }
                }
            }),
        }
    }

    fn failed(&self) -> bool {
        self.error.lock().map(|s| s.is_some()).unwrap_or(true)
    }

    fn take_error(&self) -> Option<PyErr> {
        self.error.lock().ok().and_then(|mut s| s.take())
    }

    /// Runs `optimizer` on this run without the GIL, handing it the progress report of
    /// each generation, then closes the bar. An exception from the objective or the
    /// progress callable is what stopped the optimizer, so it is raised in place of the
    /// optimizer's own result.
    fn drive<T, O>(&self, py: Python<'_>, progress: &Progress, optimizer: O) -> PyResult<T>
    where
        T: Send,
        O: Send
            + FnOnce(&mut dyn FnMut(&GenerationStats) -> ControlFlow<()>) -> Result<T, ControlError>,
    {
        let result = py.detach(|| optimizer(&mut |s| progress.report(self, s)));
        progress.close(py);
        if let Some(e) = self.take_error() {
            return Err(e);
        }
        result.map_err(control_error)
    }
}

fn run_for(objective: &Bound<'_, PyAny>, bounds: Option<&Bound<'_, PyAny>>) -> PyResult<Run> {
    let (objective, default_bounds) = if let Ok(problem) = objective.cast::<PyDesignProblem>() {
        let problem = problem.get().problem.clone();
        let bounds = problem.bounds().map_err(control_error)?;
        (Objective::Problem(problem), Some(bounds))
    } else if objective.is_callable() {
        (Objective::Callable(objective.clone().unbind()), None)
    } else {
        return Err(PyTypeError::new_err(
            "objective must be a DesignProblem or a callable f(x) -> float",
        ));
    };
    let bounds = match (bounds, default_bounds) {
        (Some(b), _) => {
            let (lower, upper): (Bound<'_, PyAny>, Bound<'_, PyAny>) =
                b.extract().map_err(|_| {
                    argument_error("bounds must be a pair (lower, upper) of 1-D arrays")
                })?;
            let lower = vector(&lower, "bounds[0] (lower)", None)?;
            let upper = vector(&upper, "bounds[1] (upper)", Some(lower.len()))?;
            Bounds::new(lower, upper).map_err(control_error)?
        }
        (None, Some(b)) => b,
        (None, None) => {
            return Err(argument_error(
                "bounds are required with a callable objective: bounds=(lower, upper)",
            ));
        }
    };
    Ok(Run {
        objective,
        bounds,
        error: Mutex::new(None),
    })
}

/// What reports progress: nothing, a tqdm bar, or the caller's callable.
enum Progress {
    Silent,
    Bar(Py<PyAny>),
    Callback(Py<PyAny>),
}

impl Progress {
    /// `progress=None`: a tqdm bar if tqdm is installed, else silent; `False`: silent;
    /// `True`: tqdm (required); a callable: called with a dict per generation.
    fn new(
        py: Python<'_>,
        progress: Option<&Bound<'_, PyAny>>,
        total: Option<usize>,
        what: &str,
    ) -> PyResult<Self> {
        let want_bar = match progress {
            None => None,
            Some(p) if p.is_callable() => return Ok(Progress::Callback(p.clone().unbind())),
            Some(p) => Some(p.is_truthy()?),
        };
        if want_bar == Some(false) {
            return Ok(Progress::Silent);
        }
        match py.import("tqdm") {
            Ok(tqdm) => {
                let kwargs = PyDict::new(py);
                kwargs.set_item("total", total)?;
                kwargs.set_item("desc", what)?;
                kwargs.set_item("unit", "gen")?;
                Ok(Progress::Bar(
                    tqdm.call_method("tqdm", (), Some(&kwargs))?.unbind(),
                ))
            }
            Err(e) if want_bar == Some(true) => Err(e),
            Err(_) => Ok(Progress::Silent),
        }
    }

    fn report(&self, run: &Run, stats: &GenerationStats) -> ControlFlow<()> {
        if run.failed() {
            return ControlFlow::Break(());
        }
        match self {
            Progress::Silent => ControlFlow::Continue(()),
            Progress::Bar(bar) => Python::attach(|py| {
                let bar = bar.bind(py);
                let _ = bar.call_method1("update", (1,));
                let kwargs = PyDict::new(py);
                let _ = kwargs.set_item("best", format!("{:.6e}", stats.best));
                let _ = bar.call_method("set_postfix", (), Some(&kwargs));
                ControlFlow::Continue(())
            }),
            Progress::Callback(f) => Python::attach(|py| {
                let stop = stats_dict(py, stats)
                    .and_then(|d| f.bind(py).call1((d,)))
                    .and_then(|r| r.is_truthy());
                match stop {
                    Ok(true) => ControlFlow::Break(()),
                    Ok(false) => ControlFlow::Continue(()),
                    Err(e) => {
                        if let Ok(mut slot) = run.error.lock()
                            && slot.is_none()
                        {
                            *slot = Some(e);
                        }
                        ControlFlow::Break(())
                    }
                }
            }),
        }
    }

    fn close(&self, py: Python<'_>) {
        if let Progress::Bar(bar) = self {
            let _ = bar.bind(py).call_method0("close");
        }
    }
}

fn stats_dict<'py>(py: Python<'py>, s: &GenerationStats) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("generation", s.generation)?;
    d.set_item("best", s.best)?;
    d.set_item("mean", s.mean)?;
    d.set_item("evaluations", s.evaluations)?;
    Ok(d)
}

fn stop_text(stop: StopReason) -> &'static str {
    match stop {
        StopReason::MaxGenerations => "max_generations",
        StopReason::Stalled => "stalled",
        StopReason::MeshTolerance => "mesh_tolerance",
        StopReason::MaxEvaluations => "max_evaluations",
        StopReason::Cancelled => "cancelled",
    }
}

/// The result of an optimizer, as ``scipy.optimize.OptimizeResult`` names things where
/// it can.
#[pyclass(name = "OptimizeResult", module = "standstill._core", frozen)]
pub struct PyOptimizeResult {
    x: Vec<f64>,
    fun: f64,
    nfev: usize,
    history: Vec<GenerationStats>,
    stop: &'static str,
}

impl From<OptimResult> for PyOptimizeResult {
    fn from(r: OptimResult) -> Self {
        Self {
            x: r.x,
            fun: r.f,
            nfev: r.evaluations,
            history: r.history,
            stop: stop_text(r.stop),
        }
    }
}

#[pymethods]
impl PyOptimizeResult {
    /// The best point found.
    #[getter]
    fn x<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec_to_py(py, self.x.clone())
    }

    /// Its objective value.
    #[getter]
    fn fun(&self) -> f64 {
        self.fun
    }

    /// Objective evaluations.
    #[getter]
    fn nfev(&self) -> usize {
        self.nfev
    }

    /// Why it stopped: ``"max_generations"``, ``"stalled"``, ``"mesh_tolerance"``,
    /// ``"max_evaluations"`` or ``"cancelled"``.
    #[getter]
    fn stop(&self) -> &'static str {
        self.stop
    }

    /// One entry per generation (iteration): a dict of arrays ``generation``, ``best``
    /// (best value so far: the fitness curve), ``mean``, ``evaluations``.
    #[getter]
    fn history<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let column =
            |f: fn(&GenerationStats) -> f64| -> Vec<f64> { self.history.iter().map(f).collect() };
        d.set_item("generation", vec_to_py(py, column(|s| s.generation as f64)))?;
        d.set_item("best", vec_to_py(py, column(|s| s.best)))?;
        d.set_item("mean", vec_to_py(py, column(|s| s.mean)))?;
        d.set_item(
            "evaluations",
            vec_to_py(py, column(|s| s.evaluations as f64)),
        )?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        format!(
            "OptimizeResult(fun={}, nfev={}, stop={:?})",
            self.fun, self.nfev, self.stop
        )
    }
}

/// Minimizes ``objective`` by the real-coded genetic algorithm (seeded, reproducible).
///
/// Parameters
/// ----------
/// objective : DesignProblem or callable
///     A design problem (evaluated in parallel in Rust) or ``f(x: ndarray) -> float``
///     (called with the GIL, one at a time). NaN counts as infinitely bad; an exception
///     stops the run and is re-raised.
/// bounds : tuple of array_like, optional
///     ``(lower, upper)``; required for a callable, the problem's box by default.
/// settings : dict, optional
///     Overrides of the GA settings (see :func:`ga_settings`).
/// progress : bool or callable, optional
///     ``None``: a tqdm bar when tqdm is installed, silent otherwise; ``False``: silent;
///     ``True``: tqdm; a callable: called with a dict per generation (``generation``,
///     ``best``, ``mean``, ``evaluations``), returning ``True`` stops the run.
///
/// Returns
/// -------
/// OptimizeResult
#[pyfunction]
#[pyo3(signature = (objective, bounds=None, settings=None, progress=None))]
pub fn ga(
    py: Python<'_>,
    objective: &Bound<'_, PyAny>,
    bounds: Option<&Bound<'_, PyAny>>,
    settings: Option<&Bound<'_, PyDict>>,
    progress: Option<&Bound<'_, PyAny>>,
) -> PyResult<PyOptimizeResult> {
    let run = run_for(objective, bounds)?;
    let settings = overlay(GaSettings::default(), settings, "settings")?;
    let progress = Progress::new(py, progress, Some(settings.generations), "GA")?;
    let result = run.drive(py, &progress, |mut report| {
        let f = |x: &[f64]| run.value(x);
        standstill_control::optimize::genetic_algorithm(&f, &run.bounds, &settings, &mut report)
    })?;
    Ok(result.into())
}

/// Minimizes ``objective`` by pattern search (compass polling) from ``x0``.
///
/// Parameters
/// ----------
/// objective : DesignProblem or callable
///     As :func:`ga`.
/// x0 : array_like
///     Start point.
/// bounds : tuple of array_like, optional
///     As :func:`ga`.
/// settings : dict, optional
///     Overrides of the pattern-search settings (see :func:`pattern_settings`).
/// progress : bool or callable, optional
///     As :func:`ga`, once per poll iteration.
///
/// Returns
/// -------
/// OptimizeResult
#[pyfunction]
#[pyo3(signature = (objective, x0, bounds=None, settings=None, progress=None))]
pub fn pattern_search(
    py: Python<'_>,
    objective: &Bound<'_, PyAny>,
    x0: &Bound<'_, PyAny>,
    bounds: Option<&Bound<'_, PyAny>>,
    settings: Option<&Bound<'_, PyDict>>,
    progress: Option<&Bound<'_, PyAny>>,
) -> PyResult<PyOptimizeResult> {
    let run = run_for(objective, bounds)?;
    let x0 = vector(x0, "x0", Some(run.bounds.dim()))?;
    let settings = overlay(PatternSettings::default(), settings, "settings")?;
    let progress = Progress::new(py, progress, None, "pattern search")?;
    let result = run.drive(py, &progress, |mut report| {
        let f = |x: &[f64]| run.value(x);
        standstill_control::optimize::pattern_search(
            &f,
            &run.bounds,
            &x0,
            None,
            &settings,
            &mut report,
        )
    })?;
    Ok(result.into())
}

/// The paper's method: :func:`ga`, then :func:`pattern_search` from its best.
///
/// Parameters
/// ----------
/// objective : DesignProblem or callable
/// bounds : tuple of array_like, optional
/// ga_settings : dict, optional
/// pattern_settings : dict, optional
/// progress : bool or callable, optional
///     As :func:`ga`; sees the GA's generations, then the pattern search's iterations.
///
/// Returns
/// -------
/// tuple of OptimizeResult
///     ``(ga_result, pattern_result)``; the final answer is ``pattern_result``.
#[pyfunction]
#[pyo3(signature = (objective, bounds=None, ga_settings=None, pattern_settings=None, progress=None))]
pub fn hybrid(
    py: Python<'_>,
    objective: &Bound<'_, PyAny>,
    bounds: Option<&Bound<'_, PyAny>>,
    ga_settings: Option<&Bound<'_, PyDict>>,
    pattern_settings: Option<&Bound<'_, PyDict>>,
    progress: Option<&Bound<'_, PyAny>>,
) -> PyResult<(PyOptimizeResult, PyOptimizeResult)> {
    let run = run_for(objective, bounds)?;
    let ga = overlay(GaSettings::default(), ga_settings, "ga_settings")?;
    let pattern = overlay(
        PatternSettings::default(),
        pattern_settings,
        "pattern_settings",
    )?;
    let progress = Progress::new(py, progress, None, "GA + pattern search")?;
    let result = run.drive(py, &progress, |mut report| {
        let f = |x: &[f64]| run.value(x);
        standstill_control::optimize::hybrid(&f, &run.bounds, &ga, &pattern, &mut report)
    })?;
    Ok((result.ga.into(), result.pattern.into()))
}

/// The default settings of :func:`ga`, as a dict to modify and pass back.
///
/// Returns
/// -------
/// dict
#[pyfunction]
pub fn ga_settings(py: Python<'_>) -> PyResult<Bound<'_, PyAny>> {
    to_dict(py, &GaSettings::default())
}

/// The default settings of :func:`pattern_search`, as a dict.
///
/// Returns
/// -------
/// dict
#[pyfunction]
pub fn pattern_settings(py: Python<'_>) -> PyResult<Bound<'_, PyAny>> {
    to_dict(py, &PatternSettings::default())
}

/// Runs the paper's claims 1-4 on our models and returns one dict per compared figure.
///
/// Each record has ``claim`` (1-4), ``plant``, ``quantity`` (with its unit and the
/// criterion), ``paper`` (the paper's figure), ``ours`` (``None`` where the project does
/// not model it), ``holds`` (``None`` where it cannot be judged) and ``note``. The GIL
/// is released while it runs.
///
/// Parameters
/// ----------
/// quick : bool
///     Tiny optimizers (population 8, 3 generations) and coarse recovery searches: the
///     paper's own designs are simulated exactly as in the full run, only the column of
///     our own optimized designs is weaker. ``False`` runs the paper-sized GAs (minutes).
///
/// Returns
/// -------
/// list of dict
#[pyfunction]
#[pyo3(signature = (quick=true))]
pub fn paper_claims(py: Python<'_>, quick: bool) -> PyResult<Bound<'_, PyAny>> {
    let settings = if quick {
        ClaimsSettings::reduced()
    } else {
        ClaimsSettings::full()
    };
    let records = py
        .detach(|| standstill_paper::paper_claims(&settings))
        .map_err(control_error)?;
    let json = serde_json::to_value(&records).map_err(|e| value_error(e.to_string()))?;
    json_to_py(py, &json)
}
