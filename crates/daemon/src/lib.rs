//! # standstill-daemon
//!
//! `standstilld`: the control loop, the shared-memory contract with the motor driver,
//! safety, and the simulated motor driver. SKELETON: filled in by issue 4.
