//! # standstill-control
//!
//! Turns a model of `standstill-dynamics` into a controller and judges it. The crate
//! root re-exports, by group:
//!
//! - **synthesis**: [`dare`]/[`dlqr`], [`care`]/[`lqr`] (python-control's conventions,
//!   any symmetric state weight, solved without LAPACK and checked by their residual),
//!   their descriptor forms [`dare_descriptor`]/[`care_descriptor`], the integral-action
//!   plant [`integral_augmentation`], [`place`], and the one path from a model to its
//!   discrete gain, [`digital_lqr`] (with [`bryson_weights`]);
//! - **estimation**: the steady-state Kalman filters [`dlqe`] and [`lqe`]
//!   (python-control's conventions, by duality on the same Riccati solvers), with both
//!   forms of the discrete gain ([`KalmanGain`]: predictor and measurement update) and
//!   their fixed-size form for a deployed estimator ([`DigitalKalman`]);
//! - **analysis**: the checks the daemon calls at start-up, [`is_controllable`],
//!   [`is_stabilizable`], [`spectral_radius`], [`eigenvalues`];
//! - **simulation**: [`simulate`], the nonlinear closed loop with actuator limits, sensor
//!   noise and delay, returning the trajectory and how the run ended ([`SimRun`]);
//! - **metrics and recovery**: [`Metrics`] of a run, the recovered/fell verdict
//!   ([`RecoveryCriteria`], [`Outcome`], [`SimResult::judge`], [`simulate_judged`]) and
//!   the largest recoverable disturbance ([`max_recoverable`]);
//! - **batches**: many judged runs at once over rayon, bit-identical whatever the thread
//!   count: from many initial states ([`simulate_judged_batch`]), the recovery map of a
//!   grid of two state axes ([`recovery_map`]), [`max_recoverable`] of many gains
//!   ([`max_recoverable_batch`]);
//! - **design and optimizers**: the genetic algorithm, pattern search and their hybrid,
//!   and the paper's design problems on them ([`design_pendulum`], [`design_dlqr`]);
//! - **constrained control**: MPC as a QP, the invariant ellipsoid, and the MPC-vs-DLQR
//!   comparison.
//!
//! The paper's claims are reproduced in the `standstill-paper` crate, on these tools.
//!
//! **Module dependencies** run one way, each module using only those before it:
//! `error` → `linalg` → `analysis` → `riccati`, `place` → `estimation` → `digital` →
//! `sim` → `metrics` → `recover` → `batch` → `optimize` → `design` → `constrained`
//! (which uses `riccati`, `digital` and `analysis` only). In particular the simulator
//! knows nothing of how its runs are scored or judged.
#![forbid(unsafe_code)]

mod analysis;
mod batch;
mod bound;
mod constrained;
mod design;
mod digital;
mod error;
mod estimation;
mod linalg;
mod metrics;
mod optimize;
mod place;
mod recover;
mod riccati;
mod sim;

pub use error::ControlError;

/// Complex numbers, as used for poles and eigenvalues.
pub use num_complex::Complex64;

// Synthesis: Riccati equations, LQR, pole placement, model to digital LQR.
pub use digital::{DigitalKalman, DigitalLqr, bryson_weights, digital_lqr};
pub use place::{PlaceSettings, Placement, place, place_robust};
pub use riccati::{
    LqrSolution, RiccatiSolution, care, care_descriptor, dare, dare_descriptor, dlqr,
    integral_augmentation, lqr,
};

// Estimation: steady-state Kalman filters by duality.
pub use estimation::{KalmanGain, LqeSolution, dlqe, lqe};

// Analysis: controllability, stabilizability, stability, eigenvalues.
pub use analysis::{
    TimeDomain, eigenvalues, is_controllable, is_stabilizable, is_stable, spectral_radius,
};

// The physical bound: the null-controllable strip under an input limit.
pub use bound::{
    NullControllablePlane, NullControllableStrip, null_controllable_plane, null_controllable_strip,
    null_controllable_strip_discrete,
};

// Simulation: the closed loop and what a run records.
pub use sim::{
    ActuatorKind, FeedbackTiming, MechanismLimits, SensorModel, SimRun, SimSettings, StateFeedback,
    Termination, Trajectory, simulate,
};

// Metrics and recovery: scoring a run, judging it, the largest recoverable disturbance.
pub use metrics::{Metrics, settling_time, trapz_samples, trapz_time};
pub use recover::{
    ConvergenceCriterion, Disturbance, Outcome, RecoverableLimit, RecoveryCriteria, RecoverySearch,
    RecoveryStatus, SimResult, max_recoverable, max_recoverable_converging,
    max_recoverable_converging_along, search_recoverable, simulate_judged,
};

// Batches: many judged runs at once, split over the cores by rayon.
pub use batch::{
    MapAxis, RecoveryMap, RunSummary, max_recoverable_batch, recovery_map, simulate_judged_batch,
};

// Design and optimizers: GA, pattern search, and the paper's design problems on them.
pub use design::{
    DesignEvaluation, DlqrDesign, DlqrDesignSettings, FELL_PENALTY, INFEASIBLE_PENALTY,
    NOT_SETTLED_PENALTY, PendulumMechanism, PoleDesign, PoleDesignSettings, design_dlqr,
    design_pendulum, dlqr_feedback, evaluate_dlqr_design, evaluate_dlqr_weights,
    evaluate_pole_design, gain_row, pole_placement_feedback,
};
pub use optimize::{
    Bounds, GaSettings, GenerationStats, HybridResult, OptimResult, PatternSettings, StopReason,
    genetic_algorithm, hybrid, no_progress, pattern_search,
};

// Constrained control: MPC as a QP (clarabel), invariant ellipsoid, MPC-vs-DLQR comparison.
pub use constrained::{
    ClosedLoopRun, ComparisonSettings, ControllerComparison, InvariantEllipsoid, Mpc,
    MpcDlqrComparison, MpcPlan, MpcSettings, MpcStatus, MpcStep, StateBound, WeightRule,
    compare_mpc_dlqr, invariant_ellipsoid, run_dlqr, run_mpc, solve_stein,
};
