//! Generalized pattern search on the coordinate basis (`2n` poll directions).

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::ops::ControlFlow;

use super::{Bounds, GenerationStats, OptimResult, StopReason, eval_clean, finite_mean};
use crate::ControlError;

/// Settings of [`pattern_search`]. Mesh sizes are fractions of each bound's width, so
/// that one mesh suits coordinates of different scales.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PatternSettings {
    /// First mesh size, as a fraction of each bound's width.
    pub initial_mesh: f64,
    /// Mesh factor after a successful poll (> 1... or 1 to keep it).
    pub expansion: f64,
    /// Mesh factor after an unsuccessful poll (in (0, 1)).
    pub contraction: f64,
    /// Stop when the mesh falls below this fraction of the widths.
    pub mesh_tolerance: f64,
    /// Cap on poll iterations.
    pub max_iterations: usize,
    /// Cap on objective evaluations.
    pub max_evaluations: usize,
}

impl Default for PatternSettings {
    fn default() -> Self {
        Self {
            initial_mesh: 0.05,
            expansion: 2.0,
            contraction: 0.5,
            mesh_tolerance: 1e-9,
            max_iterations: 2000,
            max_evaluations: 20_000,
        }
    }
}

impl PatternSettings {
    fn validate(&self) -> Result<(), ControlError> {
        let bad = |what: &'static str, reason: String| {
            Err(ControlError::InvalidArgument { what, reason })
        };
        if !(self.initial_mesh.is_finite() && self.initial_mesh > 0.0) {
            return bad(
                "initial_mesh",
                format!("must be > 0, got {}", self.initial_mesh),
            );
        }
        if !(self.expansion.is_finite() && self.expansion >= 1.0) {
            return bad("expansion", format!("must be >= 1, got {}", self.expansion));
        }
        if !(self.contraction > 0.0 && self.contraction < 1.0) {
            return bad(
                "contraction",
                format!("must be in (0, 1), got {}", self.contraction),
            );
        }
        if !(self.mesh_tolerance.is_finite() && self.mesh_tolerance > 0.0) {
            return bad(
                "mesh_tolerance",
                format!("must be > 0, got {}", self.mesh_tolerance),
            );
        }
        Ok(())
    }
}

/// Minimizes `objective` over `bounds` by generalized pattern search from `start`.
///
/// Each iteration polls the `2n` points `x +- mesh * width_i * e_i` (clamped into the
/// bounds; a point that clamps onto `x` itself is not evaluated), all of them, in
/// parallel. If the best of them (ties: lower index) is strictly better than `x`, it
/// becomes `x` and the mesh expands; otherwise the mesh contracts. The search stops when
/// the mesh is below `mesh_tolerance`, or at the iteration or evaluation cap, or when
/// the callback returns `Break`. `start_value` is `f(start)` if already known (saves an
/// evaluation).
///
/// # Example
/// ```
/// # use standstill_control::optimize::{Bounds, PatternSettings, no_progress, pattern_search};
/// let f = |x: &[f64]| (x[0] - 1.0).powi(2) + 10.0 * (x[1] + 2.0).powi(2);
/// let bounds = Bounds::uniform(2, -5.0, 5.0)?;
/// let r = pattern_search(&f, &bounds, &[4.0, 4.0], None, &PatternSettings::default(),
///                        &mut no_progress)?;
/// assert!((r.x[0] - 1.0).abs() < 1e-6 && (r.x[1] + 2.0).abs() < 1e-6);
/// # Ok::<(), standstill_control::ControlError>(())
/// ```
///
/// # Errors
/// [`ControlError::InvalidArgument`] for bad bounds or settings, or a start point of the
/// wrong dimension or not finite.
pub fn pattern_search<F, P>(
    objective: &F,
    bounds: &Bounds,
    start: &[f64],
    start_value: Option<f64>,
    settings: &PatternSettings,
    progress: &mut P,
) -> Result<OptimResult, ControlError>
where
    F: Fn(&[f64]) -> f64 + Sync,
    P: FnMut(&GenerationStats) -> ControlFlow<()>,
{
    bounds.validate()?;
    settings.validate()?;
    let dim = bounds.dim();
    if start.len() != dim || start.iter().any(|v| !v.is_finite()) {
        return Err(ControlError::InvalidArgument {
            what: "start",
            reason: format!("need {dim} finite values, got {start:?}"),
        });
    }
    let width: Vec<f64> = bounds
        .upper
        .iter()
        .zip(&bounds.lower)
        .map(|(u, l)| u - l)
        .collect();
    let mut x = start.to_vec();
    bounds.clamp(&mut x);
    let mut evaluations = 0usize;
    let mut fx = match start_value {
        Some(v) if x.as_slice() == start => {
            if v.is_nan() {
                f64::INFINITY
            } else {
                v
            }
        }
        _ => {
            evaluations += 1;
            eval_clean(objective, &x)
        }
    };
    let mut mesh = settings.initial_mesh;
    let mut history = Vec::new();
    let mut stop = StopReason::MaxGenerations;
    let mut poll: Vec<Vec<f64>> = Vec::with_capacity(2 * dim);

    for iteration in 0..settings.max_iterations {
        if mesh < settings.mesh_tolerance {
            stop = StopReason::MeshTolerance;
            break;
        }
        poll.clear();
        for i in 0..dim {
            for sign in [1.0, -1.0] {
                let mut p = x.clone();
                p[i] += sign * mesh * width[i];
                bounds.clamp(&mut p);
                if p[i] != x[i] {
                    poll.push(p);
                }
            }
        }
        if evaluations + poll.len() > settings.max_evaluations {
            stop = StopReason::MaxEvaluations;
            break;
        }
        let values: Vec<f64> = poll.par_iter().map(|p| eval_clean(objective, p)).collect();
        evaluations += values.len();
        let mut best: Option<usize> = None;
        for (k, v) in values.iter().enumerate() {
            if *v < fx && best.is_none_or(|b| *v < values[b]) {
                best = Some(k);
            }
        }
        let mean = {
            let mut all = values.clone();
            all.push(fx);
            finite_mean(&all)
        };
        match best {
            Some(k) => {
                x.clone_from(&poll[k]);
                fx = values[k];
                mesh *= settings.expansion;
                // A mesh wider than the box polls only clamped points: cap it at 1.
                mesh = mesh.min(1.0);
            }
            None => mesh *= settings.contraction,
        }
        let stats = GenerationStats {
            generation: iteration,
            best: fx,
            mean,
            evaluations,
        };
        history.push(stats);
        if progress(&stats).is_break() {
            stop = StopReason::Cancelled;
            break;
        }
        if poll.is_empty() {
            // Every width is zero: nothing to search.
            stop = StopReason::MeshTolerance;
            break;
        }
    }
    if stop == StopReason::MaxGenerations && mesh < settings.mesh_tolerance {
        stop = StopReason::MeshTolerance;
    }

    Ok(OptimResult {
        x,
        f: fx,
        evaluations,
        history,
        stop,
    })
}
