//! The closed-loop simulator with actuator limits, its metrics, and `max_recoverable`.

use nalgebra::{DMatrix, SMatrix, SVector};
use numpy::IntoPyArray;
use numpy::ndarray::Array2;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use standstill_control::recovery::{
    Disturbance, Outcome, RecoveryCriteria, RecoverySearch, RecoveryStatus, SimResult,
};
use standstill_control::simulation::{
    ActuatorKind, FeedbackTiming, MechanismLimits, SensorModel, SimSettings, StateFeedback,
    Termination,
};

use crate::convert::{expect_shape, json_to_py, matrix, positive_scalar, vec_to_py, vector};
use crate::errors::{argument_error, control_error};
use crate::models::{PyModel, PyTrajectory};
use crate::plant::{Plant, pad, with_plant};
use crate::settings::overlay;

/// Everything about a run but the plant and `x0`, owned, to run without the GIL.
#[derive(Debug, Clone)]
pub(crate) struct LoopArgs {
    gain: DMatrix<f64>,
    period_s: Option<f64>,
    duration_s: f64,
    internal_step_s: f64,
    output_period_s: Option<f64>,
    input_limit: Option<f64>,
    noise_std: Option<Vec<f64>>,
    noise_seed: u64,
    delay_ticks: usize,
    limits: MechanismLimits,
    pub(crate) recovery: RecoveryCriteria,
    motor: bool,
}

impl LoopArgs {
    pub(crate) fn feedback<const NX: usize, const NU: usize>(&self) -> StateFeedback<NX, NU> {
        StateFeedback {
            gain: SMatrix::from_fn(|i, j| self.gain[(i, j)]),
            timing: match self.period_s {
                Some(period_s) => FeedbackTiming::Discrete { period_s },
                None => FeedbackTiming::Continuous,
            },
        }
    }

    pub(crate) fn settings<const NX: usize>(&self) -> SimSettings<NX> {
        SimSettings {
            duration_s: self.duration_s,
            internal_step_s: self.internal_step_s,
            output_period_s: self.output_period_s,
            input_limit: self.input_limit,
            actuator: if self.motor {
                ActuatorKind::MotorVoltage
            } else {
                ActuatorKind::Torque
            },
            sensor: SensorModel {
                noise_std: self.noise_std.as_deref().map(pad::<NX>),
                noise_seed: self.noise_seed,
                delay_ticks: self.delay_ticks,
            },
            limits: self.limits,
        }
    }
}

/// Checks the arguments shared by `closed_loop` and `max_recoverable`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn loop_args(
    model: &PyModel,
    k: &Bound<'_, PyAny>,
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
) -> PyResult<LoopArgs> {
    if matches!(model.plant, Plant::Linear(_)) {
        return Err(argument_error(
            "the closed-loop simulator needs a bicycle model (its metrics read roll, \
             pendulum and torque); simulate a linear model with Model.simulate(K=...)",
        ));
    }
    let gain = matrix(k, "K")?;
    expect_shape(&gain, "K", model.nu, model.nx)?;
    if let Some(dt) = dt {
        positive_scalar(dt, "dt")?;
    }
    if let Some(limit) = input_limit {
        positive_scalar(limit, "input_limit")?;
    }
    let noise_std = noise_std
        .map(|n| vector(n, "noise_std", Some(model.nx)))
        .transpose()?;
    if let Some(std) = &noise_std
        && std.iter().any(|v| *v < 0.0)
    {
        return Err(argument_error("noise_std must be >= 0 in every entry"));
    }
    let degrees = |v: Option<f64>, what: &str| -> PyResult<Option<f64>> {
        v.map(|d| positive_scalar(d, what).map(f64::to_radians))
            .transpose()
    };
    Ok(LoopArgs {
        gain,
        period_s: dt,
        duration_s: positive_scalar(duration, "duration")?,
        internal_step_s: positive_scalar(internal_step, "internal_step")?,
        output_period_s: output_period
            .map(|p| positive_scalar(p, "output_period"))
            .transpose()?,
        input_limit,
        noise_std,
        noise_seed,
        delay_ticks,
        limits: MechanismLimits {
            max_roll_rad: degrees(max_roll_deg, "max_roll_deg")?,
            max_pendulum_angle_rad: degrees(max_pendulum_angle_deg, "max_pendulum_angle_deg")?,
        },
        recovery: overlay(RecoveryCriteria::default(), recovery, "recovery")?,
        motor: model.motor,
    })
}

