//! The paper's design problems, as library functions:
//!
//! 1. [`design_pendulum`] on a [`LateralParams`] bicycle: the pendulum's mechanism (mass,
//!    length, hinge height) and four real closed-loop poles, by the genetic algorithm,
//!    minimizing the paper's first cost ([`crate::metrics::Metrics::cost_area`]) under a
//!    torque limit;
//! 2. the same on a [`VerticalParams`] bicycle;
//! 3. [`design_dlqr`]: the diagonal of `Q` and `R` of the digital LQR on the motor model,
//!    searched in log10 space by the GA followed by pattern search, minimizing the
//!    paper's second cost ([`crate::metrics::Metrics::cost_dlqr`]) under the 30 V limit.
//!
//! **Fitness.** A design is scored by one nonlinear closed-loop [`simulate_judged`] from
//! the study's initial condition, judged by the settings' `recovery` criteria: its cost
//! if the run is [`Outcome::Recovered`]; `1e3 + cost` if it stayed within the limits
//! without settling; `1e6 (2 - t_fall / T)` if it fell (falling later scores better); and
//! `1e9` if no controller exists (pole placement or the Riccati solver fails, or the run
//! blew up). Nothing panics on a bad design. [`DesignEvaluation`] keeps the run and the
//! reason for an infeasible design, so the verdict is read from those, not the fitness.
//!
//! **Mechanism changes.** When the optimizer changes the pendulum's mass `m` or length
//! `L`, its inertia about its centre of mass is scaled as `m L^2` from the preset's value
//! (a geometrically similar pendulum); the rest of the bicycle is the preset's.

use nalgebra::{DMatrix, SMatrix, SVector};
use standstill_dynamics::{
    BikeParams, LateralBike, LateralParams, Model, MotorParams, Preset, VerticalBike,
    VerticalParams, WithMotor, builtin_preset, linearize,
};
use std::ops::ControlFlow;

use crate::digital::digital_lqr;
use crate::optimize::{
    Bounds, GaSettings, GenerationStats, OptimResult, PatternSettings, genetic_algorithm,
    pattern_search,
};
use crate::placement::place;
use crate::recovery::{Outcome, RecoveryCriteria, SimResult, simulate_judged};
use crate::simulation::{MechanismLimits, SimSettings, StateFeedback};
use crate::{Complex64, ControlError};

/// Fitness of a design for which no controller exists.
pub(crate) const INFEASIBLE_PENALTY: f64 = 1e9;
/// Base fitness of a design whose bicycle fell; see the module docs.
pub(crate) const FELL_PENALTY: f64 = 1e6;
/// Added to the cost of a run that stayed up but did not settle.
pub(crate) const NOT_SETTLED_PENALTY: f64 = 1e3;

/// A bicycle whose pendulum mechanism the design problem changes.
pub trait PendulumMechanism: Copy + Send + Sync {
    /// The torque-input model.
    type Bike: Model<4, 1> + Copy;
    /// `[pendulum mass kg, pendulum length m (hinge to centre of mass), hinge height m]`.
    fn mechanism(&self) -> [f64; 3];
    /// The same bicycle with another mechanism (inertia scaled as `m L^2`).
    fn with_mechanism(&self, mechanism: [f64; 3]) -> Self;
    /// The model.
    fn bike(&self) -> Self::Bike;
}

impl PendulumMechanism for LateralParams {
    type Bike = LateralBike;
    fn mechanism(&self) -> [f64; 3] {
        [
            self.pendulum_mass_kg,
            self.pendulum_length_m,
            self.pendulum_hinge_height_m,
        ]
    }
    fn with_mechanism(&self, [m, l, h]: [f64; 3]) -> Self {
        let scale = (m * l * l) / (self.pendulum_mass_kg * self.pendulum_length_m.powi(2));
        Self {
            pendulum_mass_kg: m,
            pendulum_length_m: l,
            pendulum_hinge_height_m: h,
            pendulum_inertia_xx_kg_m2: self.pendulum_inertia_xx_kg_m2 * scale,
            pendulum_inertia_yy_kg_m2: self.pendulum_inertia_yy_kg_m2 * scale,
            pendulum_inertia_zz_kg_m2: self.pendulum_inertia_zz_kg_m2 * scale,
            ..*self
        }
    }
    fn bike(&self) -> LateralBike {
        LateralBike::new(*self)
    }
}

