//! The paper's design method: a real-coded genetic algorithm, generalized pattern search,
//! and the hybrid of the two (GA, then pattern search from the GA's best).
//!
//! All three minimize `f(x)` over a box. Determinism: every random number is drawn on
//! the calling thread from one ChaCha8 generator seeded by the settings; the population
//! (or the poll set) is then evaluated in parallel with rayon and the results are
//! reduced in index order. The objective must be a pure function of its argument; then
//! the same seed gives the same result bit for bit at any thread count. A non-finite
//! objective value is treated as `+inf` (worst).
//!
//! Each takes a progress callback, as do the design problems of [`crate::design`]: it sees
//! every generation or iteration and may stop the run. [`no_progress`] never stops it.

mod ga;
mod pattern;

pub use ga::{GaSettings, genetic_algorithm};
pub use pattern::{PatternSettings, pattern_search};

use serde::{Deserialize, Serialize};
use std::ops::ControlFlow;

use crate::ControlError;

/// A box `lower <= x <= upper` (every bound finite, `lower <= upper`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Bounds {
    /// Lower bounds.
    pub lower: Vec<f64>,
    /// Upper bounds.
    pub upper: Vec<f64>,
}

impl Bounds {
    /// A box from its corners.
    ///
    /// # Errors
    /// [`ControlError::InvalidArgument`] for different lengths, no dimensions, a
    /// non-finite bound or `lower > upper`.
    pub fn new(lower: Vec<f64>, upper: Vec<f64>) -> Result<Self, ControlError> {
        let b = Self { lower, upper };
        b.validate()?;
        Ok(b)
    }

    /// The same interval `[lower, upper]` in each of `dim` dimensions.
    ///
    /// # Errors
    /// As [`Bounds::new`].
    pub fn uniform(dim: usize, lower: f64, upper: f64) -> Result<Self, ControlError> {
        Self::new(vec![lower; dim], vec![upper; dim])
    }

    /// Number of dimensions.
    pub fn dim(&self) -> usize {
        self.lower.len()
    }

    /// Checks the box.
    ///
    /// # Errors
    /// As [`Bounds::new`].
    pub fn validate(&self) -> Result<(), ControlError> {
        if self.lower.len() != self.upper.len() || self.lower.is_empty() {
            return Err(ControlError::InvalidArgument {
                what: "bounds",
                reason: format!(
                    "need equally long, non-empty lower and upper, got {} and {}",
                    self.lower.len(),
                    self.upper.len()
                ),
            });
        }
        for (i, (l, u)) in self.lower.iter().zip(&self.upper).enumerate() {
            if !(l.is_finite() && u.is_finite() && l <= u) {
                return Err(ControlError::InvalidArgument {
                    what: "bounds",
                    reason: format!("dimension {i}: need finite lower <= upper, got [{l}, {u}]"),
                });
            }
        }
        Ok(())
    }

    /// `x` clamped into the box.
    pub fn clamp(&self, x: &mut [f64]) {
        for ((v, l), u) in x.iter_mut().zip(&self.lower).zip(&self.upper) {
            *v = v.clamp(*l, *u);
        }
    }

    /// `x` reflected at the bounds back into the box (mirror, repeated; clamped last).
    pub fn reflect(&self, x: &mut [f64]) {
        for ((v, l), u) in x.iter_mut().zip(&self.lower).zip(&self.upper) {
            let w = u - l;
            if w <= 0.0 {
                *v = *l;
                continue;
            }
            if !v.is_finite() {
                *v = v.clamp(*l, *u);
                continue;
            }
            // Fold onto a period of 2w, then mirror the upper half.
            let mut r = (*v - l).rem_euclid(2.0 * w);
            if r > w {
                r = 2.0 * w - r;
            }
            *v = (l + r).clamp(*l, *u);
        }
    }

    /// Whether `x` lies in the box.
    pub fn contains(&self, x: &[f64]) -> bool {
        x.len() == self.dim()
            && x.iter()
                .zip(&self.lower)
                .zip(&self.upper)
                .all(|((v, l), u)| *l <= *v && *v <= *u)
    }
}

/// One generation (GA) or iteration (pattern search), handed to the progress callback
/// and kept in the history.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GenerationStats {
    /// Generation (or iteration) number, from 0.
    pub generation: usize,
    /// Best objective value so far.
    pub best: f64,
    /// Mean of the finite objective values of this generation (the poll set and the
    /// centre for pattern search); `NaN` if none is finite.
    pub mean: f64,
    /// Objective evaluations so far.
    pub evaluations: usize,
}

