//! The shared-memory contract between `standstilld run` and the motor driver.
//!
//! This module is the one place that defines what crosses the process boundary. A
//! motor driver written in C or C++ with iceoryx2's bindings speaks it by including
//! `include/standstill_ipc.h` (same layout, checked by a test) and opening the two
//! publish-subscribe services named below with the same type names.
//!
//! # Services
//!
//! | service                 | payload           | publisher          | subscriber         |
//! |-------------------------|-------------------|--------------------|--------------------|
//! | `<prefix>/sensor`       | [`SensorSample`]  | the motor driver   | `standstilld run`  |
//! | `<prefix>/command`      | [`MotorCommand`]  | `standstilld run`  | the motor driver   |
//!
//! `<prefix>` is the configured service prefix (`standstill` by default); the demo and
//! the tests use a unique one per run so that parallel instances never collide. Both
//! services are publish-subscribe with safe overflow (the oldest unread sample is
//! overwritten, so a reader always finds the newest), a subscriber buffer of
//! [`SUBSCRIBER_BUFFER_SIZE`] and no history: a late joiner waits for the next sample.
//!
//! # Frames and signs
//!
//! The body frame follows ISO 8855: `x` forward along the rear-wheel ground line, `y` to
//! the left, `z` up. All values are in the state convention of
//! `standstill_dynamics::LateralBike`, for which the gains are computed:
//!
//! - **roll** is the rotation of the bicycle frame about the ground line, positive
//!   right-handed about `+x`: the top of the bicycle moves to the right (towards `-y`).
//!   Zero is upright.
//! - **pendulum angle** is the angle of the pendulum arm about its own hinge, measured
//!   relative to the bicycle frame (not to gravity), zero at the arm's centre position
//!   along the bicycle, positive in the direction a positive motor torque drives it.
//! - **motor current** is the armature current; a positive current produces a positive
//!   torque `k_t * i` on the pendulum.
//! - **voltage** is the armature voltage; a positive voltage drives a positive current.
//!
//! A driver whose encoders count the other way must negate before publishing.
//!
//! # Timestamps
//!
//! `stamp_ns` is `CLOCK_MONOTONIC` in nanoseconds, the clock both processes share on
//! one machine: the sensor sample's stamp is the time the values were measured, the
//! command's the time it was published.

use iceoryx2::prelude::ZeroCopySend;

/// Status flag: the driver has detected a sensor fault; the values must not be used.
pub const STATUS_SENSOR_FAULT: u32 = 1 << 0;
/// Status flag: the driver has detected a motor or power-stage fault.
pub const STATUS_MOTOR_FAULT: u32 = 1 << 1;
/// Status flag: the samples come from a simulation (`standstilld sim`), not hardware.
pub const STATUS_SIMULATED: u32 = 1 << 2;
/// Status flag: the driver has zeroed the motor because no command arrived within its
/// dead-man time.
pub const STATUS_DEAD_MAN_ACTIVE: u32 = 1 << 3;
/// The flags that mean the values of a sample are unusable; any of them set moves the
/// controller to its safe state.
pub const STATUS_FAULT_MASK: u32 = STATUS_SENSOR_FAULT | STATUS_MOTOR_FAULT;

/// Command mode: motor off. The driver applies zero volts whatever `voltage_v` says.
pub const COMMAND_MODE_OFF: u32 = 0;
/// Command mode: apply `voltage_v` to the armature.
pub const COMMAND_MODE_VOLTAGE: u32 = 1;

/// Depth of each subscriber's buffer; with safe overflow the newest samples are kept.
pub const SUBSCRIBER_BUFFER_SIZE: usize = 16;

/// One measurement from the motor driver, published on `<prefix>/sensor`.
///
/// 64 bytes, 8-byte aligned, no implicit padding (see `include/standstill_ipc.h`).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("standstill.SensorSample.v1")]
#[repr(C)]
pub struct SensorSample {
    /// Sequence number, incremented by one for every sample the driver measures,
    /// starting at 1 (0 means "no sample"). A number that does not advance means the
    /// sample is not new.
    pub seq: u64,
    /// Measurement time, `CLOCK_MONOTONIC`, ns.
    pub stamp_ns: u64,
    /// Roll angle of the bicycle, rad, positive with the top moving right (see the
    /// module docs).
    pub roll_rad: f64,
    /// Roll rate, rad/s, the time derivative of `roll_rad`.
    pub roll_rate_rad_s: f64,
    /// Pendulum angle relative to the bicycle frame, rad, zero at the centre position.
    pub pendulum_angle_rad: f64,
    /// Pendulum rate relative to the frame, rad/s.
    pub pendulum_rate_rad_s: f64,
    /// Armature current, A; the torque on the pendulum is `k_t` times this.
    pub motor_current_a: f64,
    /// Bit set of `STATUS_*` flags.
    pub status_flags: u32,
    /// Explicit padding to the 8-byte alignment; always zero.
    pub reserved: u32,
}

/// One motor command from `standstilld run`, published on `<prefix>/command`.
///
/// 32 bytes, 8-byte aligned, no implicit padding (see `include/standstill_ipc.h`).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("standstill.MotorCommand.v1")]
#[repr(C)]
pub struct MotorCommand {
    /// The daemon's tick number; it advances by one per tick (skipped ticks included).
    pub seq: u64,
    /// Publication time, `CLOCK_MONOTONIC`, ns.
    pub stamp_ns: u64,
    /// Armature voltage, V, already saturated to the motor's limit.
    pub voltage_v: f64,
    /// [`COMMAND_MODE_OFF`] or [`COMMAND_MODE_VOLTAGE`].
    pub mode: u32,
    /// Explicit padding to the 8-byte alignment; always zero.
    pub reserved: u32,
}

/// The name of the sensor service under `prefix` (`<prefix>/sensor`).
pub fn sensor_service_name(prefix: &str) -> String {
    format!("{}/sensor", prefix.trim_end_matches('/'))
}

/// The name of the command service under `prefix` (`<prefix>/command`).
pub fn command_service_name(prefix: &str) -> String {
    format!("{}/command", prefix.trim_end_matches('/'))
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::mem::{align_of, offset_of, size_of};

    #[test]
    fn layouts_have_no_implicit_padding() {
        // The sum of the field sizes equals the struct size: every byte is a named field,
        // so the C mirror cannot disagree about hidden padding.
        assert_eq!(size_of::<SensorSample>(), 2 * 8 + 5 * 8 + 2 * 4);
        assert_eq!(size_of::<MotorCommand>(), 3 * 8 + 2 * 4);
        assert_eq!(align_of::<SensorSample>(), 8);
        assert_eq!(offset_of!(SensorSample, status_flags), 56);
        assert_eq!(offset_of!(MotorCommand, mode), 24);
    }

    #[test]
    fn service_names_sit_under_the_prefix() {
        assert_eq!(sensor_service_name("standstill"), "standstill/sensor");
        assert_eq!(command_service_name("a/b/"), "a/b/command");
    }

    #[test]
    fn type_names_are_the_documented_ones() {
        use iceoryx2::prelude::ZeroCopySend as _;
        // SAFETY: `type_name` is unsafe only because a wrong name breaks the IPC type
        // check; reading it is harmless.
        #[allow(unsafe_code)]
        let names = unsafe { (SensorSample::type_name(), MotorCommand::type_name()) };
        assert_eq!(
            names,
            ("standstill.SensorSample.v1", "standstill.MotorCommand.v1")
        );
    }
}