impl PendulumMechanism for VerticalParams {
    type Bike = VerticalBike;
    fn mechanism(&self) -> [f64; 3] {
        [
            self.pendulum_mass_kg,
            self.pendulum_length_m,
            self.pendulum_hinge_height_m,
        ]
    }
    fn with_mechanism(&self, [m, l, h]: [f64; 3]) -> Self {
        let scale = (m * l * l) / (self.pendulum_mass_kg * self.pendulum_length_m.powi(2));
        Self {
            pendulum_mass_kg: m,
            pendulum_length_m: l,
            pendulum_hinge_height_m: h,
            pendulum_inertia_kg_m2: self.pendulum_inertia_kg_m2 * scale,
            ..*self
        }
    }
    fn bike(&self) -> VerticalBike {
        VerticalBike::new(*self)
    }
}

/// Settings of the pole-placement design problem (1 and 2).
#[derive(Debug, Clone, PartialEq)]
pub struct PoleDesignSettings<P> {
    /// The bicycle; its mechanism is what the optimizer changes.
    pub base: P,
    /// Initial roll, rad.
    pub initial_roll_rad: f64,
    /// Initial roll rate, rad/s.
    pub initial_roll_rate_rad_s: f64,
    /// Motor torque limit, N m.
    pub torque_limit_nm: f64,
    /// Simulated horizon, s.
    pub duration_s: f64,
    /// RK4 step, s.
    pub internal_step_s: f64,
    /// Mechanism limits of the simulations.
    pub limits: MechanismLimits,
    /// When a run counts as recovered.
    pub recovery: RecoveryCriteria,
    /// Search range of the pendulum mass, kg.
    pub mass_bounds_kg: [f64; 2],
    /// Search range of the pendulum length (hinge to centre of mass), m.
    pub length_bounds_m: [f64; 2],
    /// Search range of the hinge height, m.
    pub hinge_height_bounds_m: [f64; 2],
    /// Search range of each of the four real poles, 1/s (negative).
    pub pole_bounds_per_s: [f64; 2],
    /// The genetic algorithm (the paper's "genetic pole placement").
    pub ga: GaSettings,
    /// An optional pattern search from the GA's best (the paper uses none here).
    pub pattern: Option<PatternSettings>,
}

fn paper_pole_settings<P>(
    base: P,
    preset_design: &standstill_dynamics::DesignParams,
    mass_bounds_kg: [f64; 2],
    length_bounds_m: [f64; 2],
    hinge_height_bounds_m: [f64; 2],
) -> PoleDesignSettings<P> {
    PoleDesignSettings {
        base,
        initial_roll_rad: preset_design.initial_roll_deg.to_radians(),
        initial_roll_rate_rad_s: preset_design.initial_roll_rate_deg_s.to_radians(),
        torque_limit_nm: preset_design.torque_limit_nm,
        duration_s: 5.0,
        internal_step_s: 1e-3,
        limits: MechanismLimits::default(),
        recovery: RecoveryCriteria::default(),
        mass_bounds_kg,
        length_bounds_m,
        hinge_height_bounds_m,
        pole_bounds_per_s: [-40.0, -1.0],
        ga: GaSettings::default(),
        pattern: None,
    }
}

impl PoleDesignSettings<LateralParams> {
    /// The paper's lateral-pendulum study on the built-in preset `preset`
    /// (`small-bike-lateral` or `large-bike-lateral`); see
    /// [`PoleDesignSettings::from_lateral_preset`].
    ///
    /// # Errors
    /// An unknown preset, or one that is not a lateral bicycle.
    pub fn paper_lateral(preset: &str) -> Result<Self, ControlError> {
        Self::from_lateral_preset(&builtin_preset(preset)?)
    }

