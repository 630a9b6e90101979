//! A real-coded genetic algorithm.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::ops::ControlFlow;

use super::{Bounds, GenerationStats, OptimResult, StopReason, eval_clean, finite_mean};
use crate::ControlError;

/// Settings of [`genetic_algorithm`]. The defaults are the paper-sized run (population
/// 50, 100 generations); binary tournaments, 80 % crossover, a mutation deviation of
/// 10 % of the widths shrinking to 5 % (on 4-D Rastrigin these found the global basin
/// from 9 of 10 seeds, against 3 of 10 with 4-way tournaments and full shrinkage).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GaSettings {
    /// Individuals per generation (>= 2).
    pub population: usize,
    /// Generations, the initial one included (>= 1).
    pub generations: usize,
    /// Best individuals copied unchanged into the next generation (< population).
    pub elite_count: usize,
    /// Fraction of the non-elite children made by crossover; the rest by mutation.
    pub crossover_fraction: f64,
    /// Individuals drawn per tournament (>= 1); the fittest of them is a parent.
    pub tournament_size: usize,
    /// BLX-alpha blend crossover: each child gene is uniform on the parents' interval
    /// widened by `alpha` times its length on both sides.
    pub blend_alpha: f64,
    /// Standard deviation of the Gaussian mutation in the first generation, as a
    /// fraction of each bound's width.
    pub mutation_scale: f64,
    /// The mutation deviation shrinks linearly to `(1 - mutation_shrink)` times its
    /// first value at the last generation (0 keeps it constant, 1 shrinks it to 0).
    pub mutation_shrink: f64,
    /// Stop when the best value improved by at most
    /// `function_tolerance * max(1, |best|)` over this many generations.
    pub stall_generations: usize,
    /// See `stall_generations`.
    pub function_tolerance: f64,
    /// Seed of the ChaCha8 generator that draws every random number.
    pub seed: u64,
    /// Points put into the first generation in place of random ones (clamped into the
    /// bounds), e.g. a known design to start from.
    pub initial_points: Vec<Vec<f64>>,
}

impl Default for GaSettings {
    fn default() -> Self {
        Self {
            population: 50,
            generations: 100,
            elite_count: 3,
            crossover_fraction: 0.8,
            tournament_size: 2,
            blend_alpha: 0.5,
            mutation_scale: 0.1,
            mutation_shrink: 0.5,
            stall_generations: 50,
            function_tolerance: 1e-6,
            seed: 0,
            initial_points: Vec::new(),
        }
    }
}

impl GaSettings {
    fn validate(&self, dim: usize) -> Result<(), ControlError> {
        let bad = |what: &'static str, reason: String| {
            Err(ControlError::InvalidArgument { what, reason })
        };
        if self.population < 2 {
            return bad(
                "population",
                format!("must be >= 2, got {}", self.population),
            );
        }
        if self.generations < 1 {
            return bad("generations", "must be >= 1".into());
        }
        if self.elite_count >= self.population {
            return bad(
                "elite_count",
                format!(
                    "must be < population {}, got {}",
                    self.population, self.elite_count
                ),
            );
        }
        if !(0.0..=1.0).contains(&self.crossover_fraction) {
            return bad(
                "crossover_fraction",
                format!("must be in [0, 1], got {}", self.crossover_fraction),
            );
        }
        if self.tournament_size < 1 {
            return bad("tournament_size", "must be >= 1".into());
        }
        if !(self.blend_alpha.is_finite() && self.blend_alpha >= 0.0) {
            return bad(
                "blend_alpha",
                format!("must be >= 0, got {}", self.blend_alpha),
            );
        }
        if !(self.mutation_scale.is_finite() && self.mutation_scale >= 0.0) {
            return bad(
                "mutation_scale",
                format!("must be >= 0, got {}", self.mutation_scale),
            );
        }
        if !(0.0..=1.0).contains(&self.mutation_shrink) {
            return bad(
                "mutation_shrink",
                format!("must be in [0, 1], got {}", self.mutation_shrink),
            );
        }
        if self.function_tolerance.is_nan() || self.function_tolerance < 0.0 {
            return bad(
                "function_tolerance",
                format!("must be >= 0, got {}", self.function_tolerance),
            );
        }
        if let Some(p) = self
            .initial_points
            .iter()
            .find(|p| p.len() != dim || p.iter().any(|v| !v.is_finite()))
        {
            return bad(
                "initial_points",
                format!("each point needs {dim} finite values, got {p:?}"),
            );
        }
        Ok(())
    }
}

/// The index of the fittest of `size` uniformly drawn individuals (ties: lower index).
fn tournament(rng: &mut ChaCha8Rng, fitness: &[f64], size: usize) -> usize {
    let mut best = rng.random_range(0..fitness.len());
    for _ in 1..size {
        let c = rng.random_range(0..fitness.len());
        if fitness[c] < fitness[best] || (fitness[c] == fitness[best] && c < best) {
            best = c;
        }
    }
    best
}

