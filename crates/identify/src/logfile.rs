//! A ride from a standstilld log, and a ride written as one (for tests and for trying
//! the command on a simulated ride).

use std::f64::consts::TAU;
use std::path::{Path, PathBuf};

use standstill_dynamics::{Preset, builtin_preset};

use standstill_log::{
    CHANNEL_COMMAND, CHANNEL_RAW, CHANNEL_RAW_SAMPLES, ChannelColumns, CommandRecord, FsyncPolicy,
    LogContents, LogWriter, RawRecord, TickRecord, WriterOptions,
};

use crate::{IdentifyError, Ride, RideSample, VoltageStep};

/// The command mode of a voltage command (the IPC contract's `COMMAND_MODE_VOLTAGE`).
const MODE_VOLTAGE: u64 = 1;

/// The ride in `log`: its raw samples (`/raw_samples`, every sample the estimator was
/// given; else `/raw`, each tick's newest) and its commands (`/command`). The IMU's
/// height is `imu_height_m`, or else the configuration the log's start-up event
/// records (`sensors.imu_height_m`).
///
/// # Errors
/// [`IdentifyError::Input`] naming the log and the missing channel or field.
pub fn ride_from_log(
    log: &LogContents,
    name: &str,
    imu_height_m: Option<f64>,
) -> Result<Ride, IdentifyError> {
    let what = |field: &str| format!("log {name}: {field}");
    let raw = [CHANNEL_RAW_SAMPLES, CHANNEL_RAW]
        .iter()
        .filter_map(|c| log.channels.get(*c))
        .find(|c| !c.is_empty())
        .ok_or_else(|| {
            IdentifyError::input(
                what("/raw"),
                "has no raw samples: identification needs a log of `sensors.mode = \"raw\"`",
            )
        })?;
    let commands = log
        .channels
        .get(CHANNEL_COMMAND)
        .filter(|c| !c.is_empty())
        .ok_or_else(|| IdentifyError::input(what("/command"), "has no motor command"))?;
    let imu_height_m = match imu_height_m {
        Some(h) => h,
        None => log
            .event_detail("startup")
            .and_then(|d| {
                d.get("config")?
                    .get("sensors")?
                    .get("imu_height_m")?
                    .as_f64()
            })
            .ok_or_else(|| {
                IdentifyError::input(
                    what("imu_height_m"),
                    "the log records no configuration with sensors.imu_height_m; give it",
                )
            })?,
    };
    let float = |c: &ChannelColumns, f: &str, channel: &str| -> Result<Vec<f64>, IdentifyError> {
        c.fields
            .get(f)
            .cloned()
            .ok_or_else(|| IdentifyError::input(what(&format!("{channel} {f}")), "is missing"))
    };
    let integer = |c: &ChannelColumns, f: &str, channel: &str| -> Result<Vec<u64>, IdentifyError> {
        c.integers
            .get(f)
            .cloned()
            .ok_or_else(|| IdentifyError::input(what(&format!("{channel} {f}")), "is missing"))
    };
    let stamp = integer(raw, "stamp_ns", "/raw")?;
    let imu_stamp = integer(raw, "imu_stamp_ns", "/raw")?;
    let cpr = integer(raw, "encoder_counts_per_rev", "/raw")?;
    let gyro = float(raw, "gyro_x_rad_s", "/raw")?;
    let accel = float(raw, "accel_y_m_s2", "/raw")?;
    let count = float(raw, "encoder_count", "/raw")?;
    let current = float(raw, "motor_current_a", "/raw")?;
    let counts_per_rev = cpr.iter().copied().find(|&c| c > 0).ok_or_else(|| {
        IdentifyError::input(what("/raw encoder_counts_per_rev"), "is 0 in every sample")
    })?;
    let c_stamp = integer(commands, "stamp_ns", "/command")?;
    let c_mode = integer(commands, "mode", "/command")?;
    let c_volt = float(commands, "voltage_v", "/command")?;
    let origin = stamp.iter().chain(&c_stamp).copied().min().unwrap_or(0);
    // Differences first: a monotonic stamp in ns is exact as u64, not always as f64.
    let seconds = |ns: u64| ns.wrapping_sub(origin) as i64 as f64 * 1e-9;
    let mut order: Vec<usize> = (0..stamp.len()).collect();
    order.sort_by_key(|&i| stamp[i]);
    let mut samples: Vec<RideSample> = Vec::with_capacity(order.len());
    for i in order {
        let t_s = seconds(stamp[i]);
        // A sample given to two ticks is logged twice: keep it once.
        if samples.last().is_some_and(|s| s.t_s >= t_s) {
            continue;
        }
        samples.push(RideSample {
            t_s,
            imu_t_s: seconds(imu_stamp[i]),
            gyro_x_rad_s: gyro[i],
            accel_y_m_s2: accel[i],
            pendulum_angle_rad: count[i] / counts_per_rev as f64 * TAU,
            current_a: current[i],
        });
    }
    let mut commands: Vec<VoltageStep> = (0..c_stamp.len())
        .map(|i| {
            let balancing = c_mode[i] == MODE_VOLTAGE;
            VoltageStep {
                t_s: seconds(c_stamp[i]),
                voltage_v: if balancing { c_volt[i] } else { 0.0 },
                balancing,
            }
        })
        .collect();
    commands.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
    Ok(Ride {
        name: name.to_owned(),
        samples,
        commands,
        imu_height_m,
        encoder_resolution_rad: TAU / counts_per_rev as f64,
    })
}

