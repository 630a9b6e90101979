//! The Python classes `Model` and `Trajectory`, and the functions that make models.

use nalgebra::{DMatrix, SMatrix};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyImportError, PyNotImplementedError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};
use standstill_dynamics::{
    BikeParams, LateralBike, Model, Preset, VerticalBike, WithMotor, builtin_preset, preset_names,
};

use crate::convert::{
    MatrixPair, finite_scalar, json_to_py, matrix, matrix_to_py, positive_scalar, real_array,
    shape_text, vec_to_py, vector,
};
use crate::errors::{SolverError, argument_error, dimension_error, dynamics_error, value_error};
use crate::plant::{LINEAR_MAX_INPUTS, LINEAR_MAX_STATES, PaddedLinear, Plant, pad, with_plant};
use crate::simulate::{self, CallableFailure, Failure, Feedforward, Method, Request};

/// Most samples one simulation may return (memory guard: 8 bytes x states x samples).
const MAX_SAMPLES: usize = 50_000_000;

/// A continuous-time model `x' = f(x, u)`: one of the paper's bicycles or a linear model.
///
/// Made by :func:`model` (a bicycle from a preset) or :func:`linear_model`. States and
/// inputs are 1-D float64 arrays in the order of :attr:`state_names` and
/// :attr:`input_names`.
#[pyclass(name = "Model", module = "standstill._core", frozen)]
pub struct PyModel {
    pub(crate) plant: Plant,
    pub(crate) nx: usize,
    pub(crate) nu: usize,
    pub(crate) name: String,
    pub(crate) preset: Option<Preset>,
    pub(crate) motor: bool,
    pub(crate) state_names: Vec<String>,
    pub(crate) input_names: Vec<String>,
}

impl PyModel {
    /// The bicycle of `preset`, with the motor or not.
    pub(crate) fn from_preset(preset: Preset, motor: bool) -> Self {
        let plant = match (preset.bike, motor) {
            (BikeParams::Lateral(p), false) => Plant::Lateral(LateralBike::new(p)),
            (BikeParams::Vertical(p), false) => Plant::Vertical(VerticalBike::new(p)),
            (BikeParams::Lateral(p), true) => {
                Plant::LateralMotor(WithMotor::new(LateralBike::new(p), preset.motor))
            }
            (BikeParams::Vertical(p), true) => {
                Plant::VerticalMotor(WithMotor::new(VerticalBike::new(p), preset.motor))
            }
        };
        let (nx, nu, state_names, input_names) = with_plant!(&plant, |m, NX, NU| {
            (
                NX,
                NU,
                m.state_names().iter().map(|s| (*s).to_owned()).collect(),
                m.input_names().iter().map(|s| (*s).to_owned()).collect(),
            )
        });
        Self {
            plant,
            nx,
            nu,
            name: preset.name.clone(),
            preset: Some(preset),
            motor,
            state_names,
            input_names,
        }
    }

    /// A state argument: `nx` finite entries.
    fn state_arg(&self, x: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<f64>> {
        vector(x, name, Some(self.nx))
    }

    /// An input argument: `nu` finite entries, zeros when `None`.
    fn input_arg(&self, u: Option<&Bound<'_, PyAny>>, name: &str) -> PyResult<Vec<f64>> {
        match u {
            Some(u) => vector(u, name, Some(self.nu)),
            None => Ok(vec![0.0; self.nu]),
        }
    }

    /// `(A, B)` at `(x, u)` as nalgebra matrices of the real size.
    pub(crate) fn jacobians_at(&self, x: &[f64], u: &[f64]) -> (DMatrix<f64>, DMatrix<f64>) {
        let (nx, nu) = (self.nx, self.nu);
        with_plant!(&self.plant, |m, NX, NU| {
            let (a, b): (SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>) =
                m.jacobians(&pad::<NX>(x), &pad::<NU>(u));
            (
                DMatrix::from_fn(nx, nx, |i, j| a[(i, j)]),
                DMatrix::from_fn(nx, nu, |i, j| b[(i, j)]),
            )
        })
    }
}

/// Parses `method`.
pub(crate) fn parse_method(method: &str) -> PyResult<Method> {
    match method {
        "rk4" => Ok(Method::Rk4),
        "dopri5" => Ok(Method::Dopri5),
        other => Err(argument_error(format!(
            "method must be \"rk4\" or \"dopri5\", got {other:?}"
        ))),
    }
}

/// Samples on the grid `0, dt, ..., t_final` (the last at or just below `t_final`).
pub(crate) fn sample_count(t_final: f64, dt: f64) -> PyResult<usize> {
    let t_final = finite_scalar(t_final, "t_final")?;
    if t_final < 0.0 {
        return Err(argument_error(format!(
            "t_final must be >= 0, got {t_final}"
        )));
    }
    let dt = positive_scalar(dt, "dt")?;
    // A relative tolerance so that t_final = 10, dt = 0.001 gives 10001 samples.
    let steps = (t_final / dt * (1.0 + 1e-12)).floor();
    if steps.is_nan() || steps + 1.0 > MAX_SAMPLES as f64 {
        return Err(argument_error(format!(
            "t_final / dt = {} steps is more than the limit of {MAX_SAMPLES} samples",
            t_final / dt
        )));
    }
    Ok(steps as usize + 1)
}

#[pymethods]
impl PyModel {
    /// Number of states.
    #[getter]
    fn nx(&self) -> usize {
        self.nx
    }

