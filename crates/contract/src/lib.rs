//! # standstill-contract
//!
//! The payloads of the contract between `standstilld run` and the motor driver: what
//! crosses the process boundary, as plain `#[repr(C)]` data. The controller re-exports
//! them as `standstill_controller::contract`; a driver uses this crate without the
//! controller.
//!
//! This crate is the one place that defines them. A motor driver written in C or C++
//! includes `include/standstill_ipc.h` (same layout, checked by a test). The transport
//! (the iceoryx2 services `<prefix>/sensor`, `/raw` and `/command`, their buffer sizes)
//! belongs to the driver kit (`standstill-driver`'s `transport` module), which the
//! daemon uses too; with the cargo feature
//! `ipc` these types also derive iceoryx2's `ZeroCopySend` under the type names
//! `standstill.SensorSample.v1`, `standstill.RawSensorSample.v1` and
//! `standstill.MotorCommand.v2`, which the C side must use too.
//!
//! [`ArmRequest`] and [`DaemonStatus`] are the operators' tools', not the driver's:
//! they travel between a tool and the daemon's operator thread over its Unix socket
//! (as JSON, `standstill-daemon`'s `operator` module), never over shared memory.
//!
//! A driver publishes either the exact state ([`SensorSample`], on `<prefix>/sensor`:
//! the simulator's ideal mode, or a driver that estimates on its own) or its raw
//! measurements ([`RawSensorSample`], on `<prefix>/raw`, for the daemon's estimator),
//! as the daemon's `sensors.mode` says.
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
//! command's the time it was formed, just before it is published (its tick's time plus
//! the time the tick took: the estimator lets its voltage act from then).

#![forbid(unsafe_code)]

#[cfg(feature = "ipc")]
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
/// Status flag: the arming switch on the bicycle is closed. With
/// `arming.require_driver_switch` the controller engages only while it is set, and a
/// switch that opens while balancing is a fault that latches the safe state.
pub const STATUS_ARM_SWITCH: u32 = 1 << 4;
/// The flags that mean the values of a sample are unusable; any of them set moves the
/// controller to its safe state.
pub const STATUS_FAULT_MASK: u32 = STATUS_SENSOR_FAULT | STATUS_MOTOR_FAULT;

/// Command mode: motor off. The driver applies zero volts whatever `voltage_v` says.
pub const COMMAND_MODE_OFF: u32 = 0;
/// Command mode: apply `voltage_v` to the armature.
pub const COMMAND_MODE_VOLTAGE: u32 = 1;

/// Arm request action: engage the controller (if the bicycle is inside the engage
/// envelope and nothing is latched).
pub const ARM_ACTION_ARM: u32 = 1;
/// Arm request action: disengage (motor off) and clear a latched safe state.
pub const ARM_ACTION_DISARM: u32 = 2;

/// One operator's request to arm or disarm, as the daemon's operator thread hands it
/// to the loop: what `standstilld arm` / `standstilld disarm` asked on the operators'
/// socket, with who asked (the socket's peer credentials).
///
/// 32 bytes, 8-byte aligned, no implicit padding.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(C)]
pub struct ArmRequest {
    /// The requester's identifier of this request (non-zero); the status service
    /// echoes it with the result.
    pub id: u64,
    /// Time of the request, `CLOCK_MONOTONIC`, ns.
    pub stamp_ns: u64,
    /// [`ARM_ACTION_ARM`] or [`ARM_ACTION_DISARM`].
    pub action: u32,
    /// The requesting process.
    pub pid: u32,
    /// The requesting user (the socket's peer credentials, not the tool's word).
    pub uid: u32,
    /// Zero.
    pub reserved: u32,
}

