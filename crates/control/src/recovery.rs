//! What "recovered" means, and the largest disturbance a design recovers from.
//!
//! **Recovered** (defined here and only here): the run covered the whole horizon without
//! leaving the mechanism's limits (|roll| under
//! [`crate::simulation::MechanismLimits::max_roll_rad`], |pendulum angle| under its limit
//! where one is set, the state finite), and over the
//! final [`RecoveryCriteria::final_window_s`] of the horizon every recorded sample has
//! `|roll| <= roll_tolerance_rad` and `|roll_rate| <= roll_rate_tolerance_rad_s`: it has
//! converged to upright. The defaults are 0.5 deg and 2 deg/s over the last 1 s.
//!
//! That is "settled", the paper's sense, and a slow but stable loop fails it: the
//! paper's DLQR weights on the motor model settle from 1.5 deg/s within 5 s, although
//! the daemon balances that controller from a 10 deg/s push. **Converges**, the sense
//! a user means by "recovers" ([`ConvergenceCriterion`]): the run stays inside the
//! same limits and, by the end of a horizon long enough for the loop's slowest pole,
//! its state is inside the certified invariant ellipsoid of the linear loop
//! ([`crate::constrained::invariant_ellipsoid`]), where the feedback never saturates and
//! the state provably decays. [`max_recoverable`] searches with the first,
//! [`max_recoverable_converging`] with the second; a figure says which.
//!
//! A run of [`crate::simulation::simulate`] is judged afterwards: [`SimResult::judge`]
//! scores it ([`Metrics`]) and gives the verdict ([`Outcome`]); [`simulate_judged`] does
//! both in one call, the common case.

use nalgebra::{DMatrix, DVector, SVector};
use serde::{Deserialize, Serialize};
use standstill_dynamics::{Model, state};

use crate::ControlError;
use crate::analysis::spectral_radius;
use crate::constrained::{InvariantEllipsoid, invariant_ellipsoid};
use crate::metrics::Metrics;
use crate::simulation::{SimRun, SimSettings, StateFeedback, Termination, Trajectory, simulate};

/// When a completed run counts as converged to upright.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RecoveryCriteria {
    /// Length of the final part of the horizon that must be upright, s (default 1 s).
    pub final_window_s: f64,
    /// Largest |roll| allowed in that window, rad (default 0.5 deg).
    pub roll_tolerance_rad: f64,
    /// Largest |roll rate| allowed in that window, rad/s (default 2 deg/s).
    pub roll_rate_tolerance_rad_s: f64,
}

impl Default for RecoveryCriteria {
    fn default() -> Self {
        Self {
            final_window_s: 1.0,
            roll_tolerance_rad: 0.5_f64.to_radians(),
            roll_rate_tolerance_rad_s: 2.0_f64.to_radians(),
        }
    }
}

/// How a run ended, judged by [`RecoveryCriteria`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Outcome {
    /// Stayed within the limits and converged to upright.
    Recovered,
    /// Left the roll limit (fallen) or the pendulum limit at `t_s`.
    Fell {
        /// When, s.
        t_s: f64,
    },
    /// Stayed within the limits but was not upright over the final window.
    NotSettled,
    /// The numerical state blew up (NaN or infinity) at `t_s`.
    Diverged {
        /// When, s.
        t_s: f64,
    },
}

impl Outcome {
    /// Whether this is [`Outcome::Recovered`].
    pub fn is_recovered(&self) -> bool {
        matches!(self, Outcome::Recovered)
    }
}

