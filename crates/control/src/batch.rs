//! Many closed-loop runs at once, split over the cores by rayon: judged runs from many
//! initial states ([`simulate_judged_batch`]), the recovery map over a grid of two state
//! axes ([`recovery_map`]) and the largest recoverable disturbance of many gains
//! ([`max_recoverable_batch`]).
//!
//! **Bit-identical whatever the thread count.** Each run is a pure function of its own
//! input (the simulator's noise generator is seeded per run from the settings, nothing
//! is shared between runs), and the results are collected in input order; so the
//! results are the same bits on one thread, on two, or in any rayon pool the caller
//! installs (`rayon::ThreadPool::install`). A run's error is reported for the first
//! failing input in input order, whichever thread met it first.
//!
//! The calls run on the current rayon pool: the global one (`RAYON_NUM_THREADS`), or the
//! pool a caller has entered with `install`. Each run keeps only its summary
//! ([`RunSummary`]: verdict, termination, metrics), not its trajectory, so a
//! 10,000-cell map holds 10,000 summaries; the trajectory a run records while it runs
//! is its one allocation (three vectors, freed when the run is judged).

use nalgebra::SVector;
use rayon::prelude::*;
use standstill_dynamics::Model;

use crate::ControlError;
use crate::metrics::Metrics;
use crate::recovery::{
    Disturbance, Outcome, RecoverableLimit, RecoveryCriteria, RecoverySearch, max_recoverable,
};
use crate::simulation::{SimSettings, StateFeedback, Termination, simulate};

/// Most runs one rayon task takes. A run is a whole simulation (tens of microseconds at
/// least), so tasks this small cost nothing in scheduling, and no thread is left idle at
/// the end of a batch while another works through a long chunk (rayon's default
/// splitting leaves chunks of a quarter of the batch unsplit unless they are stolen).
pub(crate) const RUNS_PER_TASK: usize = 4;

/// What is kept of one judged run in a batch: its verdict and metrics, not its
/// trajectory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunSummary {
    /// Recovered or not, by the criteria of the batch.
    pub outcome: Outcome,
    /// Why the run ended.
    pub termination: Termination,
    /// Metrics of the recorded trajectory ([`Metrics::of_run`]).
    pub metrics: Metrics,
}

/// One axis of a [`recovery_map`]: which state it sets and the values it takes.
#[derive(Debug, Clone, PartialEq)]
pub struct MapAxis {
    /// The state index (e.g. [`standstill_dynamics::state::ROLL`]).
    pub state: usize,
    /// The initial values of that state, in the state's unit; any order, any count.
    pub values: Vec<f64>,
}

/// The result of [`recovery_map`]: one [`RunSummary`] per grid cell.
#[derive(Debug, Clone, PartialEq)]
pub struct RecoveryMap {
    /// The two axes, as given.
    pub axes: [MapAxis; 2],
    /// The cells in row-major order: cell `(i, j)` (value `i` of the first axis, `j` of
    /// the second) is `cells[i * axes[1].values.len() + j]`.
    pub cells: Vec<RunSummary>,
}

impl RecoveryMap {
    /// `(len of the first axis, len of the second)`.
    pub fn shape(&self) -> (usize, usize) {
        (self.axes[0].values.len(), self.axes[1].values.len())
    }

    /// The cell `(i, j)`, or `None` outside the grid.
    pub fn cell(&self, i: usize, j: usize) -> Option<&RunSummary> {
        let (n0, n1) = self.shape();
        if i < n0 && j < n1 {
            self.cells.get(i * n1 + j)
        } else {
            None
        }
    }

    /// Whether the cell `(i, j)` recovered (`false` outside the grid).
    pub fn recovered(&self, i: usize, j: usize) -> bool {
        self.cell(i, j).is_some_and(|c| c.outcome.is_recovered())
    }
}

/// The initial state of the cell `(i, j)` of a grid: `base` with the two axes' states set
/// to their values.
fn grid_state<const NX: usize>(
    base: &SVector<f64, NX>,
    axes: &[MapAxis; 2],
    i: usize,
    j: usize,
) -> SVector<f64, NX> {
    let mut x0 = *base;
    x0[axes[0].state] = axes[0].values[i];
    x0[axes[1].state] = axes[1].values[j];
    x0
}

/// Results in input order, or the error of the first failing input in input order
/// (not whichever thread failed first), so that the error too is the same on any pool.
fn first_error<T>(results: Vec<Result<T, ControlError>>) -> Result<Vec<T>, ControlError> {
    results.into_iter().collect()
}