    /// Number of inputs.
    #[getter]
    fn nu(&self) -> usize {
        self.nu
    }

    /// The preset's name, or ``"linear"``.
    #[getter]
    fn name(&self) -> &str {
        &self.name
    }

    /// Whether the model includes the DC motor (state ``motor_torque``, input ``voltage``).
    #[getter]
    fn motor(&self) -> bool {
        self.motor
    }

    /// Whether this is a linear model made by :func:`linear_model`.
    #[getter]
    fn is_linear(&self) -> bool {
        matches!(self.plant, Plant::Linear(_))
    }

    /// Names of the states, in order.
    #[getter]
    fn state_names(&self) -> Vec<String> {
        self.state_names.clone()
    }

    /// Names of the inputs, in order.
    #[getter]
    fn input_names(&self) -> Vec<String> {
        self.input_names.clone()
    }

    /// The physical parameters as a flat dict (units in the keys): the bicycle's, and
    /// the motor's when the model includes it. Empty for a linear model.
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let dict = PyDict::new(py);
        let Some(preset) = &self.preset else {
            return Ok(dict);
        };
        let bike = match &preset.bike {
            BikeParams::Lateral(p) => serde_json::to_value(p),
            BikeParams::Vertical(p) => serde_json::to_value(p),
        };
        let mut parts = vec![bike];
        if self.motor {
            parts.push(serde_json::to_value(preset.motor));
        }
        for part in parts {
            let part = part.map_err(|e| value_error(e.to_string()))?;
            if let serde_json::Value::Object(map) = part {
                for (key, value) in &map {
                    dict.set_item(key, json_to_py(py, value)?)?;
                }
            }
        }
        Ok(dict)
    }

