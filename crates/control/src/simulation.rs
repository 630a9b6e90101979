//! The closed-loop simulator: a nonlinear plant integrated by RK4 at a fine internal step
//! under linear state feedback, continuous or discrete with zero-order hold, with actuator
//! saturation, optional seeded sensor noise, an optional sensor delay and the mechanism's
//! limits.
//!
//! The loop allocates nothing per step: the plant state, the held command and the delay
//! line are fixed-size or allocated once per run; only the output trajectory grows.
//!
//! [`simulate`] only runs: it returns the trajectory and how the run ended. Scoring it
//! ([`crate::metrics::Metrics::of_run`]) and judging it
//! ([`crate::recovery::SimResult::judge`], [`crate::recovery::simulate_judged`]) are done
//! afterwards, by the modules that depend on this one, so that this module depends on
//! neither.

use nalgebra::{SMatrix, SVector};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use standstill_dynamics::{Model, rk4_step, state};

use serde::{Deserialize, Serialize};

use crate::ControlError;

/// What the plant's input is, which tells the metrics where the torque is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ActuatorKind {
    /// The input `u[0]` is the motor torque, N m (the 4-state torque models).
    Torque,
    /// The input `u[0]` is the motor voltage, V, and the torque is the state
    /// [`state::MOTOR_TORQUE`] (the motor models).
    MotorVoltage,
}

/// When the state-feedback law `u = -K x` is evaluated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FeedbackTiming {
    /// "Continuous" feedback: the law is evaluated at the start of every internal
    /// integration step and held over that step (the internal step is fine, 1 ms by
    /// default, so this approximates `u(t) = -K x(t)`).
    Continuous,
    /// A digital controller: the law is evaluated at `t_k = k * period_s` from the
    /// (noisy, delayed) measurement and held constant until the next tick (ZOH).
    /// `period_s` must be an integer multiple of the internal step.
    Discrete {
        /// Controller period, s.
        period_s: f64,
    },
}

/// A linear state-feedback controller `u = -K x`, saturated by the simulator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateFeedback<const NX: usize, const NU: usize> {
    /// The gain `K` (NU x NX).
    pub gain: SMatrix<f64, NU, NX>,
    /// Continuous or discrete evaluation.
    pub timing: FeedbackTiming,
}

impl<const NX: usize, const NU: usize> StateFeedback<NX, NU> {
    /// Continuous feedback with gain `gain`.
    pub fn continuous(gain: SMatrix<f64, NU, NX>) -> Self {
        Self {
            gain,
            timing: FeedbackTiming::Continuous,
        }
    }

    /// A digital controller with gain `gain` running every `period_s` seconds.
    pub fn discrete(gain: SMatrix<f64, NU, NX>, period_s: f64) -> Self {
        Self {
            gain,
            timing: FeedbackTiming::Discrete { period_s },
        }
    }

    /// Builds the gain from a dynamically sized `K` as [`crate::riccati::dlqr`] and
    /// [`crate::placement::place`] return it.
    ///
    /// # Errors
    /// [`ControlError::Shape`] if `k` is not NU x NX.
    pub fn from_dmatrix(
        k: &nalgebra::DMatrix<f64>,
        timing: FeedbackTiming,
    ) -> Result<Self, ControlError> {
        if k.nrows() != NU || k.ncols() != NX {
            return Err(ControlError::Shape {
                what: format!(
                    "gain K is {}x{}, the plant needs {NU}x{NX}",
                    k.nrows(),
                    k.ncols()
                ),
            });
        }
        Ok(Self {
            gain: SMatrix::<f64, NU, NX>::from_fn(|i, j| k[(i, j)]),
            timing,
        })
    }
}

/// Mechanism limits: leaving them ends the run early (the bicycle has fallen, or the
/// pendulum has hit its stop).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MechanismLimits {
    /// Largest |roll| before the bicycle counts as fallen, rad (default 45 deg).
    pub max_roll_rad: Option<f64>,
    /// Largest |pendulum angle|, rad. Default `None`: the paper gives no pendulum stop.
    pub max_pendulum_angle_rad: Option<f64>,
}

impl Default for MechanismLimits {
    fn default() -> Self {
        Self {
            max_roll_rad: Some(45.0_f64.to_radians()),
            max_pendulum_angle_rad: None,
        }
    }
}