/// The daemon's state after a tick, as the operators' socket answers it (the newest
/// the loop handed its operator thread, as JSON) to `standstilld status`, `arm`,
/// `disarm` and any tool of an operator's.
///
/// 128 bytes, 8-byte aligned, no implicit padding. Version 2 added the log's health
/// (`dropped_records`, `log_errors`, `log_lost`), version 3 the estimator's
/// (`dropped_samples`, the bias's and the offset's standard deviations, whether it has
/// converged).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[repr(C)]
pub struct DaemonStatus {
    /// The tick this status is of.
    pub tick: u64,
    /// Its time, `CLOCK_MONOTONIC`, ns.
    pub stamp_ns: u64,
    /// The identifier of the last arm request handled (0 = none yet).
    pub last_request_id: u64,
    /// Ticks spent in the safe state since the start.
    pub safe_ticks: u64,
    /// Transitions into the safe state since the start.
    pub faults: u64,
    /// Deadlines skipped after overruns since the start.
    pub missed_ticks: u64,
    /// New samples whose sequence number went back, since the start.
    pub seq_regressions: u64,
    /// Tick records the logger queue dropped (the logger fell behind), since the start.
    pub dropped_records: u64,
    /// Errors writing, syncing, rotating or pruning the log, since the start (a full
    /// disk, an unwritable directory).
    pub log_errors: u64,
    /// Records, events and stats lost to those errors, since the start.
    pub log_lost: u64,
    /// The mode code (`crate::Mode::code`: 0 disarmed, 1 balancing, 2 safe).
    pub mode: u32,
    /// The safe state's reason code (`crate::SafeReason::code`), or when not safe the
    /// fault condition present (why an arm would be refused); 0 for none.
    pub reason: u32,
    /// The result code of the last arm request (`crate::RequestResult::code`).
    pub last_request_result: u32,
    /// The newest sample's status flags.
    pub driver_flags: u32,
    /// Raw mode: raw samples the estimator dropped since the start (duplicated, out
    /// of order, or more than a tick takes).
    pub dropped_samples: u64,
    /// Raw mode: the standard deviation of the gyro bias's estimate, rad/s (0 in ideal
    /// mode).
    pub gyro_bias_std_rad_s: f64,
    /// Raw mode: the standard deviation of the current offset's estimate, A.
    pub current_offset_std_a: f64,
    /// 1 when the estimator has converged (an arm is not held back for it) or there is
    /// none (ideal mode), 0 while it converges.
    pub estimator_converged: u32,
    /// Zero.
    pub reserved: u32,
}

/// One measurement from the motor driver, published on `<prefix>/sensor`.
///
/// 64 bytes, 8-byte aligned, no implicit padding (see `include/standstill_ipc.h`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(
    feature = "ipc",
    derive(ZeroCopySend),
    type_name("standstill.SensorSample.v1")
)]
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

/// Raw-sample flag: the driver measures the motor current; `motor_current_a` is valid.
/// Without it the estimator takes the current from the motor model.
pub const RAW_CURRENT_MEASURED: u32 = 1 << 0;