    /// The paper's lateral-pendulum study on `preset`: its initial condition and torque
    /// limit, a 5 s horizon at 1 ms, the paper-sized GA. Our search ranges: mass
    /// 0.5-3x the preset's, length 0.05-0.40 m, hinge height 0.05-0.50 m, poles -40 to
    /// -1 1/s.
    ///
    /// # Errors
    /// A preset that is not a lateral bicycle.
    pub fn from_lateral_preset(preset: &Preset) -> Result<Self, ControlError> {
        let BikeParams::Lateral(base) = preset.bike else {
            return Err(ControlError::InvalidArgument {
                what: "preset",
                reason: format!("`{}` is not a lateral-pendulum bicycle", preset.name),
            });
        };
        let m = base.pendulum_mass_kg;
        Ok(paper_pole_settings(
            base,
            &preset.design,
            [0.5 * m, 3.0 * m],
            [0.05, 0.40],
            [0.05, 0.50],
        ))
    }
}

impl PoleDesignSettings<VerticalParams> {
    /// The paper's vertical-pendulum study on `small-bike-vertical`; see
    /// [`PoleDesignSettings::from_vertical_preset`].
    ///
    /// # Errors
    /// Only if the built-in preset failed to load (a bug).
    pub fn paper_vertical() -> Result<Self, ControlError> {
        Self::from_vertical_preset(&builtin_preset("small-bike-vertical")?)
    }

    /// The paper's vertical-pendulum study on `preset`, as
    /// [`PoleDesignSettings::from_lateral_preset`]; search ranges: mass 0.1-2 kg, length
    /// 0.05-0.60 m, hinge height 0.05-0.60 m, poles -40 to -1 1/s.
    ///
    /// # Errors
    /// A preset that is not a vertical bicycle.
    pub fn from_vertical_preset(preset: &Preset) -> Result<Self, ControlError> {
        let BikeParams::Vertical(base) = preset.bike else {
            return Err(ControlError::InvalidArgument {
                what: "preset",
                reason: format!("`{}` is not a vertical-pendulum bicycle", preset.name),
            });
        };
        Ok(paper_pole_settings(
            base,
            &preset.design,
            [0.1, 2.0],
            [0.05, 0.60],
            [0.05, 0.60],
        ))
    }
}

impl<P> PoleDesignSettings<P> {
    /// The simulation settings of the study.
    pub fn sim_settings(&self) -> SimSettings<4> {
        let mut s = SimSettings::torque_model(self.duration_s, self.torque_limit_nm);
        s.internal_step_s = self.internal_step_s;
        s.limits = self.limits;
        s
    }

    /// The study's initial state `[roll, roll_rate, 0, 0]`.
    pub fn initial_state(&self) -> SVector<f64, 4> {
        SVector::<f64, 4>::new(
            self.initial_roll_rad,
            self.initial_roll_rate_rad_s,
            0.0,
            0.0,
        )
    }

    /// The search box of the design vector `[mass, length, hinge height, p1..p4]`.
    ///
    /// # Errors
    /// An empty or non-finite range.
    pub fn bounds(&self) -> Result<Bounds, ControlError> {
        let mut lower = vec![
            self.mass_bounds_kg[0],
            self.length_bounds_m[0],
            self.hinge_height_bounds_m[0],
        ];
        let mut upper = vec![
            self.mass_bounds_kg[1],
            self.length_bounds_m[1],
            self.hinge_height_bounds_m[1],
        ];
        lower.extend([self.pole_bounds_per_s[0]; 4]);
        upper.extend([self.pole_bounds_per_s[1]; 4]);
        if lower[..3].iter().any(|v| v.is_nan() || *v <= 0.0) || self.pole_bounds_per_s[1] >= 0.0 {
            return Err(ControlError::InvalidArgument {
                what: "bounds",
                reason: "mechanism bounds must be positive and poles negative".into(),
            });
        }
        Bounds::new(lower, upper)
    }
}

