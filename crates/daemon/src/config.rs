//! The daemon's configuration: the controller's sections
//! ([`standstill_controller::config`], which decide what the motor does) and the
//! daemon's own
//! ([`DAEMON_SECTIONS`](standstill_controller::config::DAEMON_SECTIONS): its
//! transport, its log, its real-time set-up, its simulated driver), read from one TOML
//! file.
//!
//! The controller's parser accepts the daemon's sections unread; this module parses
//! them from the same text, so that each key is checked once, by the crate that acts on
//! it, and the errors are the same kind (the file, the dotted key, the line).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use standstill_controller::ControllerError;
use standstill_controller::config::{Config, LoadedConfig};
/// The `[ipc]` section, shared with every driver (`standstill-driver`).
pub use standstill_driver::IpcConfig;

/// `[sim.plant]`: the simulated bicycle's true make-up.
pub use crate::plant_config::{BikeOverrides, MotorOverrides, PlantConfig};

/// The daemon's sections of a configuration file; the controller's keys pass (they are
/// the controller's to check), the daemon's are checked here.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
struct DaemonSections {
    ipc: IpcConfig,
    log: LogConfig,
    realtime: RealtimeConfig,
    sim: SimConfig,
}

/// A whole configuration: the controller's (with its file) and the daemon's sections.
#[derive(Debug, Clone, PartialEq)]
pub struct DaemonConfig {
    /// The controller's configuration, the file it came from and its directory.
    pub controller: LoadedConfig,
    /// Shared-memory service names.
    pub ipc: IpcConfig,
    /// The MCAP log.
    pub log: LogConfig,
    /// Real-time settings of the control thread.
    pub realtime: RealtimeConfig,
    /// The simulated motor driver (`standstilld sim`).
    pub sim: SimConfig,
}

impl DaemonConfig {
    /// Reads, parses and validates `path`; `None` gives the built-in default.
    ///
    /// # Errors
    /// As [`Config::load`], for the daemon's sections too.
    pub fn load(path: Option<&Path>) -> Result<Self, ControllerError> {
        let Some(path) = path else {
            return Ok(Self::with_controller(Config::load(None)?));
        };
        let text = std::fs::read_to_string(path).map_err(|source| ControllerError::ConfigIo {
            path: path.display().to_string(),
            source,
        })?;
        let controller = LoadedConfig::from_text(&text, path)?;
        Self::with_sections(controller, &text)
    }

    /// Parses and validates TOML text; `origin` names the file in errors (relative
    /// paths are taken from the working directory).
    ///
    /// # Errors
    /// As [`DaemonConfig::load`].
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ControllerError> {
        Self::with_sections(LoadedConfig::from_toml_str(text, origin)?, text)
    }

    /// `controller` with the daemon's default sections.
    pub fn with_controller(controller: LoadedConfig) -> Self {
        let DaemonSections {
            ipc,
            log,
            realtime,
            sim,
        } = DaemonSections::default();
        Self {
            controller,
            ipc,
            log,
            realtime,
            sim,
        }
    }

    /// `controller` with the daemon's sections of `text`, checked.
    fn with_sections(controller: LoadedConfig, text: &str) -> Result<Self, ControllerError> {
        let sections: DaemonSections =
            toml::from_str(text).map_err(|source| ControllerError::ConfigParse {
                path: controller.origin.clone(),
                source,
            })?;
        let config = Self {
            ipc: sections.ipc,
            log: sections.log,
            realtime: sections.realtime,
            sim: sections.sim,
            controller,
        };
        config.validate()?;
        Ok(config)
    }

    /// The controller's configuration.
    pub fn config(&self) -> &Config {
        &self.controller.config
    }

    /// The whole configuration as one TOML table: the controller's sections and the
    /// daemon's (what the demo writes for its two processes, and the start-up event
    /// records).
    ///
    /// # Errors
    /// A value TOML cannot hold.
    pub fn to_table(&self) -> Result<toml::Table, toml::ser::Error> {
        let mut table = toml::Table::try_from(self.config())?;
        let sections = toml::Table::try_from(DaemonSections {
            ipc: self.ipc.clone(),
            log: self.log.clone(),
            realtime: self.realtime.clone(),
            sim: self.sim.clone(),
        })?;
        table.extend(sections);
        Ok(table)
    }