impl RecoveryCriteria {
    /// Checks that the tolerances and the window are positive and finite.
    ///
    /// # Errors
    /// [`ControlError::InvalidArgument`] naming the field.
    pub fn validate(&self) -> Result<(), ControlError> {
        for (what, v) in [
            ("recovery.final_window_s", self.final_window_s),
            ("recovery.roll_tolerance_rad", self.roll_tolerance_rad),
            (
                "recovery.roll_rate_tolerance_rad_s",
                self.roll_rate_tolerance_rad_s,
            ),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ControlError::InvalidArgument {
                    what,
                    reason: format!("must be non-negative and finite, got {v}"),
                });
            }
        }
        Ok(())
    }

    /// Judges a run: its termination, then the final window of its trajectory.
    ///
    /// # Example
    /// ```
    /// # use standstill_control::recovery::{Outcome, RecoveryCriteria};
    /// # use standstill_control::simulation::{Termination, Trajectory};
    /// # use standstill_dynamics::nalgebra::SVector;
    /// let mut run = Trajectory::<2, 1>::default();
    /// for k in 0..=30 {
    ///     let roll = 0.1 * (-(k as f64) / 3.0).exp();
    ///     run.push(0.1 * k as f64, SVector::<f64, 2>::new(roll, 0.0), SVector::<f64, 1>::zeros());
    /// }
    /// let criteria = RecoveryCriteria::default();
    /// assert_eq!(criteria.judge(&run, Termination::Completed), Outcome::Recovered);
    /// assert_eq!(
    ///     criteria.judge(&run, Termination::RollLimit { t_s: 3.0 }),
    ///     Outcome::Fell { t_s: 3.0 }
    /// );
    /// ```
    pub fn judge<const NX: usize, const NU: usize>(
        &self,
        trajectory: &Trajectory<NX, NU>,
        termination: Termination,
    ) -> Outcome {
        match termination {
            Termination::NonFinite { t_s } => return Outcome::Diverged { t_s },
            Termination::RollLimit { t_s } | Termination::PendulumLimit { t_s } => {
                return Outcome::Fell { t_s };
            }
            Termination::Completed => {}
        }
        let Some(&t_end) = trajectory.t_s.last() else {
            return Outcome::NotSettled;
        };
        let from = t_end - self.final_window_s;
        let upright = trajectory
            .t_s
            .iter()
            .zip(&trajectory.x)
            .filter(|(t, _)| **t >= from - 1e-12)
            .all(|(_, x)| {
                let roll = x[state::ROLL].abs();
                let rate = if NX > state::ROLL_RATE {
                    x[state::ROLL_RATE].abs()
                } else {
                    0.0
                };
                roll <= self.roll_tolerance_rad && rate <= self.roll_rate_tolerance_rad_s
            });
        if upright {
            Outcome::Recovered
        } else {
            Outcome::NotSettled
        }
    }
}

/// A judged run: the run of [`simulate`], its metrics and its verdict.
#[derive(Debug, Clone, PartialEq)]
pub struct SimResult<const NX: usize, const NU: usize> {
    /// The recorded trajectory.
    pub trajectory: Trajectory<NX, NU>,
    /// Why the run ended.
    pub termination: Termination,
    /// Metrics of the recorded trajectory.
    pub metrics: Metrics,
    /// Recovered or not, by the criteria it was judged with.
    pub outcome: Outcome,
}

impl<const NX: usize, const NU: usize> SimResult<NX, NU> {
    /// Scores `run` and judges it by `criteria`.
    pub fn judge(run: SimRun<NX, NU>, criteria: &RecoveryCriteria) -> Self {
        let metrics = Metrics::of_run(&run);
        let outcome = criteria.judge(&run.trajectory, run.termination);
        Self {
            trajectory: run.trajectory,
            termination: run.termination,
            metrics,
            outcome,
        }
    }
}

/// "Converges": the run stays inside the limits and ends inside the certified region of
/// the linear loop, within a horizon long enough for its slowest pole (see the module
/// docs). The region is the closed-form invariant ellipsoid of the discrete linear loop
/// `A_d - B_d K` under the input limit (Lyapunov weight the identity): inside it the
/// linear loop never saturates and `x' P x` strictly decreases, so a state there is on
/// its way to upright without further help from the nonlinearity, which is small that
/// close to upright.
#[derive(Debug, Clone, PartialEq)]
pub struct ConvergenceCriterion {
    /// The certified region.
    pub region: InvariantEllipsoid,
    /// Spectral radius of the discrete linear loop (its slowest pole's modulus).
    pub slowest_pole: f64,
    /// Time for the slowest pole to shrink a state a thousandfold, s:
    /// `ln(1000) dt / -ln(slowest_pole)`.
    pub slowest_decay_s: f64,
}

