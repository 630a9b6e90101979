//! The paper's claims 1-4 (numbered as in `shared/paper/NOTES.md`), run on our own
//! models and solvers with the paper's own parameters, poles and weights, and, beside
//! them, what our own optimizer achieves under the same actuator limit.
//!
//! Nothing here is tuned to make a claim hold: the paper's values go in, the figures
//! that come out are reported, and `holds` compares them with the paper's statement by
//! the criterion the record's `quantity` names. Where the project does not model what
//! the claim is about (the handlebar of claim 3), `ours` and `holds` are empty and the
//! note says so.
//!
//! Conventions: pole-placement studies use continuous state feedback on the torque model
//! (the paper's Simulink setting), the DLQR study a digital controller at 0.01 s with ZOH
//! on the motor model; all runs are nonlinear, RK4 at 1 ms, 5 s long, judged by
//! [`crate::RecoveryCriteria`] (fallen at 45 deg roll). "Peak pendulum rate within 20 %
//! of the paper's" is our reading of the paper's "around".

use nalgebra::{DMatrix, SMatrix, SVector};
use serde::{Deserialize, Serialize};
use standstill_dynamics::{LateralParams, VerticalParams};

use crate::design::{
    DlqrDesignSettings, PendulumMechanism, PoleDesignSettings, design_dlqr, design_pendulum,
    evaluate_dlqr_weights, evaluate_pole_design, pole_placement_feedback,
};
use crate::optimize::{GaSettings, PatternSettings, no_progress};
use crate::{
    ActuatorKind, ControlError, Disturbance, Metrics, Outcome, RecoverySearch, SimResult,
    Termination, Trajectory, dlqr, max_recoverable,
};

/// A figure in a claim record: a yes/no, a number, or a statement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Figure {
    /// Yes or no.
    Bool(bool),
    /// A number, in the unit the record's quantity names.
    Number(f64),
    /// A statement, e.g. `"< 1"`.
    Text(String),
}

/// One line of the claims report, one of the records of `paper_claims.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClaimRecord {
    /// The claim's number in NOTES.md (1-4).
    pub claim: u8,
    /// Which model (and design) or printed plant the figure comes from.
    pub plant: String,
    /// What is compared, with its unit and the criterion for `holds`.
    pub quantity: String,
    /// The paper's figure.
    pub paper: Figure,
    /// Ours; `None` where the project does not model it.
    pub ours: Option<Figure>,
    /// Whether ours confirms the paper's; `None` where it cannot be judged.
    pub holds: Option<bool>,
    /// Context: how the run ended, assumptions, what is not modelled.
    pub note: String,
}

/// Settings of [`paper_claims`].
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

fn outcome_text(o: &Outcome) -> String {
    match o {
        Outcome::Recovered => "recovered".into(),
        Outcome::Fell { t_s } => format!("fell (|roll| > 45 deg) at t = {t_s:.3} s"),
        Outcome::NotSettled => "stayed up but did not settle within the horizon".into(),
        Outcome::Diverged { t_s } => format!("numerical blow-up at t = {t_s:.3} s"),
    }
}

fn within(ours: f64, paper: f64, fraction: f64) -> bool {
    (ours - paper).abs() <= fraction * paper.abs()
}

/// Pole-study plumbing shared by claims 1-3.
struct PoleStudy<'a, P: PendulumMechanism> {
    settings: PoleDesignSettings<P>,
    claims: &'a ClaimsSettings,
}