    /// Checks the daemon's sections' values (the controller's are checked by its own
    /// parser).
    ///
    /// # Errors
    /// [`ControllerError::ConfigValue`] naming the first offending key.
    pub fn validate(&self) -> Result<(), ControllerError> {
        let origin = &self.controller.origin;
        let bad = |key: &str, reason: String| ControllerError::ConfigValue {
            path: origin.clone(),
            key: key.to_owned(),
            reason,
        };
        let in_range = |key: &str, v: f64, lo: f64, hi: f64| {
            if v.is_finite() && v >= lo && v <= hi {
                Ok(())
            } else {
                Err(bad(key, format!("{v} is outside [{lo}, {hi}]")))
            }
        };
        let prefix = &self.ipc.service_prefix;
        if prefix.is_empty()
            || prefix.len() > 200
            || !prefix
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "/_-.".contains(c))
        {
            return Err(bad(
                "ipc.service_prefix",
                format!("`{prefix}` must be 1-200 characters of [A-Za-z0-9/_.-]"),
            ));
        }
        if let Some(dir) = &self.ipc.runtime_dir
            && !dir.is_absolute()
        {
            return Err(bad(
                "ipc.runtime_dir",
                format!("`{}` must be an absolute path", dir.display()),
            ));
        }
        let socket = self.ipc.operator_socket();
        if socket.as_os_str().len() > MAX_SOCKET_PATH {
            return Err(bad(
                "ipc.runtime_dir",
                format!(
                    "the operators' socket `{}` would be longer than a Unix socket's {MAX_SOCKET_PATH} bytes (a shorter runtime_dir or service_prefix)",
                    socket.display()
                ),
            ));
        }
        let group = &self.ipc.operators_group;
        if group.is_empty()
            || group.len() > 32
            || !group
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "_-.".contains(c))
        {
            return Err(bad(
                "ipc.operators_group",
                format!("`{group}` must be 1-32 characters of [A-Za-z0-9_.-]"),
            ));
        }
        let log = &self.log;
        if log.path.as_ref().is_some_and(|p| p.as_os_str().is_empty()) {
            return Err(bad("log.path", "must not be empty".into()));
        }
        if log.dir.as_os_str().is_empty() {
            return Err(bad("log.dir", "must not be empty".into()));
        }
        if log.max_file_bytes < MIN_LOG_FILE_BYTES {
            return Err(bad(
                "log.max_file_bytes",
                format!(
                    "{} is below the minimum {MIN_LOG_FILE_BYTES}",
                    log.max_file_bytes
                ),
            ));
        }
        in_range("log.max_age_s", log.max_age_s, 1.0, 1e7)?;
        if log.retention_bytes != 0 && log.retention_bytes < log.max_file_bytes {
            return Err(bad(
                "log.retention_bytes",
                format!(
                    "{} is below log.max_file_bytes ({}); give at least that, or 0 to keep everything",
                    log.retention_bytes, log.max_file_bytes
                ),
            ));
        }
        if !(16..=1 << 22).contains(&self.log.queue_capacity) {
            return Err(bad(
                "log.queue_capacity",
                format!("{} is outside [16, 4194304]", self.log.queue_capacity),
            ));
        }
        if self.realtime.priority > 99 {
            return Err(bad(
                "realtime.priority",
                format!("{} is outside [0, 99]", self.realtime.priority),
            ));
        }
        if let Some(cpu) = self.realtime.cpu
            && cpu >= 1024
        {
            return Err(bad("realtime.cpu", format!("{cpu} is not a CPU number")));
        }
        let s = &self.sim;
        in_range("sim.step_s", s.step_s, 1e-5, 0.01)?;
        in_range("sim.sensor_rate_hz", s.sensor_rate_hz, 1.0, 1.0 / s.step_s)?;
        in_range("sim.dead_man_s", s.dead_man_s, 0.001, 10.0)?;
        in_range(
            "sim.initial_roll_rate_deg_s",
            s.initial_roll_rate_deg_s,
            -500.0,
            500.0,
        )?;
        in_range("sim.gyro_bias_deg_s", s.gyro_bias_deg_s, -100.0, 100.0)?;
        in_range("sim.noise_scale", s.noise_scale, 0.0, 100.0)?;
        in_range("sim.current_offset_a", s.current_offset_a, -10.0, 10.0)?;
        in_range("sim.sensor_delay_ms", s.sensor_delay_ms, 0.0, 100.0)?;
        in_range("sim.sensor_jitter_us", s.sensor_jitter_us, 0.0, 10_000.0)?;
        s.plant.validate(origin, "sim.plant.")?;
        Ok(())
    }
}

