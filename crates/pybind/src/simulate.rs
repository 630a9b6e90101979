//! Open-loop (or state-feedback) simulation of a `Model` on a fixed time grid.

use nalgebra::{DMatrix, SMatrix, SVector};
use numpy::PyArray1;
use numpy::ndarray::Array2;
use pyo3::prelude::*;
use standstill_dynamics::{DopriOptions, DopriStats, DynamicsError, Model, dopri5, rk4_step};

use crate::convert::vector;
use crate::errors::value_error;
use crate::plant::pad;

/// Which integrator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// Fixed-step RK4, input held over each step.
    Rk4,
    /// Adaptive Dormand-Prince 5(4).
    Dopri5,
}

/// The feed-forward input.
#[derive(Debug, Clone, PartialEq)]
pub enum Feedforward {
    /// No input.
    Zero,
    /// The same input at every time.
    Constant(Vec<f64>),
    /// One input per sample, row-major `(nu, n_samples)`, held until the next sample.
    Samples(Array2<f64>),
}

/// Everything a simulation needs, owned, so that it runs without the GIL.
#[derive(Debug, Clone, PartialEq)]
pub struct Request {
    /// Initial state (`nx` entries).
    pub x0: Vec<f64>,
    /// Samples on the grid, the first at t = 0.
    pub n_samples: usize,
    /// Grid step, s.
    pub dt_s: f64,
    /// Feed-forward input.
    pub feedforward: Feedforward,
    /// Optional state feedback `u = u_ff - K x`, `K` of shape `(nu, nx)`.
    pub gain: Option<DMatrix<f64>>,
    /// Integrator.
    pub method: Method,
    /// Tolerances of the adaptive integrator.
    pub rtol: f64,
    /// Absolute tolerance.
    pub atol: f64,
}

/// The sampled trajectory: states `(nx, n_samples)`, inputs `(nu, n_samples)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Output {
    /// States, one column per sample.
    pub x: Array2<f64>,
    /// Inputs applied at each sample.
    pub u: Array2<f64>,
    /// Cost of the adaptive integration (`None` for RK4).
    pub stats: Option<DopriStats>,
}

/// Why a simulation stopped.
#[derive(Debug)]
pub enum Failure {
    /// The integrator's own error.
    Dynamics(DynamicsError),
    /// The state left the finite numbers.
    Diverged {
        /// Time of the first non-finite state, s.
        t_s: f64,
    },
}

/// Simulates `model` (real dimensions `nx`, `nu` within its fixed `NX`, `NU`).
pub fn run<M, const NX: usize, const NU: usize>(
    model: &M,
    nx: usize,
    nu: usize,
    request: &Request,
) -> Result<Output, Failure>
where
    M: Model<NX, NU>,
{
    let gain: SMatrix<f64, NU, NX> = padded_gain(request.gain.as_ref(), nu, nx);
    let constant: SVector<f64, NU> = match &request.feedforward {
        Feedforward::Constant(u) => pad(u),
        _ => SVector::zeros(),
    };
    let feedforward = |k: usize| -> SVector<f64, NU> {
        match &request.feedforward {
            Feedforward::Samples(samples) => {
                SVector::from_fn(|i, _| if i < nu { samples[[i, k]] } else { 0.0 })
            }
            _ => constant,
        }
    };
    let n = request.n_samples;
    let dt = request.dt_s;
    let mut record = Recorder::new(nx, nu, n);
    let mut store = |k: usize, x: &SVector<f64, NX>, u: &SVector<f64, NU>| record.store(k, x, u);
    let mut x: SVector<f64, NX> = pad(&request.x0);
    let mut stats = None;
    match request.method {
        Method::Rk4 => {
            for k in 0..n {
                if !x.iter().all(|v| v.is_finite()) {
                    return Err(Failure::Diverged { t_s: k as f64 * dt });
                }
                let u = feedforward(k) - gain * x;
                store(k, &x, &u);
                if k + 1 < n {
                    x = rk4_step(model, &x, &u, dt);
                }
            }
        }
        Method::Dopri5 => {
            let options = DopriOptions {
                rtol: request.rtol,
                atol: request.atol,
                ..DopriOptions::default()
            };
            let mut total = DopriStats::default();
            if matches!(request.feedforward, Feedforward::Samples(_)) {
                // The input jumps at every sample: integrate interval by interval so
                // that no step straddles a jump.
                for k in 0..n {
                    let u_ff = feedforward(k);
                    store(k, &x, &(u_ff - gain * x));
                    if k + 1 < n {
                        let grid = [k as f64 * dt, (k + 1) as f64 * dt];
                        let (states, step_stats) =
                            dopri5(model, &x, |_, x| u_ff - gain * x, &grid, &options)
                                .map_err(Failure::Dynamics)?;
                        x = states[1];
                        total.accepted += step_stats.accepted;
                        total.rejected += step_stats.rejected;
                        total.evaluations += step_stats.evaluations;
                    }
                }
            } else {
                let grid: Vec<f64> = (0..n).map(|k| k as f64 * dt).collect();
                let (states, step_stats) =
                    dopri5(model, &x, |_, x| constant - gain * x, &grid, &options)
                        .map_err(Failure::Dynamics)?;
                for (k, state) in states.iter().enumerate() {
                    store(k, state, &(constant - gain * state));
                }
                total = step_stats;
            }
            stats = Some(total);
        }
    }
    Ok(record.finish(stats))
}

