//! Plumbing shared by the pole-placement claims 1-3: runs, recovery searches and our
//! GA's designs on one preset, and the records of one design's run.

use nalgebra::SVector;
use standstill_control::ControlError;
use standstill_control::design::{
    PendulumMechanism, PoleDesign, PoleDesignSettings, design_pendulum, evaluate_pole_design,
    pole_placement_feedback,
};
use standstill_control::optimize::no_progress;
use standstill_control::recovery::{Disturbance, RecoverableLimit, SimResult, max_recoverable};

use crate::records::{ClaimRecord, Figure};
use crate::settings::ClaimsSettings;
use crate::text::{mechanism_text, outcome_text, poles_text, within};

/// One preset's pole-placement study under the report's settings.
pub(crate) struct PoleStudy<'a, P: PendulumMechanism> {
    pub(crate) settings: PoleDesignSettings<P>,
    pub(crate) claims: &'a ClaimsSettings,
}

impl<'a, P: PendulumMechanism> PoleStudy<'a, P> {
    /// The preset's study with the report's horizon and step.
    pub(crate) fn new(mut settings: PoleDesignSettings<P>, claims: &'a ClaimsSettings) -> Self {
        settings.duration_s = claims.duration_s;
        settings.internal_step_s = claims.internal_step_s;
        Self { settings, claims }
    }

    fn design_vector(params: &P, poles: &[f64; 4]) -> Vec<f64> {
        let m = params.mechanism();
        vec![m[0], m[1], m[2], poles[0], poles[1], poles[2], poles[3]]
    }

    /// A run from the study's initial condition with `initial` overriding
    /// `[roll, roll_rate]`.
    pub(crate) fn run(
        &self,
        params: &P,
        poles: &[f64; 4],
        initial: Option<(f64, f64)>,
    ) -> Result<SimResult<4, 1>, String> {
        let mut s = self.settings.clone();
        s.base = *params;
        if let Some((roll, rate)) = initial {
            s.initial_roll_rad = roll;
            s.initial_roll_rate_rad_s = rate;
        }
        let e = evaluate_pole_design(&s, &Self::design_vector(params, poles));
        match (e.run, e.infeasible) {
            (Some(run), _) => Ok(run),
            (None, why) => Err(why.unwrap_or_default()),
        }
    }

    /// Whether the design recovers from `rate` (rad/s) upright, and how the run ended.
    pub(crate) fn recovers(&self, params: &P, poles: &[f64; 4], rate: f64) -> (bool, String) {
        match self.run(params, poles, Some((0.0, rate))) {
            Ok(run) => (run.outcome.is_recovered(), outcome_text(&run.outcome)),
            Err(why) => (false, format!("no controller: {why}")),
        }
    }

    pub(crate) fn max_recoverable(
        &self,
        params: &P,
        poles: &[f64; 4],
        direction: Disturbance,
    ) -> Result<RecoverableLimit, ControlError> {
        let bike = params.bike();
        let feedback = pole_placement_feedback(&bike, poles)?;
        let search = match direction {
            Disturbance::Roll => &self.claims.roll_search,
            Disturbance::RollRate => &self.claims.roll_rate_search,
        };
        max_recoverable(
            &bike,
            &feedback,
            &SVector::<f64, 4>::zeros(),
            direction,
            &self.settings.sim_settings(),
            &self.settings.recovery,
            search,
        )
    }

    /// Our GA's design: poles only (mechanism fixed to `params`) or everything.
    fn optimize(&self, params: &P, poles_only: bool) -> Result<PoleDesign<P>, ControlError> {
        let mut s = self.settings.clone();
        s.base = *params;
        s.ga = self.claims.pole_ga.clone();
        if poles_only {
            let m = params.mechanism();
            s.mass_bounds_kg = [m[0], m[0]];
            s.length_bounds_m = [m[1], m[1]];
            s.hinge_height_bounds_m = [m[2], m[2]];
        }
        design_pendulum(&s, &mut no_progress)
    }

    /// [`Self::optimize`] and the plant label of its records: `model` names the preset
    /// and the model, `kept` what a poles-only design keeps of the paper's.
    pub(crate) fn ga_design(
        &self,
        params: &P,
        poles_only: bool,
        model: &str,
        kept: &str,
    ) -> Result<(PoleDesign<P>, String), ControlError> {
        let d = self.optimize(params, poles_only)?;
        let what = if poles_only {
            format!("our GA's poles, the paper's {kept}")
        } else {
            "our GA's mechanism and poles".to_string()
        };
        let plant = format!(
            "{model}, {what} ({}, {}), {} N m",
            mechanism_text(d.params.mechanism()),
            poles_text(&d.poles),
            self.settings.torque_limit_nm
        );
        Ok((d, plant))
    }
}

/// The design whose run [`push_pole_run_records`] reports.
pub(crate) struct RunRecords<'p, P> {
    pub(crate) claim: u8,
    pub(crate) plant: &'p str,
    pub(crate) params: &'p P,
    pub(crate) poles: &'p [f64; 4],
    /// Initial roll rate, rad/s.
    pub(crate) rate0: f64,
    /// The paper's peak pendulum rate from `rate0`, deg/s.
    pub(crate) paper_peak_rate_deg_s: f64,
    /// Whether the peak rate is judged against the paper's (only for its own design).
    pub(crate) judge_peak_rate: bool,
}

/// "recovers from the study's roll rate" and "peak pendulum rate" records of one design.
pub(crate) fn push_pole_run_records<P: PendulumMechanism>(
    out: &mut Vec<ClaimRecord>,
    study: &PoleStudy<'_, P>,
    r: &RunRecords<'_, P>,
) {
    let deg = r.rate0.to_degrees();
    let claim = r.claim;
    match study.run(r.params, r.poles, Some((0.0, r.rate0))) {
        Ok(run) => {
            let rec = run.outcome.is_recovered();
            out.push(ClaimRecord {
                claim,
                plant: r.plant.into(),
                quantity: format!("recovers from {deg:.1} deg/s initial roll rate"),
                paper: Figure::Bool(true),
                ours: Some(Figure::Bool(rec)),
                holds: Some(rec),
                note: format!(
                    "{}; peak |roll| {:.2} deg, peak torque {:.2} N m",
                    outcome_text(&run.outcome),
                    run.metrics.peak_roll_rad.to_degrees(),
                    run.metrics.peak_torque_nm
                ),
            });
            let paper_rate = r.paper_peak_rate_deg_s;
            let ours = run.metrics.peak_pendulum_rate_rad_s.to_degrees();
            out.push(ClaimRecord {
                claim,
                plant: r.plant.into(),
                quantity: if r.judge_peak_rate {
                    format!(
                        "peak pendulum rate from {deg:.1} deg/s, deg/s (holds if recovered and within 20 %)"
                    )
                } else {
                    format!("peak pendulum rate from {deg:.1} deg/s, deg/s (for comparison)")
                },
                paper: Figure::Number(paper_rate),
                ours: Some(Figure::Number(ours)),
                holds: r
                    .judge_peak_rate
                    .then_some(rec && within(ours, paper_rate, 0.2)),
                note: format!("over the run until it ended: {}", outcome_text(&run.outcome)),
            });
        }
        Err(why) => out.push(ClaimRecord {
            claim,
            plant: r.plant.into(),
            quantity: format!("recovers from {deg:.1} deg/s initial roll rate"),
            paper: Figure::Bool(true),
            ours: Some(Figure::Bool(false)),
            holds: Some(false),
            note: format!("no controller: {why}"),
        }),
    }
}
