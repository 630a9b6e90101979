//! The records the study produces: one [`ClaimRecord`] per compared figure.

use serde::{Deserialize, Serialize};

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
    /// The claim's number as `docs/paper.md` numbers them (1-4).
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