    /// The whole preset (bicycle, motor, design and DLQR studies, assumed fields) as
    /// nested dicts, or ``None`` for a linear model.
    #[getter]
    fn preset<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        match &self.preset {
            Some(preset) => {
                let value = serde_json::to_value(preset).map_err(|e| value_error(e.to_string()))?;
                json_to_py(py, &value)
            }
            None => Ok(py.None().into_bound(py)),
        }
    }

    /// Pickling: a bicycle by its preset (and motor), a linear model by ``A``, ``B`` and
    /// its names, so that a model crosses to another process (an executor's worker).
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let core = py.import("standstill._core")?;
        match (&self.preset, &self.plant) {
            (_, Plant::Linear(_)) => PyTuple::new(
                py,
                [
                    core.getattr("linear_model")?,
                    PyTuple::new(
                        py,
                        [
                            self.a_matrix(py)?.into_any(),
                            self.b_matrix(py)?.into_any(),
                            self.state_names.clone().into_pyobject(py)?.into_any(),
                            self.input_names.clone().into_pyobject(py)?.into_any(),
                        ],
                    )?
                    .into_any(),
                ],
            ),
            (Some(preset), _) => {
                let json = serde_json::to_string(preset).map_err(|e| value_error(e.to_string()))?;
                PyTuple::new(
                    py,
                    [
                        core.getattr("_model_from_preset")?,
                        (json, self.motor).into_pyobject(py)?.into_any(),
                    ],
                )
            }
            (None, _) => Err(value_error("this model cannot be pickled")),
        }
    }

    /// For a linear model, its ``A`` (nx, nx).
    #[getter(A)]
    fn a_matrix<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        match &self.plant {
            Plant::Linear(_) => Ok(matrix_to_py(py, &self.jacobians_at(&[], &[]).0)),
            _ => Err(value_error(
                "A is defined for a linear model only; use linearize() for a bicycle",
            )),
        }
    }

    /// For a linear model, its ``B`` (nx, nu).
    #[getter(B)]
    fn b_matrix<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        match &self.plant {
            Plant::Linear(_) => Ok(matrix_to_py(py, &self.jacobians_at(&[], &[]).1)),
            _ => Err(value_error(
                "B is defined for a linear model only; use linearize() for a bicycle",
            )),
        }
    }

    /// The state derivative ``f(x, u)``.
    ///
    /// Parameters
    /// ----------
    /// x : array_like, shape (nx,)
    ///     State.
    /// u : array_like, shape (nu,), optional
    ///     Input; zero when omitted.
    ///
    /// Returns
    /// -------
    /// numpy.ndarray, shape (nx,)
    #[pyo3(signature = (x, u=None))]
    fn f<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        u: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let x = self.state_arg(x, "x")?;
        let u = self.input_arg(u, "u")?;
        let nx = self.nx;
        let dx: Vec<f64> = with_plant!(&self.plant, |m, NX, NU| {
            let dx = m.f(&pad::<NX>(&x), &pad::<NU>(&u));
            dx.iter().take(nx).copied().collect()
        });
        Ok(vec_to_py(py, dx))
    }

    /// The analytic Jacobians ``(df/dx, df/du)`` at ``(x, u)``.
    ///
    /// Parameters
    /// ----------
    /// x : array_like, shape (nx,)
    ///     State.
    /// u : array_like, shape (nu,), optional
    ///     Input; zero when omitted.
    ///
    /// Returns
    /// -------
    /// A : numpy.ndarray, shape (nx, nx)
    /// B : numpy.ndarray, shape (nx, nu)
    #[pyo3(signature = (x, u=None))]
    fn jacobians<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        u: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<MatrixPair<'py>> {
        let x = self.state_arg(x, "x")?;
        let u = self.input_arg(u, "u")?;
        let (a, b) = self.jacobians_at(&x, &u);
        Ok((matrix_to_py(py, &a), matrix_to_py(py, &b)))
    }

    /// The linearization ``(A, B)`` about ``(x0, u0)``, upright and at rest by default.
    ///
    /// Parameters
    /// ----------
    /// x0 : array_like, shape (nx,), optional
    ///     Operating state; zero when omitted.
    /// u0 : array_like, shape (nu,), optional
    ///     Operating input; zero when omitted.
    ///
    /// Returns
    /// -------
    /// A : numpy.ndarray, shape (nx, nx)
    /// B : numpy.ndarray, shape (nx, nu)
    #[pyo3(signature = (x0=None, u0=None))]
    fn linearize<'py>(
        &self,
        py: Python<'py>,
        x0: Option<&Bound<'py, PyAny>>,
        u0: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<MatrixPair<'py>> {
        let x0 = match x0 {
            Some(x0) => self.state_arg(x0, "x0")?,
            None => vec![0.0; self.nx],
        };
        let u0 = self.input_arg(u0, "u0")?;
        let (a, b) = self.jacobians_at(&x0, &u0);
        Ok((matrix_to_py(py, &a), matrix_to_py(py, &b)))
    }

    /// Mechanical energy (kinetic + potential) of state ``x``, J.
    ///
    /// Parameters
    /// ----------
    /// x : array_like, shape (nx,)
    ///
    /// Returns
    /// -------
    /// float
    ///
    /// Raises
    /// ------
    /// NotImplementedError
    ///     For a linear model, which has no energy.
    fn energy(&self, x: &Bound<'_, PyAny>) -> PyResult<f64> {
        if matches!(self.plant, Plant::Linear(_)) {
            return Err(PyNotImplementedError::new_err(
                "a linear model has no mechanical energy",
            ));
        }
        let x = self.state_arg(x, "x")?;
        Ok(with_plant!(&self.plant, |m, NX, NU| m.energy(&pad::<NX>(&x))))
    }

    /// Simulates the model from ``x0`` on the grid ``t = 0, dt, ..., t_final``.
    ///
    /// The input is ``u(t) - K x``: a feed-forward ``u`` (held constant between samples)
    /// and an optional state feedback gain ``K``. With ``method="rk4"`` (fixed step
    /// ``dt``) the whole input, feedback included, is sampled at each grid time and held
    /// over the step: a discrete controller at rate ``1/dt``. With ``method="dopri5"``
    /// (adaptive, error-controlled) the feedback ``-K x`` acts continuously and the
    /// feed-forward is held between samples. The GIL is released while it runs.
    ///
    /// ``u`` may also be a Python callable ``u(t, x)`` returning the input (``nu``
    /// numbers; a number when ``nu = 1``), for a control law of one's own: with
    /// ``rk4`` it is called once per grid time and held over the step; with ``dopri5``
    /// at every stage of every step (a continuous law) and once more at each grid time
    /// for the recorded ``u``. ``x`` is a new array at each call. The GIL is held (the
    /// law is Python), and an exception the law raises stops the run and propagates.
    /// What a call costs is in BENCHMARKS.md.
    ///
    /// Parameters
    /// ----------
    /// x0 : array_like, shape (nx,)
    ///     Initial state.
    /// t_final : float
    ///     End time, s (>= 0).
    /// dt : float
    ///     Grid step, s (> 0); the RK4 step.
    /// u : array_like, shape (nu,) or (nu, N), or callable, optional
    ///     Feed-forward input: constant, or one column per grid time, or a law
    ///     ``u(t, x)``. Zero if omitted.
    /// K : array_like, shape (nu, nx), optional
    ///     State feedback gain (the law is ``u - K x``).
    /// method : {"rk4", "dopri5"}
    ///     Integrator.
    /// rtol, atol : float
    ///     Tolerances of ``dopri5`` (ignored by ``rk4``).
    ///
    /// Returns
    /// -------
    /// Trajectory
    ///     ``t`` (N,), ``x`` (nx, N), ``u`` (nu, N).
    ///
    /// Raises
    /// ------
    /// ValueError
    ///     Bad shapes, non-finite values, a bad method or grid.
    /// SolverError
    ///     The state diverged to non-finite values, or ``dopri5`` failed.
    #[pyo3(signature = (x0, t_final, dt, u=None, K=None, method="rk4", rtol=1e-9, atol=1e-12))]
    #[allow(non_snake_case, clippy::too_many_arguments)]
    fn simulate<'py>(
        &self,
        py: Python<'py>,
        x0: &Bound<'py, PyAny>,
        t_final: f64,
        dt: f64,
        u: Option<&Bound<'py, PyAny>>,
        K: Option<&Bound<'py, PyAny>>,
        method: &str,
        rtol: f64,
        atol: f64,
    ) -> PyResult<PyTrajectory> {
        let x0 = self.state_arg(x0, "x0")?;
        let method = parse_method(method)?;
        let n_samples = sample_count(t_final, dt)?;
        if method == Method::Dopri5 {
            positive_scalar(rtol, "rtol")?;
            positive_scalar(atol, "atol")?;
        }
        // A callable input law runs with the GIL held; anything else is data.
        let law = u.filter(|u| u.is_callable());
        let feedforward = match u {
            Some(u) if law.is_none() => self.feedforward_arg(u, n_samples)?,
            _ => Feedforward::Zero,
        };
        let gain = match K {
            Some(k) => {
                let k = matrix(k, "K")?;
                crate::convert::expect_shape(&k, "K", self.nu, self.nx)?;
                Some(k)
            }
            None => None,
        };
        let request = Request {
            x0,
            n_samples,
            dt_s: dt,
            feedforward,
            gain,
            method,
            rtol,
            atol,
        };
        let (nx, nu) = (self.nx, self.nu);
        let plant = &self.plant;
        let run_failure = |failure| match failure {
            Failure::Dynamics(e) => dynamics_error(e),
            Failure::Diverged { t_s } => SolverError::new_err(format!(
                "the simulation diverged: the state became non-finite at t = {t_s} s"
            )),
        };
        let output = match law {
            Some(law) => with_plant!(plant, |m, NX, NU| simulate::run_with_law::<_, NX, NU>(
                py, m, nx, nu, &request, law
            ))
            .map_err(|failure| match failure {
                CallableFailure::Law(e) => e,
                CallableFailure::Run(f) => run_failure(f),
            })?,
            None => py
                .detach(|| {
                    with_plant!(plant, |m, NX, NU| simulate::run::<_, NX, NU>(
                        m, nx, nu, &request
                    ))
                })
                .map_err(run_failure)?,
        };
        let t: Vec<f64> = (0..n_samples).map(|k| k as f64 * dt).collect();
        let stats = output
            .stats
            .map(|s| (s.accepted, s.rejected, s.evaluations));
        Ok(PyTrajectory {
            t: vec_to_py(py, t).unbind(),
            x: output.x.into_pyarray(py).unbind(),
            u: output.u.into_pyarray(py).unbind(),
            state_names: self.state_names.clone(),
            input_names: self.input_names.clone(),
            stats,
        })
    }

    /// The linearization about ``(x0, u0)`` as a linear :class:`Model`.
    ///
    /// Parameters
    /// ----------
    /// x0 : array_like, shape (nx,), optional
    /// u0 : array_like, shape (nu,), optional
    ///
    /// Returns
    /// -------
    /// Model
    #[pyo3(signature = (x0=None, u0=None))]
    fn linear(
        &self,
        x0: Option<&Bound<'_, PyAny>>,
        u0: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<PyModel> {
        let x0 = match x0 {
            Some(x0) => self.state_arg(x0, "x0")?,
            None => vec![0.0; self.nx],
        };
        let u0 = self.input_arg(u0, "u0")?;
        let (a, b) = self.jacobians_at(&x0, &u0);
        linear_from(&a, &b, self.state_names.clone(), self.input_names.clone())
    }

    /// A ``control.StateSpace`` of the (linearized) model with full-state output
    /// (``C = I``, ``D = 0``), with the state and input names: the model moved into
    /// python-control in one call.
    ///
    /// A bicycle is linearized about the upright rest state first (``A``, ``B`` as
    /// :meth:`linearize`). With ``dt`` the system is the zero-order-hold discretization
    /// of period ``dt`` (``A``, ``B`` as :func:`c2d`, the same as ``control.c2d(sys, dt)``),
    /// with that timebase.
    ///
    /// python-control is imported here, when the method is called; ``standstill`` does
    /// not depend on it.
    ///
    /// Parameters
    /// ----------
    /// dt : float, optional
    ///     Sampling period, s (> 0); continuous time (``dt = 0``) when omitted.
    ///
    /// Returns
    /// -------
    /// control.StateSpace
    ///
    /// Raises
    /// ------
    /// ImportError
    ///     When python-control is not installed.
    /// ValueError
    ///     For a ``dt`` that is not positive and finite.
    #[pyo3(signature = (dt=None))]
    fn to_control<'py>(&self, py: Python<'py>, dt: Option<f64>) -> PyResult<Bound<'py, PyAny>> {
        let dt = dt.map(|dt| positive_scalar(dt, "dt")).transpose()?;
        let control = py.import("control").map_err(|e| {
            PyImportError::new_err(format!(
                "to_control() needs python-control: install it with `pip install control` ({e})"
            ))
        })?;
        let (a, b) = self.jacobians_at(&vec![0.0; self.nx], &vec![0.0; self.nu]);
        let (a, b) = match dt {
            Some(dt) => standstill_dynamics::c2d(&a, &b, dt).map_err(dynamics_error)?,
            None => (a, b),
        };
        let c = DMatrix::<f64>::identity(self.nx, self.nx);
        let d = DMatrix::<f64>::zeros(self.nx, self.nu);
        let kwargs = PyDict::new(py);
        kwargs.set_item("states", PyList::new(py, &self.state_names)?)?;
        kwargs.set_item("inputs", PyList::new(py, &self.input_names)?)?;
        kwargs.set_item("outputs", PyList::new(py, &self.state_names)?)?;
        control.call_method(
            "ss",
            (
                matrix_to_py(py, &a),
                matrix_to_py(py, &b),
                matrix_to_py(py, &c),
                matrix_to_py(py, &d),
                dt.unwrap_or(0.0),
            ),
            Some(&kwargs),
        )
    }

    fn __repr__(&self) -> String {
        if self.is_linear() {
            format!("Model(linear, nx={}, nu={})", self.nx, self.nu)
        } else {
            format!(
                "Model({:?}, motor={}, nx={}, nu={})",
                self.name,
                if self.motor { "True" } else { "False" },
                self.nx,
                self.nu
            )
        }
    }
}