/// The state-feedback gain that places the linearized torque model's poles at `poles`
/// (real, 1/s), continuous feedback.
///
/// # Errors
/// Any error of [`place`].
pub fn pole_placement_feedback<B: Model<4, 1>>(
    bike: &B,
    poles: &[f64; 4],
) -> Result<StateFeedback<4, 1>, ControlError> {
    let (a, b) = linearize(
        bike,
        &SVector::<f64, 4>::zeros(),
        &SVector::<f64, 1>::zeros(),
    );
    let a = DMatrix::from_fn(4, 4, |i, j| a[(i, j)]);
    let b = DMatrix::from_fn(4, 1, |i, j| b[(i, j)]);
    let poles: Vec<Complex64> = poles.iter().map(|p| Complex64::new(*p, 0.0)).collect();
    let k = place(&a, &b, &poles)?;
    StateFeedback::from_dmatrix(&k, crate::simulation::FeedbackTiming::Continuous)
}

/// One scored design.
#[derive(Debug, Clone, PartialEq)]
pub struct DesignEvaluation<const NX: usize> {
    /// Its fitness (see the module docs).
    pub fitness: f64,
    /// The controller, if one exists.
    pub feedback: Option<StateFeedback<NX, 1>>,
    /// The closed-loop run, if a controller exists.
    pub run: Option<SimResult<NX, 1>>,
    /// Why no controller exists, if none does.
    pub infeasible: Option<String>,
}

fn fitness_of(outcome: Outcome, duration_s: f64, cost: f64) -> f64 {
    match outcome {
        Outcome::Recovered => cost,
        Outcome::NotSettled => NOT_SETTLED_PENALTY + cost,
        Outcome::Fell { t_s } => FELL_PENALTY * (2.0 - (t_s / duration_s).clamp(0.0, 1.0)),
        Outcome::Diverged { .. } => INFEASIBLE_PENALTY,
    }
}

fn infeasible<const NX: usize>(why: String) -> DesignEvaluation<NX> {
    DesignEvaluation {
        fitness: INFEASIBLE_PENALTY,
        feedback: None,
        run: None,
        infeasible: Some(why),
    }
}

/// Scores one pole-placement design `[mass, length, hinge height, p1..p4]`.
///
/// # Example
/// ```
/// # use standstill_control::design::{PoleDesignSettings, evaluate_pole_design};
/// let settings = PoleDesignSettings::paper_lateral("small-bike-lateral")?;
/// // The paper's own design: 6.6 kg, 0.15 m, 0.13 m and its poles.
/// let e = evaluate_pole_design(&settings, &[6.6, 0.15, 0.13, -19.7726, -15.4665, -21.7665, -11.1548]);
/// assert!(e.run.is_some() && e.fitness.is_finite());
/// # Ok::<(), standstill_control::ControlError>(())
/// ```
pub fn evaluate_pole_design<P: PendulumMechanism>(
    settings: &PoleDesignSettings<P>,
    design: &[f64],
) -> DesignEvaluation<4> {
    if design.len() != 7 || design.iter().any(|v| !v.is_finite()) {
        return infeasible(format!("need 7 finite values, got {design:?}"));
    }
    let params = settings
        .base
        .with_mechanism([design[0], design[1], design[2]]);
    let bike = params.bike();
    let poles = [design[3], design[4], design[5], design[6]];
    let feedback = match pole_placement_feedback(&bike, &poles) {
        Ok(f) => f,
        Err(e) => return infeasible(e.to_string()),
    };
    match simulate_judged(
        &bike,
        &feedback,
        &settings.initial_state(),
        &settings.sim_settings(),
        &settings.recovery,
    ) {
        Ok(run) => DesignEvaluation {
            fitness: fitness_of(run.outcome, settings.duration_s, run.metrics.cost_area),
            feedback: Some(feedback),
            run: Some(run),
            infeasible: None,
        },
        Err(e) => infeasible(e.to_string()),
    }
}

/// The result of [`design_pendulum`].
#[derive(Debug, Clone, PartialEq)]
pub struct PoleDesign<P> {
    /// The bicycle with the best mechanism.
    pub params: P,
    /// The best poles, 1/s.
    pub poles: [f64; 4],
    /// Its score and run.
    pub evaluation: DesignEvaluation<4>,
    /// The genetic algorithm's run (its history is the paper's "fitness" figure).
    pub ga: OptimResult,
    /// The pattern search, if one was asked for.
    pub pattern: Option<OptimResult>,
}

