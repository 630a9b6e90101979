//! The whole report: claims 1-4 in order.

use standstill_control::ControlError;

use crate::dlqr::claim4;
use crate::lateral::{claim1, claim3};
use crate::presets::PaperPresets;
use crate::records::ClaimRecord;
use crate::settings::ClaimsSettings;
use crate::vertical::claim2;

/// Runs claims 1-4 on the built-in presets and returns one record per compared figure,
/// in claim order.
///
/// # Example
/// ```no_run
/// # use standstill_paper::{ClaimsSettings, paper_claims};
/// let records = paper_claims(&ClaimsSettings::reduced())?;
/// assert!(records.iter().any(|r| r.claim == 4));
/// # Ok::<(), standstill_control::ControlError>(())
/// ```
///
/// # Errors
/// A built-in preset failing to load, or bad optimizer or search settings.
pub fn paper_claims(settings: &ClaimsSettings) -> Result<Vec<ClaimRecord>, ControlError> {
    paper_claims_on(&PaperPresets::builtin()?, settings)
}

/// [`paper_claims`] on `presets`: every paper value the study uses (mechanisms, poles,
/// torque limits, initial conditions, DLQR weights and period, voltage limit, printed
/// plant) is read from them.
///
/// # Errors
/// A preset of the wrong kind or lacking a value the study needs (4 poles, a `[dlqr]`
/// study with its printed plant), or bad optimizer or search settings.
pub fn paper_claims_on(
    presets: &PaperPresets,
    settings: &ClaimsSettings,
) -> Result<Vec<ClaimRecord>, ControlError> {
    let mut out = Vec::new();
    claim1(&presets.small_lateral, settings, &mut out)?;
    claim2(&presets.small_vertical, settings, &mut out)?;
    claim3(&presets.large_lateral, settings, &mut out)?;
    claim4(&presets.small_lateral, settings, &mut out)?;
    Ok(out)
}
