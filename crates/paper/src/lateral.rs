//! Claims 1 and 3: the lateral pendulum on the small bike (initial roll rate) and on the
//! large bike (initial roll).

use standstill_control::ControlError;
use standstill_control::design::PoleDesignSettings;
use standstill_control::recovery::Disturbance;
use standstill_dynamics::{LateralParams, Preset};

use crate::pole_study::{PoleStudy, RunRecords, push_pole_run_records};
use crate::presets::{design_reported, four_poles};
use crate::records::{ClaimRecord, Figure};
use crate::settings::ClaimsSettings;
use crate::text::{limit_note, outcome_text};

/// Claim 1 on `preset` (the small lateral bike): it recovers from the preset's initial
/// roll rate with the preset's mechanism, poles and torque limit.
pub(crate) fn claim1(
    preset: &Preset,
    c: &ClaimsSettings,
    out: &mut Vec<ClaimRecord>,
) -> Result<(), ControlError> {
    let study =
        PoleStudy::<LateralParams>::new(PoleDesignSettings::from_lateral_preset(preset)?, c);
    let poles = four_poles(preset)?;
    let paper = study.settings.base;
    let rate0 = study.settings.initial_roll_rate_rad_s;
    // The paper claims recovery from its study's initial roll rate, so that rate is the
    // threshold of the largest recoverable one.
    let claimed_deg_s = preset.design.initial_roll_rate_deg_s;
    let peak_rate_deg_s = design_reported(preset, "peak_pendulum_rate_deg_s", |r| {
        r.peak_pendulum_rate_deg_s
    })?;
    let limit = study.settings.torque_limit_nm;
    let model = format!("{}: LateralBike", preset.name);
    let plant = format!("{model}, the paper's mechanism and poles, {limit} N m");
    let quantity =
        format!("largest recoverable initial roll rate, deg/s (holds if >= {claimed_deg_s})");
    push_pole_run_records(
        out,
        &study,
        &RunRecords {
            claim: 1,
            plant: &plant,
            params: &paper,
            poles: &poles,
            rate0,
            paper_peak_rate_deg_s: peak_rate_deg_s,
            judge_peak_rate: true,
        },
    );
    let lim = study.max_recoverable(&paper, &poles, Disturbance::RollRate)?;
    out.push(ClaimRecord {
        claim: 1,
        plant: plant.clone(),
        quantity: quantity.clone(),
        paper: Figure::Text(format!(">= {claimed_deg_s}")),
        ours: Some(Figure::Number(lim.recovered.to_degrees())),
        holds: Some(lim.recovered.to_degrees() >= claimed_deg_s),
        note: limit_note(&lim),
    });
    for poles_only in [true, false] {
        let (d, plant) = study.ga_design(&paper, poles_only, &model, "mechanism")?;
        push_pole_run_records(
            out,
            &study,
            &RunRecords {
                claim: 1,
                plant: &plant,
                params: &d.params,
                poles: &d.poles,
                rate0,
                paper_peak_rate_deg_s: peak_rate_deg_s,
                judge_peak_rate: false,
            },
        );
        let lim = study.max_recoverable(&d.params, &d.poles, Disturbance::RollRate)?;
        out.push(ClaimRecord {
            claim: 1,
            plant,
            quantity: quantity.clone(),
            paper: Figure::Text(format!(">= {claimed_deg_s}")),
            ours: Some(Figure::Number(lim.recovered.to_degrees())),
            holds: Some(lim.recovered.to_degrees() >= claimed_deg_s),
            note: format!(
                "GA fitness (cost 1) {:.4}; {}",
                d.evaluation.fitness,
                limit_note(&lim)
            ),
        });
    }
    Ok(())
}

/// Claim 3 on `preset` (the large lateral bike): it recovers from the preset's initial
/// roll, more than the handlebar does.
pub(crate) fn claim3(
    preset: &Preset,
    c: &ClaimsSettings,
    out: &mut Vec<ClaimRecord>,
) -> Result<(), ControlError> {
    let study =
        PoleStudy::<LateralParams>::new(PoleDesignSettings::from_lateral_preset(preset)?, c);
    let poles = four_poles(preset)?;
    let paper = study.settings.base;
    let roll0 = study.settings.initial_roll_rad;
    let claimed_deg = preset.design.initial_roll_deg;
    let handlebar_deg = design_reported(preset, "handlebar_max_roll_deg", |r| {
        r.handlebar_max_roll_deg
    })?;
    let limit = study.settings.torque_limit_nm;
    let model = format!("{}: LateralBike", preset.name);
    let plant = format!(
        "{model}, the paper's mechanism and poles, {limit} N m (assumed: the study prints no torque limit)"
    );
    let quantity = format!("largest recoverable initial roll, deg (holds if >= {claimed_deg})");
    let run = study.run(&paper, &poles, Some((roll0, 0.0)));
    let (rec, note) = match &run {
        Ok(run) => (run.outcome.is_recovered(), outcome_text(&run.outcome)),
        Err(why) => (false, format!("no controller: {why}")),
    };
    out.push(ClaimRecord {
        claim: 3,
        plant: plant.clone(),
        quantity: format!("recovers from {:.1} deg initial roll", roll0.to_degrees()),
        paper: Figure::Bool(true),
        ours: Some(Figure::Bool(rec)),
        holds: Some(rec),
        note,
    });
    let lim = study.max_recoverable(&paper, &poles, Disturbance::Roll)?;
    out.push(ClaimRecord {
        claim: 3,
        plant: plant.clone(),
        quantity: quantity.clone(),
        paper: Figure::Text(format!(">= {claimed_deg}")),
        ours: Some(Figure::Number(lim.recovered.to_degrees())),
        holds: Some(lim.recovered.to_degrees() >= claimed_deg),
        note: limit_note(&lim),
    });
    out.push(ClaimRecord {
        claim: 3,
        plant: "large bicycle balanced by its handlebar".into(),
        quantity: "largest recoverable initial roll with the handlebar, deg".into(),
        paper: Figure::Number(handlebar_deg),
        ours: None,
        holds: None,
        note: "the handlebar is not modelled in this project; the paper quotes this figure from its reference [2]".into(),
    });
    for poles_only in [true, false] {
        let (d, plant) = study.ga_design(&paper, poles_only, &model, "mechanism")?;
        let lim = study.max_recoverable(&d.params, &d.poles, Disturbance::Roll)?;
        out.push(ClaimRecord {
            claim: 3,
            plant,
            quantity: quantity.clone(),
            paper: Figure::Text(format!(">= {claimed_deg}")),
            ours: Some(Figure::Number(lim.recovered.to_degrees())),
            holds: Some(lim.recovered.to_degrees() >= claimed_deg),
            note: format!(
                "designed from {claimed_deg} deg; GA fitness (cost 1) {:.4}; {}",
                d.evaluation.fitness,
                limit_note(&lim)
            ),
        });
    }
    Ok(())
}