/// Design problems 1 and 2: the mechanism and the poles by the GA (then pattern search
/// if set), minimizing the first cost under the torque limit.
///
/// # Example
/// ```
/// # use standstill_control::design::{PoleDesignSettings, design_pendulum};
/// # use standstill_control::optimize::{GaSettings, no_progress};
/// let mut settings = PoleDesignSettings::paper_lateral("small-bike-lateral")?;
/// // A tiny search for the example; the defaults are the paper-sized GA.
/// settings.ga = GaSettings { population: 6, generations: 2, elite_count: 1, ..GaSettings::default() };
/// let design = design_pendulum(&settings, &mut no_progress)?;
/// assert_eq!(design.ga.history.len(), 2);
/// assert_eq!(design.evaluation.fitness, design.ga.f);
/// # Ok::<(), standstill_control::ControlError>(())
/// ```
///
/// # Errors
/// Bad bounds or optimizer settings.
pub fn design_pendulum<P, F>(
    settings: &PoleDesignSettings<P>,
    progress: &mut F,
) -> Result<PoleDesign<P>, ControlError>
where
    P: PendulumMechanism,
    F: FnMut(&GenerationStats) -> ControlFlow<()>,
{
    let bounds = settings.bounds()?;
    let objective = |x: &[f64]| evaluate_pole_design(settings, x).fitness;
    let ga = genetic_algorithm(&objective, &bounds, &settings.ga, progress)?;
    let (best, pattern) = match &settings.pattern {
        Some(ps) => {
            let r = pattern_search(&objective, &bounds, &ga.x, Some(ga.f), ps, progress)?;
            (r.x.clone(), Some(r))
        }
        None => (ga.x.clone(), None),
    };
    let evaluation = evaluate_pole_design(settings, &best);
    Ok(PoleDesign {
        params: settings.base.with_mechanism([best[0], best[1], best[2]]),
        poles: [best[3], best[4], best[5], best[6]],
        evaluation,
        ga,
        pattern,
    })
}

/// Settings of design problem 3, the DLQR on the motor model.
#[derive(Debug, Clone, PartialEq)]
pub struct DlqrDesignSettings {
    /// The bicycle.
    pub bike: LateralParams,
    /// The motor (its voltage limit is the saturation).
    pub motor: MotorParams,
    /// Controller period, s.
    pub dt_s: f64,
    /// Initial roll rate, rad/s (the rest of the state starts at zero).
    pub initial_roll_rate_rad_s: f64,
    /// Simulated horizon, s.
    pub duration_s: f64,
    /// RK4 step, s.
    pub internal_step_s: f64,
    /// Mechanism limits of the simulations.
    pub limits: MechanismLimits,
    /// When a run counts as recovered.
    pub recovery: RecoveryCriteria,
    /// Search range of log10 of each diagonal entry of `Q` (5) and of `R` (1).
    pub log10_bounds: [f64; 2],
    /// The genetic algorithm.
    pub ga: GaSettings,
    /// The pattern search from the GA's best.
    pub pattern: PatternSettings,
}

impl DlqrDesignSettings {
    /// The paper's implementation study on `small-bike-lateral`: the motor model, 0.01 s,
    /// 30 V, 20 deg/s, a 5 s horizon at 1 ms; `log10` of every weight in [-3, 9] (the
    /// paper's weights lie in [0.3, 8]).
    ///
    /// # Errors
    /// Only if the built-in preset failed to load (a bug).
    pub fn paper() -> Result<Self, ControlError> {
        Self::from_preset(&builtin_preset("small-bike-lateral")?)
    }