/// Longest path of a Unix socket (`sun_path`, 108 bytes with its terminating zero).
const MAX_SOCKET_PATH: usize = 107;

/// The MCAP log.
///
/// Two modes. By default (`path` absent) `run` writes into the directory `dir`, one new
/// file per run named by its wall-clock start in UTC
/// (`standstilld-20261216T221530Z-<pid>.mcap`), rotated to a new file when it exceeds
/// `max_file_bytes` or spans `max_age_s`, and the oldest `standstilld-*.mcap` files
/// of `dir` are deleted while the directory holds more than `retention_bytes`. When
/// `path` is given (`run --log PATH`, the demo, the tests), `run` writes that one file
/// and nothing else: no rotation, no retention, `dir` is not used. Either way a log is
/// never overwritten: an existing `path` is refused at start-up.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LogConfig {
    /// One explicit log file (relative to the working directory); when given, `dir`
    /// and the rotation keys do not apply. It must not exist.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub path: Option<PathBuf>,
    /// The directory of the rotated logs (relative to the working directory; created
    /// when missing).
    pub dir: PathBuf,
    /// Rotate to a new file once the current one holds more than this, bytes.
    pub max_file_bytes: u64,
    /// Rotate to a new file once the current one spans this much log time, s.
    pub max_age_s: f64,
    /// After opening a file, delete the oldest `standstilld-*.mcap` files of `dir`
    /// until they total at most this, bytes (the file being written is never deleted);
    /// 0 keeps everything.
    pub retention_bytes: u64,
    /// `chunk`: `fdatasync` every closed chunk (about once a second); `never`: only at
    /// the end of a file.
    pub fsync: standstill_log::FsyncPolicy,
    /// Capacity of the queue from the loop to the logger thread, records.
    pub queue_capacity: usize,
    /// Draw the bicycle on `/scene` (`foxglove.SceneUpdate`, at most 100 Hz) for
    /// Foxglove's 3D panel; `false` leaves the channel out, for a smaller log
    /// (`BENCHMARKS.md` has the sizes).
    pub scene: bool,
}

/// Smallest `log.max_file_bytes`: a few chunks, so that a file is more than its start-up
/// event.
pub const MIN_LOG_FILE_BYTES: u64 = 64 * 1024;

impl Default for LogConfig {
    fn default() -> Self {
        Self {
            path: None,
            dir: PathBuf::from("logs"),
            // About 20 min at 100 Hz in raw mode with the scene (~570 bytes per tick,
            // BENCHMARKS.md), about 27 min without it (~410 bytes per tick).
            max_file_bytes: 64 * 1024 * 1024,
            max_age_s: 3600.0,
            retention_bytes: 4 * 1024 * 1024 * 1024,
            fsync: standstill_log::FsyncPolicy::Chunk,
            queue_capacity: 8192,
            scene: true,
        }
    }
}

/// Whether the real-time settings are a condition of running.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RealtimeMode {
    /// Every setting asked for (`mlockall`, `SCHED_FIFO`, CPU pinning) must succeed, or
    /// `run` exits with the reason before it commands anything: the choice for a bike.
    Required,
    /// A setting that fails is reported once, and the loop runs without it: the choice
    /// for a development machine without the privileges.
    #[default]
    BestEffort,
}