/// The sensor between the plant and the controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorModel<const NX: usize> {
    /// Standard deviation of additive Gaussian noise on each measured state, in the
    /// state's unit; `None` for a perfect sensor.
    pub noise_std: Option<SVector<f64, NX>>,
    /// Seed of the noise generator (ChaCha8); the same seed gives the same noise.
    pub noise_seed: u64,
    /// Delay of whole controller ticks (internal steps under continuous feedback):
    /// the law at tick `k` sees the measurement of tick `k - delay_ticks`. Before the
    /// first measurement is that old, the law sees the first measurement (as if the
    /// plant had rested at `x0` before `t = 0`).
    pub delay_ticks: usize,
}

impl<const NX: usize> Default for SensorModel<NX> {
    fn default() -> Self {
        Self {
            noise_std: None,
            noise_seed: 0,
            delay_ticks: 0,
        }
    }
}

/// Everything about a closed-loop run except the plant, the controller and `x0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimSettings<const NX: usize> {
    /// Horizon, s.
    pub duration_s: f64,
    /// RK4 step, s (default 1 ms).
    pub internal_step_s: f64,
    /// Spacing of the recorded trajectory, s; an integer multiple of the internal step.
    /// `None`: the controller period for a discrete controller, the internal step for
    /// continuous feedback.
    pub output_period_s: Option<f64>,
    /// Symmetric limit on every input, `|u_i| <= limit` (N m for the torque models,
    /// V for the motor models); `None` for no saturation.
    pub input_limit: Option<f64>,
    /// What the input is, so that the metrics know where the torque is.
    pub actuator: ActuatorKind,
    /// Sensor noise and delay.
    pub sensor: SensorModel<NX>,
    /// Mechanism limits that end the run early.
    pub limits: MechanismLimits,
}

impl<const NX: usize> SimSettings<NX> {
    /// Settings for a torque-input model: `duration_s` at a 1 ms internal step, the torque
    /// saturated at `torque_limit_nm`, a perfect sensor, the default limits and
    /// recovery criteria.
    pub fn torque_model(duration_s: f64, torque_limit_nm: f64) -> Self {
        Self {
            duration_s,
            internal_step_s: 1e-3,
            output_period_s: None,
            input_limit: Some(torque_limit_nm),
            actuator: ActuatorKind::Torque,
            sensor: SensorModel::default(),
            limits: MechanismLimits::default(),
        }
    }

    /// As [`SimSettings::torque_model`] for a motor model: the voltage saturated at
    /// `voltage_limit_v`, the torque read from the motor-torque state.
    pub fn motor_model(duration_s: f64, voltage_limit_v: f64) -> Self {
        Self {
            input_limit: Some(voltage_limit_v),
            actuator: ActuatorKind::MotorVoltage,
            ..Self::torque_model(duration_s, voltage_limit_v)
        }
    }
}

/// A recorded run, one sample per output period. `u[k]` is the (saturated) command
/// applied from `t_s[k]` on.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Trajectory<const NX: usize, const NU: usize> {
    /// Sample times, s.
    pub t_s: Vec<f64>,
    /// Plant states (true, not measured).
    pub x: Vec<SVector<f64, NX>>,
    /// Applied commands.
    pub u: Vec<SVector<f64, NU>>,
}

impl<const NX: usize, const NU: usize> Trajectory<NX, NU> {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }

    /// An empty trajectory with room for `n` samples.
    pub fn with_capacity(n: usize) -> Self {
        Self {
            t_s: Vec::with_capacity(n),
            x: Vec::with_capacity(n),
            u: Vec::with_capacity(n),
        }
    }

    /// Appends one sample.
    pub fn push(&mut self, t_s: f64, x: SVector<f64, NX>, u: SVector<f64, NU>) {
        self.t_s.push(t_s);
        self.x.push(x);
        self.u.push(u);
    }
}

/// Why a run ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Termination {
    /// The whole horizon was simulated.
    Completed,
    /// |roll| exceeded [`MechanismLimits::max_roll_rad`] at `t_s`: fallen.
    RollLimit {
        /// When, s.
        t_s: f64,
    },
    /// |pendulum angle| exceeded [`MechanismLimits::max_pendulum_angle_rad`] at `t_s`.
    PendulumLimit {
        /// When, s.
        t_s: f64,
    },
    /// The state became NaN or infinite at `t_s` (numerical blow-up).
    NonFinite {
        /// When, s.
        t_s: f64,
    },
}

/// The result of [`simulate`]: what happened, not yet scored or judged.
#[derive(Debug, Clone, PartialEq)]
pub struct SimRun<const NX: usize, const NU: usize> {
    /// The recorded trajectory.
    pub trajectory: Trajectory<NX, NU>,
    /// Why the run ended.
    pub termination: Termination,
    /// What the input was ([`SimSettings::actuator`]), for scoring the run.
    pub actuator: ActuatorKind,
}

