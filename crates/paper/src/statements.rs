//! What the paper says its designs achieve: the figures the study compares ours with.
//!
//! These are the claims under test, not parameters of a bicycle or of a design, so they
//! live here, in one place, rather than in the presets (which hold every value the
//! study feeds into a model or a design: mechanism, poles, weights, limits, initial
//! conditions, sampling period and the printed plant). Thresholds that restate a preset
//! value (e.g. "recovers from the study's 30 deg/s") are read from the preset instead.

/// Claim 1: peak pendulum rate of the small lateral bike from its initial roll rate,
/// deg/s ("around 330 deg/s").
pub(crate) const LATERAL_PEAK_PENDULUM_RATE_DEG_S: f64 = 330.0;
/// Claim 2: peak pendulum rate of the vertical pendulum from its initial roll rate,
/// deg/s ("around 450 deg/s").
pub(crate) const VERTICAL_PEAK_PENDULUM_RATE_DEG_S: f64 = 450.0;
/// Claim 2: the initial roll rate the paper says the vertical pendulum cannot recover
/// from, deg/s.
pub(crate) const VERTICAL_FAILING_ROLL_RATE_DEG_S: f64 = 15.0;
/// Claim 3: the largest initial roll the large bike recovers from with its handlebar,
/// deg (quoted by the paper from its reference \[2\]).
pub(crate) const HANDLEBAR_MAX_ROLL_DEG: f64 = 2.5;
/// Claim 4: the DLQR's 2 % settling time of the roll is at most this, s.
pub(crate) const DLQR_SETTLING_TIME_S: f64 = 3.0;
/// Claim 4: the DLQR's roll overshoot is below this, deg.
pub(crate) const DLQR_OVERSHOOT_DEG: f64 = 1.0;