/// Why an optimizer stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum StopReason {
    /// The generation or iteration cap.
    MaxGenerations,
    /// The best value improved by less than the tolerance over the stall window (GA).
    Stalled,
    /// The mesh shrank below its tolerance (pattern search).
    MeshTolerance,
    /// The evaluation budget.
    MaxEvaluations,
    /// The progress callback asked to stop.
    Cancelled,
}

/// The result of an optimizer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OptimResult {
    /// The best point found.
    pub x: Vec<f64>,
    /// Its objective value.
    pub f: f64,
    /// Objective evaluations.
    pub evaluations: usize,
    /// One entry per generation or iteration (the paper's "fitness" figure).
    pub history: Vec<GenerationStats>,
    /// Why it stopped.
    pub stop: StopReason,
}

/// The result of [`hybrid`]: the GA stage and the pattern-search stage from its best.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HybridResult {
    /// The genetic algorithm's result.
    pub ga: OptimResult,
    /// The pattern search started at `ga.x`.
    pub pattern: OptimResult,
}

impl HybridResult {
    /// The best point of the two stages (the pattern search never returns a worse one).
    pub fn x(&self) -> &[f64] {
        &self.pattern.x
    }

    /// Its objective value.
    pub fn f(&self) -> f64 {
        self.pattern.f
    }
}

/// A progress callback that never stops the optimizer.
pub fn no_progress(_: &GenerationStats) -> ControlFlow<()> {
    ControlFlow::Continue(())
}

/// The paper's method: [`genetic_algorithm`], then [`pattern_search`] from its best.
/// The callback sees the GA's generations and then the pattern search's iterations
/// (numbered on from the GA's); stopping it during the GA skips the pattern search.
///
/// # Example
/// ```
/// # use standstill_control::optimize::{Bounds, GaSettings, PatternSettings, hybrid, no_progress};
/// let sphere = |x: &[f64]| x.iter().map(|v| (v - 0.5) * (v - 0.5)).sum::<f64>();
/// let bounds = Bounds::uniform(3, -5.0, 5.0)?;
/// let ga = GaSettings { population: 30, generations: 40, ..GaSettings::default() };
/// let result = hybrid(&sphere, &bounds, &ga, &PatternSettings::default(), &mut no_progress)?;
/// assert!(result.f() < 1e-10);
/// # Ok::<(), standstill_control::ControlError>(())
/// ```
///
/// # Errors
/// As [`genetic_algorithm`] and [`pattern_search`].
pub fn hybrid<F, P>(
    objective: &F,
    bounds: &Bounds,
    ga: &GaSettings,
    pattern: &PatternSettings,
    progress: &mut P,
) -> Result<HybridResult, ControlError>
where
    F: Fn(&[f64]) -> f64 + Sync,
    P: FnMut(&GenerationStats) -> ControlFlow<()>,
{
    let ga_result = genetic_algorithm(objective, bounds, ga, progress)?;
    if ga_result.stop == StopReason::Cancelled {
        let pattern = OptimResult {
            x: ga_result.x.clone(),
            f: ga_result.f,
            evaluations: 0,
            history: Vec::new(),
            stop: StopReason::Cancelled,
        };
        return Ok(HybridResult {
            ga: ga_result,
            pattern,
        });
    }
    let offset = ga_result.history.len();
    let evals = ga_result.evaluations;
    let mut shifted = |s: &GenerationStats| {
        progress(&GenerationStats {
            generation: s.generation + offset,
            evaluations: s.evaluations + evals,
            ..*s
        })
    };
    let pattern_result = pattern_search(
        objective,
        bounds,
        &ga_result.x,
        Some(ga_result.f),
        pattern,
        &mut shifted,
    )?;
    Ok(HybridResult {
        ga: ga_result,
        pattern: pattern_result,
    })
}

/// `f(x)`, with a non-finite value mapped to `+inf`.
pub(crate) fn eval_clean<F: Fn(&[f64]) -> f64>(f: &F, x: &[f64]) -> f64 {
    let v = f(x);
    if v.is_nan() { f64::INFINITY } else { v }
}

/// Mean of the finite values, in index order; `NaN` if none.
pub(crate) fn finite_mean(values: &[f64]) -> f64 {
    let mut sum = 0.0;
    let mut n = 0usize;
    for v in values {
        if v.is_finite() {
            sum += v;
            n += 1;
        }
    }
    if n == 0 { f64::NAN } else { sum / n as f64 }
}