impl PyModel {
    /// The feed-forward `u` of `simulate`: `(nu,)` constant or `(nu, n_samples)`.
    pub(crate) fn feedforward_arg(
        &self,
        u: &Bound<'_, PyAny>,
        n_samples: usize,
    ) -> PyResult<Feedforward> {
        let array = real_array(u, "u")?;
        let readonly = array.readonly();
        let view = readonly.as_array();
        let shape = view.shape().to_vec();
        if let Some((_, bad)) = view.indexed_iter().find(|(_, v)| !v.is_finite()) {
            return Err(value_error(format!("u must be finite, got {bad}")));
        }
        match shape.as_slice() {
            [] if self.nu == 1 => Ok(Feedforward::Constant(view.iter().copied().collect())),
            [n] if *n == self.nu => Ok(Feedforward::Constant(view.iter().copied().collect())),
            [rows, cols] if *rows == self.nu && *cols == n_samples => {
                let samples: Array2<f64> = view
                    .into_dimensionality::<numpy::ndarray::Ix2>()
                    .map_err(|e| value_error(e.to_string()))?
                    .to_owned();
                Ok(Feedforward::Samples(samples))
            }
            _ => Err(dimension_error(format!(
                "u must have shape {} (constant) or {} (one column per sample), got shape {}",
                shape_text(&[self.nu]),
                shape_text(&[self.nu, n_samples]),
                shape_text(&shape)
            ))),
        }
    }
}

