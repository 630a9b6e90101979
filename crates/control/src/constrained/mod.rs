//! Control under actuator and state limits: a constrained linear MPC solved as a QP
//! with clarabel ([`Mpc`]), a certified inner estimate of a linear feedback's
//! stabilizable set under saturation ([`invariant_ellipsoid`]), and a closed-loop
//! comparison of the clipped DLQR and the MPC on the nonlinear motor-driven bicycle
//! ([`compare_mpc_dlqr`]).

mod compare;
mod invariant;
mod mpc;

pub use compare::{
    ClosedLoopRun, ComparisonSettings, ControllerComparison, MpcDlqrComparison, WeightRule,
    compare_mpc_dlqr, run_dlqr, run_mpc,
};
pub use invariant::{InvariantEllipsoid, invariant_ellipsoid, solve_stein};
pub use mpc::{Mpc, MpcPlan, MpcSettings, MpcStatus, MpcStep, StateBound};
