//! Claim 4: the paper's digital LQR on the motor model, on the paper's printed plant,
//! and our GA + pattern search's, all under the motor's voltage limit.

use nalgebra::{SMatrix, SVector};
use standstill_control::ControlError;
use standstill_control::design::{DlqrDesignSettings, design_dlqr, evaluate_dlqr_weights};
use standstill_control::digital::DigitalLqr;
use standstill_control::metrics::Metrics;
use standstill_control::optimize::no_progress;
use standstill_control::recovery::{Disturbance, Outcome, RecoverySearch, max_recoverable};
use standstill_control::simulation::{ActuatorKind, StateFeedback};
use standstill_dynamics::Preset;

use crate::presets::{dlqr_study, reported};
use crate::printed::{printed_plant, simulate_discrete_linear};
use crate::records::{ClaimRecord, Figure};
use crate::settings::ClaimsSettings;
use crate::text::{limit_note, outcome_text};

/// The study's kick and limit, as the records word them.
struct Claim4 {
    /// Initial roll rate, deg/s.
    rate_deg_s: f64,
    /// Voltage limit, V.
    voltage_v: f64,
    /// The paper's settling time: at most this, s.
    settling_time_s: f64,
    /// The paper's overshoot: below this, deg.
    overshoot_deg: f64,
}

impl Claim4 {
    fn recovers_quantity(&self) -> String {
        format!(
            "recovers from {} deg/s initial roll rate under {} V",
            self.rate_deg_s, self.voltage_v
        )
    }

    /// The four records of one run: recovered, settling time, overshoot, peak roll.
    fn run_records(
        &self,
        out: &mut Vec<ClaimRecord>,
        plant: &str,
        metrics: &Metrics,
        outcome: &Outcome,
        extra: &str,
    ) {
        let rec = outcome.is_recovered();
        let base = outcome_text(outcome);
        out.push(ClaimRecord {
            claim: 4,
            plant: plant.into(),
            quantity: self.recovers_quantity(),
            paper: Figure::Bool(true),
            ours: Some(Figure::Bool(rec)),
            holds: Some(rec),
            note: format!("{base}{extra}"),
        });
        let (settle_max, over_max) = (self.settling_time_s, self.overshoot_deg);
        let settle = metrics.settling_time_s;
        out.push(ClaimRecord {
            claim: 4,
            plant: plant.into(),
            quantity: format!("2 % settling time of the roll, s (holds if <= {settle_max})"),
            paper: Figure::Text(format!("<= {settle_max}")),
            ours: settle.map(Figure::Number),
            holds: Some(settle.is_some_and(|t| t <= settle_max)),
            note: if settle.is_none() {
                format!("not settled: {base}")
            } else {
                "band 2 % of the peak |roll|".into()
            },
        });
        let over = metrics.overshoot_rad.to_degrees();
        out.push(ClaimRecord {
            claim: 4,
            plant: plant.into(),
            quantity: format!(
                "roll overshoot past zero, deg (holds if recovered and < {over_max})"
            ),
            paper: Figure::Text(format!("< {over_max}")),
            ours: Some(Figure::Number(over)),
            holds: Some(rec && over < over_max),
            note: "overshoot: the excursion to the side opposite the initial fall".into(),
        });
        let peak = metrics.peak_roll_rad.to_degrees();
        out.push(ClaimRecord {
            claim: 4,
            plant: plant.into(),
            quantity: format!(
                "peak |roll|, deg (the other reading of the paper's \"overshoot\"; holds if recovered and < {over_max})"
            ),
            paper: Figure::Text(format!("< {over_max}")),
            ours: Some(Figure::Number(peak)),
            holds: Some(rec && peak < over_max),
            note: format!(
                "peak pendulum rate {:.1} deg/s, peak torque {:.2} N m, peak voltage {:.1} V",
                metrics.peak_pendulum_rate_rad_s.to_degrees(),
                metrics.peak_torque_nm,
                metrics.peak_voltage_v.unwrap_or(0.0)
            ),
        });
    }

    /// The record of a design for which no controller exists.
    fn no_controller(&self, out: &mut Vec<ClaimRecord>, plant: &str, note: String) {
        out.push(ClaimRecord {
            claim: 4,
            plant: plant.into(),
            quantity: self.recovers_quantity(),
            paper: Figure::Bool(true),
            ours: Some(Figure::Bool(false)),
            holds: Some(false),
            note,
        });
    }

    /// The "largest recoverable initial roll rate" record of a DLQR on the motor model.
    fn limit_record(
        &self,
        out: &mut Vec<ClaimRecord>,
        plant: &str,
        s: &DlqrDesignSettings,
        feedback: Option<&StateFeedback<5, 1>>,
        search: &RecoverySearch,
    ) -> Result<(), ControlError> {
        let Some(fb) = feedback else {
            return Ok(());
        };
        let lim = max_recoverable(
            &s.model(),
            fb,
            &SVector::<f64, 5>::zeros(),
            Disturbance::RollRate,
            &s.sim_settings(),
            &s.recovery,
            search,
        )?;
        let v = lim.recovered.to_degrees();
        out.push(ClaimRecord {
            claim: 4,
            plant: plant.into(),
            quantity: format!(
                "largest recoverable initial roll rate under {} V, deg/s (holds if >= {})",
                self.voltage_v, self.rate_deg_s
            ),
            paper: Figure::Text(format!(">= {}", self.rate_deg_s)),
            ours: Some(Figure::Number(v)),
            holds: Some(v >= self.rate_deg_s),
            note: limit_note(&lim),
        });
        Ok(())
    }
}

