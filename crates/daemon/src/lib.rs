//! # standstill-daemon
//!
//! `standstilld`, the program that balances the bicycle. The controller it runs (the
//! configuration, the gains, the pure step with its safety state machine, the
//! contract's payloads) is `standstill-controller`; this crate adds what moves it:
//!
//! - [`ipc`]: the contract's iceoryx2 services (names, buffer sizes), opened the same
//!   way by both sides;
//! - [`control_loop`]: `standstilld run`, the fixed-rate loop around the step;
//! - [`arming`]: `standstilld arm`, `disarm` and `status`, the operator's side;
//! - [`operator`]: the daemon's thread that receives the arm requests and publishes
//!   the status, so that the loop never handles an operator's connection;
//! - [`logger`]: the logger thread that drains the loop's queues into the MCAP log;
//! - [`log_files`]: where the log goes (one file, or a rotated directory with
//!   retention) and what a write error costs;
//! - [`simulated_driver`]: `standstilld sim`, the simulated motor driver, with fault
//!   injection;
//! - [`demo`]: the main job, `sim` and `run` as two processes, and its summary;
//! - [`replay_log`]: `standstilld replay`, a log through its own or another controller;
//! - [`raw_sensors`] and [`offline`]: the simulated bike computer's sensors, and the
//!   closed loop of plant, sensors, estimator and step in one thread (the estimator's
//!   tests and tables);
//! - [`rt`] and [`notify`]: the real-time set-up, clocks and signals, and systemd's
//!   notifications;
//! - [`timing`]: the loop's fixed-size timing histograms and its `/stats` summaries;
//! - [`alloc_count`]: the counting allocator `standstilld` installs, so that the
//!   running loop reports its own allocations.
#![deny(unsafe_code)]

pub mod alloc_count;
pub mod arming;
pub mod control_loop;
pub mod demo;
mod error;
pub mod ipc;
pub mod live;
pub mod log_files;
pub mod logger;
pub mod notify;
pub mod offline;
pub mod operator;
pub mod raw_sensors;
pub mod replay_log;
pub mod rt;
pub mod simulated_driver;
pub mod timing;

pub use error::DaemonError;