/// Real-time settings of the control thread.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RealtimeConfig {
    /// `required` or `best-effort` (see [`RealtimeMode`]).
    pub mode: RealtimeMode,
    /// `SCHED_FIFO` priority (1 to 99); 0 keeps the normal scheduler.
    pub priority: u32,
    /// CPU to pin the control thread to; none leaves it free.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cpu: Option<usize>,
    /// Lock all memory (`mlockall`) so that the loop never page-faults.
    pub mlock: bool,
}

impl Default for RealtimeConfig {
    fn default() -> Self {
        Self {
            mode: RealtimeMode::BestEffort,
            priority: 80,
            cpu: None,
            mlock: true,
        }
    }
}

/// The simulated motor driver.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    /// Integration step of the plant (RK4, input held over the step), s.
    pub step_s: f64,
    /// Rate at which the simulator publishes sensor samples, Hz (at most 1/step_s).
    pub sensor_rate_hz: f64,
    /// The simulator zeroes the motor when no command has arrived for this long, s.
    pub dead_man_s: f64,
    /// Roll rate of the push the bicycle gets when it is let go, deg/s.
    pub initial_roll_rate_deg_s: f64,
    /// The simulated arming switch is closed (`STATUS_ARM_SWITCH` set), except during
    /// a `switch@T:D` fault.
    pub arm_switch: bool,
    /// Raw mode: the gyro's bias at the start, deg/s (a BMI088 is within +-1 deg/s);
    /// it then drifts as `sensors.gyro_bias_walk_deg_s_rt_s` says.
    pub gyro_bias_deg_s: f64,
    /// Raw mode: every noise figure of `[sensors]` multiplied by this (1 = the
    /// datasheet's; the benchmarks also run 3).
    pub noise_scale: f64,
    /// Raw mode: offset of the current sense, A.
    pub current_offset_a: f64,
    /// How old the measurements are when the sample is published, ms (both modes).
    pub sensor_delay_ms: f64,
    /// Raw mode: the IMU's sampling instant varies uniformly by up to this, us.
    pub sensor_jitter_us: f64,
    /// Seed of the noise (the same seed, the same noise).
    pub seed: u64,
    /// The simulated bicycle's true make-up where it is not the preset's model
    /// (`[sim.plant]`, [`PlantConfig`]); the default is the model.
    pub plant: PlantConfig,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            step_s: 0.001,
            sensor_rate_hz: 1000.0,
            dead_man_s: 0.05,
            initial_roll_rate_deg_s: 10.0,
            arm_switch: true,
            gyro_bias_deg_s: 0.5,
            noise_scale: 1.0,
            current_offset_a: 0.02,
            sensor_delay_ms: 1.0,
            sensor_jitter_us: 50.0,
            seed: 1,
            plant: PlantConfig::default(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use standstill_controller::config::DAEMON_SECTIONS;

    fn err_text(text: &str) -> String {
        match DaemonConfig::from_toml_str(text, "test.toml") {
            Ok(_) => panic!("accepted a bad config: {text}"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn the_sections_are_the_ones_the_controller_leaves_to_the_daemon() {
        let table = toml::Table::try_from(DaemonSections::default()).expect("a table");
        let mut names: Vec<&str> = table.keys().map(String::as_str).collect();
        names.sort_unstable();
        let mut expected = DAEMON_SECTIONS.to_vec();
        expected.sort_unstable();
        assert_eq!(names, expected);
    }

    #[test]
    fn an_empty_file_is_the_default() {
        let c = DaemonConfig::from_toml_str("", "empty.toml").expect("valid");
        assert_eq!(c.ipc, IpcConfig::default());
        assert_eq!(c.sim, SimConfig::default());
        assert_eq!(c.config(), &Config::default());
    }

    #[test]
    fn the_shipped_example_requires_real_time_and_spells_out_the_defaults() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../deploy/standstilld.toml");
        let loaded = DaemonConfig::load(Some(Path::new(path))).expect("the example loads");
        assert_eq!(loaded.realtime.mode, RealtimeMode::Required);
        let expected = RealtimeConfig {
            mode: RealtimeMode::Required,
            ..RealtimeConfig::default()
        };
        assert_eq!(loaded.realtime, expected);
        assert_eq!(
            (&loaded.log, &loaded.sim),
            (&LogConfig::default(), &SimConfig::default())
        );
        // Its shared memory and socket as the units set them up, the rest the defaults.
        let deployed = IpcConfig {
            runtime_dir: Some(PathBuf::from("/run/standstill")),
            require_private_shm: true,
            ..IpcConfig::default()
        };
        assert_eq!(loaded.ipc, deployed);
        assert_eq!(
            (loaded.ipc.iceoryx2_root(), loaded.ipc.operator_socket()),
            (
                PathBuf::from("/run/standstill/iceoryx2"),
                PathBuf::from("/run/standstill/standstill.sock")
            )
        );
        let e = err_text("[realtime]\nmode = \"sometimes\"");
        assert!(e.contains("sometimes") && e.contains("best-effort"), "{e}");
    }

    #[test]
    fn out_of_range_values_are_named() {
        let cases = [
            ("[ipc]\nservice_prefix = \"a b\"", "ipc.service_prefix"),
            ("[ipc]\nruntime_dir = \"run/here\"", "ipc.runtime_dir"),
            (
                "[ipc]\nruntime_dir = \"/a/very/long/path/that/goes/on/and/on/and/on/past/what/a/unix/socket/can/hold/in/its/sun_path\"",
                "ipc.runtime_dir",
            ),
            (
                "[ipc]\noperators_group = \"wheel; rm\"",
                "ipc.operators_group",
            ),
            ("[realtime]\npriority = 120", "realtime.priority"),
            ("[sim]\nsensor_rate_hz = 5000.0", "sim.sensor_rate_hz"),
            ("[log]\npath = \"\"", "log.path"),
            ("[log]\ndir = \"\"", "log.dir"),
            ("[log]\nmax_file_bytes = 1000", "log.max_file_bytes"),
            ("[log]\nmax_age_s = 0.0", "log.max_age_s"),
            (
                "[log]\nmax_file_bytes = 1000000\nretention_bytes = 999999",
                "log.retention_bytes",
            ),
        ];
        for (text, key) in cases {
            let e = err_text(text);
            assert!(e.contains(&format!("`{key}`")), "{text}: {e}");
        }
    }

    #[test]
    fn unknown_keys_of_a_daemon_section_are_named_with_their_line() {
        let e = err_text("rate_hz = 100.0\n[sim]\nstep = 0.001\n");
        assert!(
            e.contains("step") && e.contains("test.toml") && e.contains('3'),
            "{e}"
        );
        // The controller's keys still go through the controller's own check.
        let e = err_text("[limits]\nmax_rol_deg = 3.0\n");
        assert!(e.contains("max_rol_deg"), "{e}");
    }

    #[test]
    fn the_log_keys_parse_and_a_written_configuration_reads_back() {
        let c = DaemonConfig::from_toml_str(
            "rate_hz = 200.0\n[log]\npath = \"one.mcap\"\nfsync = \"never\"\nretention_bytes = 0\n",
            "t.toml",
        )
        .expect("valid");
        assert_eq!(c.log.path.as_deref(), Some(Path::new("one.mcap")));
        assert_eq!(c.log.fsync, standstill_log::FsyncPolicy::Never);
        assert_eq!(c.log.retention_bytes, 0);
        let e = err_text("[log]\nfsync = \"always\"");
        assert!(e.contains("always") && e.contains("chunk"), "{e}");
        // A configuration written back (the demo does) reads back the same.
        let text = toml::to_string(&c.to_table().expect("a table")).expect("serializes");
        let back = DaemonConfig::from_toml_str(&text, "t.toml").expect("valid");
        assert_eq!(back, c);
        assert_eq!(back.config().rate_hz, 200.0);
    }
}
