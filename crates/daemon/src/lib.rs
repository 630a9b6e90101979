//! # standstill-daemon
//!
//! `standstilld`, the program that balances the bicycle. The controller it runs (the
//! configuration, the gains, the pure step with its safety state machine, the
//! contract's payloads) is `standstill-controller`; this crate adds what moves it:
//!
//! The modules the binary, the tests and the benches use are public; the rest are the
//! crate's own (`pub(crate)`), and named here without links:
//!
//! - [`ipc`]: the contract's iceoryx2 services (one description per service), opened
//!   the same way by both sides;
//! - [`control_loop`]: `standstilld run`, the fixed-rate loop around the controller's
//!   tick, in start, tick and finish;
//! - [`config`]: the daemon's configuration, the controller's sections and its own;
//! - [`arming`]: `standstilld arm`, `disarm` and `status`, the operator's side;
//! - `operator`: the daemon's thread that receives the arm requests and publishes the
//!   status, so that the loop never handles an operator's connection;
//! - `logger`: the logger thread that drains the loop's queues into the MCAP log, as
//!   typed events;
//! - [`log_files`]: where the log goes (one file, or a rotated directory with
//!   retention) and what a write error costs;
//! - `live`: the live view over the Foxglove WebSocket protocol;
//! - `live_gate`: who may watch: the live view's token file and the check of a
//!   client's handshake;
//! - `live_server`: the live view's Foxglove WebSocket server, with the token checked
//!   in the handshake;
//! - [`simulated_driver`]: `standstilld sim`, the simulated motor driver, with fault
//!   injection;
//! - `plant_config` and `sim_plant`: the simulated bicycle itself (`[sim.plant]`),
//!   apart from the controller's model: its parameters, the joint's friction, the
//!   gearbox's backlash, the actuation's delay and sign, the sensors' mounting;
//! - `sensor_chain` and `raw_sensors`: the simulated sensors from the plant to a sample
//!   (delay, stamps, faults; the raw measurement's noise), for the simulated driver and
//!   the offline loop alike;
//! - [`offline`]: the closed loop of plant, sensors and the controller in one thread
//!   (the estimator's tests and tables);
//! - [`demo`]: the main job, `sim` and `run` as two processes, and its summary;
//! - [`replay_log`]: `standstilld replay`, a log through its own or another controller;
//! - [`rt`] and `notify`: the real-time set-up, clocks and signals, and systemd's
//!   notifications;
//! - `timing`: the loop's fixed-size timing histograms and its `/stats` summaries;
//! - [`alloc_count`]: the counting allocator `standstilld` installs, so that the
//!   running loop reports its own allocations.
#![deny(unsafe_code)]

pub mod alloc_count;
pub mod arming;
pub mod config;
pub mod control_loop;
pub mod demo;
mod error;
pub mod identify_log;
pub mod ipc;
pub(crate) mod live;
pub(crate) mod live_gate;
pub(crate) mod live_server;
pub mod log_files;
pub(crate) mod logger;
pub(crate) mod notify;
pub mod offline;
pub(crate) mod operator;
pub(crate) mod plant_config;
pub(crate) mod raw_sensors;
pub mod replay_log;
pub mod rt;
pub(crate) mod sensor_chain;
pub(crate) mod sim_plant;
pub mod simulated_driver;
pub(crate) mod timing;

pub use error::DaemonError;