impl ConvergenceCriterion {
    /// The criterion of the loop `x+ = A_d x + B_d u`, `u = -K x` clipped to
    /// `|u_j| <= input_limit_j`, sampled at `period_s` (for a continuous feedback, the
    /// model discretized at any short period).
    ///
    /// # Errors
    /// Those of [`crate::constrained::invariant_ellipsoid`] (shapes, an unstable linear
    /// loop, bad limits); [`ControlError::InvalidArgument`] for a period that is not
    /// positive.
    pub fn for_linear_loop(
        a_d: &DMatrix<f64>,
        b_d: &DMatrix<f64>,
        k: &DMatrix<f64>,
        input_limit: &[f64],
        period_s: f64,
    ) -> Result<Self, ControlError> {
        if !(period_s.is_finite() && period_s > 0.0) {
            return Err(ControlError::InvalidArgument {
                what: "period_s",
                reason: format!("must be positive and finite, got {period_s}"),
            });
        }
        let n = a_d.nrows();
        let region = invariant_ellipsoid(a_d, b_d, k, &DMatrix::identity(n, n), input_limit, &[])?;
        let slowest_pole = spectral_radius(&(a_d - b_d * k))?;
        let slowest_decay_s = 1000f64.ln() * period_s / -slowest_pole.ln();
        Ok(Self {
            region,
            slowest_pole,
            slowest_decay_s,
        })
    }

    /// The horizon a run needs: the settings' own, or the slowest pole's thousandfold
    /// decay time if that is longer.
    pub fn horizon_s(&self, settings_duration_s: f64) -> f64 {
        settings_duration_s.max(self.slowest_decay_s)
    }

    /// Judges a run: [`Outcome::Fell`] or [`Outcome::Diverged`] by its termination as
    /// the settle criterion does; a completed run is [`Outcome::Recovered`] when its last
    /// recorded state is in the region, else [`Outcome::NotSettled`].
    pub fn judge<const NX: usize, const NU: usize>(
        &self,
        trajectory: &Trajectory<NX, NU>,
        termination: Termination,
    ) -> Outcome {
        match termination {
            Termination::NonFinite { t_s } => Outcome::Diverged { t_s },
            Termination::RollLimit { t_s } | Termination::PendulumLimit { t_s } => {
                Outcome::Fell { t_s }
            }
            Termination::Completed => {
                let inside = trajectory.x.last().is_some_and(|x| {
                    self.region
                        .contains(&DVector::from_column_slice(x.as_slice()))
                        .unwrap_or(false)
                });
                if inside {
                    Outcome::Recovered
                } else {
                    Outcome::NotSettled
                }
            }
        }
    }
}

/// [`simulate`], then [`SimResult::judge`] by `criteria`.
///
/// # Errors
/// Bad `settings` or `criteria` ([`SimSettings::validate`],
/// [`RecoveryCriteria::validate`]), or any error of [`simulate`].
pub fn simulate_judged<M, const NX: usize, const NU: usize>(
    model: &M,
    feedback: &StateFeedback<NX, NU>,
    x0: &SVector<f64, NX>,
    settings: &SimSettings<NX>,
    criteria: &RecoveryCriteria,
) -> Result<SimResult<NX, NU>, ControlError>
where
    M: Model<NX, NU> + ?Sized,
{
    // The settings first, then the criteria: the order in which a bad value is reported
    // is the one from before the judging left the simulator.
    settings.validate()?;
    criteria.validate()?;
    let run = simulate(model, feedback, x0, settings)?;
    Ok(SimResult::judge(run, criteria))
}

/// Which initial condition [`max_recoverable`] grows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Disturbance {
    /// The initial roll angle, rad.
    Roll,
    /// The initial roll rate, rad/s.
    RollRate,
}

impl Disturbance {
    /// The state index this disturbance sets.
    pub fn state_index(self) -> usize {
        match self {
            Disturbance::Roll => state::ROLL,
            Disturbance::RollRate => state::ROLL_RATE,
        }
    }
}

/// Settings of [`max_recoverable`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RecoverySearch {
    /// First magnitude tried, rad or rad/s (> 0).
    pub initial_guess: f64,
    /// Largest magnitude considered; if it recovers, the search stops there.
    pub max_magnitude: f64,
    /// Bracketing stops below this magnitude: nothing recovers (> 0).
    pub min_magnitude: f64,
    /// Bisection stops when the bracket is narrower than this, absolute.
    pub tolerance: f64,
    /// Cap on the number of simulations (bracketing and bisection together).
    pub max_simulations: usize,
}

