//! Wording shared by the records of every claim.

use standstill_control::recovery::{Outcome, RecoverableLimit};

pub(crate) fn outcome_text(o: &Outcome) -> String {
    match o {
        Outcome::Recovered => "recovered".into(),
        Outcome::Fell { t_s } => format!("fell (|roll| > 45 deg) at t = {t_s:.3} s"),
        Outcome::NotSettled => "stayed up but did not settle within the horizon".into(),
        Outcome::Diverged { t_s } => format!("numerical blow-up at t = {t_s:.3} s"),
    }
}

/// "Within 20 %" of the paper's figure: our reading of the paper's "around".
pub(crate) fn within(ours: f64, paper: f64, fraction: f64) -> bool {
    (ours - paper).abs() <= fraction * paper.abs()
}

pub(crate) fn limit_note(l: &RecoverableLimit) -> String {
    format!(
        "bracketing + bisection, {:?} after {} simulations; first failure at {}",
        l.status,
        l.simulations,
        l.failed
            .map_or("none found".into(), |f| format!("{:.3}", f.to_degrees()))
    )
}

pub(crate) fn mechanism_text(m: [f64; 3]) -> String {
    format!(
        "pendulum {:.3} kg, length {:.3} m, hinge {:.3} m",
        m[0], m[1], m[2]
    )
}

pub(crate) fn poles_text(p: &[f64; 4]) -> String {
    format!(
        "poles [{:.3}, {:.3}, {:.3}, {:.3}] 1/s",
        p[0], p[1], p[2], p[3]
    )
}
