//! # standstill-control
//!
//! Turns a model of `standstill-dynamics` into a controller and judges it:
//!
//! - gain synthesis: [`dare`]/[`dlqr`], [`care`]/[`lqr`] (python-control's conventions,
//!   solved without LAPACK and checked by their residual), [`place`];
//! - checks the daemon calls at start-up: [`is_controllable`], [`is_stabilizable`],
//!   [`spectral_radius`], [`eigenvalues`];
//! - the closed-loop simulator with actuator limits, its metrics, and the paper's design
//!   method (genetic algorithm, pattern search) — see the modules re-exported below.
#![forbid(unsafe_code)]

mod analysis;
mod digital;
mod error;
mod linalg;
mod place;
mod riccati;

pub use analysis::{
    TimeDomain, eigenvalues, is_controllable, is_stabilizable, is_stable, spectral_radius,
};
pub use digital::{DigitalLqr, bryson_weights, digital_lqr};
pub use error::ControlError;
pub use place::place;
pub use riccati::{LqrSolution, RiccatiSolution, care, dare, dlqr, lqr};

/// Complex numbers, as used for poles and eigenvalues.
pub use num_complex::Complex64;

// Closed-loop simulation, metrics, recovery and the paper's design method.
mod metrics;
mod recover;
mod sim;

pub use metrics::{ActuatorKind, Metrics, trapz_samples, trapz_time};
pub use recover::{
    Disturbance, Outcome, RecoverableLimit, RecoveryCriteria, RecoverySearch, RecoveryStatus,
    max_recoverable,
};
pub use sim::{
    FeedbackTiming, MechanismLimits, SensorModel, SimResult, SimSettings, StateFeedback,
    Termination, Trajectory, simulate,
};
mod optimize;
pub use optimize::{
    Bounds, GaSettings, GenerationStats, HybridResult, OptimResult, PatternSettings, StopReason,
    genetic_algorithm, hybrid, no_progress, pattern_search,
};
mod design;
pub use design::{
    DesignEvaluation, DlqrDesign, DlqrDesignSettings, FELL_PENALTY, INFEASIBLE_PENALTY,
    NOT_SETTLED_PENALTY, PendulumMechanism, PoleDesign, PoleDesignSettings, design_dlqr,
    design_pendulum, dlqr_feedback, evaluate_dlqr_design, evaluate_dlqr_weights,
    evaluate_pole_design, gain_row, pole_placement_feedback,
};

// Constrained control: MPC as a QP (clarabel), invariant ellipsoid, MPC-vs-DLQR comparison.
mod constrained;
pub use constrained::{
    ClosedLoopRun, ComparisonSettings, ControllerComparison, InvariantEllipsoid, Mpc,
    MpcDlqrComparison, MpcPlan, MpcSettings, MpcStatus, MpcStep, StateBound, WeightRule,
    compare_mpc_dlqr, invariant_ellipsoid, run_dlqr, run_mpc, solve_stein,
};