/// A run, converted to plain owned data (the trajectory in `(n, N)` layout).
pub(crate) struct RunData {
    t: Vec<f64>,
    x: Array2<f64>,
    u: Array2<f64>,
    metrics: serde_json::Value,
    outcome: Outcome,
    termination: Termination,
}

pub(crate) fn run_data<const NX: usize, const NU: usize>(run: &SimResult<NX, NU>) -> RunData {
    let traj = &run.trajectory;
    let n = traj.len();
    RunData {
        t: traj.t_s.clone(),
        x: Array2::from_shape_fn((NX, n), |(i, k)| traj.x[k][i]),
        u: Array2::from_shape_fn((NU, n), |(i, k)| traj.u[k][i]),
        metrics: serde_json::to_value(run.metrics).unwrap_or(serde_json::Value::Null),
        outcome: run.outcome,
        termination: run.termination,
    }
}

pub(crate) fn outcome_text(outcome: &Outcome) -> (&'static str, Option<f64>) {
    match outcome {
        Outcome::Recovered => ("recovered", None),
        Outcome::Fell { t_s } => ("fell", Some(*t_s)),
        Outcome::NotSettled => ("not_settled", None),
        Outcome::Diverged { t_s } => ("diverged", Some(*t_s)),
    }
}

/// The name of a search's end, as `max_recoverable` returns it.
pub(crate) fn status_text(status: RecoveryStatus) -> &'static str {
    match status {
        RecoveryStatus::Converged => "converged",
        RecoveryStatus::RecoversAtMax => "recovers_at_max",
        RecoveryStatus::NoneRecovers => "none_recovers",
        RecoveryStatus::SimulationCap => "simulation_cap",
    }
}

fn termination_text(termination: &Termination) -> &'static str {
    match termination {
        Termination::Completed => "completed",
        Termination::RollLimit { .. } => "roll_limit",
        Termination::PendulumLimit { .. } => "pendulum_limit",
        Termination::NonFinite { .. } => "non_finite",
    }
}

/// The result of :func:`closed_loop`: the trajectory, its metrics and the verdict.
#[pyclass(name = "ClosedLoopResult", module = "standstill._core", frozen)]
pub struct PyClosedLoop {
    trajectory: Py<PyTrajectory>,
    metrics: Py<PyDict>,
    outcome: &'static str,
    outcome_time_s: Option<f64>,
    termination: &'static str,
}

impl PyClosedLoop {
    pub(crate) fn from_data(py: Python<'_>, model: &PyModel, data: RunData) -> PyResult<Self> {
        let trajectory = PyTrajectory {
            t: vec_to_py(py, data.t).unbind(),
            x: data.x.into_pyarray(py).unbind(),
            u: data.u.into_pyarray(py).unbind(),
            state_names: model.state_names.clone(),
            input_names: model.input_names.clone(),
            stats: None,
        };
        let metrics = json_to_py(py, &data.metrics)?.cast_into::<PyDict>()?;
        let (outcome, outcome_time_s) = outcome_text(&data.outcome);
        Ok(Self {
            trajectory: Py::new(py, trajectory)?,
            metrics: metrics.unbind(),
            outcome,
            outcome_time_s,
            termination: termination_text(&data.termination),
        })
    }
}

