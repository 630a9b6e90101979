//! Running the estimator again on a log's raw samples, tick by tick as the daemon's loop
//! fed them: research on a recorded ride (`standstilld replay --reestimate`, the
//! wheel's `standstill.estimate`).
//!
//! A raw-mode log holds every raw sample the estimator was given (`/raw_samples`, each
//! at the log time of the tick that took it), the command stamped when it was formed
//! (`/command`; the tick's time is that stamp less `/timing`'s `command_latency_ns`)
//! and the estimate the step used (`/sensor`). Fed the same samples
//! in the same ticks, the same parameters reproduce `/sensor` bit for bit; other
//! parameters show what another estimator would have made of the same ride.
//!
//! The estimator's parameters and the plant of the log are in its start-up event
//! (`estimator.params` and `preset`: [`logged_estimator`]).

use std::path::Path;

use standstill_dynamics::{LateralBike, Preset, WithMotor};
use standstill_log::{
    CHANNEL_COMMAND, CHANNEL_ESTIMATE, CHANNEL_RAW_SAMPLES, CHANNEL_SENSOR, CHANNEL_TIMING,
    ChannelColumns, LogContents,
};

use crate::ControllerError;
use crate::config::{Config, SensorMode};
use crate::contract::MotorCommand;
use crate::estimator::{ESTIMATED_STATES, Estimator, EstimatorParams, MEASUREMENTS, RawBatch};
use crate::estimator_design::design_estimator;
use crate::events::startup_of;
use crate::gains;
use crate::records::raw_sample_of_record;
use crate::replay::{floats, ints};
use standstill_log::RawRecord;

/// The estimator run again over a log: per tick, what it estimates, beside what the log
/// says the step used.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Reestimate {
    /// The tick's time (its command's stamp less the tick's command latency), ns.
    pub stamp_ns: Vec<u64>,
    /// The estimated state at the tick's time `[roll, roll_rate, pendulum_angle,
    /// pendulum_rate, motor_torque]`.
    pub state: Vec<[f64; 5]>,
    /// The gyro bias's estimate, rad/s.
    pub gyro_bias_rad_s: Vec<f64>,
    /// The current offset's estimate, A.
    pub current_offset_a: Vec<f64>,
    /// The standard deviation of each of the seven estimated states.
    pub std: Vec<[f64; ESTIMATED_STATES]>,
    /// The tick's innovation (of its newest sample; zeros without one).
    pub innovation: Vec<[f64; MEASUREMENTS]>,
    /// The tick's normalized innovations (NaN for a measurement it did not have, and
    /// for a tick without a sample).
    pub normalized_innovation: Vec<[f64; MEASUREMENTS]>,
    /// The tick's mean normalized innovation squared (0 without a sample).
    pub nis: Vec<f64>,
    /// Its running average.
    pub nis_average: Vec<f64>,
    /// Whether the estimator had converged.
    pub converged: Vec<bool>,
    /// The estimator's fault code (0 none).
    pub fault: Vec<u32>,
    /// The state the log says the step used (`/sensor`, the current as a torque).
    pub logged_state: Vec<[f64; 5]>,
    /// Ticks whose estimate differs from the logged one (compared bit for bit).
    pub mismatches: usize,
    /// The index of the first such tick.
    pub first_mismatch: Option<usize>,
    /// The log holds every raw sample the estimator was given (as many in each tick as
    /// the logged estimate says it used), so a re-estimate with the logged parameters
    /// is exact; `false` when the logger's queue dropped some.
    pub complete: bool,
}

/// The estimator of the log's start-up event: its parameters and its plant.
///
/// # Errors
/// [`ControllerError::Replay`] when the log has no start-up event, or it records no
/// estimator (an ideal-mode log) or no preset, or they do not read.
pub fn logged_estimator(
    log: &LogContents,
) -> Result<(EstimatorParams, WithMotor<LateralBike>), ControllerError> {
    let missing = |reason: String| ControllerError::Replay {
        what: "the log's estimator".into(),
        reason,
    };
    let startup = startup_of(log).map_err(missing)?;
    let params = startup
        .estimator
        .as_ref()
        .and_then(|e| e.get("params"))
        .ok_or_else(|| missing("its start-up event records no estimator (ideal mode?)".into()))
        .and_then(|p| {
            serde_json::from_value::<EstimatorParams>(p.clone())
                .map_err(|e| missing(format!("its parameters do not read: {e}")))
        })?;
    let preset = startup
        .preset
        .as_ref()
        .ok_or_else(|| missing("its start-up event records no preset".into()))
        .and_then(|p| {
            serde_json::from_value::<Preset>(p.clone())
                .map_err(|e| missing(format!("its preset does not read: {e}")))
        })?;
    let model = gains::plant(&preset, "the log's preset")?;
    Ok((params, model))
}

