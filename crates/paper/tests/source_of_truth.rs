//! The study reads every paper value from the presets: run on edited presets, its
//! records carry the edited values (inputs and reported figures alike), and its figures
//! are those of the edited designs.
#![allow(clippy::unwrap_used)]

use standstill_control::design::{
    DlqrDesignSettings, PendulumMechanism, PoleDesignSettings, evaluate_dlqr_weights,
    evaluate_pole_design,
};
use standstill_control::digital::DigitalLqr;
use standstill_control::metrics::Metrics;
use standstill_control::simulation::ActuatorKind;
use standstill_dynamics::nalgebra::{SMatrix, SVector};
use standstill_paper::{
    ClaimRecord, ClaimsSettings, Figure, PaperPresets, paper_claims, paper_claims_on,
    printed_plant, simulate_discrete_linear,
};

fn number(f: Option<&Figure>) -> f64 {
    match f {
        Some(Figure::Number(v)) => *v,
        other => panic!("not a number: {other:?}"),
    }
}

fn find<'a>(records: &'a [ClaimRecord], claim: u8, plant: &str, quantity: &str) -> &'a ClaimRecord {
    records
        .iter()
        .find(|r| r.claim == claim && r.plant.contains(plant) && r.quantity.starts_with(quantity))
        .unwrap_or_else(|| panic!("no claim-{claim} record `{quantity}` on `{plant}`"))
}

/// The builtin presets with every paper input of the study changed.
fn edited() -> PaperPresets {
    let mut p = PaperPresets::builtin().unwrap();
    let small = &mut p.small_lateral;
    small.design.poles = vec![-18.0, -14.0, -20.0, -10.0];
    small.design.torque_limit_nm = 5.0;
    small.design.initial_roll_rate_deg_s = 25.0;
    small
        .design
        .reported
        .as_mut()
        .unwrap()
        .peak_pendulum_rate_deg_s = Some(300.0);
    small.motor.voltage_limit_v = 24.0;
    let dlqr = small.dlqr.as_mut().unwrap();
    dlqr.q_diag[0] *= 2.0;
    dlqr.r *= 0.5;
    dlqr.dt_s = 0.02;
    dlqr.initial_roll_rate_deg_s = 18.0;
    dlqr.printed_plant.as_mut().unwrap().b[4] = 0.06;
    let reported = dlqr.reported.as_mut().unwrap();
    reported.settling_time_s = Some(2.5);
    reported.max_overshoot_deg = Some(0.5);
    p.small_vertical.design.initial_roll_rate_deg_s = 4.0;
    let vertical = p.small_vertical.design.reported.as_mut().unwrap();
    vertical.failing_roll_rate_deg_s = Some(12.0);
    vertical.peak_pendulum_rate_deg_s = Some(400.0);
    p.small_vertical.design.poles = vec![-21.0, -16.0, -23.0, -12.0];
    p.large_lateral.design.initial_roll_deg = 5.0;
    p.large_lateral
        .design
        .reported
        .as_mut()
        .unwrap()
        .handlebar_max_roll_deg = Some(2.0);
    p.large_lateral.design.poles = vec![-24.0, -18.0, -16.0, -13.0];
    p
}

