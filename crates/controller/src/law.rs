//! What sets the voltage while balancing: the DLQR law `-K x`, or the MPC's proposal
//! when it has a finite one in time ([`Proposal`], [`Law`]). The step decides; the
//! [`crate::Controller`] solves the MPC before it.

use serde::{Deserialize, Serialize};

use crate::codes::wire_table;

/// What the MPC proposes for a tick (`controller = "mpc"`): the controller solves it
/// before the step, times the solve against its budget and hands the outcome in
/// [`crate::TickInput::proposal`]; [`crate::step()`] decides whether it acts (see
/// [`Law`]). A replay feeds the logged proposal instead of solving again.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Proposal {
    /// No MPC ran (`controller = "dlqr"`, or not balancing): the DLQR law.
    #[default]
    None,
    /// The MPC's first move, V (used when finite).
    Voltage(f64),
    /// The solve did not succeed (clarabel's status not solved, or the solver refused
    /// the state).
    NotSolved,
    /// The solve gave this voltage, but after its time budget: not used.
    OverBudget {
        /// The late voltage, V.
        voltage_v: f64,
    },
}

/// A [`Proposal`] without its voltage: `ControllerRecord::proposal`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ProposalKind {
    /// [`Proposal::None`].
    None,
    /// [`Proposal::Voltage`].
    Voltage,
    /// [`Proposal::NotSolved`].
    NotSolved,
    /// [`Proposal::OverBudget`].
    OverBudget,
}

wire_table! {
    ProposalKind {
        None = 0, "none";
        Voltage = 1, "voltage";
        NotSolved = 2, "not_solved";
        OverBudget = 3, "over_budget";
    }
}

impl Proposal {
    /// Its kind.
    pub const fn kind(self) -> ProposalKind {
        match self {
            Self::None => ProposalKind::None,
            Self::Voltage(_) => ProposalKind::Voltage,
            Self::NotSolved => ProposalKind::NotSolved,
            Self::OverBudget { .. } => ProposalKind::OverBudget,
        }
    }

    /// The number logged in `ControllerRecord::proposal` (its kind's code).
    pub const fn code(self) -> u32 {
        self.kind().code()
    }

    /// The voltage logged in `ControllerRecord::proposed_voltage_v` (0 when none).
    pub fn voltage_v(self) -> f64 {
        match self {
            Self::Voltage(v) | Self::OverBudget { voltage_v: v } => v,
            Self::None | Self::NotSolved => 0.0,
        }
    }

    /// The proposal a log records (its code and voltage); unknown codes read as none.
    pub fn from_logged(code: u32, voltage_v: f64) -> Self {
        match ProposalKind::from_code(code) {
            Some(ProposalKind::Voltage) => Self::Voltage(voltage_v),
            Some(ProposalKind::NotSolved) => Self::NotSolved,
            Some(ProposalKind::OverBudget) => Self::OverBudget { voltage_v },
            Some(ProposalKind::None) | None => Self::None,
        }
    }

    /// The proposal of a solve that took `elapsed_ns` against a budget of `budget_ns`:
    /// its voltage (`None`: the solve did not succeed), used only within the budget.
    pub fn of_solve(voltage_v: Option<f64>, elapsed_ns: u64, budget_ns: u64) -> Self {
        match voltage_v {
            None => Self::NotSolved,
            Some(v) if elapsed_ns > budget_ns => Self::OverBudget { voltage_v: v },
            Some(v) => Self::Voltage(v),
        }
    }
}

/// Why the DLQR law acted in place of the MPC.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FallbackReason {
    /// The solve did not succeed.
    NotSolved,
    /// The solve overran its time budget.
    OverBudget,
    /// The MPC's voltage was NaN or infinite.
    NonFinite,
}

/// The law that set the tick's voltage.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Law {
    /// None: the motor is off (waiting or safe; any proposal is ignored).
    #[default]
    Off,
    /// The DLQR law `-K x`, no MPC proposal (`controller = "dlqr"`).
    Dlqr,
    /// The MPC's proposal.
    Mpc,
    /// The DLQR law `-K x` in place of the MPC's proposal, for the reason given.
    Fallback(FallbackReason),
}

// `ControllerRecord::law`.
wire_table! {
    Law {
        Off = 0, "off";
        Dlqr = 1, "dlqr";
        Mpc = 2, "mpc";
        Fallback(FallbackReason::NotSolved) = 3, "dlqr_fallback_not_solved";
        Fallback(FallbackReason::OverBudget) = 4, "dlqr_fallback_over_budget";
        Fallback(FallbackReason::NonFinite) = 5, "dlqr_fallback_non_finite";
    }
}

impl Law {
    /// The law of a logged code (unknown codes read as [`Law::Off`]).
    pub fn of_logged(code: u64) -> Self {
        u32::try_from(code)
            .ok()
            .and_then(Self::from_code)
            .unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_law_and_proposal_reads_back_from_its_code() {
        for &law in Law::ALL {
            assert_eq!(Law::from_code(law.code()), Some(law));
            assert_eq!(Law::of_logged(u64::from(law.code())), law);
        }
        assert_eq!(Law::ALL.len(), 6);
        assert_eq!(Law::of_logged(99), Law::Off);
        for &kind in ProposalKind::ALL {
            assert_eq!(ProposalKind::from_code(kind.code()), Some(kind));
        }
        for p in [
            Proposal::None,
            Proposal::Voltage(1.5),
            Proposal::NotSolved,
            Proposal::OverBudget { voltage_v: -2.0 },
        ] {
            let back = Proposal::from_logged(p.code(), p.voltage_v());
            assert_eq!(back, p);
        }
        assert_eq!(Proposal::from_logged(42, 3.0), Proposal::None);
    }
}
