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
/// Channel of [`RawRecord`]s, raw mode (protobuf `standstill.log.RawSensorSample`).
pub const CHANNEL_RAW: &str = "/raw";
/// Channel of [`EstimateRecord`]s, raw mode (protobuf `standstill.log.Estimate`).
pub const CHANNEL_ESTIMATE: &str = "/estimate";
/// Channel of every raw sample the estimator was given, raw mode (protobuf
/// `standstill.log.RawSensorSample`, as `/raw`): each at the log time of the tick that
/// took it, in the order it took them ([`CHANNEL_RAW`] holds only each tick's newest).
pub const CHANNEL_RAW_SAMPLES: &str = "/raw_samples";
/// Channel of [`StatsRecord`]s, one a second (protobuf `standstill.log.Stats`).
pub const CHANNEL_STATS: &str = "/stats";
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
    /// The acting law's voltage before saturation (`-K x`, or the MPC's proposal), V.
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
    /// Which law set the voltage (0 none: motor off, 1 DLQR, 2 MPC, 3-5 the DLQR as
    /// the MPC's fallback: solve failed, over its time budget, not finite; see the
    /// controller's `Law`).
    pub law: u32,
    /// What the MPC proposed (0 nothing, 1 a voltage, 2 solve failed, 3 a voltage after
    /// its time budget; see the controller's `Proposal`).
    pub proposal: u32,
    /// The MPC's voltage when it gave one (proposal 1 or 3), else 0, V.
    pub proposed_voltage_v: f64,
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
    /// Time from wake to command published, ns (receive, controller and the
    /// command's send together).
    pub compute_ns: u64,
    /// Ticks skipped before this one because of an overrun.
    pub missed_ticks: u32,
    /// Records the logger queue has dropped so far (full queue).
    pub dropped_records: u64,
    /// Time in iceoryx2 this tick: taking the newest sample and the arm request, and
    /// publishing the command and the status, ns.
    pub ipc_ns: u64,
    /// Time in the controller's step alone, ns.
    pub controller_ns: u64,
    /// Age of the sample the tick used at wake (wake time minus the sample's own
    /// stamp), ns; 0 before the first sample.
    pub sample_age_ns: u64,
    /// Time in the MPC's solve (`controller = "mpc"`), ns; 0 when no MPC ran.
    pub mpc_ns: u64,
    /// From the controller's start on the tick to its command's being formed, ns: the
    /// estimator lets the command's voltage act from the tick's time plus this (0 in
    /// logs from before it was recorded, and in the offline loop).
    pub command_latency_ns: u64,
}

/// The distribution of one timing figure over a window of ticks: percentiles as the
/// upper bounds of histogram buckets (the daemon's are about 3 % wide), the maximum
/// exact.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub struct Percentiles {
    /// Values counted.
    pub count: u64,
    /// Median, ns.
    pub p50_ns: u64,
    /// 99th percentile, ns.
    pub p99_ns: u64,
    /// 99.9th percentile, ns.
    pub p999_ns: u64,
    /// Largest value, ns.
    pub max_ns: u64,
}

/// The loop's timing over a window (a second, in the daemon), on [`CHANNEL_STATS`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub struct StatsRecord {
    /// Wake time of the window's first tick, `CLOCK_MONOTONIC`, ns.
    pub window_start_ns: u64,
    /// Wake time of its last tick, ns.
    pub window_end_ns: u64,
    /// Ticks run in the window.
    pub ticks: u64,
    /// Deadlines skipped in the window after overruns.
    pub missed_ticks: u64,
    /// Records the logger queue has dropped since the start.
    pub dropped_records: u64,
    /// How late the loop woke after its deadline.
    pub wake_latency: Percentiles,
    /// Time in iceoryx2 (receive and send).
    pub ipc: Percentiles,
    /// Time in the controller's step.
    pub controller: Percentiles,
    /// Age of the sample at wake.
    pub sample_age: Percentiles,
    /// Heap allocations the loop's thread made in the window, outside the IPC
    /// library's send (0 when the daemon runs as designed).
    pub loop_allocations: u64,
    /// Heap allocations inside the IPC library's send in the window (iceoryx2 0.10
    /// allocates one per sent sample).
    pub send_allocations: u64,
}

/// Raw mode: the raw measurements a tick used.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RawRecord {
    /// The driver's sequence number.
    pub seq: u64,
    /// Encoder and current read, `CLOCK_MONOTONIC`, ns.
    pub stamp_ns: u64,
    /// The IMU's sampling time, ns.
    pub imu_stamp_ns: u64,
    /// Angular rate of the frame, body `[x, y, z]`, rad/s.
    pub gyro_rad_s: [f64; 3],
    /// Specific force at the IMU, body `[x, y, z]`, m/s^2.
    pub accel_m_s2: [f64; 3],
    /// Armature current, A.
    pub motor_current_a: f64,
    /// The pendulum encoder's count.
    pub encoder_count: i64,
    /// Its counts per revolution.
    pub encoder_counts_per_rev: u32,
    /// The driver's status flags.
    pub status_flags: u32,
    /// The raw flags.
    pub raw_flags: u32,
}

/// Raw mode: the estimator's output in a tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EstimateRecord {
    /// Tick number.
    pub tick: u64,
    /// The estimated state `[roll, roll_rate, pendulum_angle, pendulum_rate,
    /// motor_torque]`.
    pub state: [f64; 5],
    /// The estimated gyro bias, rad/s.
    pub gyro_bias_rad_s: f64,
    /// The innovation of `[gyro, accelerometer, encoder, current]`.
    pub innovation: [f64; 4],
    /// The normalized innovation squared.
    pub nis: f64,
    /// Its running average.
    pub nis_average: f64,
    /// The estimator's fault code (0 none; see the controller's `EstimatorFault`).
    pub fault: u32,
    /// The estimated current-sense offset, A.
    pub current_offset_a: f64,
    /// The standard deviation of the gyro bias's estimate, rad/s.
    pub gyro_bias_std_rad_s: f64,
    /// The standard deviation of the current offset's estimate, A.
    pub current_offset_std_a: f64,
    /// Raw samples used in the tick.
    pub samples: u32,
    /// Raw samples dropped since the start.
    pub dropped_samples: u64,
    /// Pushes detected since the start.
    pub pushes: u64,
    /// Whether the estimator had converged.
    pub converged: bool,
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
    /// Raw mode: the raw sample (on `/raw`).
    pub raw: Option<RawRecord>,
    /// Raw mode: the estimate (on `/estimate`).
    pub estimate: Option<EstimateRecord>,
}