/// How many whole `step`s make `period`, or an error naming `what`.
pub(crate) fn ratio_of(period: f64, step: f64, what: &'static str) -> Result<usize, ControlError> {
    if !(period.is_finite() && period > 0.0) {
        return Err(ControlError::InvalidArgument {
            what,
            reason: format!("must be positive and finite, got {period}"),
        });
    }
    let r = period / step;
    let n = r.round();
    if n < 1.0 || (r - n).abs() > 1e-9 * n.max(1.0) {
        return Err(ControlError::InvalidArgument {
            what,
            reason: format!("{period} s is not an integer multiple of the internal step {step} s"),
        });
    }
    Ok(n as usize)
}

fn saturate<const NU: usize>(u: SVector<f64, NU>, limit: Option<f64>) -> SVector<f64, NU> {
    match limit {
        Some(l) => u.map(|v| v.clamp(-l, l)),
        None => u,
    }
}

impl<const NX: usize> SimSettings<NX> {
    /// The checks [`simulate`] makes of its settings, for callers that must report a bad
    /// setting before anything else (e.g. before their own arguments).
    ///
    /// # Errors
    /// [`ControlError::InvalidArgument`] naming the setting.
    pub fn validate(&self) -> Result<(), ControlError> {
        check_settings(self)
    }
}

fn check_settings<const NX: usize>(s: &SimSettings<NX>) -> Result<(), ControlError> {
    if !(s.internal_step_s.is_finite() && s.internal_step_s > 0.0) {
        return Err(ControlError::InvalidArgument {
            what: "internal_step_s",
            reason: format!("must be positive and finite, got {}", s.internal_step_s),
        });
    }
    if !(s.duration_s.is_finite() && s.duration_s >= 0.0) {
        return Err(ControlError::InvalidArgument {
            what: "duration_s",
            reason: format!("must be non-negative and finite, got {}", s.duration_s),
        });
    }
    if let Some(l) = s.input_limit
        && (l <= 0.0 || l.is_nan())
    {
        return Err(ControlError::InvalidArgument {
            what: "input_limit",
            reason: format!("must be positive, got {l}"),
        });
    }
    if let Some(std) = &s.sensor.noise_std
        && std.iter().any(|v| !(v.is_finite() && *v >= 0.0))
    {
        return Err(ControlError::InvalidArgument {
            what: "sensor.noise_std",
            reason: "every entry must be finite and non-negative".into(),
        });
    }
    for (what, lim) in [
        ("limits.max_roll_rad", s.limits.max_roll_rad),
        (
            "limits.max_pendulum_angle_rad",
            s.limits.max_pendulum_angle_rad,
        ),
    ] {
        if let Some(l) = lim
            && (l <= 0.0 || l.is_nan())
        {
            return Err(ControlError::InvalidArgument {
                what,
                reason: format!("must be positive, got {l}"),
            });
        }
    }
    Ok(())
}