impl Default for RecoverySearch {
    /// Suits a roll rate in rad/s: start at 10 deg/s, up to 10 rad/s, to 0.01 deg/s.
    fn default() -> Self {
        Self {
            initial_guess: 10.0_f64.to_radians(),
            max_magnitude: 10.0,
            min_magnitude: 1e-3_f64.to_radians(),
            tolerance: 0.01_f64.to_radians(),
            max_simulations: 60,
        }
    }
}

/// How the search for the largest recoverable disturbance ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum RecoveryStatus {
    /// A bracket `[recovered, failed]` narrower than the tolerance was found.
    Converged,
    /// Even [`RecoverySearch::max_magnitude`] recovers: the limit is at least that.
    RecoversAtMax,
    /// Nothing down to [`RecoverySearch::min_magnitude`] recovers.
    NoneRecovers,
    /// The simulation cap was hit; the bracket is wider than the tolerance.
    SimulationCap,
}

/// The result of [`max_recoverable`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RecoverableLimit {
    /// The largest magnitude found to recover (0 if none did), rad or rad/s.
    pub recovered: f64,
    /// The smallest magnitude found to fail above it (`None` if none failed).
    pub failed: Option<f64>,
    /// How the search ended.
    pub status: RecoveryStatus,
    /// Simulations run.
    pub simulations: usize,
}

/// The largest initial roll rate (or roll angle) along `direction` (positive side) from
/// which the design recovers: `x0 = base + magnitude * e_direction`.
///
/// Bracketing: from `initial_guess`, double while recovered (up to `max_magnitude`) or
/// halve while not (down to `min_magnitude`); then bisect the bracket
/// `[recovered, failed]` down to `tolerance`. Each probe is a full nonlinear
/// [`simulate`] judged by the settings' [`RecoveryCriteria`]. The set of recoverable
/// magnitudes need not be an interval; bisection finds one boundary of it, the first
/// one above a recovered magnitude that the bracketing saw.
/// The limit belongs to the settings: a longer horizon or looser
/// [`RecoveryCriteria`] lets slower recoveries near the boundary count.
///
/// # Example
/// ```
/// # use standstill_control::recovery::{max_recoverable, Disturbance, RecoveryCriteria, RecoverySearch, RecoveryStatus};
/// # use standstill_control::simulation::{SimSettings, StateFeedback};
/// # use standstill_dynamics::{Model, nalgebra::{SMatrix, SVector}};
/// // roll' = roll + u, |u| <= 1, u = -3 roll: recovers iff |roll0| < 1.
/// struct Unstable;
/// impl Model<2, 1> for Unstable {
///     fn f(&self, x: &SVector<f64, 2>, u: &SVector<f64, 1>) -> SVector<f64, 2> {
///         SVector::<f64, 2>::new(x[0] + u[0], -x[1])
///     }
///     fn jacobians(&self, _: &SVector<f64, 2>, _: &SVector<f64, 1>)
///         -> (SMatrix<f64, 2, 2>, SMatrix<f64, 2, 1>) {
///         (SMatrix::<f64, 2, 2>::new(1.0, 0.0, 0.0, -1.0), SMatrix::<f64, 2, 1>::new(1.0, 0.0))
///     }
///     fn energy(&self, _: &SVector<f64, 2>) -> f64 { 0.0 }
///     fn state_names(&self) -> [&'static str; 2] { ["roll", "roll_rate"] }
///     fn input_names(&self) -> [&'static str; 1] { ["motor_torque"] }
/// }
/// let mut settings = SimSettings::torque_model(25.0, 1.0);
/// settings.internal_step_s = 0.01;
/// settings.limits.max_roll_rad = Some(2.0);
/// let search = RecoverySearch { initial_guess: 0.3, max_magnitude: 1.9, min_magnitude: 1e-3,
///                               tolerance: 1e-4, max_simulations: 60 };
/// let limit = max_recoverable(
///     &Unstable,
///     &StateFeedback::continuous(SMatrix::<f64, 1, 2>::new(3.0, 0.0)),
///     &SVector::<f64, 2>::zeros(),
///     Disturbance::Roll,
///     &settings,
///     &RecoveryCriteria::default(),
///     &search,
/// )?;
/// assert_eq!(limit.status, RecoveryStatus::Converged);
/// assert!((limit.recovered - 1.0).abs() < 1e-3);
/// # Ok::<(), standstill_control::ControlError>(())
/// ```
///
/// # Errors
/// [`ControlError::InvalidArgument`] for bad search settings or a direction the model
/// does not have; any error of [`simulate`].
pub fn max_recoverable<M, const NX: usize, const NU: usize>(
    model: &M,
    feedback: &StateFeedback<NX, NU>,
    base: &SVector<f64, NX>,
    direction: Disturbance,
    settings: &SimSettings<NX>,
    criteria: &RecoveryCriteria,
    search: &RecoverySearch,
) -> Result<RecoverableLimit, ControlError>
where
    M: Model<NX, NU> + ?Sized,
{
    let idx = checked_search::<NX>(direction, search)?;
    settings.validate()?;
    criteria.validate()?;
    boundary_search(search, |magnitude| {
        let mut x0 = *base;
        x0[idx] += magnitude;
        let run = simulate(model, feedback, &x0, settings)?;
        Ok(criteria
            .judge(&run.trajectory, run.termination)
            .is_recovered())
    })
}

