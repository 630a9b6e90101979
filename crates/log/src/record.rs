//! What the control loop logs every tick: plain `Copy` records, so that handing one to
//! the logger thread through a lock-free queue allocates nothing.

/// Channel of [`SensorRecord`]s (protobuf `standstill.log.SensorSample`).
pub const CHANNEL_SENSOR: &str = "/sensor";
/// Channel of [`CommandRecord`]s (protobuf `standstill.log.MotorCommand`).
pub const CHANNEL_COMMAND: &str = "/command";
/// Channel of [`ControllerRecord`]s (protobuf `standstill.log.ControllerState`).
pub const CHANNEL_CONTROLLER: &str = "/controller";
/// Channel of [`TimingRecord`]s (protobuf `standstill.log.Timing`).
pub const CHANNEL_TIMING: &str = "/timing";
/// Channel of low-rate events (JSON with a JSON schema): start-up info with the gains
/// and the config, mode changes with their reasons, faults, shutdown.
pub const CHANNEL_EVENTS: &str = "/events";

/// The sensor sample the tick used, as received from the motor driver.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorRecord {
    /// The driver's sequence number.
    pub seq: u64,
    /// The driver's timestamp, `CLOCK_MONOTONIC`, ns.
    pub stamp_ns: u64,
    /// Roll angle, rad.
    pub roll_rad: f64,
    /// Roll rate, rad/s.
    pub roll_rate_rad_s: f64,
    /// Pendulum angle, rad.
    pub pendulum_angle_rad: f64,
    /// Pendulum rate, rad/s.
    pub pendulum_rate_rad_s: f64,
    /// Motor current, A.
    pub motor_current_a: f64,
    /// The driver's status flags (see the IPC contract).
    pub status_flags: u32,
}

/// The command the tick published.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CommandRecord {
    /// The daemon's sequence number (the tick number).
    pub seq: u64,
    /// Publication time, `CLOCK_MONOTONIC`, ns.
    pub stamp_ns: u64,
    /// Commanded motor voltage after saturation, V.
    pub voltage_v: f64,
    /// Command mode (see the IPC contract: 0 = off, 1 = voltage).
    pub mode: u32,
}

/// The controller's view in the tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControllerRecord {
    /// Tick number.
    pub tick: u64,
    /// The state the controller formed: `[roll, roll_rate, pendulum_angle,
    /// pendulum_rate, motor_torque]` (rad, rad/s, rad, rad/s, N m).
    pub state: [f64; 5],
    /// `-K x` before saturation, V.
    pub voltage_unsaturated_v: f64,
    /// Safety mode after the tick (0 = waiting, 1 = balancing, 2 = safe).
    pub mode: u32,
    /// Ticks since the newest sample was new (0 = fresh).
    pub sample_age_ticks: u32,
    /// The arm request handled in the tick (0 none, 1 arm, 2 disarm).
    pub request: u32,
    /// What became of it (0 none, 1 accepted, 2-6 refused: see the controller's
    /// `RequestResult`).
    pub request_result: u32,
    /// New samples whose sequence number went back, since the start (cumulative).
    pub seq_regressions: u64,
}

/// Timing of the tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TimingRecord {
    /// Tick number.
    pub tick: u64,
    /// The absolute deadline the loop slept to, `CLOCK_MONOTONIC`, ns.
    pub deadline_ns: u64,
    /// How late the loop woke after its deadline, ns.
    pub wake_latency_ns: u64,
    /// Time from wake to command published, ns.
    pub compute_ns: u64,
    /// Ticks skipped before this one because of an overrun.
    pub missed_ticks: u32,
    /// Records the logger queue has dropped so far (full queue).
    pub dropped_records: u64,
}

/// Everything one tick logs; the loop pushes one of these to the logger queue.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TickRecord {
    /// The sample.
    pub sensor: SensorRecord,
    /// The command.
    pub command: CommandRecord,
    /// The controller state.
    pub controller: ControllerRecord,
    /// The timing.
    pub timing: TimingRecord,
}