/// Runs the closed loop from `x0` over `settings.duration_s`.
///
/// Each internal step: if a controller tick is due, the sensor measures the state (plus
/// noise), the delay line hands the law its measurement, and `u = sat(-K y)` is held;
/// the sample is recorded if an output tick is due; the mechanism limits are checked
/// (a violation ends the run, the violating sample included); then one RK4 step of the
/// nonlinear plant. The last sample is at `t = duration_s` (rounded to whole steps).
///
/// # Example
/// ```
/// # use standstill_control::simulation::{simulate, SimSettings, StateFeedback, Termination};
/// # use standstill_dynamics::{Model, nalgebra::{SMatrix, SVector}};
/// // x'' = u, a double integrator, under a digital PD law at 10 ms.
/// struct DoubleIntegrator;
/// impl Model<2, 1> for DoubleIntegrator {
///     fn f(&self, x: &SVector<f64, 2>, u: &SVector<f64, 1>) -> SVector<f64, 2> {
///         SVector::<f64, 2>::new(x[1], u[0])
///     }
///     fn jacobians(&self, _: &SVector<f64, 2>, _: &SVector<f64, 1>)
///         -> (SMatrix<f64, 2, 2>, SMatrix<f64, 2, 1>) {
///         (SMatrix::<f64, 2, 2>::new(0.0, 1.0, 0.0, 0.0), SMatrix::<f64, 2, 1>::new(0.0, 1.0))
///     }
///     fn energy(&self, x: &SVector<f64, 2>) -> f64 { 0.5 * x[1] * x[1] }
///     fn state_names(&self) -> [&'static str; 2] { ["roll", "roll_rate"] }
///     fn input_names(&self) -> [&'static str; 1] { ["motor_torque"] }
/// }
/// let k = SMatrix::<f64, 1, 2>::new(4.0, 4.0);
/// let run = simulate(
///     &DoubleIntegrator,
///     &StateFeedback::discrete(k, 0.01),
///     &SVector::<f64, 2>::new(0.1, 0.0),
///     &SimSettings::torque_model(5.0, 10.0),
/// )?;
/// assert_eq!(run.termination, Termination::Completed);
/// assert_eq!(run.trajectory.len(), 501);
/// assert!(run.trajectory.x.last().is_some_and(|x| x[0].abs() < 1e-3));
/// # Ok::<(), standstill_control::ControlError>(())
/// ```
///
/// # Errors
/// [`ControlError::InvalidArgument`] for a non-positive step or horizon, a controller or
/// output period that is not an integer multiple of the internal step, a bad limit or
/// noise level; [`ControlError::NonFinite`] for a non-finite `x0` or gain.
pub fn simulate<M, const NX: usize, const NU: usize>(
    model: &M,
    feedback: &StateFeedback<NX, NU>,
    x0: &SVector<f64, NX>,
    settings: &SimSettings<NX>,
) -> Result<SimRun<NX, NU>, ControlError>
where
    M: Model<NX, NU> + ?Sized,
{
    check_settings(settings)?;
    if x0.iter().any(|v| !v.is_finite()) {
        return Err(ControlError::NonFinite { what: "x0" });
    }
    if feedback.gain.iter().any(|v| !v.is_finite()) {
        return Err(ControlError::NonFinite { what: "gain K" });
    }
    let h = settings.internal_step_s;
    let ctrl_ratio = match feedback.timing {
        FeedbackTiming::Continuous => 1,
        FeedbackTiming::Discrete { period_s } => ratio_of(period_s, h, "controller period_s")?,
    };
    let out_ratio = match settings.output_period_s {
        Some(p) => ratio_of(p, h, "output_period_s")?,
        None => ctrl_ratio,
    };
    let n_steps = (settings.duration_s / h - 1e-9).ceil().max(0.0) as usize;

    let mut rng = ChaCha8Rng::seed_from_u64(settings.sensor.noise_seed);
    let delay = settings.sensor.delay_ticks;
    // The delay line: a ring of the last `delay + 1` measurements, allocated once.
    let mut ring: Vec<SVector<f64, NX>> = Vec::with_capacity(delay + 1);
    let mut ring_head = 0usize;
    let mut trajectory = Trajectory::with_capacity(n_steps / out_ratio + 2);

    let mut x = *x0;
    let mut u = SVector::<f64, NU>::zeros();
    let mut termination = Termination::Completed;
    for i in 0..=n_steps {
        let t = i as f64 * h;
        if i % ctrl_ratio == 0 {
            let mut y = x;
            if let Some(std) = &settings.sensor.noise_std {
                for j in 0..NX {
                    let z: f64 = StandardNormal.sample(&mut rng);
                    y[j] += std[j] * z;
                }
            }
            let seen = if ring.len() < delay + 1 {
                // Filling: before the line is full the law sees the first measurement.
                ring.push(y);
                ring[0]
            } else {
                // Full: overwrite the oldest; the oldest remaining is `delay` ticks old.
                ring[ring_head] = y;
                ring_head = (ring_head + 1) % (delay + 1);
                ring[ring_head]
            };
            u = saturate(-(feedback.gain * seen), settings.input_limit);
        }
        // The final sample is always recorded, even off the output grid.
        let record = i % out_ratio == 0 || i == n_steps;
        if record {
            trajectory.push(t, x, u);
        }
        if x.iter().any(|v| !v.is_finite()) {
            termination = Termination::NonFinite { t_s: t };
        } else if settings
            .limits
            .max_roll_rad
            .is_some_and(|l| x[state::ROLL].abs() > l)
        {
            termination = Termination::RollLimit { t_s: t };
        } else if NX > state::PENDULUM_ANGLE
            && settings
                .limits
                .max_pendulum_angle_rad
                .is_some_and(|l| x[state::PENDULUM_ANGLE].abs() > l)
        {
            termination = Termination::PendulumLimit { t_s: t };
        }
        if termination != Termination::Completed {
            if !record {
                trajectory.push(t, x, u);
            }
            break;
        }
        if i == n_steps {
            break;
        }
        x = rk4_step(model, &x, &u, h);
    }

    Ok(SimRun {
        trajectory,
        termination,
        actuator: settings.actuator,
    })
}
