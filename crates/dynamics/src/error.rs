//! The crate's error type.

use thiserror::Error;

/// Everything that can go wrong in this crate.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum DynamicsError {
    /// A preset file could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// A preset is malformed or holds a non-physical value.
    #[error("{origin}: field `{field}`: {reason}")]
    Preset {
        /// The file (or other origin) of the preset.
        origin: String,
        /// The offending field, dotted (`bike.pendulum_mass_kg`).
        field: String,
        /// What is wrong, with the bound where there is one.
        reason: String,
    },
    /// No built-in preset has this name.
    #[error("unknown preset `{name}`; known presets: {known}")]
    UnknownPreset {
        /// The name asked for.
        name: String,
        /// The known names, comma-separated.
        known: String,
    },
    /// A matrix or vector argument holds NaN or infinity.
    #[error("`{what}` has a non-finite entry")]
    NonFinite {
        /// Which argument.
        what: &'static str,
    },
    /// Matrix dimensions do not fit together.
    #[error("shape mismatch: {what}")]
    Shape {
        /// What was expected and what was given.
        what: String,
    },
    /// A step, tolerance or time argument is out of range.
    #[error("invalid argument `{what}`: {reason}")]
    InvalidArgument {
        /// Which argument.
        what: &'static str,
        /// Why.
        reason: String,
    },
    /// The adaptive integrator's solution became NaN or infinite (a blow-up).
    #[error("the state became non-finite at t = {t} s")]
    NonFiniteState {
        /// Time reached.
        t: f64,
    },
    /// The adaptive integrator's step fell below its floor.
    #[error("step size {h:e} s fell below the floor {h_min:e} s at t = {t} s")]
    StepTooSmall {
        /// Time reached.
        t: f64,
        /// Step proposed.
        h: f64,
        /// The floor.
        h_min: f64,
    },
    /// The adaptive integrator used its step budget.
    #[error("step budget of {max_steps} exhausted at t = {t} s")]
    TooManySteps {
        /// Time reached.
        t: f64,
        /// The budget.
        max_steps: usize,
    },
}