#[pymethods]
impl PyClosedLoop {
    /// The recorded run (true plant states and the saturated commands).
    #[getter]
    fn trajectory(&self, py: Python<'_>) -> Py<PyTrajectory> {
        self.trajectory.clone_ref(py)
    }

    /// Shortcut for ``trajectory.t``.
    #[getter]
    fn t(&self, py: Python<'_>) -> Py<PyAny> {
        self.trajectory.get().t.clone_ref(py).into_any()
    }

    /// Shortcut for ``trajectory.x``.
    #[getter]
    fn x(&self, py: Python<'_>) -> Py<PyAny> {
        self.trajectory.get().x.clone_ref(py).into_any()
    }

    /// Shortcut for ``trajectory.u``.
    #[getter]
    fn u(&self, py: Python<'_>) -> Py<PyAny> {
        self.trajectory.get().u.clone_ref(py).into_any()
    }

    /// Metrics in SI units: ``peak_roll_rad``, ``overshoot_rad``, ``settling_time_s``
    /// (``None`` if not settled), ``peak_pendulum_angle_rad``,
    /// ``peak_pendulum_rate_rad_s``, ``peak_torque_nm``, ``peak_voltage_v`` (motor
    /// models), ``energy_j``, ``cost_area`` and ``cost_dlqr`` (the paper's two costs),
    /// ``final_time_s``.
    #[getter]
    fn metrics(&self, py: Python<'_>) -> Py<PyDict> {
        self.metrics.clone_ref(py)
    }

    /// Whether the run stayed within the limits and converged to upright.
    #[getter]
    fn recovered(&self) -> bool {
        self.outcome == "recovered"
    }

    /// ``"recovered"``, ``"fell"``, ``"not_settled"`` or ``"diverged"``.
    #[getter]
    fn outcome(&self) -> &'static str {
        self.outcome
    }

    /// When the bicycle fell or the run diverged, s; else ``None``.
    #[getter]
    fn outcome_time_s(&self) -> Option<f64> {
        self.outcome_time_s
    }

    /// Why the run ended: ``"completed"``, ``"roll_limit"``, ``"pendulum_limit"`` or
    /// ``"non_finite"``.
    #[getter]
    fn termination(&self) -> &'static str {
        self.termination
    }

    fn __repr__(&self) -> String {
        format!(
            "ClosedLoopResult(outcome={:?}, termination={:?})",
            self.outcome, self.termination
        )
    }
}

/// Simulates a bicycle under the state feedback ``u = sat(-K x)``.
///
/// The nonlinear plant is integrated by RK4 at ``internal_step``; the law is evaluated
/// continuously (every internal step, ``dt=None``) or by a digital controller every
/// ``dt`` seconds with zero-order hold; the command saturates at ``+-input_limit`` (N m
/// for a torque model, V for a motor model). Sensor noise (seeded Gaussian) and a delay
/// of whole controller ticks are optional. The run ends early when the bicycle falls
/// (|roll| > ``max_roll_deg``). The GIL is released while it runs.
///
/// Parameters
/// ----------
/// model : Model
///     A bicycle from :func:`model`.
/// K : array_like, shape (nu, nx)
///     The gain.
/// x0 : array_like, shape (nx,)
///     Initial state.
/// dt : float, optional
///     Controller period, s (a multiple of ``internal_step``); continuous if omitted.
/// duration : float
///     Horizon, s.
/// internal_step : float
///     RK4 step, s.
/// output_period : float, optional
///     Spacing of the recorded samples, s; default ``dt`` (or ``internal_step``).
/// input_limit : float, optional
///     Saturation of the command; none if omitted.
/// noise_std : array_like, shape (nx,), optional
///     Standard deviation of the measurement noise of each state.
/// noise_seed : int
///     Seed of the noise.
/// delay_ticks : int
///     Measurement delay in controller ticks.
/// max_roll_deg : float or None
///     Fallen beyond this roll, deg (45 by default; ``None`` for no limit).
/// max_pendulum_angle_deg : float, optional
///     Pendulum stop, deg.
/// recovery : dict, optional
///     Overrides of ``final_window_s``, ``roll_tolerance_rad``,
///     ``roll_rate_tolerance_rad_s`` (defaults 1 s, 0.5 deg, 2 deg/s).
///
/// Returns
/// -------
/// ClosedLoopResult
#[pyfunction]
#[pyo3(signature = (model, K, x0, dt=None, duration=5.0, internal_step=1e-3, output_period=None,
    input_limit=None, noise_std=None, noise_seed=0, delay_ticks=0, max_roll_deg=Some(45.0),
    max_pendulum_angle_deg=None, recovery=None))]