    /// The paper's implementation study on `preset`: its bicycle, motor, period and
    /// initial roll rate (its `[dlqr]` table), a 5 s horizon at 1 ms; `log10` of every
    /// weight in [-3, 9].
    ///
    /// # Errors
    /// A preset that is not a lateral bicycle or has no `[dlqr]` study.
    pub fn from_preset(preset: &Preset) -> Result<Self, ControlError> {
        let BikeParams::Lateral(bike) = preset.bike else {
            return Err(ControlError::InvalidArgument {
                what: "preset",
                reason: format!("`{}` is not a lateral-pendulum bicycle", preset.name),
            });
        };
        let Some(study) = &preset.dlqr else {
            return Err(ControlError::InvalidArgument {
                what: "preset",
                reason: format!("`{}` has no [dlqr] study", preset.name),
            });
        };
        Ok(Self {
            bike,
            motor: preset.motor,
            dt_s: study.dt_s,
            initial_roll_rate_rad_s: study.initial_roll_rate_deg_s.to_radians(),
            duration_s: 5.0,
            internal_step_s: 1e-3,
            limits: MechanismLimits::default(),
            recovery: RecoveryCriteria::default(),
            log10_bounds: [-3.0, 9.0],
            ga: GaSettings::default(),
            pattern: PatternSettings::default(),
        })
    }

    /// The motor model.
    pub fn model(&self) -> WithMotor<LateralBike> {
        WithMotor::new(LateralBike::new(self.bike), self.motor)
    }

    /// The simulation settings of the study.
    pub fn sim_settings(&self) -> SimSettings<5> {
        let mut s = SimSettings::motor_model(self.duration_s, self.motor.voltage_limit_v);
        s.internal_step_s = self.internal_step_s;
        s.limits = self.limits;
        s
    }

    /// The study's initial state `[0, roll_rate, 0, 0, 0]`.
    pub fn initial_state(&self) -> SVector<f64, 5> {
        SVector::<f64, 5>::new(0.0, self.initial_roll_rate_rad_s, 0.0, 0.0, 0.0)
    }
}

/// The digital LQR of `model` linearized at rest and discretized (ZOH) at `dt_s`, with
/// `Q = diag(q_diag)` and `R = r`.
///
/// # Errors
/// Any error of [`digital_lqr`].
pub fn dlqr_feedback<M: Model<5, 1>>(
    model: &M,
    q_diag: &[f64; 5],
    r: f64,
    dt_s: f64,
) -> Result<StateFeedback<5, 1>, ControlError> {
    let lqr = digital_lqr(
        model,
        &SVector::<f64, 5>::zeros(),
        &SVector::<f64, 1>::zeros(),
        dt_s,
        &SMatrix::<f64, 5, 5>::from_diagonal(&SVector::from(*q_diag)),
        &SMatrix::<f64, 1, 1>::new(r),
    )?;
    Ok(StateFeedback::discrete(lqr.k, dt_s))
}

/// Scores one DLQR design `[log10 q1..q5, log10 r]`.
pub fn evaluate_dlqr_design(settings: &DlqrDesignSettings, design: &[f64]) -> DesignEvaluation<5> {
    if design.len() != 6 || design.iter().any(|v| !v.is_finite()) {
        return infeasible(format!("need 6 finite values, got {design:?}"));
    }
    let q: [f64; 5] = std::array::from_fn(|i| 10f64.powf(design[i]));
    let r = 10f64.powf(design[5]);
    evaluate_dlqr_weights(settings, &q, r)
}

/// Scores the DLQR with weights `Q = diag(q_diag)`, `R = r` (not in log space).
///
/// # Example
/// ```
/// # use standstill_control::design::{DlqrDesignSettings, evaluate_dlqr_weights};
/// let settings = DlqrDesignSettings::paper()?;
/// let e = evaluate_dlqr_weights(&settings, &[5.9619e6, 2.4446, 3.4464, 7.8203e5, 9.7913e7], 2.2404);
/// assert!(e.feedback.is_some());
/// # Ok::<(), standstill_control::ControlError>(())
/// ```
pub fn evaluate_dlqr_weights(
    settings: &DlqrDesignSettings,
    q_diag: &[f64; 5],
    r: f64,
) -> DesignEvaluation<5> {
    let model = settings.model();
    let feedback = match dlqr_feedback(&model, q_diag, r, settings.dt_s) {
        Ok(f) => f,
        Err(e) => return infeasible(e.to_string()),
    };
    match simulate_judged(
        &model,
        &feedback,
        &settings.initial_state(),
        &settings.sim_settings(),
        &settings.recovery,
    ) {
        Ok(run) => DesignEvaluation {
            fitness: fitness_of(run.outcome, settings.duration_s, run.metrics.cost_dlqr),
            feedback: Some(feedback),
            run: Some(run),
            infeasible: None,
        },
        Err(e) => infeasible(e.to_string()),
    }
}