#[test]
fn edited_presets_change_the_records_and_the_figures() {
    let settings = ClaimsSettings::reduced();
    let presets = edited();
    let records = paper_claims_on(&presets, &settings).unwrap();
    let builtin = paper_claims(&settings).unwrap();

    // Claim 1: the edited kick, torque limit and poles.
    let paper1 = "small-bike-lateral: LateralBike, the paper's mechanism and poles, 5 N m";
    find(
        &records,
        1,
        paper1,
        "recovers from 25.0 deg/s initial roll rate",
    );
    let limit1 = find(&records, 1, paper1, "largest recoverable initial roll rate");
    assert_eq!(limit1.paper, Figure::Text(">= 25".into()));
    let peak1 = find(&records, 1, paper1, "peak pendulum rate from 25.0 deg/s");
    let s1 = PoleDesignSettings::from_lateral_preset(&presets.small_lateral).unwrap();
    let m = s1.base.mechanism();
    let mut design = m.to_vec();
    design.extend(&presets.small_lateral.design.poles);
    let run = evaluate_pole_design(&s1, &design).run.unwrap();
    let expected = run.metrics.peak_pendulum_rate_rad_s.to_degrees();
    assert_eq!(number(peak1.ours.as_ref()), expected);
    assert_eq!(peak1.paper, Figure::Number(300.0));
    let builtin_peak = find(&builtin, 1, "the paper's mechanism", "peak pendulum rate");
    assert_ne!(number(builtin_peak.ours.as_ref()), expected);

    // Claim 2: the edited stable and failing rates bound the claimed range.
    let hinge = find(
        &records,
        2,
        "(as assumed)",
        "largest recoverable initial roll rate",
    );
    assert_eq!(hinge.paper, Figure::Text("in [4, 12)".into()));
    find(
        &records,
        2,
        "the paper's pendulum",
        "recovers from 4.0 deg/s",
    );
    let fails = find(
        &records,
        2,
        "the paper's pendulum",
        "recovers from 12 deg/s",
    );
    assert_eq!(fails.paper, Figure::Bool(false));
    let peak2 = find(&records, 2, "the paper's pendulum", "peak pendulum rate");
    assert_eq!(peak2.paper, Figure::Number(400.0));

    // Claim 3: the edited initial roll.
    find(
        &records,
        3,
        "the paper's mechanism",
        "recovers from 5.0 deg initial roll",
    );
    let limit3 = find(
        &records,
        3,
        "the paper's mechanism",
        "largest recoverable initial roll",
    );
    assert_eq!(limit3.paper, Figure::Text(">= 5".into()));
    let handlebar = find(&records, 3, "handlebar", "largest recoverable initial roll");
    assert_eq!(handlebar.paper, Figure::Number(2.0));

    // Claim 4 on the motor model: the edited weights, period, kick and voltage limit.
    let model4 = "small-bike-lateral + DC motor: WithMotor<LateralBike>, the paper's Q and R, c2d + dlqr at 0.02 s";
    let rec4 = find(
        &records,
        4,
        model4,
        "recovers from 18 deg/s initial roll rate under 24 V",
    );
    let study = presets.small_lateral.dlqr.as_ref().unwrap();
    let s4 = DlqrDesignSettings::from_preset(&presets.small_lateral).unwrap();
    let q: [f64; 5] = study.q_diag.as_slice().try_into().unwrap();
    let e = evaluate_dlqr_weights(&s4, &q, study.r);
    let cost = e.run.unwrap().metrics.cost_dlqr;
    assert!(
        rec4.note.ends_with(&format!("; cost 2 = {cost:.3}")),
        "{}",
        rec4.note
    );
    let settle = find(&records, 4, model4, "2 % settling time");
    assert_eq!(settle.paper, Figure::Text("<= 2.5".into()));
    let over = find(&records, 4, model4, "roll overshoot past zero");
    assert_eq!(over.paper, Figure::Text("< 0.5".into()));

    // Claim 4 on the printed plant: the edited entry of B changes the peak roll.
    let (a, b) = printed_plant(&presets.small_lateral).unwrap();
    assert_eq!(b[4], 0.06);
    let qm = SMatrix::<f64, 5, 5>::from_diagonal(&SVector::from(q));
    let lqr =
        DigitalLqr::on_plant(&a, &b, s4.dt_s, &qm, &SMatrix::<f64, 1, 1>::new(study.r)).unwrap();
    let steps = (settings.duration_s / s4.dt_s).round() as usize;
    let (tr, _) = simulate_discrete_linear(
        &a,
        &b,
        &lqr.k,
        &s4.initial_state(),
        s4.dt_s,
        steps,
        24.0,
        s4.limits.max_roll_rad.unwrap(),
    );
    let peak = Metrics::from_trajectory(&tr, ActuatorKind::MotorVoltage).peak_roll_rad;
    let printed = find(&records, 4, "printed discrete plant", "peak |roll|");
    assert_eq!(number(printed.ours.as_ref()), peak.to_degrees());
    let builtin_printed = find(&builtin, 4, "printed discrete plant", "peak |roll|");
    assert_ne!(builtin_printed.ours, printed.ours);
}

#[test]
fn the_builtin_records_print_the_presets_values() {
    let presets = PaperPresets::builtin().unwrap();
    let records = paper_claims(&ClaimsSettings::reduced()).unwrap();
    let small = &presets.small_lateral;
    let study = small.dlqr.as_ref().unwrap();
    let limit1 = find(&records, 1, "the paper's mechanism", "largest recoverable");
    assert_eq!(
        limit1.paper,
        Figure::Text(format!(">= {}", small.design.initial_roll_rate_deg_s))
    );
    assert!(
        limit1
            .plant
            .ends_with(&format!("{} N m", small.design.torque_limit_nm))
    );
    let quantity = format!(
        "recovers from {} deg/s initial roll rate under {} V",
        study.initial_roll_rate_deg_s, small.motor.voltage_limit_v
    );
    assert_eq!(records.iter().filter(|r| r.quantity == quantity).count(), 3);
    let reported = small.design.reported.as_ref().unwrap();
    let peak = find(&records, 1, "the paper's mechanism", "peak pendulum rate");
    let paper_peak = reported.peak_pendulum_rate_deg_s.unwrap();
    assert_eq!(peak.paper, Figure::Number(paper_peak));
    let settle = study.reported.as_ref().unwrap().settling_time_s.unwrap();
    let settling = find(&records, 4, "the paper's Q and R", "2 % settling time");
    assert_eq!(settling.paper, Figure::Text(format!("<= {settle}")));
    let large = find(
        &records,
        3,
        "the paper's mechanism",
        "largest recoverable initial roll",
    );
    assert_eq!(
        large.paper,
        Figure::Text(format!(
            ">= {}",
            presets.large_lateral.design.initial_roll_deg
        ))
    );
}
