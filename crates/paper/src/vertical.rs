//! Claim 2: the vertical pendulum on the small bike recovers from the preset's small
//! initial roll rate but not from the one the paper says fails.

use standstill_control::ControlError;
use standstill_control::design::{PendulumMechanism, PoleDesignSettings};
use standstill_control::recovery::Disturbance;
use standstill_dynamics::{Preset, VerticalParams};

use crate::pole_study::{PoleStudy, RunRecords, push_pole_run_records};
use crate::presets::{design_reported, four_poles};
use crate::records::{ClaimRecord, Figure};
use crate::settings::ClaimsSettings;
use crate::text::limit_note;

/// Claim 2 on `preset` (the small vertical bike).
pub(crate) fn claim2(
    preset: &Preset,
    c: &ClaimsSettings,
    out: &mut Vec<ClaimRecord>,
) -> Result<(), ControlError> {
    let study =
        PoleStudy::<VerticalParams>::new(PoleDesignSettings::from_vertical_preset(preset)?, c);
    let poles = four_poles(preset)?;
    let paper = study.settings.base;
    let limit = study.settings.torque_limit_nm;
    let hinge = paper.pendulum_hinge_height_m;
    let rate0 = study.settings.initial_roll_rate_rad_s;
    let stable_deg_s = preset.design.initial_roll_rate_deg_s;
    let fails_deg_s = design_reported(preset, "failing_roll_rate_deg_s", |r| {
        r.failing_roll_rate_deg_s
    })?;
    let peak_rate_deg_s = design_reported(preset, "peak_pendulum_rate_deg_s", |r| {
        r.peak_pendulum_rate_deg_s
    })?;
    let model = format!("{}: VerticalBike", preset.name);
    let plant = format!(
        "{model}, the paper's pendulum and poles, hinge height {hinge} m and I2 assumed, {limit} N m"
    );
    push_pole_run_records(
        out,
        &study,
        &RunRecords {
            claim: 2,
            plant: &plant,
            params: &paper,
            poles: &poles,
            rate0,
            paper_peak_rate_deg_s: peak_rate_deg_s,
            judge_peak_rate: true,
        },
    );
    let (rec_fail, note_fail) = study.recovers(&paper, &poles, fails_deg_s.to_radians());
    out.push(ClaimRecord {
        claim: 2,
        plant: plant.clone(),
        quantity: format!("recovers from {fails_deg_s} deg/s initial roll rate"),
        paper: Figure::Bool(false),
        ours: Some(Figure::Bool(rec_fail)),
        holds: Some(!rec_fail),
        note: note_fail,
    });
    // The paper's conclusion (the study's rate recovers, the failing one does not) as a
    // function of the hinge height the paper does not give.
    let between = format!("in [{stable_deg_s}, {fails_deg_s})");
    for (label, factor) in [("as assumed", 1.0), ("halved", 0.5), ("doubled", 2.0)] {
        let params = paper.with_mechanism([
            paper.pendulum_mass_kg,
            paper.pendulum_length_m,
            hinge * factor,
        ]);
        let lim = study.max_recoverable(&params, &poles, Disturbance::RollRate);
        let plant = format!(
            "{model}, the paper's pendulum and poles, hinge height {:.4} m ({label}), {limit} N m",
            hinge * factor
        );
        let (ours, holds, note) = match lim {
            Ok(lim) => {
                let v = lim.recovered.to_degrees();
                (
                    Some(Figure::Number(v)),
                    (stable_deg_s..fails_deg_s).contains(&v),
                    limit_note(&lim),
                )
            }
            Err(e) => (None, false, format!("no controller: {e}")),
        };
        out.push(ClaimRecord {
            claim: 2,
            plant,
            quantity: format!("largest recoverable initial roll rate, deg/s (holds if {between})"),
            paper: Figure::Text(between.clone()),
            ours,
            holds: Some(holds),
            note,
        });
    }
    for poles_only in [true, false] {
        let (d, plant) = study.ga_design(&paper, poles_only, &model, "pendulum")?;
        push_pole_run_records(
            out,
            &study,
            &RunRecords {
                claim: 2,
                plant: &plant,
                params: &d.params,
                poles: &d.poles,
                rate0,
                paper_peak_rate_deg_s: peak_rate_deg_s,
                judge_peak_rate: false,
            },
        );
        let lim = study.max_recoverable(&d.params, &d.poles, Disturbance::RollRate)?;
        let v = lim.recovered.to_degrees();
        out.push(ClaimRecord {
            claim: 2,
            plant,
            quantity: format!(
                "largest recoverable initial roll rate, deg/s (holds if < {fails_deg_s}, the rate the paper says fails)"
            ),
            paper: Figure::Text(format!("< {fails_deg_s}")),
            ours: Some(Figure::Number(v)),
            holds: Some(v < fails_deg_s),
            note: format!(
                "designed from {stable_deg_s} deg/s; GA fitness (cost 1) {:.4}; {}",
                d.evaluation.fitness,
                limit_note(&lim)
            ),
        });
    }
    Ok(())
}