impl<P: PendulumMechanism> PoleStudy<'_, P> {
    fn design_vector(&self, params: &P, poles: &[f64; 4]) -> Vec<f64> {
        let m = params.mechanism();
        vec![m[0], m[1], m[2], poles[0], poles[1], poles[2], poles[3]]
    }

    /// A run from the study's initial condition with `initial` overriding
    /// `[roll, roll_rate]`.
    fn run(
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
        let e = evaluate_pole_design(&s, &self.design_vector(params, poles));
        match (e.run, e.infeasible) {
            (Some(run), _) => Ok(run),
            (None, why) => Err(why.unwrap_or_default()),
        }
    }

    fn max_recoverable(
        &self,
        params: &P,
        poles: &[f64; 4],
        direction: Disturbance,
    ) -> Result<crate::RecoverableLimit, ControlError> {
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
            search,
        )
    }

    /// Our GA's design: poles only (mechanism fixed to `params`) or everything.
    fn optimize(&self, params: &P, poles_only: bool) -> Result<crate::PoleDesign<P>, ControlError> {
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
    fn ga_design(
        &self,
        params: &P,
        poles_only: bool,
        model: &str,
        kept: &str,
    ) -> Result<(crate::PoleDesign<P>, String), ControlError> {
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

fn limit_note(l: &crate::RecoverableLimit) -> String {
    format!(
        "bracketing + bisection, {:?} after {} simulations; first failure at {}",
        l.status,
        l.simulations,
        l.failed
            .map_or("none found".into(), |f| format!("{:.3}", f.to_degrees()))
    )
}

fn mechanism_text(m: [f64; 3]) -> String {
    format!(
        "pendulum {:.3} kg, length {:.3} m, hinge {:.3} m",
        m[0], m[1], m[2]
    )
}

fn poles_text(p: &[f64; 4]) -> String {
    format!(
        "poles [{:.3}, {:.3}, {:.3}, {:.3}] 1/s",
        p[0], p[1], p[2], p[3]
    )
}

fn study_settings<P: Clone>(
    mut s: PoleDesignSettings<P>,
    c: &ClaimsSettings,
) -> PoleDesignSettings<P> {
    s.duration_s = c.duration_s;
    s.internal_step_s = c.internal_step_s;
    s
}

const PAPER_SMALL_POLES: [f64; 4] = [-19.7726, -15.4665, -21.7665, -11.1548];
const PAPER_LARGE_POLES: [f64; 4] = [-22.5121, -17.5332, -15.6349, -12.1521];

fn claim1(c: &ClaimsSettings, out: &mut Vec<ClaimRecord>) -> Result<(), ControlError> {
    let study = PoleStudy::<LateralParams> {
        settings: study_settings(PoleDesignSettings::paper_lateral("small-bike-lateral")?, c),
        claims: c,
    };
    let paper = study.settings.base;
    let rate0 = study.settings.initial_roll_rate_rad_s;
    let limit = study.settings.torque_limit_nm;
    let plant =
        format!("small-bike-lateral: LateralBike, the paper's mechanism and poles, {limit} N m");
    push_pole_run_records(
        out,
        1,
        &plant,
        &study,
        &paper,
        &PAPER_SMALL_POLES,
        rate0,
        Some(330.0),
        true,
    )?;
    let lim = study.max_recoverable(&paper, &PAPER_SMALL_POLES, Disturbance::RollRate)?;
    out.push(ClaimRecord {
        claim: 1,
        plant: plant.clone(),
        quantity: "largest recoverable initial roll rate, deg/s (holds if >= 30)".into(),
        paper: Figure::Text(">= 30".into()),
        ours: Some(Figure::Number(lim.recovered.to_degrees())),
        holds: Some(lim.recovered.to_degrees() >= 30.0),
        note: limit_note(&lim),
    });
    for poles_only in [true, false] {
        let (d, plant) = study.ga_design(
            &paper,
            poles_only,
            "small-bike-lateral: LateralBike",
            "mechanism",
        )?;
        push_pole_run_records(
            out,
            1,
            &plant,
            &study,
            &d.params,
            &d.poles,
            rate0,
            Some(330.0),
            false,
        )?;
        let lim = study.max_recoverable(&d.params, &d.poles, Disturbance::RollRate)?;
        out.push(ClaimRecord {
            claim: 1,
            plant,
            quantity: "largest recoverable initial roll rate, deg/s (holds if >= 30)".into(),
            paper: Figure::Text(">= 30".into()),
            ours: Some(Figure::Number(lim.recovered.to_degrees())),
            holds: Some(lim.recovered.to_degrees() >= 30.0),
            note: format!(
                "GA fitness (cost 1) {:.4}; {}",
                d.evaluation.fitness,
                limit_note(&lim)
            ),
        });
    }
    Ok(())
}

/// "recovers from the study's roll rate" and "peak pendulum rate" records of one design.
#[allow(clippy::too_many_arguments)]
fn push_pole_run_records<P: PendulumMechanism>(
    out: &mut Vec<ClaimRecord>,
    claim: u8,
    plant: &str,
    study: &PoleStudy<'_, P>,
    params: &P,
    poles: &[f64; 4],
    rate0: f64,
    paper_peak_rate_deg_s: Option<f64>,
    judge_peak_rate: bool,
) -> Result<(), ControlError> {
    let deg = rate0.to_degrees();
    match study.run(params, poles, Some((0.0, rate0))) {
        Ok(run) => {
            let rec = run.outcome.is_recovered();
            out.push(ClaimRecord {
                claim,
                plant: plant.into(),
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
            if let Some(paper_rate) = paper_peak_rate_deg_s {
                let ours = run.metrics.peak_pendulum_rate_rad_s.to_degrees();
                out.push(ClaimRecord {
                    claim,
                    plant: plant.into(),
                    quantity: if judge_peak_rate {
                        format!(
                            "peak pendulum rate from {deg:.1} deg/s, deg/s (holds if recovered and within 20 %)"
                        )
                    } else {
                        format!("peak pendulum rate from {deg:.1} deg/s, deg/s (for comparison)")
                    },
                    paper: Figure::Number(paper_rate),
                    ours: Some(Figure::Number(ours)),
                    holds: judge_peak_rate.then_some(rec && within(ours, paper_rate, 0.2)),
                    note: format!("over the run until it ended: {}", outcome_text(&run.outcome)),
                });
            }
        }
        Err(why) => out.push(ClaimRecord {
            claim,
            plant: plant.into(),
            quantity: format!("recovers from {deg:.1} deg/s initial roll rate"),
            paper: Figure::Bool(true),
            ours: Some(Figure::Bool(false)),
            holds: Some(false),
            note: format!("no controller: {why}"),
        }),
    }
    Ok(())
}

fn recovers<P: PendulumMechanism>(
    study: &PoleStudy<'_, P>,
    params: &P,
    poles: &[f64; 4],
    rate: f64,
) -> (bool, String) {
    match study.run(params, poles, Some((0.0, rate))) {
        Ok(run) => (run.outcome.is_recovered(), outcome_text(&run.outcome)),
        Err(why) => (false, format!("no controller: {why}")),
    }
}

fn claim2(c: &ClaimsSettings, out: &mut Vec<ClaimRecord>) -> Result<(), ControlError> {
    let study = PoleStudy::<VerticalParams> {
        settings: study_settings(PoleDesignSettings::paper_vertical()?, c),
        claims: c,
    };
    let paper = study.settings.base;
    let limit = study.settings.torque_limit_nm;
    let hinge = paper.pendulum_hinge_height_m;
    let plant = format!(
        "small-bike-vertical: VerticalBike, the paper's pendulum and poles, hinge height {hinge} m and I2 assumed, {limit} N m"
    );
    push_pole_run_records(
        out,
        2,
        &plant,
        &study,
        &paper,
        &PAPER_SMALL_POLES,
        3.0_f64.to_radians(),
        Some(450.0),
        true,
    )?;
    let (rec15, note15) = recovers(&study, &paper, &PAPER_SMALL_POLES, 15.0_f64.to_radians());
    out.push(ClaimRecord {
        claim: 2,
        plant: plant.clone(),
        quantity: "recovers from 15 deg/s initial roll rate".into(),
        paper: Figure::Bool(false),
        ours: Some(Figure::Bool(rec15)),
        holds: Some(!rec15),
        note: note15,
    });
    // The paper's conclusion (3 deg/s recovers, 15 deg/s does not) as a function of the
    // hinge height the paper does not give.
    for (label, factor) in [("as assumed", 1.0), ("halved", 0.5), ("doubled", 2.0)] {
        let params = paper.with_mechanism([
            paper.pendulum_mass_kg,
            paper.pendulum_length_m,
            hinge * factor,
        ]);
        let lim = study.max_recoverable(&params, &PAPER_SMALL_POLES, Disturbance::RollRate);
        let plant = format!(
            "small-bike-vertical: VerticalBike, the paper's pendulum and poles, hinge height {:.4} m ({label}), {limit} N m",
            hinge * factor
        );
        let (ours, holds, note) = match lim {
            Ok(lim) => {
                let v = lim.recovered.to_degrees();
                (
                    Some(Figure::Number(v)),
                    (3.0..15.0).contains(&v),
                    limit_note(&lim),
                )
            }
            Err(e) => (None, false, format!("no controller: {e}")),
        };
        out.push(ClaimRecord {
            claim: 2,
            plant,
            quantity: "largest recoverable initial roll rate, deg/s (holds if in [3, 15))".into(),
            paper: Figure::Text("in [3, 15)".into()),
            ours,
            holds: Some(holds),
            note,
        });
    }
    for poles_only in [true, false] {
        let (d, plant) = study.ga_design(
            &paper,
            poles_only,
            "small-bike-vertical: VerticalBike",
            "pendulum",
        )?;
        push_pole_run_records(
            out,
            2,
            &plant,
            &study,
            &d.params,
            &d.poles,
            3.0_f64.to_radians(),
            Some(450.0),
            false,
        )?;
        let lim = study.max_recoverable(&d.params, &d.poles, Disturbance::RollRate)?;
        let v = lim.recovered.to_degrees();
        out.push(ClaimRecord {
            claim: 2,
            plant,
            quantity: "largest recoverable initial roll rate, deg/s (holds if < 15, the rate the paper says fails)".into(),
            paper: Figure::Text("< 15".into()),
            ours: Some(Figure::Number(v)),
            holds: Some(v < 15.0),
            note: format!(
                "designed from 3 deg/s; GA fitness (cost 1) {:.4}; {}",
                d.evaluation.fitness,
                limit_note(&lim)
            ),
        });
    }
    Ok(())
}

fn claim3(c: &ClaimsSettings, out: &mut Vec<ClaimRecord>) -> Result<(), ControlError> {
    let study = PoleStudy::<LateralParams> {
        settings: study_settings(PoleDesignSettings::paper_lateral("large-bike-lateral")?, c),
        claims: c,
    };
    let paper = study.settings.base;
    let roll0 = study.settings.initial_roll_rad;
    let limit = study.settings.torque_limit_nm;
    let plant = format!(
        "large-bike-lateral: LateralBike, the paper's mechanism and poles, {limit} N m (assumed: the study prints no torque limit)"
    );
    let run = study.run(&paper, &PAPER_LARGE_POLES, Some((roll0, 0.0)));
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
        note: note.clone(),
    });
    let lim = study.max_recoverable(&paper, &PAPER_LARGE_POLES, Disturbance::Roll)?;
    out.push(ClaimRecord {
        claim: 3,
        plant: plant.clone(),
        quantity: "largest recoverable initial roll, deg (holds if >= 6)".into(),
        paper: Figure::Text(">= 6".into()),
        ours: Some(Figure::Number(lim.recovered.to_degrees())),
        holds: Some(lim.recovered.to_degrees() >= 6.0),
        note: limit_note(&lim),
    });
    out.push(ClaimRecord {
        claim: 3,
        plant: "large bicycle balanced by its handlebar".into(),
        quantity: "largest recoverable initial roll with the handlebar, deg".into(),
        paper: Figure::Number(2.5),
        ours: None,
        holds: None,
        note: "the handlebar is not modelled in this project; the paper quotes this figure from its reference [2]".into(),
    });
    for poles_only in [true, false] {
        let (d, plant) = study.ga_design(
            &paper,
            poles_only,
            "large-bike-lateral: LateralBike",
            "mechanism",
        )?;
        let lim = study.max_recoverable(&d.params, &d.poles, Disturbance::Roll)?;
        out.push(ClaimRecord {
            claim: 3,
            plant,
            quantity: "largest recoverable initial roll, deg (holds if >= 6)".into(),
            paper: Figure::Text(">= 6".into()),
            ours: Some(Figure::Number(lim.recovered.to_degrees())),
            holds: Some(lim.recovered.to_degrees() >= 6.0),
            note: format!(
                "designed from 6 deg; GA fitness (cost 1) {:.4}; {}",
                d.evaluation.fitness,
                limit_note(&lim)
            ),
        });
    }
    Ok(())
}

/// The paper's printed discrete motor-model plant (its implementation section), state
/// `[x_r, x_r', n, n', U]`, input the voltage; kept as a data set of its own.
pub fn printed_plant() -> (SMatrix<f64, 5, 5>, SMatrix<f64, 5, 1>) {
    #[rustfmt::skip]
    let a = SMatrix::<f64, 5, 5>::from_row_slice(&[
        1.0000, 0.0010, -0.0000, -0.0000, 0.0001,
        0.0223, 1.0011, -0.0517, -0.0037, 0.0211,
        -0.0051, -0.0000, 1.0000, 0.0098, 0.0018,
        -1.0151, -0.0051, -0.0101, 0.9994, 0.3495,
        0.1528, 0.0005, 0.0149, -0.2851, 0.8060,
    ]);
    let b = SMatrix::<f64, 5, 1>::from_column_slice(&[0.0000, 0.0006, 0.0000, 0.0103, 0.0518]);
    (a, b)
}

/// The paper's printed discrete plant under `u = sat(-K x)` from `x0`, sample by sample
/// over `steps` periods of `dt_s`, stopping at |roll| > `max_roll_rad`.
#[allow(clippy::too_many_arguments)]
pub fn simulate_discrete_linear(
    a: &SMatrix<f64, 5, 5>,
    b: &SMatrix<f64, 5, 1>,
    k: &SMatrix<f64, 1, 5>,
    x0: &SVector<f64, 5>,
    dt_s: f64,
    steps: usize,
    voltage_limit_v: f64,
    max_roll_rad: f64,
) -> (Trajectory<5, 1>, Termination) {
    let mut tr = Trajectory::with_capacity(steps + 1);
    let mut x = *x0;
    let mut termination = Termination::Completed;
    for i in 0..=steps {
        let t = i as f64 * dt_s;
        let u = (-(k * x)).map(|v| v.clamp(-voltage_limit_v, voltage_limit_v));
        tr.push(t, x, u);
        if x.iter().any(|v| !v.is_finite()) {
            termination = Termination::NonFinite { t_s: t };
            break;
        }
        if x[0].abs() > max_roll_rad {
            termination = Termination::RollLimit { t_s: t };
            break;
        }
        x = a * x + b * u;
    }
    (tr, termination)
}

fn dlqr_records(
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
        quantity: "recovers from 20 deg/s initial roll rate under 30 V".into(),
        paper: Figure::Bool(true),
        ours: Some(Figure::Bool(rec)),
        holds: Some(rec),
        note: format!("{base}{extra}"),
    });
    let settle = metrics.settling_time_s;
    out.push(ClaimRecord {
        claim: 4,
        plant: plant.into(),
        quantity: "2 % settling time of the roll, s (holds if <= 3)".into(),
        paper: Figure::Text("<= 3".into()),
        ours: settle.map(Figure::Number),
        holds: Some(settle.is_some_and(|t| t <= 3.0)),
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
        quantity: "roll overshoot past zero, deg (holds if recovered and < 1)".into(),
        paper: Figure::Text("< 1".into()),
        ours: Some(Figure::Number(over)),
        holds: Some(rec && over < 1.0),
        note: "overshoot: the excursion to the side opposite the initial fall".into(),
    });
    let peak = metrics.peak_roll_rad.to_degrees();
    out.push(ClaimRecord {
        claim: 4,
        plant: plant.into(),
        quantity: "peak |roll|, deg (the other reading of the paper's \"overshoot\"; holds if recovered and < 1)".into(),
        paper: Figure::Text("< 1".into()),
        ours: Some(Figure::Number(peak)),
        holds: Some(rec && peak < 1.0),
        note: format!(
            "peak pendulum rate {:.1} deg/s, peak torque {:.2} N m, peak voltage {:.1} V",
            metrics.peak_pendulum_rate_rad_s.to_degrees(),
            metrics.peak_torque_nm,
            metrics.peak_voltage_v.unwrap_or(0.0)
        ),
    });
}

