//! How hard the study searches: its horizon, optimizers and recovery searches.

use standstill_control::optimize::{GaSettings, PatternSettings};
use standstill_control::recovery::RecoverySearch;

/// Settings of [`crate::paper_claims`].
#[derive(Debug, Clone, PartialEq)]
pub struct ClaimsSettings {
    /// Horizon of every run, s.
    pub duration_s: f64,
    /// RK4 step, s.
    pub internal_step_s: f64,
    /// The GA of the pole-placement designs (claims 1-3).
    pub pole_ga: GaSettings,
    /// The GA of the DLQR design (claim 4).
    pub dlqr_ga: GaSettings,
    /// The pattern search after the DLQR GA.
    pub pattern: PatternSettings,
    /// Search for the largest recoverable initial roll rate, rad/s.
    pub roll_rate_search: RecoverySearch,
    /// Search for the largest recoverable initial roll angle, rad.
    pub roll_search: RecoverySearch,
}

impl ClaimsSettings {
    /// The full report: paper-sized GAs (population 50, 100 generations), seed 1.
    pub fn full() -> Self {
        let ga = GaSettings {
            seed: 1,
            ..GaSettings::default()
        };
        Self {
            duration_s: 5.0,
            internal_step_s: 1e-3,
            pole_ga: ga.clone(),
            dlqr_ga: ga,
            pattern: PatternSettings {
                max_evaluations: 3000,
                mesh_tolerance: 1e-6,
                ..PatternSettings::default()
            },
            roll_rate_search: RecoverySearch::default(),
            roll_search: RecoverySearch {
                initial_guess: 2.0_f64.to_radians(),
                max_magnitude: 44.0_f64.to_radians(),
                min_magnitude: 1e-3_f64.to_radians(),
                tolerance: 0.01_f64.to_radians(),
                max_simulations: 60,
            },
        }
    }

    /// A quick report for tests: tiny GAs (population 8, 3 generations), a short
    /// pattern search, coarse recovery searches. The paper's own figures are computed
    /// exactly as in [`ClaimsSettings::full`]; only the optimizer column is weaker.
    pub fn reduced() -> Self {
        let ga = GaSettings {
            population: 8,
            generations: 3,
            elite_count: 1,
            seed: 1,
            ..GaSettings::default()
        };
        let full = Self::full();
        Self {
            pole_ga: ga.clone(),
            dlqr_ga: ga,
            pattern: PatternSettings {
                max_evaluations: 30,
                ..full.pattern
            },
            roll_rate_search: RecoverySearch {
                tolerance: 0.5_f64.to_radians(),
                max_simulations: 20,
                ..full.roll_rate_search
            },
            roll_search: RecoverySearch {
                tolerance: 0.2_f64.to_radians(),
                max_simulations: 20,
                ..full.roll_search
            },
            ..full
        }
    }
}
