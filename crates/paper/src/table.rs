//! The plain-text rendering of the records.

use crate::records::{ClaimRecord, Figure};

fn figure_text(f: Option<&Figure>) -> String {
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
        // One heading per run of records on the same plant keeps the table readable.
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
            figure_text(Some(&r.paper)),
            figure_text(r.ours.as_ref()),
            holds,
            r.note
        ));
    }
    s
}