/// The "largest recoverable initial roll rate" record of a DLQR on the motor model.
fn dlqr_limit_record(
    out: &mut Vec<ClaimRecord>,
    plant: &str,
    s: &DlqrDesignSettings,
    feedback: Option<&crate::StateFeedback<5, 1>>,
    search: &RecoverySearch,
) -> Result<(), ControlError> {
    let Some(fb) = feedback else {
        return Ok(());
    };
    let model = s.model();
    let lim = max_recoverable(
        &model,
        fb,
        &SVector::<f64, 5>::zeros(),
        Disturbance::RollRate,
        &s.sim_settings(),
        search,
    )?;
    let v = lim.recovered.to_degrees();
    out.push(ClaimRecord {
        claim: 4,
        plant: plant.into(),
        quantity: "largest recoverable initial roll rate under 30 V, deg/s (holds if >= 20)".into(),
        paper: Figure::Text(">= 20".into()),
        ours: Some(Figure::Number(v)),
        holds: Some(v >= 20.0),
        note: limit_note(&lim),
    });
    Ok(())
}

const PAPER_Q: [f64; 5] = [5.9619e6, 2.4446, 3.4464, 7.8203e5, 9.7913e7];
const PAPER_R: f64 = 2.2404;

fn claim4(c: &ClaimsSettings, out: &mut Vec<ClaimRecord>) -> Result<(), ControlError> {
    let mut s = DlqrDesignSettings::paper()?;
    s.duration_s = c.duration_s;
    s.internal_step_s = c.internal_step_s;
    s.ga = c.dlqr_ga.clone();
    s.pattern = c.pattern;
    let plant = "small-bike-lateral + DC motor: WithMotor<LateralBike>, the paper's Q and R, c2d + dlqr at 0.01 s";
    let e = evaluate_dlqr_weights(&s, &PAPER_Q, PAPER_R);
    match (&e.run, &e.infeasible) {
        (Some(run), _) => dlqr_records(
            out,
            plant,
            &run.metrics,
            &run.outcome,
            &format!("; cost 2 = {:.3}", run.metrics.cost_dlqr),
        ),
        (None, why) => out.push(ClaimRecord {
            claim: 4,
            plant: plant.into(),
            quantity: "recovers from 20 deg/s initial roll rate under 30 V".into(),
            paper: Figure::Bool(true),
            ours: Some(Figure::Bool(false)),
            holds: Some(false),
            note: format!("no controller: {}", why.clone().unwrap_or_default()),
        }),
    }
    dlqr_limit_record(out, plant, &s, e.feedback.as_ref(), &c.roll_rate_search)?;

    // The paper's printed discrete plant, with the paper's weights.
    let (ap, bp) = printed_plant();
    let plant_p = "the paper's printed discrete plant (A, B of its implementation section), the paper's Q and R";
    let ad = DMatrix::from_fn(5, 5, |i, j| ap[(i, j)]);
    let bd = DMatrix::from_fn(5, 1, |i, j| bp[(i, j)]);
    let q = DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&PAPER_Q));
    let r = DMatrix::from_element(1, 1, PAPER_R);
    match dlqr(&ad, &bd, &q, &r, None) {
        Ok(sol) => {
            let k = SMatrix::<f64, 1, 5>::from_fn(|i, j| sol.k[(i, j)]);
            let steps = (c.duration_s / s.dt_s).round() as usize;
            let (tr, term) = simulate_discrete_linear(
                &ap,
                &bp,
                &k,
                &s.initial_state(),
                s.dt_s,
                steps,
                s.motor.voltage_limit_v,
                s.limits.max_roll_rad.unwrap_or(f64::INFINITY),
            );
            let metrics = Metrics::from_trajectory(&tr, ActuatorKind::MotorVoltage);
            let outcome = s.recovery.judge(&tr, term);
            dlqr_records(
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
            quantity: "recovers from 20 deg/s initial roll rate under 30 V".into(),
            paper: Figure::Bool(true),
            ours: None,
            holds: None,
            note: format!("dlqr failed on the printed plant: {e}"),
        }),
    }

    // Our GA + pattern search on the second cost, same limit.
    let d = design_dlqr(&s, &mut no_progress)?;
    let plant_o = format!(
        "small-bike-lateral + DC motor: WithMotor<LateralBike>, our GA + pattern search Q = diag({:.3e}, {:.3e}, {:.3e}, {:.3e}, {:.3e}), R = {:.3e}",
        d.q_diag[0], d.q_diag[1], d.q_diag[2], d.q_diag[3], d.q_diag[4], d.r
    );
    match &d.evaluation.run {
        Some(run) => dlqr_records(
            out,
            &plant_o,
            &run.metrics,
            &run.outcome,
            &format!("; cost 2 = {:.3}", d.evaluation.fitness),
        ),
        None => out.push(ClaimRecord {
            claim: 4,
            plant: plant_o.clone(),
            quantity: "recovers from 20 deg/s initial roll rate under 30 V".into(),
            paper: Figure::Bool(true),
            ours: Some(Figure::Bool(false)),
            holds: Some(false),
            note: "the optimizer found no feasible design".into(),
        }),
    }
    dlqr_limit_record(
        out,
        &plant_o,
        &s,
        d.evaluation.feedback.as_ref(),
        &c.roll_rate_search,
    )?;
    Ok(())
}