/// Claim 4 on `preset` (the small lateral bike with its `[dlqr]` study).
pub(crate) fn claim4(
    preset: &Preset,
    c: &ClaimsSettings,
    out: &mut Vec<ClaimRecord>,
) -> Result<(), ControlError> {
    let study = dlqr_study(preset)?;
    let q_diag: [f64; 5] =
        study
            .q_diag
            .as_slice()
            .try_into()
            .map_err(|_| ControlError::InvalidArgument {
                what: "preset",
                reason: format!("`{}`: dlqr.q_diag must have 5 entries", preset.name),
            })?;
    let r = study.r;
    let mut s = DlqrDesignSettings::from_preset(preset)?;
    s.duration_s = c.duration_s;
    s.internal_step_s = c.internal_step_s;
    s.ga = c.dlqr_ga.clone();
    s.pattern = c.pattern;
    let figures = study.reported.as_ref();
    let claim = Claim4 {
        rate_deg_s: study.initial_roll_rate_deg_s,
        voltage_v: s.motor.voltage_limit_v,
        settling_time_s: reported(preset, "dlqr", figures, "settling_time_s", |r| {
            r.settling_time_s
        })?,
        overshoot_deg: reported(preset, "dlqr", figures, "max_overshoot_deg", |r| {
            r.max_overshoot_deg
        })?,
    };

    // The paper's weights on our motor model.
    let plant = format!(
        "{} + DC motor: WithMotor<LateralBike>, the paper's Q and R, c2d + dlqr at {} s",
        preset.name, s.dt_s
    );
    let e = evaluate_dlqr_weights(&s, &q_diag, r);
    match (&e.run, &e.infeasible) {
        (Some(run), _) => claim.run_records(
            out,
            &plant,
            &run.metrics,
            &run.outcome,
            &format!("; cost 2 = {:.3}", run.metrics.cost_dlqr),
        ),
        (None, why) => claim.no_controller(
            out,
            &plant,
            format!("no controller: {}", why.clone().unwrap_or_default()),
        ),
    }
    claim.limit_record(out, &plant, &s, e.feedback.as_ref(), &c.roll_rate_search)?;

    // The paper's printed discrete plant, with the paper's weights.
    let (ap, bp) = printed_plant(preset)?;
    let plant_p = "the paper's printed discrete plant (A, B of its implementation section), the paper's Q and R";
    let q = SMatrix::<f64, 5, 5>::from_diagonal(&SVector::from(q_diag));
    match DigitalLqr::on_plant(&ap, &bp, s.dt_s, &q, &SMatrix::<f64, 1, 1>::new(r)) {
        Ok(lqr) => {
            let steps = (c.duration_s / s.dt_s).round() as usize;
            let (tr, term) = simulate_discrete_linear(
                &ap,
                &bp,
                &lqr.k,
                &s.initial_state(),
                s.dt_s,
                steps,
                s.motor.voltage_limit_v,
                s.limits.max_roll_rad.unwrap_or(f64::INFINITY),
            );
            let metrics = Metrics::from_trajectory(&tr, ActuatorKind::MotorVoltage);
            let outcome = s.recovery.judge(&tr, term);
            claim.run_records(
                out,
                plant_p,
                &metrics,
                &outcome,
                "; linear plant, so it recovers from any roll rate it recovers from without saturating",
            );
        }
        Err(e) => out.push(ClaimRecord {
            claim: 4,
            plant: plant_p.into(),
            quantity: claim.recovers_quantity(),
            paper: Figure::Bool(true),
            ours: None,
            holds: None,
            note: format!("dlqr failed on the printed plant: {e}"),
        }),
    }

    // Our GA + pattern search on the second cost, same limit.
    let d = design_dlqr(&s, &mut no_progress)?;
    let plant_o = format!(
        "{} + DC motor: WithMotor<LateralBike>, our GA + pattern search Q = diag({:.3e}, {:.3e}, {:.3e}, {:.3e}, {:.3e}), R = {:.3e}",
        preset.name, d.q_diag[0], d.q_diag[1], d.q_diag[2], d.q_diag[3], d.q_diag[4], d.r
    );
    match &d.evaluation.run {
        Some(run) => claim.run_records(
            out,
            &plant_o,
            &run.metrics,
            &run.outcome,
            &format!("; cost 2 = {:.3}", d.evaluation.fitness),
        ),
        None => claim.no_controller(
            out,
            &plant_o,
            "the optimizer found no feasible design".into(),
        ),
    }
    claim.limit_record(
        out,
        &plant_o,
        &s,
        d.evaluation.feedback.as_ref(),
        &c.roll_rate_search,
    )?;
    Ok(())
}