/// Why a simulation with a Python input law stopped.
#[derive(Debug)]
pub enum CallableFailure {
    /// The law raised, or returned something that is not `nu` finite numbers.
    Law(PyErr),
    /// The integrator or the state failed, as for [`run`].
    Run(Failure),
}

/// Simulates `model` with the input `u(t, x) - K x` from a Python callable `law`, holding
/// the GIL throughout (the law is Python code).
///
/// With RK4 the law is called once per grid time and its value held over the step, as a
/// discrete controller would be; with Dormand-Prince it is called at every stage of every
/// step (a continuous law), and once more at each grid time for the recorded input. The
/// request's feed-forward must be [`Feedforward::Zero`]. The first error the law raises
/// (or a wrong shape or non-finite value it returns) stops the run and is returned.
pub fn run_with_law<M, const NX: usize, const NU: usize>(
    py: Python<'_>,
    model: &M,
    nx: usize,
    nu: usize,
    request: &Request,
    law: &Bound<'_, PyAny>,
) -> Result<Output, CallableFailure>
where
    M: Model<NX, NU>,
{
    let gain: SMatrix<f64, NU, NX> = padded_gain(request.gain.as_ref(), nu, nx);
    // The first error of the law; once set, the law returns NaN so that the integrator
    // stops at once, and this error is what the caller sees.
    let mut error: Option<PyErr> = None;
    let mut call = |t: f64, x: &SVector<f64, NX>| -> SVector<f64, NU> {
        if error.is_some() {
            return SVector::from_element(f64::NAN);
        }
        match call_law(py, law, t, &x.as_slice()[..nx], nu) {
            Ok(u) => pad::<NU>(&u) - gain * x,
            Err(e) => {
                error = Some(e);
                SVector::from_element(f64::NAN)
            }
        }
    };
    let n = request.n_samples;
    let dt = request.dt_s;
    let mut record = Recorder::new(nx, nu, n);
    let mut store = |k: usize, x: &SVector<f64, NX>, u: &SVector<f64, NU>| record.store(k, x, u);
    let mut x: SVector<f64, NX> = pad(&request.x0);
    let mut stats = None;
    let outcome = match request.method {
        Method::Rk4 => (|| {
            for k in 0..n {
                if !x.iter().all(|v| v.is_finite()) {
                    return Err(Failure::Diverged { t_s: k as f64 * dt });
                }
                let u = call(k as f64 * dt, &x);
                if !u.iter().all(|v| v.is_finite()) {
                    return Err(Failure::Diverged { t_s: k as f64 * dt });
                }
                store(k, &x, &u);
                if k + 1 < n {
                    x = rk4_step(model, &x, &u, dt);
                }
            }
            Ok(())
        })(),
        Method::Dopri5 => {
            let options = DopriOptions {
                rtol: request.rtol,
                atol: request.atol,
                ..DopriOptions::default()
            };
            let grid: Vec<f64> = (0..n).map(|k| k as f64 * dt).collect();
            dopri5(model, &x, &mut call, &grid, &options)
                .map_err(Failure::Dynamics)
                .map(|(states, step_stats)| {
                    stats = Some(step_stats);
                    for (k, state) in states.iter().enumerate() {
                        let u = call(grid[k], state);
                        store(k, state, &u);
                    }
                })
        }
    };
    if let Some(e) = error {
        return Err(CallableFailure::Law(e));
    }
    outcome.map_err(CallableFailure::Run)?;
    Ok(record.finish(stats))
}

/// One call of the input law: `law(t, x)` with `x` a new float64 array of `nx` entries,
/// its result as `nu` finite numbers (a number is accepted when `nu = 1`).
fn call_law(
    py: Python<'_>,
    law: &Bound<'_, PyAny>,
    t: f64,
    x: &[f64],
    nu: usize,
) -> PyResult<Vec<f64>> {
    let x = PyArray1::from_slice(py, x);
    let value = law.call1((t, x))?;
    vector(&value, "the value of u(t, x)", Some(nu)).map_err(|e| {
        value_error(format!(
            "u(t, x) at t = {t} s must return {nu} finite number(s): {}",
            e.value(py)
        ))
    })
}

/// The gain `K` (`nu` x `nx`) in the top-left corner of the model's fixed-size gain, zero
/// without one.
fn padded_gain<const NU: usize, const NX: usize>(
    gain: Option<&DMatrix<f64>>,
    nu: usize,
    nx: usize,
) -> SMatrix<f64, NU, NX> {
    match gain {
        Some(k) => SMatrix::from_fn(|i, j| if i < nu && j < nx { k[(i, j)] } else { 0.0 }),
        None => SMatrix::zeros(),
    }
}

/// The sampled trajectory as a simulation fills it in, sample by sample.
struct Recorder {
    xs: Array2<f64>,
    us: Array2<f64>,
}

impl Recorder {
    fn new(nx: usize, nu: usize, n_samples: usize) -> Self {
        Self {
            xs: Array2::zeros((nx, n_samples)),
            us: Array2::zeros((nu, n_samples)),
        }
    }

    /// Sample `k`: the real `nx` states and `nu` inputs of the padded vectors.
    fn store<const NX: usize, const NU: usize>(
        &mut self,
        k: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) {
        for (i, slot) in self.xs.column_mut(k).iter_mut().enumerate() {
            *slot = x[i];
        }
        for (i, slot) in self.us.column_mut(k).iter_mut().enumerate() {
            *slot = u[i];
        }
    }

    fn finish(self, stats: Option<DopriStats>) -> Output {
        Output {
            x: self.xs,
            u: self.us,
            stats,
        }
    }
}