/// The estimator a configuration file deploys on raw sensors (whatever its
/// `sensors.mode` says): its parameters, the plant of its preset, and the file's name as
/// the configuration gives it. What a log's [`logged_estimator`] is to the log.
///
/// # Errors
/// The configuration's own: a file that does not read or validate, gains or an
/// estimator that cannot be designed.
pub fn configured_estimator(
    path: &Path,
) -> Result<(EstimatorParams, WithMotor<LateralBike>, String), ControllerError> {
    let mut loaded = Config::load(Some(path))?;
    loaded.config.sensors.mode = SensorMode::Raw;
    let synthesis = gains::synthesize(&loaded)?;
    let params = design_estimator(&loaded, &synthesis)?.params;
    let model = gains::plant(&synthesis.preset, &loaded.origin)?;
    Ok((params, model, loaded.origin))
}

/// One channel of the log, or the error naming it.
fn channel<'a>(log: &'a LogContents, name: &str) -> Result<&'a ChannelColumns, ControllerError> {
    log.channels
        .get(name)
        .filter(|c| !c.is_empty())
        .ok_or_else(|| ControllerError::Replay {
            what: "the log".into(),
            reason: format!(
                "it has no {name} (a raw-mode log since 2026-12-25 has one; an older one holds only each tick's newest raw sample)"
            ),
        })
}

/// Every logged raw sample, with its log time (its tick's).
fn raw_samples(log: &LogContents) -> Result<(Vec<RawRecord>, &[u64]), ControllerError> {
    let raw = channel(log, CHANNEL_RAW_SAMPLES)?;
    let f = |name| floats(raw, CHANNEL_RAW_SAMPLES, name);
    let i = |name| ints(raw, CHANNEL_RAW_SAMPLES, name);
    let (gx, gy, gz) = (f("gyro_x_rad_s")?, f("gyro_y_rad_s")?, f("gyro_z_rad_s")?);
    let (ax, ay, az) = (f("accel_x_m_s2")?, f("accel_y_m_s2")?, f("accel_z_m_s2")?);
    let (current, encoder) = (f("motor_current_a")?, f("encoder_count")?);
    let (seq, stamp, imu_stamp) = (i("seq")?, i("stamp_ns")?, i("imu_stamp_ns")?);
    let (counts, status, flags) = (
        i("encoder_counts_per_rev")?,
        i("status_flags")?,
        i("raw_flags")?,
    );
    // The log widens the 32-bit fields; a wider value cannot have been logged.
    let narrow = |v: u64| u32::try_from(v).unwrap_or(u32::MAX);
    let records = (0..raw.len())
        .map(|k| RawRecord {
            seq: seq[k],
            stamp_ns: stamp[k],
            imu_stamp_ns: imu_stamp[k],
            gyro_rad_s: [gx[k], gy[k], gz[k]],
            accel_m_s2: [ax[k], ay[k], az[k]],
            motor_current_a: current[k],
            encoder_count: encoder[k] as i64,
            encoder_counts_per_rev: narrow(counts[k]),
            status_flags: narrow(status[k]),
            raw_flags: narrow(flags[k]),
        })
        .collect();
    Ok((records, &raw.log_time_ns))
}