/// One set of raw measurements from the motor driver, published on `<prefix>/raw`: what
/// a bike computer's sensors give, for the daemon's estimator (`sensors.mode = "raw"`).
///
/// - The IMU is fixed to the frame on its centre plane, `sensors.imu_height_m` above the
///   ground line, its axes along the body frame (ISO 8855: `x` forward, `y` left, `z`
///   up; see the module docs). The gyro gives the frame's angular rate (roll rate about
///   `x`, plus its bias and noise); the accelerometer gives the specific force at its
///   point (acceleration minus gravity: `+g` along `z` when upright and at rest), which
///   also holds the frame's own acceleration, so the pendulum's reaction shows in it.
/// - The encoder counts the pendulum's angle relative to the frame, zero at the centre
///   position, positive in the pendulum angle's direction; `encoder_counts_per_rev`
///   counts per turn (4 per line of a quadrature encoder).
/// - `motor_current_a` is the armature current when [`RAW_CURRENT_MEASURED`] is set.
///
/// 104 bytes, 8-byte aligned, no implicit padding (see `include/standstill_ipc.h`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(
    feature = "ipc",
    derive(ZeroCopySend),
    type_name("standstill.RawSensorSample.v1")
)]
#[repr(C)]
pub struct RawSensorSample {
    /// Sequence number, as [`SensorSample::seq`].
    pub seq: u64,
    /// When the driver read the encoder and the current (and assembled the sample),
    /// `CLOCK_MONOTONIC`, ns.
    pub stamp_ns: u64,
    /// When the IMU sampled, `CLOCK_MONOTONIC`, ns (its own data-ready time).
    pub imu_stamp_ns: u64,
    /// Angular rate of the frame in the body frame `[x, y, z]`, rad/s.
    pub gyro_rad_s: [f64; 3],
    /// Specific force at the IMU in the body frame `[x, y, z]`, m/s^2.
    pub accel_m_s2: [f64; 3],
    /// Armature current, A (valid with [`RAW_CURRENT_MEASURED`]).
    pub motor_current_a: f64,
    /// The pendulum encoder's count, zero at the centre position.
    pub encoder_count: i64,
    /// Encoder counts per revolution of the pendulum (4 x lines for quadrature).
    pub encoder_counts_per_rev: u32,
    /// Bit set of `STATUS_*` flags, as [`SensorSample::status_flags`].
    pub status_flags: u32,
    /// Bit set of `RAW_*` flags.
    pub raw_flags: u32,
    /// Explicit padding to the 8-byte alignment; always zero.
    pub reserved: u32,
}

/// One motor command from `standstilld run`, published on `<prefix>/command`.
///
/// The driver must apply it only until `valid_until_ns` and zero the motor after that
/// unless a newer command has arrived: a daemon that stalls or dies stops the motor
/// within about two control periods, sooner than the driver's own dead-man time.
///
/// 40 bytes, 8-byte aligned, no implicit padding (see `include/standstill_ipc.h`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(
    feature = "ipc",
    derive(ZeroCopySend),
    type_name("standstill.MotorCommand.v2")
)]
#[repr(C)]
pub struct MotorCommand {
    /// The daemon's tick number; it advances by one per tick (skipped ticks included).
    pub seq: u64,
    /// The time the command was formed, just before its publication (its tick's time
    /// plus what the tick took), `CLOCK_MONOTONIC`, ns: the estimator lets its voltage
    /// act from then.
    pub stamp_ns: u64,
    /// The command holds until this time, `CLOCK_MONOTONIC`, ns; after it the driver
    /// zeroes the motor (0: no limit, for commands that switch the motor off).
    pub valid_until_ns: u64,
    /// Armature voltage, V, already saturated to the motor's limit.
    pub voltage_v: f64,
    /// [`COMMAND_MODE_OFF`] or [`COMMAND_MODE_VOLTAGE`].
    pub mode: u32,
    /// Explicit padding to the 8-byte alignment; always zero.
    pub reserved: u32,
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
        assert_eq!(size_of::<MotorCommand>(), 4 * 8 + 2 * 4);
        assert_eq!(align_of::<SensorSample>(), 8);
        assert_eq!(offset_of!(SensorSample, status_flags), 56);
        assert_eq!(offset_of!(MotorCommand, valid_until_ns), 16);
        assert_eq!(offset_of!(MotorCommand, mode), 32);
        assert_eq!(size_of::<ArmRequest>(), 2 * 8 + 4 * 4);
        assert_eq!(size_of::<DaemonStatus>(), 13 * 8 + 6 * 4);
        assert_eq!(size_of::<RawSensorSample>(), 3 * 8 + 6 * 8 + 8 + 8 + 4 * 4);
        assert_eq!(align_of::<RawSensorSample>(), 8);
        assert_eq!(offset_of!(RawSensorSample, accel_m_s2), 48);
        assert_eq!(offset_of!(RawSensorSample, encoder_count), 80);
    }
}
