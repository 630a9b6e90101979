//! # standstill-controller
//!
//! The controller that `standstilld` deploys, without its transport: everything that
//! decides what the motor does, and nothing that moves bytes between processes.
//!
//! - [`contract`]: the plain `#[repr(C)]` payloads the motor driver and the daemon
//!   exchange ([`SensorSample`], [`MotorCommand`]) and their flags, mirrored for C in
//!   `include/standstill_ipc.h`;
//! - [`config`]: the daemon's TOML configuration, parsed and validated (errors name the
//!   file and the key);
//! - [`gains`]: the gains synthesized from the configured preset and weights by the
//!   control crate's `digital_lqr`, checked for closed-loop stability;
//! - [`step`](mod@step): the pure controller step with its safety state machine;
//! - [`mpc`]: the MPC of `controller = "mpc"`, which the daemon's loop solves and
//!   whose proposal the step uses while balancing (the DLQR law its fallback);
//! - [`records`]: the payloads as the log records them;
//! - [`replay`](mod@replay): a log's samples through the same step.
//!
//! The daemon (`standstill-daemon`) adds the iceoryx2 transport, the fixed-rate loop,
//! the logger thread and the CLI; the Python wheel links this crate to replay logs.
//! The cargo feature `ipc` derives iceoryx2's `ZeroCopySend` on the payloads; nothing
//! else here knows iceoryx2, and without the feature the crate builds without it.
//!
//! # Example
//! ```
//! use standstill_controller::contract::STATUS_ARM_SWITCH;
//! use standstill_controller::{ArmAction, Config, ControllerState, SensorSample, TickInput, gains, step};
//!
//! let loaded = Config::load(None)?; // the built-in default configuration
//! let params = gains::synthesize(&loaded)?.controller_params(&loaded);
//! let sample = SensorSample { seq: 1, roll_rad: 0.01, ..Default::default() };
//! // A person arms (the default configuration also requires the arming switch).
//! let sample = SensorSample { status_flags: STATUS_ARM_SWITCH, ..sample };
//! let tick = TickInput { request: ArmAction::Arm, ..Default::default() };
//! let (state, command, _record) = step(&ControllerState::new(), &sample, tick, &params);
//! assert_eq!(state.mode.name(), "balancing");
//! assert!(command.voltage_v.abs() <= params.voltage_limit_v);
//! # Ok::<(), standstill_controller::ControllerError>(())
//! ```
#![forbid(unsafe_code)]

pub mod config;
pub mod contract;
mod error;
pub mod estimator;
pub mod estimator_design;
pub mod gains;
pub mod mpc;
pub mod records;
pub mod replay;
pub mod step;

pub use config::{Config, LoadedConfig};
pub use contract::{MotorCommand, SensorSample};
pub use error::ControllerError;
pub use gains::Synthesis;
pub use mpc::MpcController;
pub use replay::{Replay, ReplayedTick, logged_inputs, logged_params, replay, replay_ticks};
pub use step::{
    ArmAction, ControllerParams, ControllerState, FallbackReason, Law, Mode, Proposal,
    RequestResult, SafeReason, SafetyLimits, SensorField, TickInput, step,
};
