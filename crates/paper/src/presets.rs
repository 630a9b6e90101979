//! The presets the study reads every one of the paper's input values from.

use standstill_control::ControlError;
use standstill_dynamics::{DlqrParams, Preset, ReportedFigures, builtin_preset};

/// The three parameter sets of the paper the study runs on. [`PaperPresets::builtin`]
/// is the paper's; edit a copy to run the study on other values.
#[derive(Debug, Clone, PartialEq)]
pub struct PaperPresets {
    /// Claims 1 and 4: the small bike with the lateral pendulum, its poles and its
    /// DLQR study (weights, period, initial roll rate, printed plant).
    pub small_lateral: Preset,
    /// Claim 2: the small bike with the vertical pendulum and its poles.
    pub small_vertical: Preset,
    /// Claim 3: the large bike with the lateral pendulum and its poles.
    pub large_lateral: Preset,
}

impl PaperPresets {
    /// The built-in presets `small-bike-lateral`, `small-bike-vertical` and
    /// `large-bike-lateral`.
    ///
    /// # Errors
    /// Only if a built-in preset failed to load (a bug).
    pub fn builtin() -> Result<Self, ControlError> {
        Ok(Self {
            small_lateral: builtin_preset("small-bike-lateral")?,
            small_vertical: builtin_preset("small-bike-vertical")?,
            large_lateral: builtin_preset("large-bike-lateral")?,
        })
    }
}

/// The preset's four real closed-loop poles, 1/s.
pub(crate) fn four_poles(preset: &Preset) -> Result<[f64; 4], ControlError> {
    preset
        .design
        .poles
        .as_slice()
        .try_into()
        .map_err(|_| ControlError::InvalidArgument {
            what: "preset",
            reason: format!(
                "`{}`: design.poles must have 4 entries (the torque model's states), got {}",
                preset.name,
                preset.design.poles.len()
            ),
        })
}

/// The preset's DLQR study.
pub(crate) fn dlqr_study(preset: &Preset) -> Result<&DlqrParams, ControlError> {
    preset
        .dlqr
        .as_ref()
        .ok_or_else(|| ControlError::InvalidArgument {
            what: "preset",
            reason: format!("`{}` has no [dlqr] study", preset.name),
        })
}

/// A figure the paper reports, which the study compares with: `field` of
/// `reported` (the preset's `[table.reported]`), or an error naming it.
pub(crate) fn reported(
    preset: &Preset,
    table: &str,
    reported: Option<&ReportedFigures>,
    field: &str,
    pick: fn(&ReportedFigures) -> Option<f64>,
) -> Result<f64, ControlError> {
    reported
        .and_then(pick)
        .ok_or_else(|| ControlError::InvalidArgument {
            what: "preset",
            reason: format!(
                "`{}` has no {table}.reported.{field}, a figure the study compares with",
                preset.name
            ),
        })
}

/// [`reported`] from the preset's `[design.reported]`.
pub(crate) fn design_reported(
    preset: &Preset,
    field: &str,
    pick: fn(&ReportedFigures) -> Option<f64>,
) -> Result<f64, ControlError> {
    reported(
        preset,
        "design",
        preset.design.reported.as_ref(),
        field,
        pick,
    )
}