/// Runs the estimator of `params` on `model` over the log's raw samples and commands,
/// tick by tick from its start state, and compares each tick's estimate with the logged
/// one.
///
/// # Errors
/// [`ControllerError::Replay`] naming a missing channel or field.
pub fn reestimate(
    log: &LogContents,
    params: &EstimatorParams,
    model: &WithMotor<LateralBike>,
) -> Result<Reestimate, ControllerError> {
    let (raw, raw_times) = raw_samples(log)?;
    let ticks = channel(log, CHANNEL_TIMING)?;
    let tick_times = &ticks.log_time_ns;
    // A command is stamped when it was formed, this long after its tick's time (0 in
    // logs from before it was recorded, whose commands were stamped at the tick's
    // time).
    let latencies = ints(ticks, CHANNEL_TIMING, "command_latency_ns")?;
    let command = channel(log, CHANNEL_COMMAND)?;
    let stamps = ints(command, CHANNEL_COMMAND, "stamp_ns")?;
    let modes = ints(command, CHANNEL_COMMAND, "mode")?;
    let voltages = floats(command, CHANNEL_COMMAND, "voltage_v")?;
    let sensor = channel(log, CHANNEL_SENSOR)?;
    let logged: Vec<&[f64]> = [
        "roll_rad",
        "roll_rate_rad_s",
        "pendulum_angle_rad",
        "pendulum_rate_rad_s",
        "motor_current_a",
    ]
    .iter()
    .map(|name| floats(sensor, CHANNEL_SENSOR, name))
    .collect::<Result<_, _>>()?;
    let estimate = channel(log, CHANNEL_ESTIMATE)?;
    let used = ints(estimate, CHANNEL_ESTIMATE, "samples")?;
    let n = tick_times
        .len()
        .min(stamps.len())
        .min(sensor.len())
        .min(voltages.len());
    let kt = params.torque_constant_nm_per_a;
    let mut estimator = Estimator::new(params.clone(), *model);
    let mut out = Reestimate {
        complete: true,
        ..Reestimate::default()
    };
    // The step's sample carries the newest raw sample's number, stamps and flags.
    let mut newest = crate::contract::RawSensorSample::default();
    let mut next_raw = 0;
    for k in 0..n {
        // The samples this tick took: those at its log time.
        while next_raw < raw.len() && raw_times[next_raw] < tick_times[k] {
            next_raw += 1;
        }
        let mut batch = RawBatch::default();
        while next_raw < raw.len() && raw_times[next_raw] == tick_times[k] {
            let sample = raw_sample_of_record(&raw[next_raw]);
            if sample.seq != 0 && (newest.seq == 0 || sample.stamp_ns > newest.stamp_ns) {
                newest = sample;
            }
            batch.push(sample);
            next_raw += 1;
        }
        let sample = newest;
        let tick_ns = stamps[k].saturating_sub(latencies[k]);
        let e = estimator.update(&batch, tick_ns);
        // The estimator counts a dropped sample among neither; a sample the logger's
        // queue dropped leaves the log with fewer than the tick used.
        let given = batch.samples().len() as u64;
        if used.get(k).is_some_and(|&u| u > given) {
            out.complete = false;
        }
        estimator.commanded(&MotorCommand {
            stamp_ns: stamps[k],
            voltage_v: voltages[k],
            mode: u32::try_from(modes[k]).unwrap_or(u32::MAX),
            ..MotorCommand::default()
        });
        let as_logged = e.as_sample(&sample, kt);
        let mine = [
            as_logged.roll_rad,
            as_logged.roll_rate_rad_s,
            as_logged.pendulum_angle_rad,
            as_logged.pendulum_rate_rad_s,
            as_logged.motor_current_a,
        ];
        let theirs: [f64; 5] = std::array::from_fn(|j| logged[j][k]);
        if mine.map(f64::to_bits) != theirs.map(f64::to_bits) {
            out.mismatches += 1;
            out.first_mismatch.get_or_insert(k);
        }
        out.stamp_ns.push(tick_ns);
        out.state.push(e.state);
        out.gyro_bias_rad_s.push(e.gyro_bias_rad_s);
        out.current_offset_a.push(e.current_offset_a);
        out.std.push(e.std);
        out.innovation.push(e.innovation);
        out.normalized_innovation.push(
            e.normalized_innovations()
                .last()
                .copied()
                .unwrap_or([f64::NAN; MEASUREMENTS]),
        );
        out.nis.push(e.nis);
        out.nis_average.push(e.nis_average);
        out.converged.push(e.converged);
        out.fault.push(e.fault.map_or(0, |f| f.code()));
        out.logged_state
            .push([theirs[0], theirs[1], theirs[2], theirs[3], theirs[4] * kt]);
    }
    Ok(out)
}