/// Writes `ride` as a standstilld log at `path` (a new file): a tick per command, with
/// the command, its newest raw sample on `/raw`, and every raw sample on
/// `/raw_samples`; stamps from `origin_ns` on. The encoder's angle is written as its
/// count at `counts_per_rev`.
///
/// # Errors
/// The log writer's, for a path that exists or cannot be written.
pub fn write_ride_log(
    ride: &Ride,
    path: &Path,
    counts_per_rev: u32,
    origin_ns: u64,
) -> Result<(), IdentifyError> {
    let options = WriterOptions {
        fsync: FsyncPolicy::Never,
        ..WriterOptions::default()
    };
    let mut writer = LogWriter::create(path, &options)?;
    let ns = |t: f64| origin_ns.saturating_add_signed((t * 1e9).round() as i64);
    let raw = |s: &RideSample, seq: u64| RawRecord {
        seq,
        stamp_ns: ns(s.t_s),
        imu_stamp_ns: ns(s.imu_t_s),
        gyro_rad_s: [s.gyro_x_rad_s, 0.0, 0.0],
        accel_m_s2: [0.0, s.accel_y_m_s2, 9.81],
        motor_current_a: s.current_a,
        encoder_count: (s.pendulum_angle_rad / TAU * f64::from(counts_per_rev)).round() as i64,
        encoder_counts_per_rev: counts_per_rev,
        status_flags: 0,
        raw_flags: 0,
    };
    let mut next = 0usize;
    for (tick, c) in ride.commands.iter().enumerate() {
        let tick = tick as u64;
        let deadline = ns(c.t_s);
        let mut newest = None;
        while next < ride.samples.len() && ride.samples[next].t_s <= c.t_s {
            let record = raw(&ride.samples[next], next as u64);
            writer.write_raw_sample(tick, deadline, &record)?;
            newest = Some(record);
            next += 1;
        }
        let mut record = TickRecord {
            command: CommandRecord {
                seq: tick,
                stamp_ns: deadline,
                voltage_v: c.voltage_v,
                mode: u32::from(c.balancing),
            },
            raw: newest,
            ..TickRecord::default()
        };
        record.timing.tick = tick;
        record.timing.deadline_ns = deadline;
        record.controller.tick = tick;
        writer.write_tick(&record)?;
    }
    writer.finish()?;
    Ok(())
}

/// The preset a log's start-up event records (the one its plant came from), read back
/// and validated as a preset file is; else the built-in preset it names.
pub fn logged_preset(log: &LogContents) -> Option<Preset> {
    let startup = log.event_detail("startup")?;
    let recorded = startup
        .get("preset")
        .cloned()
        .and_then(|v| serde_json::from_value::<Preset>(v).ok())
        .and_then(|p| toml::to_string(&p).ok())
        .and_then(|text| Preset::from_toml_str(&text, "the log's preset").ok());
    recorded.or_else(|| {
        let name = startup.get("synthesis")?.get("preset")?.as_str()?;
        builtin_preset(name).ok()
    })
}

/// A preset by a built-in name or a `.toml` path.
///
/// # Errors
/// The preset loader's, naming the file or the unknown name.
pub fn load_preset(name: &str) -> Result<Preset, IdentifyError> {
    Ok(if name.ends_with(".toml") {
        Preset::load(Path::new(name))?
    } else {
        builtin_preset(name)?
    })
}

/// Reads the logs at `paths` and fits them from `preset` (a built-in name or a
/// `.toml` path; `None`: the preset the first log records), the IMU at
/// `imu_height_m` (`None`: the logs' configuration). Returns the start and the fit.
///
/// # Errors
/// A log that does not read or is not a raw ride, a preset that does not load, and
/// [`identify`](crate::identify)'s errors; each named.
pub fn identify_logs(
    paths: &[PathBuf],
    preset: Option<&str>,
    imu_height_m: Option<f64>,
    options: &crate::IdentifyOptions,
) -> Result<(Preset, crate::Identification), IdentifyError> {
    if paths.is_empty() {
        return Err(IdentifyError::input("logs", "give at least one log"));
    }
    let mut rides = Vec::with_capacity(paths.len());
    let mut start = preset.map(load_preset).transpose()?;
    for path in paths {
        let log = standstill_log::read_log(path)?;
        if start.is_none() {
            start = Some(logged_preset(&log).ok_or_else(|| {
                IdentifyError::input(
                    "preset",
                    format!(
                        "log {} records no preset in a start-up event; give the one to start from",
                        path.display()
                    ),
                )
            })?);
        }
        rides.push(ride_from_log(
            &log,
            &path.display().to_string(),
            imu_height_m,
        )?);
    }
    let start = start.ok_or_else(|| IdentifyError::input("logs", "give at least one log"))?;
    let fit = crate::identify(&rides, &start, options)?;
    Ok((start, fit))
}