/// Runs claims 1-4 and returns one record per compared figure, in claim order.
///
/// # Example
/// ```no_run
/// # use standstill_control::{ClaimsSettings, paper_claims};
/// let records = paper_claims(&ClaimsSettings::reduced())?;
/// assert!(records.iter().any(|r| r.claim == 4));
/// # Ok::<(), standstill_control::ControlError>(())
/// ```
///
/// # Errors
/// A built-in preset failing to load, or bad optimizer or search settings.
pub fn paper_claims(settings: &ClaimsSettings) -> Result<Vec<ClaimRecord>, ControlError> {
    let mut out = Vec::new();
    claim1(settings, &mut out)?;
    claim2(settings, &mut out)?;
    claim3(settings, &mut out)?;
    claim4(settings, &mut out)?;
    Ok(out)
}

fn figure_text(f: &Option<Figure>) -> String {
    match f {
        None => "-".into(),
        Some(Figure::Bool(b)) => if *b { "yes" } else { "no" }.into(),
        Some(Figure::Number(v)) => format!("{v:.3}"),
        Some(Figure::Text(t)) => t.clone(),
    }
}

/// The records as a plain-text table (claim, quantity, paper, ours, holds, plant).
pub fn claims_table(records: &[ClaimRecord]) -> String {
    let mut s = String::new();
    let mut last_plant = String::new();
    for r in records {
        if r.plant != last_plant {
            s.push_str(&format!("\n[claim {}] {}\n", r.claim, r.plant));
            last_plant.clone_from(&r.plant);
        }
        let holds = match r.holds {
            None => "n/a",
            Some(true) => "HOLDS",
            Some(false) => "does not hold",
        };
        s.push_str(&format!(
            "  {:<88} paper {:>12}  ours {:>12}  {}\n      ({})\n",
            r.quantity,
            figure_text(&Some(r.paper.clone())),
            figure_text(&r.ours),
            holds,
            r.note
        ));
    }
    s
}