/// A linear `Model` from checked `A`, `B`.
pub(crate) fn linear_from(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    state_names: Vec<String>,
    input_names: Vec<String>,
) -> PyResult<PyModel> {
    let (nx, nu) = (a.nrows(), b.ncols());
    if nx > LINEAR_MAX_STATES || nu > LINEAR_MAX_INPUTS {
        return Err(dimension_error(format!(
            "a linear model may have at most {LINEAR_MAX_STATES} states and \
             {LINEAR_MAX_INPUTS} inputs, got A of shape {} and B of shape {}",
            shape_text(&[a.nrows(), a.ncols()]),
            shape_text(&[b.nrows(), b.ncols()])
        )));
    }
    let padded = PaddedLinear {
        a: SMatrix::from_fn(|i, j| if i < nx && j < nx { a[(i, j)] } else { 0.0 }),
        b: SMatrix::from_fn(|i, j| if i < nx && j < nu { b[(i, j)] } else { 0.0 }),
    };
    Ok(PyModel {
        plant: Plant::Linear(Box::new(padded)),
        nx,
        nu,
        name: "linear".to_owned(),
        preset: None,
        motor: false,
        state_names,
        input_names,
    })
}

/// The sampled result of :meth:`Model.simulate`.
///
/// Time is on the last axis, as in python-control: ``t`` (N,), ``x`` (nx, N),
/// ``u`` (nu, N); ``x[:, k]`` is the state at ``t[k]`` and ``u[:, k]`` the input applied
/// from ``t[k]`` on.
#[pyclass(name = "Trajectory", module = "standstill._core", frozen)]
pub struct PyTrajectory {
    pub(crate) t: Py<PyArray1<f64>>,
    pub(crate) x: Py<PyArray2<f64>>,
    pub(crate) u: Py<PyArray2<f64>>,
    pub(crate) state_names: Vec<String>,
    pub(crate) input_names: Vec<String>,
    pub(crate) stats: Option<(usize, usize, usize)>,
}