/// [`max_recoverable`] by the "converges" criterion: each probe runs for
/// [`ConvergenceCriterion::horizon_s`] (the settings' duration or longer) and is judged by
/// [`ConvergenceCriterion::judge`].
///
/// # Errors
/// As [`max_recoverable`].
pub fn max_recoverable_converging<M, const NX: usize, const NU: usize>(
    model: &M,
    feedback: &StateFeedback<NX, NU>,
    base: &SVector<f64, NX>,
    direction: Disturbance,
    settings: &SimSettings<NX>,
    criterion: &ConvergenceCriterion,
    search: &RecoverySearch,
) -> Result<RecoverableLimit, ControlError>
where
    M: Model<NX, NU> + ?Sized,
{
    let idx = checked_search::<NX>(direction, search)?;
    let mut along = SVector::<f64, NX>::zeros();
    along[idx] = 1.0;
    max_recoverable_converging_along(model, feedback, base, &along, settings, criterion, search)
}

/// [`max_recoverable_converging`] along any direction of the state space: the largest
/// `s` with `base + s direction` converging (`direction` as given, not normalized; the
/// magnitudes of `search` are multiples of it). The slices of the recoverable set in a
/// plane of two states are this over the directions of that plane.
///
/// # Errors
/// As [`max_recoverable`]; [`ControlError::InvalidArgument`] for a direction that is
/// zero or not finite.
pub fn max_recoverable_converging_along<M, const NX: usize, const NU: usize>(
    model: &M,
    feedback: &StateFeedback<NX, NU>,
    base: &SVector<f64, NX>,
    direction: &SVector<f64, NX>,
    settings: &SimSettings<NX>,
    criterion: &ConvergenceCriterion,
    search: &RecoverySearch,
) -> Result<RecoverableLimit, ControlError>
where
    M: Model<NX, NU> + ?Sized,
{
    check_search(search)?;
    if direction.iter().any(|v| !v.is_finite()) || direction.norm() == 0.0 {
        return Err(ControlError::InvalidArgument {
            what: "direction",
            reason: format!("{direction:?} is zero or not finite"),
        });
    }
    settings.validate()?;
    if criterion.region.p.nrows() != NX {
        return Err(ControlError::Shape {
            what: format!(
                "the criterion's region has {} states, the model {NX}",
                criterion.region.p.nrows()
            ),
        });
    }
    let settings = SimSettings {
        duration_s: criterion.horizon_s(settings.duration_s),
        ..*settings
    };
    boundary_search(search, |magnitude| {
        let x0 = *base + direction * magnitude;
        let run = simulate(model, feedback, &x0, &settings)?;
        Ok(criterion
            .judge(&run.trajectory, run.termination)
            .is_recovered())
    })
}

/// The direction's state index, after checking it and the search settings.
fn checked_search<const NX: usize>(
    direction: Disturbance,
    search: &RecoverySearch,
) -> Result<usize, ControlError> {
    let idx = direction.state_index();
    if idx >= NX {
        return Err(ControlError::InvalidArgument {
            what: "direction",
            reason: format!("the model has {NX} states, no state {idx}"),
        });
    }
    check_search(search)?;
    Ok(idx)
}