/// Minimizes `objective` over `bounds` by a real-coded genetic algorithm.
///
/// Each generation: the new individuals are evaluated in parallel; the population is
/// ranked (ties by index); `elite_count` best survive unchanged; of the remaining
/// places, `crossover_fraction` are filled by BLX-alpha crossover of two
/// tournament-selected parents and the rest by Gaussian mutation of one; children are
/// reflected at the bounds. The run stops at the generation cap, on stall, or when the
/// callback returns `Break`. The callback is called once per generation.
///
/// # Example
/// ```
/// # use standstill_control::optimize::{Bounds, GaSettings, genetic_algorithm, no_progress};
/// let f = |x: &[f64]| (x[0] - 1.0).powi(2) + (x[1] + 2.0).powi(2);
/// let bounds = Bounds::uniform(2, -5.0, 5.0)?;
/// let settings = GaSettings { population: 40, generations: 60, seed: 1, ..GaSettings::default() };
/// let result = genetic_algorithm(&f, &bounds, &settings, &mut no_progress)?;
/// assert!((result.x[0] - 1.0).abs() < 0.05 && (result.x[1] + 2.0).abs() < 0.05);
/// assert_eq!(result.history.len(), 60);
/// # Ok::<(), standstill_control::ControlError>(())
/// ```
///
/// # Errors
/// [`ControlError::InvalidArgument`] for bad bounds or settings.
pub fn genetic_algorithm<F, P>(
    objective: &F,
    bounds: &Bounds,
    settings: &GaSettings,
    progress: &mut P,
) -> Result<OptimResult, ControlError>
where
    F: Fn(&[f64]) -> f64 + Sync,
    P: FnMut(&GenerationStats) -> ControlFlow<()>,
{
    bounds.validate()?;
    let dim = bounds.dim();
    settings.validate(dim)?;
    let n = settings.population;
    let width: Vec<f64> = bounds
        .upper
        .iter()
        .zip(&bounds.lower)
        .map(|(u, l)| u - l)
        .collect();
    let mut rng = ChaCha8Rng::seed_from_u64(settings.seed);

    // The first generation: the given points, then uniform random ones.
    let mut population: Vec<Vec<f64>> = Vec::with_capacity(n);
    for p in settings.initial_points.iter().take(n) {
        let mut p = p.clone();
        bounds.clamp(&mut p);
        population.push(p);
    }
    while population.len() < n {
        let p: Vec<f64> = (0..dim)
            .map(|i| bounds.lower[i] + width[i] * rng.random::<f64>())
            .collect();
        population.push(p);
    }
    let mut fitness: Vec<f64> = vec![f64::INFINITY; n];
    // Individuals whose fitness is already known (the elites) need no new evaluation.
    let mut known = 0usize;

    let mut history = Vec::with_capacity(settings.generations);
    let mut evaluations = 0usize;
    let mut best_x = population[0].clone();
    let mut best_f = f64::INFINITY;
    let mut stop = StopReason::MaxGenerations;

    for generation in 0..settings.generations {
        // One task per individual: an evaluation is a whole simulation, and with rayon's
        // default splitting a thread could be left idle while another works through a
        // chunk of a dozen at the end of each generation.
        let fresh: Vec<f64> = population[known..]
            .par_iter()
            .with_max_len(1)
            .map(|x| eval_clean(objective, x))
            .collect();
        evaluations += fresh.len();
        fitness[known..].copy_from_slice(&fresh);

        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| fitness[a].total_cmp(&fitness[b]).then(a.cmp(&b)));
        if fitness[order[0]] < best_f {
            best_f = fitness[order[0]];
            best_x.clone_from(&population[order[0]]);
        }
        let stats = GenerationStats {
            generation,
            best: best_f,
            mean: finite_mean(&fitness),
            evaluations,
        };
        history.push(stats);
        if progress(&stats).is_break() {
            stop = StopReason::Cancelled;
            break;
        }
        if generation + 1 == settings.generations {
            break;
        }
        if settings.stall_generations > 0 && generation >= settings.stall_generations {
            let then = history[generation - settings.stall_generations].best;
            if then - best_f <= settings.function_tolerance * best_f.abs().max(1.0) {
                stop = StopReason::Stalled;
                break;
            }
        }

        // The next generation.
        let sigma_fraction = settings.mutation_scale
            * (1.0 - settings.mutation_shrink * generation as f64 / settings.generations as f64);
        let elites = settings.elite_count;
        let children = n - elites;
        let n_cross = (settings.crossover_fraction * children as f64).round() as usize;
        let mut next: Vec<Vec<f64>> = Vec::with_capacity(n);
        let mut next_fitness: Vec<f64> = Vec::with_capacity(n);
        for &e in order.iter().take(elites) {
            next.push(population[e].clone());
            next_fitness.push(fitness[e]);
        }
        let alpha = settings.blend_alpha;
        for c in 0..children {
            let child: Vec<f64> = if c < n_cross {
                let a = tournament(&mut rng, &fitness, settings.tournament_size);
                let b = tournament(&mut rng, &fitness, settings.tournament_size);
                (0..dim)
                    .map(|i| {
                        let gamma = (1.0 + 2.0 * alpha) * rng.random::<f64>() - alpha;
                        population[a][i] + gamma * (population[b][i] - population[a][i])
                    })
                    .collect()
            } else {
                let a = tournament(&mut rng, &fitness, settings.tournament_size);
                (0..dim)
                    .map(|i| {
                        let z: f64 = StandardNormal.sample(&mut rng);
                        population[a][i] + sigma_fraction * width[i] * z
                    })
                    .collect()
            };
            let mut child = child;
            bounds.reflect(&mut child);
            next.push(child);
            next_fitness.push(f64::INFINITY);
        }
        population = next;
        fitness = next_fitness;
        known = elites;
    }

    Ok(OptimResult {
        x: best_x,
        f: best_f,
        evaluations,
        history,
        stop,
    })
}