/// The result of [`design_dlqr`].
#[derive(Debug, Clone, PartialEq)]
pub struct DlqrDesign {
    /// The diagonal of `Q`.
    pub q_diag: [f64; 5],
    /// `R`.
    pub r: f64,
    /// Its score and run.
    pub evaluation: DesignEvaluation<5>,
    /// The GA stage (its history is the paper's Fig. 21).
    pub ga: OptimResult,
    /// The pattern search from the GA's best.
    pub pattern: OptimResult,
}

/// Design problem 3: `Q` and `R` by GA + pattern search on the second cost.
///
/// # Example
/// ```
/// # use standstill_control::design::{DlqrDesignSettings, design_dlqr};
/// # use standstill_control::optimize::{GaSettings, PatternSettings, no_progress};
/// let mut settings = DlqrDesignSettings::paper()?;
/// settings.ga = GaSettings { population: 6, generations: 2, elite_count: 1, ..GaSettings::default() };
/// settings.pattern = PatternSettings { max_evaluations: 12, ..PatternSettings::default() };
/// let design = design_dlqr(&settings, &mut no_progress)?;
/// assert!(design.pattern.f <= design.ga.f);
/// # Ok::<(), standstill_control::ControlError>(())
/// ```
///
/// # Errors
/// Bad bounds or optimizer settings.
pub fn design_dlqr<F>(
    settings: &DlqrDesignSettings,
    progress: &mut F,
) -> Result<DlqrDesign, ControlError>
where
    F: FnMut(&GenerationStats) -> ControlFlow<()>,
{
    let bounds = Bounds::uniform(6, settings.log10_bounds[0], settings.log10_bounds[1])?;
    let objective = |x: &[f64]| evaluate_dlqr_design(settings, x).fitness;
    let result = crate::optimize::hybrid(
        &objective,
        &bounds,
        &settings.ga,
        &settings.pattern,
        progress,
    )?;
    let best = result.x().to_vec();
    let evaluation = evaluate_dlqr_design(settings, &best);
    Ok(DlqrDesign {
        q_diag: std::array::from_fn(|i| 10f64.powf(best[i])),
        r: 10f64.powf(best[5]),
        evaluation,
        ga: result.ga,
        pattern: result.pattern,
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn bad_designs_get_penalties_not_panics() {
        let s = PoleDesignSettings::paper_lateral("small-bike-lateral").unwrap();
        // Wrong length, non-finite.
        assert_eq!(
            evaluate_pole_design(&s, &[1.0, 2.0]).fitness,
            INFEASIBLE_PENALTY
        );
        let nan = [6.6, 0.15, 0.13, f64::NAN, -1.0, -2.0, -3.0];
        assert_eq!(evaluate_pole_design(&s, &nan).fitness, INFEASIBLE_PENALTY);
        // An unstable "design" (poles in the right half plane) falls: a fall penalty.
        let unstable = [6.6, 0.15, 0.13, 1.0, 2.0, 3.0, 4.0];
        let e = evaluate_pole_design(&s, &unstable);
        assert!(matches!(
            e.run.as_ref().unwrap().outcome,
            Outcome::Fell { .. }
        ));
        assert!(e.fitness >= FELL_PENALTY && e.fitness <= 2.0 * FELL_PENALTY);
        // A non-positive weight is a Riccati error: infeasible.
        let d = DlqrDesignSettings::paper().unwrap();
        let e = evaluate_dlqr_weights(&d, &[1.0; 5], -1.0);
        assert_eq!(e.fitness, INFEASIBLE_PENALTY);
        assert!(e.infeasible.is_some());
    }
}
