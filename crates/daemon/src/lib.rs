//! # standstill-daemon
//!
//! `standstilld`, the program that balances the bicycle:
//!
//! - [`contract`]: the shared-memory contract with the motor driver (iceoryx2 payloads
//!   and service names), mirrored for C in `include/standstill_ipc.h`;
//! - [`controller`]: the pure controller step with its safety state machine;
//! - [`config`] and [`gains`]: the TOML configuration and the gains synthesized from it;
//! - [`run`]: the fixed-rate loop around the step, with its logger thread;
//! - [`sim`]: the simulated motor driver, with fault injection;
//! - [`demo`]: the main job, `sim` and `run` as two processes, and its summary.
#![deny(unsafe_code)]

pub mod config;
pub mod contract;
pub mod controller;
pub mod demo;
mod error;
pub mod gains;
mod ipc;
pub mod notify;
pub mod rt;
pub mod run;
pub mod sim;

pub use error::DaemonError;