/// The search settings are consistent: positive magnitudes in order, a positive
/// tolerance.
fn check_search(search: &RecoverySearch) -> Result<(), ControlError> {
    let positive = |v: f64| v.is_finite() && v > 0.0;
    if !(positive(search.initial_guess)
        && positive(search.max_magnitude)
        && positive(search.min_magnitude)
        && positive(search.tolerance)
        && search.min_magnitude <= search.initial_guess
        && search.initial_guess <= search.max_magnitude)
    {
        return Err(ControlError::InvalidArgument {
            what: "search",
            reason: format!(
                "need 0 < min_magnitude <= initial_guess <= max_magnitude and tolerance > 0, got {search:?}"
            ),
        });
    }
    Ok(())
}

/// The search of [`max_recoverable`] around any trial: `recovers(magnitude)` runs one
/// and says whether it recovered. The bracketing and bisection are the same (see
/// [`max_recoverable`]); what a trial is, and what "recovered" means for it, belongs to
/// the caller (e.g. the daemon's offline loop, with the deployed step and its safety
/// machine in the loop).
///
/// # Errors
/// [`ControlError::InvalidArgument`] (into `E`) for bad search settings; any error of
/// `recovers`.
pub fn search_recoverable<E: From<ControlError>>(
    search: &RecoverySearch,
    recovers: impl FnMut(f64) -> Result<bool, E>,
) -> Result<RecoverableLimit, E> {
    check_search(search)?;
    boundary_search(search, recovers)
}

/// Bracketing and bisection of the boundary of the magnitudes `recovers` accepts.
fn boundary_search<E>(
    search: &RecoverySearch,
    mut probe: impl FnMut(f64) -> Result<bool, E>,
) -> Result<RecoverableLimit, E> {
    // A cell, so that the probe closure and the loops below can both see the count.
    let count = std::cell::Cell::new(0usize);
    let mut recovers = |magnitude: f64| -> Result<bool, E> {
        count.set(count.get() + 1);
        probe(magnitude)
    };

    // Bracketing.
    let mut lo: f64; // recovered
    let mut hi: f64; // failed
    let mut m = search.initial_guess;
    if recovers(m)? {
        lo = m;
        loop {
            if lo >= search.max_magnitude {
                return Ok(RecoverableLimit {
                    recovered: lo,
                    failed: None,
                    status: RecoveryStatus::RecoversAtMax,
                    simulations: count.get(),
                });
            }
            if count.get() >= search.max_simulations {
                return Ok(RecoverableLimit {
                    recovered: lo,
                    failed: None,
                    status: RecoveryStatus::SimulationCap,
                    simulations: count.get(),
                });
            }
            m = (2.0 * lo).min(search.max_magnitude);
            if recovers(m)? {
                lo = m;
            } else {
                hi = m;
                break;
            }
        }
    } else {
        hi = m;
        loop {
            if hi <= search.min_magnitude {
                return Ok(RecoverableLimit {
                    recovered: 0.0,
                    failed: Some(hi),
                    status: RecoveryStatus::NoneRecovers,
                    simulations: count.get(),
                });
            }
            if count.get() >= search.max_simulations {
                return Ok(RecoverableLimit {
                    recovered: 0.0,
                    failed: Some(hi),
                    status: RecoveryStatus::SimulationCap,
                    simulations: count.get(),
                });
            }
            m = (0.5 * hi).max(search.min_magnitude);
            if recovers(m)? {
                lo = m;
                break;
            }
            hi = m;
        }
    }

    // Bisection of [lo (recovered), hi (failed)].
    while hi - lo > search.tolerance {
        if count.get() >= search.max_simulations {
            return Ok(RecoverableLimit {
                recovered: lo,
                failed: Some(hi),
                status: RecoveryStatus::SimulationCap,
                simulations: count.get(),
            });
        }
        let mid = 0.5 * (lo + hi);
        if recovers(mid)? {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(RecoverableLimit {
        recovered: lo,
        failed: Some(hi),
        status: RecoveryStatus::Converged,
        simulations: count.get(),
    })
}
