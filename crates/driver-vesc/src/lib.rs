//! # standstill-driver-vesc
//!
//! A reference motor driver for real hardware, on the driver kit (`standstill-driver`):
//! a VESC motor controller on a serial line (its UART protocol: `COMM_SET_DUTY` out,
//! `COMM_GET_VALUES` in: the tachometer as the pendulum's encoder, the motor current,
//! the supply voltage) and an IMU through Linux's IIO sysfs files. It publishes raw
//! samples (`sensors.mode = "raw"`): the daemon estimates the state.
//!
//! The daemon's voltage becomes a duty cycle of the supply voltage the VESC reports.
//! The kit zeroes it when the command runs out or no command comes (the dead-man); the
//! VESC's own timeout (its app configuration's `timeout_msec`) is a second, independent
//! one behind it for a driver process that dies.
//!
//! - [`packet`]: the framing and its CRC;
//! - [`commands`]: the commands and the telemetry reply;
//! - [`serial`]: the tty in raw mode;
//! - [`imu`]: the IIO IMU;
//! - [`config`]: the driver's file, `vesc.toml`;
//! - [`driver`]: the loop's period;
//! - [`simulated`]: a simulated VESC on a pty pair, for the tests and for trying the
//!   driver without hardware.
#![forbid(unsafe_code)]

pub mod commands;
pub mod config;
pub mod driver;
mod error;
pub mod imu;
pub mod packet;
pub mod serial;
pub mod simulated;

pub use error::VescError;