/// Checks that a state or gain holds only finite numbers; the error names the input.
fn check_finite<'a>(
    what: &'static str,
    values: impl IntoIterator<Item = &'a f64>,
    index: Option<usize>,
) -> Result<(), ControlError> {
    if values.into_iter().all(|v| v.is_finite()) {
        return Ok(());
    }
    Err(ControlError::InvalidArgument {
        what,
        reason: match index {
            Some(i) => format!("entry {i} has a non-finite value"),
            None => "has a non-finite value".into(),
        },
    })
}

/// One run of [`simulate`] judged by `criteria`, keeping its summary only.
fn summary<M, const NX: usize, const NU: usize>(
    model: &M,
    feedback: &StateFeedback<NX, NU>,
    x0: &SVector<f64, NX>,
    settings: &SimSettings<NX>,
    criteria: &RecoveryCriteria,
) -> Result<RunSummary, ControlError>
where
    M: Model<NX, NU> + ?Sized,
{
    let run = simulate(model, feedback, x0, settings)?;
    Ok(RunSummary {
        outcome: criteria.judge(&run.trajectory, run.termination),
        termination: run.termination,
        metrics: Metrics::of_run(&run),
    })
}

/// [`crate::recovery::simulate_judged`] from every initial state of `x0s`, in parallel; the
/// summaries in the order of `x0s`, the same bits on any number of threads.
///
/// # Example
/// ```
/// # use standstill_control::batch::simulate_judged_batch;
/// # use standstill_control::recovery::{simulate_judged, RecoveryCriteria};
/// # use standstill_control::simulation::{SimSettings, StateFeedback};
/// # use standstill_dynamics::{Model, nalgebra::{SMatrix, SVector}};
/// # struct Unstable;
/// # impl Model<2, 1> for Unstable {
/// #     fn f(&self, x: &SVector<f64, 2>, u: &SVector<f64, 1>) -> SVector<f64, 2> {
/// #         SVector::<f64, 2>::new(x[0] + u[0], -x[1])
/// #     }
/// #     fn jacobians(&self, _: &SVector<f64, 2>, _: &SVector<f64, 1>)
/// #         -> (SMatrix<f64, 2, 2>, SMatrix<f64, 2, 1>) {
/// #         (SMatrix::<f64, 2, 2>::new(1.0, 0.0, 0.0, -1.0), SMatrix::<f64, 2, 1>::new(1.0, 0.0))
/// #     }
/// #     fn energy(&self, _: &SVector<f64, 2>) -> f64 { 0.0 }
/// #     fn state_names(&self) -> [&'static str; 2] { ["roll", "roll_rate"] }
/// #     fn input_names(&self) -> [&'static str; 1] { ["motor_torque"] }
/// # }
/// // roll' = roll + u, |u| <= 1, u = -3 roll: recovers iff |roll0| < 1.
/// let feedback = StateFeedback::continuous(SMatrix::<f64, 1, 2>::new(3.0, 0.0));
/// let mut settings = SimSettings::torque_model(25.0, 1.0);
/// settings.internal_step_s = 0.01;
/// settings.limits.max_roll_rad = Some(2.0);
/// let x0s = [0.5, 0.9, 1.1].map(|r| SVector::<f64, 2>::new(r, 0.0));
/// let criteria = RecoveryCriteria::default();
/// let runs = simulate_judged_batch(&Unstable, &feedback, &x0s, &settings, &criteria)?;
/// let recovered: Vec<bool> = runs.iter().map(|r| r.outcome.is_recovered()).collect();
/// assert_eq!(recovered, [true, true, false]);
/// let one = simulate_judged(&Unstable, &feedback, &x0s[2], &settings, &criteria)?;
/// assert_eq!(runs[2].metrics, one.metrics);
/// # Ok::<(), standstill_control::ControlError>(())
/// ```
///
/// # Errors
/// Bad `settings` or `criteria` (checked once, before any run), a non-finite gain, an
/// initial state with a non-finite entry ([`ControlError::InvalidArgument`] `x0s`
/// naming its index), or the error of the first failing run.
pub fn simulate_judged_batch<M, const NX: usize, const NU: usize>(
    model: &M,
    feedback: &StateFeedback<NX, NU>,
    x0s: &[SVector<f64, NX>],
    settings: &SimSettings<NX>,
    criteria: &RecoveryCriteria,
) -> Result<Vec<RunSummary>, ControlError>
where
    M: Model<NX, NU> + Sync + ?Sized,
{
    settings.validate()?;
    criteria.validate()?;
    if feedback.gain.iter().any(|v| !v.is_finite()) {
        return Err(ControlError::NonFinite { what: "gain K" });
    }
    for (i, x0) in x0s.iter().enumerate() {
        check_finite("x0s", x0.iter(), Some(i))?;
    }
    first_error(
        x0s.par_iter()
            .with_max_len(RUNS_PER_TASK)
            .map(|x0| summary(model, feedback, x0, settings, criteria))
            .collect(),
    )
}