#[allow(non_snake_case, clippy::too_many_arguments)]
pub fn closed_loop(
    py: Python<'_>,
    model: &PyModel,
    K: &Bound<'_, PyAny>,
    x0: &Bound<'_, PyAny>,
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
) -> PyResult<PyClosedLoop> {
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
    let x0 = vector(x0, "x0", Some(model.nx))?;
    let plant = &model.plant;
    let data = py
        .detach(|| {
            with_plant!(plant, |m, NX, NU| {
                let x0: SVector<f64, NX> = pad(&x0);
                standstill_control::recovery::simulate_judged(
                    m,
                    &args.feedback::<NX, NU>(),
                    &x0,
                    &args.settings::<NX>(),
                    &args.recovery,
                )
                .map(|run| run_data(&run))
            })
        })
        .map_err(control_error)?;
    PyClosedLoop::from_data(py, model, data)
}

/// The largest initial roll rate (or roll) from which the closed loop recovers.
///
/// Brackets by doubling or halving from ``search["initial_guess"]``, then bisects, each
/// probe a full nonlinear :func:`closed_loop` run judged by the recovery criteria. The
/// GIL is released while it runs.
///
/// Parameters
/// ----------
/// model : Model
/// K : array_like, shape (nu, nx)
/// direction : {"roll_rate", "roll"}
///     Which initial state grows (rad/s or rad).
/// base : array_like, shape (nx,), optional
///     The state the disturbance is added to; zero by default.
/// dt, duration, internal_step, output_period, input_limit, noise_std, noise_seed,
/// delay_ticks, max_roll_deg, max_pendulum_angle_deg, recovery
///     As :func:`closed_loop`.
/// search : dict, optional
///     Overrides of ``initial_guess``, ``max_magnitude``, ``min_magnitude``,
///     ``tolerance`` (rad or rad/s) and ``max_simulations``.
/// criterion : {"settled", "converges"}
///     What "recovered" means. ``"settled"`` (the default, the paper's sense): upright
///     within ``recovery``'s tolerances over the final window of ``duration``.
///     ``"converges"``: inside the limits, and the last state inside the certified
///     invariant ellipsoid of the linear loop (the model linearized at upright,
///     sampled at ``dt`` or, for a continuous gain, at ``internal_step``), after a
///     horizon of ``duration`` or the slowest pole's thousandfold decay time if longer.
///     It needs ``input_limit``.
///
/// Returns
/// -------
/// dict
///     ``recovered`` (the largest magnitude that recovered), ``failed`` (the smallest
///     above it that failed, or ``None``), ``status`` (``"converged"``,
///     ``"recovers_at_max"``, ``"none_recovers"``, ``"simulation_cap"``),
///     ``simulations``, ``criterion`` and ``horizon`` (s, the duration each run had).
#[pyfunction]
#[pyo3(signature = (model, K, direction="roll_rate", base=None, dt=None, duration=5.0,
    internal_step=1e-3, output_period=None, input_limit=None, noise_std=None, noise_seed=0,
    delay_ticks=0, max_roll_deg=Some(45.0), max_pendulum_angle_deg=None, recovery=None,
    search=None, criterion="settled"))]
