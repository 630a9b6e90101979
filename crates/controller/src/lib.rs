//! # standstill-controller
//!
//! The controller that `standstilld` deploys, without its transport: everything that
//! decides what the motor does, and nothing that moves bytes between processes.
//!
//! - [`contract`]: the plain `#[repr(C)]` payloads the motor driver and the daemon
//!   exchange ([`contract::SensorSample`], [`contract::MotorCommand`]) and their flags,
//!   mirrored for C in `include/standstill_ipc.h`;
//! - [`config`]: the daemon's TOML configuration, parsed and validated (errors name the
//!   file and the key);
//! - [`gains`]: the gains synthesized from the configured preset and weights by the
//!   control crate's `digital_lqr`, checked for closed-loop stability;
//! - [`Controller`]: the controller as one value (parameters, safety state, estimator,
//!   MPC) with the one composition of a tick ([`Controller::tick`]) that the daemon's
//!   loop, the offline loop, a replay and the Python wheel run;
//! - [`step()`]: the pure controller step with its safety state machine, whose
//!   vocabulary is [`Mode`], [`SafeReason`], [`ArmAction`], [`RequestResult`];
//! - [`MpcController`]: the MPC of `controller = "mpc"`, whose proposal
//!   ([`Proposal`]) the step uses while balancing (the DLQR law its fallback, [`Law`]);
//! - [`estimator`], [`estimator_design`]: raw mode's estimator and its design;
//! - [`records`]: the payloads as the log records them;
//! - [`events`]: the log's events as types, written and read back the same way;
//! - [`replay()`]: a log's samples through the same controller; [`reestimate()`]: its raw
//!   samples through the estimator again.
//!
//! The daemon (`standstill-daemon`) adds the iceoryx2 transport, the fixed-rate loop,
//! the logger thread and the CLI; the Python wheel links this crate to replay logs.
//! The cargo feature `ipc` derives iceoryx2's `ZeroCopySend` on the payloads; nothing
//! else here knows iceoryx2, and without the feature the crate builds without it.
//!
//! # Example
//! ```
//! use standstill_controller::config::Config;
//! use standstill_controller::contract::{STATUS_ARM_SWITCH, SensorSample};
//! use standstill_controller::{ArmAction, Controller, Measurement, Mode, NoClock, TickTime};
//!
//! let loaded = Config::load(None)?; // the built-in default configuration
//! let (mut controller, _design) = Controller::from_config(&loaded)?;
//! // A sample with the arming switch closed (the default configuration requires it),
//! // and a person arms.
//! let sample = SensorSample { seq: 1, roll_rad: 0.01, status_flags: STATUS_ARM_SWITCH, ..Default::default() };
//! let out = controller.tick(Measurement::State(sample), ArmAction::Arm, TickTime::default(), &NoClock);
//! assert_eq!(out.state.mode, Mode::Balancing);
//! assert!(out.command.voltage_v.abs() <= controller.params().voltage_limit_v);
//! # Ok::<(), standstill_controller::ControllerError>(())
//! ```
#![forbid(unsafe_code)]

mod codes;
pub mod config;
/// The contract's payloads, from their own crate (`standstill-contract`), which a
/// motor driver uses without the controller.
pub use standstill_contract as contract;
mod controller;
mod error;
pub mod estimator;
pub mod estimator_design;
pub mod events;
pub mod gains;
mod law;
mod mpc;
pub mod records;
mod reestimate;
mod replay;
mod safety;
mod step;

pub use controller::{
    Clock, Controller, Design, LoggedTick, Measurement, NoClock, TickOutput, TickTime,
};
pub use error::ControllerError;
pub use law::{FallbackReason, Law, Proposal, ProposalKind};
pub use mpc::MpcController;
pub use reestimate::{Reestimate, configured_estimator, logged_estimator, reestimate};
pub use replay::{Replay, ReplayedTick, logged_inputs, logged_params, replay, replay_ticks};
pub use safety::{
    ArmAction, Mode, ModeKind, RequestResult, SafeReason, SafeReasonKind, SafetyLimits, SensorField,
};
pub use step::{ControllerParams, ControllerState, TickInput, state_vector, step};