/// The recovery map of one design: the closed loop judged from every initial state of
/// the grid `axes[0].values x axes[1].values` (the two axes' states set to their values,
/// every other state from `base`), in parallel, in row-major order (see
/// [`RecoveryMap::cells`]), the same bits on any number of threads.
///
/// A cell is exactly the run [`crate::recovery::simulate_judged`] makes from its initial
/// state, and the cell whose value along [`Disturbance::state_index`] equals
/// `base + magnitude` is the probe [`max_recoverable`] makes at that magnitude.
///
/// # Example
/// ```
/// # use standstill_control::batch::{recovery_map, MapAxis};
/// # use standstill_control::recovery::RecoveryCriteria;
/// # use standstill_control::simulation::{SimSettings, StateFeedback};
/// # use standstill_dynamics::{Model, nalgebra::{SMatrix, SVector}};
/// # struct Unstable;
/// # impl Model<2, 1> for Unstable {
/// #     fn f(&self, x: &SVector<f64, 2>, u: &SVector<f64, 1>) -> SVector<f64, 2> {
/// #         SVector::<f64, 2>::new(x[0] + u[0], -x[1])
/// #     }
/// #     fn jacobians(&self, _: &SVector<f64, 2>, _: &SVector<f64, 1>)
/// #         -> (SMatrix<f64, 2, 2>, SMatrix<f64, 2, 1>) {
/// #         (SMatrix::<f64, 2, 2>::new(1.0, 0.0, 0.0, -1.0), SMatrix::<f64, 2, 1>::new(1.0, 0.0))
/// #     }
/// #     fn energy(&self, _: &SVector<f64, 2>) -> f64 { 0.0 }
/// #     fn state_names(&self) -> [&'static str; 2] { ["roll", "roll_rate"] }
/// #     fn input_names(&self) -> [&'static str; 1] { ["motor_torque"] }
/// # }
/// let feedback = StateFeedback::continuous(SMatrix::<f64, 1, 2>::new(3.0, 0.0));
/// let mut settings = SimSettings::torque_model(25.0, 1.0);
/// settings.internal_step_s = 0.01;
/// settings.limits.max_roll_rad = Some(2.0);
/// let axes = [
///     MapAxis { state: 0, values: vec![-1.5, -0.5, 0.5, 1.5] },
///     MapAxis { state: 1, values: vec![0.0, 0.1] },
/// ];
/// let map = recovery_map(&Unstable, &feedback, &SVector::zeros(), axes, &settings,
///                        &RecoveryCriteria::default())?;
/// assert_eq!(map.shape(), (4, 2));
/// assert!(!map.recovered(0, 0) && map.recovered(1, 1) && map.recovered(2, 0) && !map.recovered(3, 1));
/// # Ok::<(), standstill_control::ControlError>(())
/// ```
///
/// # Errors
/// An axis state the model does not have, a non-finite axis value or `base`
/// ([`ControlError::InvalidArgument`] naming `axes[0]`, `axes[1]` or `base`), and the
/// errors of [`simulate_judged_batch`].
pub fn recovery_map<M, const NX: usize, const NU: usize>(
    model: &M,
    feedback: &StateFeedback<NX, NU>,
    base: &SVector<f64, NX>,
    axes: [MapAxis; 2],
    settings: &SimSettings<NX>,
    criteria: &RecoveryCriteria,
) -> Result<RecoveryMap, ControlError>
where
    M: Model<NX, NU> + Sync + ?Sized,
{
    settings.validate()?;
    criteria.validate()?;
    if feedback.gain.iter().any(|v| !v.is_finite()) {
        return Err(ControlError::NonFinite { what: "gain K" });
    }
    check_finite("base", base.iter(), None)?;
    for (what, axis) in [("axes[0]", &axes[0]), ("axes[1]", &axes[1])] {
        if axis.state >= NX {
            return Err(ControlError::InvalidArgument {
                what,
                reason: format!("the model has {NX} states, no state {}", axis.state),
            });
        }
        check_finite(what, axis.values.iter(), None)?;
    }
    if axes[0].state == axes[1].state {
        return Err(ControlError::InvalidArgument {
            what: "axes",
            reason: format!("both axes set state {}", axes[0].state),
        });
    }
    let n1 = axes[1].values.len();
    let cells = axes[0].values.len() * n1;
    let results: Vec<Result<RunSummary, ControlError>> = (0..cells)
        .into_par_iter()
        .with_max_len(RUNS_PER_TASK)
        .map(|k| {
            let x0 = grid_state(base, &axes, k / n1, k % n1);
            summary(model, feedback, &x0, settings, criteria)
        })
        .collect();
    let cells = first_error(results)?;
    Ok(RecoveryMap { axes, cells })
}

