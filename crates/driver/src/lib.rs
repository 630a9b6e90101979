//! # standstill-driver
//!
//! The driver kit: what a motor driver process needs to talk to `standstilld`, in one
//! place, for the simulated driver, the reference drivers and any driver of a bike
//! computer (in C through `standstill-driver-c`'s ABI, `include/standstill_driver.h`).
//!
//! - [`DriverSettings`]: where the daemon is (its `[ipc]` section and `sensors.mode`,
//!   read from the daemon's own file) and the driver's limits;
//! - [`DriverLink`]: the services (one sample publisher, one command subscriber), the
//!   samples numbered and flagged, the commands taken;
//! - [`CommandWatch`]: the motor's obligations without any transport: the newest
//!   command, clamped; zero once it runs out (`valid_until_ns`) or when none came for
//!   the dead-man's timeout;
//! - [`transport`]: the contract's iceoryx2 services, opened the same way by the daemon
//!   and the driver, in a runtime directory of the service's user's own;
//! - [`monotonic_ns`]: the clock of every stamp.
//!
//! The payloads are `standstill-contract`'s, re-exported as [`contract`].
//!
//! A driver's loop, in outline:
//!
//! ```no_run
//! use standstill_driver::{DriverLink, DriverSettings, monotonic_ns};
//! use standstill_driver::contract::SensorSample;
//!
//! # fn main() -> Result<(), standstill_driver::DriverError> {
//! let settings = DriverSettings::load("/etc/standstill/standstilld.toml".as_ref(), 24.0)?;
//! let mut link = DriverLink::open(&settings)?;
//! loop {
//!     let now = monotonic_ns();
//!     let voltage_v = link.poll(now).voltage_v; // to the power stage
//!     link.set_arm_switch(true); // read from the bicycle's switch
//!     let sample = SensorSample { stamp_ns: now, ..SensorSample::default() }; // measured
//!     link.publish_state(sample)?;
//!     # let _ = voltage_v; break;
//! }
//! # Ok(()) }
//! ```
#![forbid(unsafe_code)]

mod clock;
pub mod command;
mod error;
mod ipc_config;
mod link;
mod settings;
pub mod transport;

pub use clock::monotonic_ns;
pub use command::{CommandEvents, CommandWatch, DeadMan, Expired};
pub use error::DriverError;
pub use ipc_config::IpcConfig;
pub use link::{DRIVER_FLAGS, DriverLink, Poll};
pub use settings::{DEFAULT_DEAD_MAN_S, DriverSettings, SampleKind};
/// The contract's payloads and flags.
pub use standstill_contract as contract;
