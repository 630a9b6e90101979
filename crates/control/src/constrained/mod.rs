//! Control under actuator and state limits: a constrained linear MPC solved as a QP
//! with clarabel ([`Mpc`]).

mod mpc;

pub use mpc::{Mpc, MpcPlan, MpcSettings, MpcStatus, MpcStep, StateBound};