#[pymethods]
impl PyTrajectory {
    /// Sample times, s, shape (N,).
    #[getter]
    fn t(&self, py: Python<'_>) -> Py<PyArray1<f64>> {
        self.t.clone_ref(py)
    }

    /// States, shape (nx, N).
    #[getter]
    fn x(&self, py: Python<'_>) -> Py<PyArray2<f64>> {
        self.x.clone_ref(py)
    }

    /// Inputs, shape (nu, N).
    #[getter]
    fn u(&self, py: Python<'_>) -> Py<PyArray2<f64>> {
        self.u.clone_ref(py)
    }

    /// Names of the rows of ``x``.
    #[getter]
    fn state_names(&self) -> Vec<String> {
        self.state_names.clone()
    }

    /// Names of the rows of ``u``.
    #[getter]
    fn input_names(&self) -> Vec<String> {
        self.input_names.clone()
    }

    /// For ``dopri5``: a dict with ``accepted``, ``rejected`` steps and ``evaluations``
    /// of ``f``; ``None`` for ``rk4``.
    #[getter]
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        self.stats
            .map(|(accepted, rejected, evaluations)| {
                let dict = PyDict::new(py);
                dict.set_item("accepted", accepted)?;
                dict.set_item("rejected", rejected)?;
                dict.set_item("evaluations", evaluations)?;
                Ok(dict)
            })
            .transpose()
    }

    /// Number of samples N.
    fn __len__(&self, py: Python<'_>) -> usize {
        self.t.bind(py).len()
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        let t = self.t.bind(py);
        format!(
            "Trajectory(N={}, nx={}, nu={})",
            t.len(),
            self.state_names.len(),
            self.input_names.len()
        )
    }
}

