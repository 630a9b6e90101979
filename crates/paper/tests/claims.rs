//! The claims report runs with reduced settings and yields sound records for each claim.
#![allow(clippy::unwrap_used)]

use standstill_control::metrics::Metrics;
use standstill_control::simulation::{ActuatorKind, Termination};
use standstill_dynamics::builtin_preset;
use standstill_dynamics::nalgebra::{SMatrix, SVector};
use standstill_paper::{
    ClaimsSettings, Figure, claims_table, paper_claims, printed_plant, simulate_discrete_linear,
};

#[test]
fn reduced_claims_report_has_every_claim_with_finite_numbers() {
    let records = paper_claims(&ClaimsSettings::reduced()).unwrap();
    for claim in 1..=4u8 {
        let of_claim: Vec<_> = records.iter().filter(|r| r.claim == claim).collect();
        assert!(!of_claim.is_empty(), "no record for claim {claim}");
        // Every claim has the paper's own design and at least one design of ours.
        assert!(of_claim.iter().any(|r| r.plant.contains("the paper's")));
        assert!(of_claim.iter().any(|r| r.plant.contains("our GA")));
    }
    for r in &records {
        if let Some(Figure::Number(v)) = &r.ours {
            assert!(v.is_finite(), "{r:?}");
        }
        if let Figure::Number(v) = &r.paper {
            assert!(v.is_finite(), "{r:?}");
        }
        assert!(!r.plant.is_empty() && !r.quantity.is_empty());
        // A record either judges the claim or says why it cannot.
        if r.holds.is_none() {
            assert!(!r.note.is_empty());
        }
    }
    // Claim 4 is also compared on the paper's printed plant.
    assert!(
        records
            .iter()
            .any(|r| r.claim == 4 && r.plant.contains("printed"))
    );
    // The handlebar of claim 3 is not modelled: reported, not judged.
    let handlebar = records
        .iter()
        .find(|r| r.claim == 3 && r.plant.contains("handlebar"))
        .unwrap();
    assert_eq!(handlebar.ours, None);
    assert_eq!(handlebar.holds, None);
    // The JSON form has the agreed keys.
    let json = serde_json::to_value(&records).unwrap();
    for key in ["claim", "plant", "quantity", "paper", "ours", "holds"] {
        assert!(json[0].get(key).is_some(), "missing {key}");
    }
    assert!(claims_table(&records).contains("[claim 4]"));
}

#[test]
fn printed_plant_simulation_follows_the_recursion() {
    // Unsaturated, the sampled run is exactly x[k+1] = (A - B K) x[k], u[k] = -K x[k].
    let (a, b) = printed_plant(&builtin_preset("small-bike-lateral").unwrap()).unwrap();
    let k = SMatrix::<f64, 1, 5>::new(2.0, 0.5, -1.0, 0.1, 0.2);
    let x0 = SVector::<f64, 5>::new(0.0, 0.35, 0.0, 0.0, 0.0);
    let (tr, term) = simulate_discrete_linear(&a, &b, &k, &x0, 0.01, 50, 1e9, 10.0);
    assert_eq!(term, Termination::Completed);
    assert_eq!(tr.len(), 51);
    let mut x = x0;
    for (xs, us) in tr.x.iter().zip(&tr.u) {
        assert!((xs - x).norm() <= 1e-12, "{xs} vs {x}");
        assert!((us[0] + (k * x)[0]).abs() <= 1e-12);
        x = (a - b * k) * x;
    }
    // Saturated: the command never exceeds the limit, and the limit binds here.
    let (tr, _) = simulate_discrete_linear(&a, &b, &(k * 1e3), &x0, 0.01, 50, 0.5, 10.0);
    assert!(tr.u.iter().all(|u| u[0].abs() <= 0.5));
    assert!(tr.u.iter().any(|u| u[0].abs() == 0.5));
    let m = Metrics::from_trajectory(&tr, ActuatorKind::MotorVoltage);
    assert_eq!(m.peak_voltage_v, Some(0.5));
}