#[allow(non_snake_case, clippy::too_many_arguments)]
pub fn max_recoverable<'py>(
    py: Python<'py>,
    model: &PyModel,
    K: &Bound<'py, PyAny>,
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
    criterion: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let converges = match criterion {
        "settled" => false,
        "converges" => true,
        other => {
            return Err(argument_error(format!(
                "criterion must be \"settled\" or \"converges\", got {other:?}"
            )));
        }
    };
    if converges && input_limit.is_none() {
        return Err(argument_error(
            "criterion=\"converges\" needs input_limit: the certified region is the one of the saturated loop",
        ));
    }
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
    let (direction, base) = search_args(model, direction, base)?;
    let search = overlay(RecoverySearch::default(), search, "search")?;
    let plant = &model.plant;
    let (limit, horizon) = py
        .detach(|| {
            with_plant!(plant, |m, NX, NU| {
                let settings = args.settings::<NX>();
                if converges {
                    let criterion = convergence_criterion::<_, NX, NU>(m, &args)?;
                    let horizon = criterion.horizon_s(settings.duration_s);
                    standstill_control::recovery::max_recoverable_converging(
                        m,
                        &args.feedback::<NX, NU>(),
                        &pad::<NX>(&base),
                        direction,
                        &settings,
                        &criterion,
                        &search,
                    )
                    .map(|limit| (limit, horizon))
                } else {
                    standstill_control::recovery::max_recoverable(
                        m,
                        &args.feedback::<NX, NU>(),
                        &pad::<NX>(&base),
                        direction,
                        &settings,
                        &args.recovery,
                        &search,
                    )
                    .map(|limit| (limit, settings.duration_s))
                }
            })
        })
        .map_err(control_error)?;
    let dict = PyDict::new(py);
    dict.set_item("criterion", criterion)?;
    dict.set_item("horizon", horizon)?;
    dict.set_item("recovered", limit.recovered)?;
    dict.set_item("failed", limit.failed)?;
    dict.set_item("status", status_text(limit.status))?;
    dict.set_item("simulations", limit.simulations)?;
    Ok(dict)
}

/// The "converges" criterion of the loop `args` describes on `model`: linearized at
/// upright, sampled at the gain's period (or the internal step for a continuous gain).
fn convergence_criterion<M, const NX: usize, const NU: usize>(
    model: &M,
    args: &LoopArgs,
) -> Result<standstill_control::recovery::ConvergenceCriterion, standstill_control::ControlError>
where
    M: standstill_dynamics::Model<NX, NU>,
{
    let (a, b) = standstill_dynamics::linearize(model, &SVector::zeros(), &SVector::zeros());
    let a = DMatrix::from_fn(NX, NX, |i, j| a[(i, j)]);
    let b = DMatrix::from_fn(NX, NU, |i, j| b[(i, j)]);
    let period = args.period_s.unwrap_or(args.internal_step_s);
    let (a_d, b_d) = standstill_dynamics::c2d(&a, &b, period)?;
    let limit = args.input_limit.unwrap_or(f64::INFINITY);
    standstill_control::recovery::ConvergenceCriterion::for_linear_loop(
        &a_d,
        &b_d,
        &args.gain,
        &vec![limit; NU],
        period,
    )
}

/// The disturbance direction (`"roll_rate"` or `"roll"`) and the base state (zero when
/// omitted) of a recovery search, checked.
pub(crate) fn search_args(
    model: &PyModel,
    direction: &str,
    base: Option<&Bound<'_, PyAny>>,
) -> PyResult<(Disturbance, Vec<f64>)> {
    let direction = match direction {
        "roll_rate" => Disturbance::RollRate,
        "roll" => Disturbance::Roll,
        other => {
            return Err(argument_error(format!(
                "direction must be \"roll_rate\" or \"roll\", got {other:?}"
            )));
        }
    };
    let base = match base {
        Some(b) => vector(b, "base", Some(model.nx))?,
        None => vec![0.0; model.nx],
    };
    Ok((direction, base))
}