/// Names of the built-in parameter presets (the paper's bicycles).
///
/// Returns
/// -------
/// list of str
#[pyfunction]
pub fn presets() -> Vec<String> {
    preset_names().iter().map(|s| (*s).to_owned()).collect()
}

/// One of the paper's bicycles from a built-in preset.
///
/// Parameters
/// ----------
/// name : str
///     A name from :func:`presets`, e.g. ``"small-bike-lateral"``.
/// motor : bool
///     Include the DC motor: a fifth state ``motor_torque`` (N m) and the input becomes
///     the voltage (V) instead of the torque (N m).
///
/// Returns
/// -------
/// Model
///
/// Raises
/// ------
/// ValueError
///     An unknown preset name (the message lists the known ones).
#[pyfunction]
#[pyo3(signature = (name, motor=false))]
pub fn model(name: &str, motor: bool) -> PyResult<PyModel> {
    let preset = builtin_preset(name).map_err(dynamics_error)?;
    Ok(PyModel::from_preset(preset, motor))
}

/// A linear model ``x' = A x + B u``.
///
/// Parameters
/// ----------
/// A : array_like, shape (n, n)
/// B : array_like, shape (n, m)
/// state_names : list of str, optional
///     Defaults to ``x0, x1, ...``.
/// input_names : list of str, optional
///     Defaults to ``u0, u1, ...``.
///
/// Returns
/// -------
/// Model
///     With ``n <= 16`` states and ``m <= 8`` inputs.
#[pyfunction]
#[pyo3(signature = (A, B, state_names=None, input_names=None))]
#[allow(non_snake_case)]
pub fn linear_model(
    A: &Bound<'_, PyAny>,
    B: &Bound<'_, PyAny>,
    state_names: Option<Vec<String>>,
    input_names: Option<Vec<String>>,
) -> PyResult<PyModel> {
    let a = matrix(A, "A")?;
    let n = crate::convert::expect_square(&a, "A")?;
    let b = matrix(B, "B")?;
    if b.nrows() != n || b.ncols() == 0 {
        return Err(dimension_error(format!(
            "B must have shape ({n}, m) with m >= 1 to match A, got shape {}",
            shape_text(&[b.nrows(), b.ncols()])
        )));
    }
    let state_names = names_arg(state_names, n, "state_names", "x")?;
    let input_names = names_arg(input_names, b.ncols(), "input_names", "u")?;
    linear_from(&a, &b, state_names, input_names)
}

/// Checked names, or `prefix0, prefix1, ...`.
fn names_arg(
    names: Option<Vec<String>>,
    count: usize,
    what: &str,
    prefix: &str,
) -> PyResult<Vec<String>> {
    match names {
        Some(names) if names.len() == count => Ok(names),
        Some(names) => Err(dimension_error(format!(
            "{what} must have {count} entries, got {}",
            names.len()
        ))),
        None => Ok((0..count).map(|i| format!("{prefix}{i}")).collect()),
    }
}