/// [`max_recoverable`] of every gain of `feedbacks`, in parallel (one search per gain,
/// each search serial), in the order of `feedbacks`, the same bits on any number of
/// threads.
///
/// # Example
/// ```
/// # use standstill_control::batch::max_recoverable_batch;
/// # use standstill_control::recovery::{Disturbance, RecoveryCriteria, RecoverySearch};
/// # use standstill_control::simulation::{SimSettings, StateFeedback};
/// # use standstill_dynamics::{Model, nalgebra::{SMatrix, SVector}};
/// # struct Unstable;
/// # impl Model<2, 1> for Unstable {
/// #     fn f(&self, x: &SVector<f64, 2>, u: &SVector<f64, 1>) -> SVector<f64, 2> {
/// #         SVector::<f64, 2>::new(x[0] + u[0], -x[1])
/// #     }
/// #     fn jacobians(&self, _: &SVector<f64, 2>, _: &SVector<f64, 1>)
/// #         -> (SMatrix<f64, 2, 2>, SMatrix<f64, 2, 1>) {
/// #         (SMatrix::<f64, 2, 2>::new(1.0, 0.0, 0.0, -1.0), SMatrix::<f64, 2, 1>::new(1.0, 0.0))
/// #     }
/// #     fn energy(&self, _: &SVector<f64, 2>) -> f64 { 0.0 }
/// #     fn state_names(&self) -> [&'static str; 2] { ["roll", "roll_rate"] }
/// #     fn input_names(&self) -> [&'static str; 1] { ["motor_torque"] }
/// # }
/// let mut settings = SimSettings::torque_model(25.0, 1.0);
/// settings.internal_step_s = 0.01;
/// settings.limits.max_roll_rad = Some(2.0);
/// let search = RecoverySearch { initial_guess: 0.3, max_magnitude: 1.9, min_magnitude: 1e-3,
///                               tolerance: 1e-4, max_simulations: 60 };
/// let gains = [2.0, 3.0].map(|k| StateFeedback::continuous(SMatrix::<f64, 1, 2>::new(k, 0.0)));
/// let limits = max_recoverable_batch(&Unstable, &gains, &SVector::zeros(), Disturbance::Roll,
///                                    &settings, &RecoveryCriteria::default(), &search)?;
/// // |u| <= 1 holds roll' = roll + u back while |roll| < 1, whatever the gain above 1.
/// assert!(limits.iter().all(|l| (l.recovered - 1.0).abs() < 1e-3));
/// # Ok::<(), standstill_control::ControlError>(())
/// ```
///
/// # Errors
/// A non-finite gain or `base` ([`ControlError::InvalidArgument`] naming `feedbacks`
/// with its index, or `base`), and the errors of [`max_recoverable`] (for the first
/// failing gain in order).
pub fn max_recoverable_batch<M, const NX: usize, const NU: usize>(
    model: &M,
    feedbacks: &[StateFeedback<NX, NU>],
    base: &SVector<f64, NX>,
    direction: Disturbance,
    settings: &SimSettings<NX>,
    criteria: &RecoveryCriteria,
    search: &RecoverySearch,
) -> Result<Vec<RecoverableLimit>, ControlError>
where
    M: Model<NX, NU> + Sync + ?Sized,
{
    check_finite("base", base.iter(), None)?;
    for (i, feedback) in feedbacks.iter().enumerate() {
        check_finite("feedbacks", feedback.gain.iter(), Some(i))?;
    }
    first_error(
        feedbacks
            .par_iter()
            // A search is a dozen simulations or more: one task each.
            .with_max_len(1)
            .map(|feedback| {
                max_recoverable(model, feedback, base, direction, settings, criteria, search)
            })
            .collect(),
    )
}
