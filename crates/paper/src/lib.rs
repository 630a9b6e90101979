//! # standstill-paper
//!
//! The paper's claims 1-4 (numbered as in `docs/paper.md`), run on the
//! project's own models and solvers (`standstill-control`) with the paper's own
//! parameters, poles and weights, and, beside them, what our own optimizer achieves
//! under the same actuator limit.
//!
//! **One source of truth.** Every value the study feeds into a model or a design (the
//! mechanisms, poles, torque limits, initial conditions, DLQR weights and period, the
//! voltage limit and the paper's printed discrete plant) is read from the presets
//! ([`PaperPresets`], `presets/*.toml`), and so is every figure the paper *reports*
//! its designs reach, which the study compares with (the presets' `reported` tables:
//! peak pendulum rates, the failing roll rate, the handlebar's limit, the DLQR's
//! settling time and overshoot). [`paper_claims_on`] runs the study on edited presets.
//!
//! Nothing here is tuned to make a claim hold: the paper's values go in, the figures
//! that come out are reported, and `holds` compares them with the paper's statement by
//! the criterion the record's `quantity` names. Where the project does not model what
//! the claim is about (the handlebar of claim 3), `ours` and `holds` are empty and the
//! note says so.
//!
//! Conventions: pole-placement studies use continuous state feedback on the torque model
//! (the paper's Simulink setting), the DLQR study a digital controller at the preset's
//! period with ZOH on the motor model; all runs are nonlinear, RK4 at 1 ms, 5 s long,
//! judged by [`standstill_control::recovery::RecoveryCriteria`] (fallen at 45 deg
//! roll). "Peak pendulum rate within 20 % of the paper's" is our reading of the
//! paper's "around".
//!
//! Modules: the records ([`ClaimRecord`], [`Figure`]); the settings
//! ([`ClaimsSettings`]); the presets read ([`PaperPresets`]); the printed plant
//! ([`printed_plant`], [`simulate_discrete_linear`]); the study ([`paper_claims`]);
//! the table ([`claims_table`]).
#![forbid(unsafe_code)]

mod dlqr;
mod lateral;
mod pole_study;
mod presets;
mod printed;
mod records;
mod settings;
mod study;
mod table;
mod text;
mod vertical;

pub use presets::PaperPresets;
pub use printed::{printed_plant, simulate_discrete_linear};
pub use records::{ClaimRecord, Figure};
pub use settings::ClaimsSettings;
pub use study::{paper_claims, paper_claims_on};
pub use table::claims_table;
