//! What a driver needs to know to meet its daemon: the `[ipc]` section and the sample
//! kind (`sensors.mode`) of the daemon's own configuration file, and the driver's own
//! limits (its supply's voltage, its dead-man's timeout).

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::{DriverError, IpcConfig};

/// Which samples a driver publishes, as the daemon's `sensors.mode` asks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SampleKind {
    /// The exact state (`SensorSample` on `<prefix>/sensor`; `sensors.mode = "ideal"`).
    State,
    /// Raw measurements (`RawSensorSample` on `<prefix>/raw`; `sensors.mode = "raw"`).
    Raw,
}

impl SampleKind {
    /// The word the configuration uses (`ideal`, `raw`).
    pub fn config_name(self) -> &'static str {
        match self {
            Self::State => "ideal",
            Self::Raw => "raw",
        }
    }
}

/// How long a driver keeps the motor going without any command before it zeroes it
/// (the simulator's `sim.dead_man_s` default): a last resort behind each command's own
/// `valid_until_ns`.
pub const DEFAULT_DEAD_MAN_S: f64 = 0.05;

/// A driver's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct DriverSettings {
    /// Where the services are (the daemon's `[ipc]`).
    pub ipc: IpcConfig,
    /// Which samples to publish (the daemon's `sensors.mode`).
    pub samples: SampleKind,
    /// The largest magnitude of voltage the driver applies, V: every command is
    /// clamped to it (the daemon saturates its commands already; this is the
    /// hardware's own limit).
    pub voltage_limit_v: f64,
    /// No command for this long, s: the motor is zeroed (the dead-man).
    pub dead_man_s: f64,
    /// The iceoryx2 node's name (`standstill-driver`).
    pub node_name: String,
}

/// `[sensors]`: only `mode` is the driver's.
#[derive(Debug, Default)]
struct Sensors {
    mode: Option<String>,
}

impl DriverSettings {
    /// The settings of a driver that publishes `samples` under `ipc`, with the
    /// hardware's `voltage_limit_v` and the default dead-man.
    pub fn new(ipc: IpcConfig, samples: SampleKind, voltage_limit_v: f64) -> Self {
        Self {
            ipc,
            samples,
            voltage_limit_v,
            dead_man_s: DEFAULT_DEAD_MAN_S,
            node_name: "standstill-driver".to_owned(),
        }
    }

    /// The `[ipc]` section and `sensors.mode` of the daemon's configuration file
    /// (`/etc/standstill/standstilld.toml` on the bike computer), so that the driver
    /// meets the daemon where the daemon looks; the rest of the file is the daemon's.
    ///
    /// # Errors
    /// [`DriverError::Os`] when the file cannot be read; [`DriverError::Settings`]
    /// naming the key (a misspelt `[ipc]` key, a `sensors.mode` that is neither
    /// `ideal` nor `raw`, a bad limit).
    pub fn load(path: &Path, voltage_limit_v: f64) -> Result<Self, DriverError> {
        let text = std::fs::read_to_string(path).map_err(|source| DriverError::Os {
            context: format!("reading `{}`", path.display()),
            source,
        })?;
        Self::from_text(&text, Some(path), voltage_limit_v)
    }

    /// As [`DriverSettings::load`], from the file's text.
    ///
    /// # Errors
    /// As [`DriverSettings::load`].
    pub fn from_text(
        text: &str,
        path: Option<&Path>,
        voltage_limit_v: f64,
    ) -> Result<Self, DriverError> {
        let error = |key: &str, problem: String| DriverError::Settings {
            path: path.map(Path::to_path_buf),
            key: key.to_owned(),
            problem,
        };
        let document: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| error("(file)", e.message().to_owned()))?;
        let ipc = match document.get("ipc") {
            Some(value) => IpcConfig::deserialize(value.clone())
                .map_err(|e| error("ipc", e.message().to_owned()))?,
            None => IpcConfig::default(),
        };
        let sensors: Sensors = match document.get("sensors") {
            Some(value) => {
                // `[sensors]` is mostly the daemon's (the estimator's noise figures);
                // only its mode is read here.
                let mode = value.get("mode").cloned();
                Sensors {
                    mode: match mode {
                        Some(toml::Value::String(s)) => Some(s),
                        Some(other) => {
                            return Err(error(
                                "sensors.mode",
                                format!("expected \"ideal\" or \"raw\", found {other}"),
                            ));
                        }
                        None => None,
                    },
                }
            }
            None => Sensors::default(),
        };
        let samples = match sensors.mode.as_deref() {
            None | Some("ideal") => SampleKind::State,
            Some("raw") => SampleKind::Raw,
            Some(other) => {
                return Err(error(
                    "sensors.mode",
                    format!("expected \"ideal\" or \"raw\", found \"{other}\""),
                ));
            }
        };
        let settings = Self::new(ipc, samples, voltage_limit_v);
        settings.validate().map_err(|e| match e {
            DriverError::Settings { key, problem, .. } => DriverError::Settings {
                path: path.map(Path::to_path_buf),
                key,
                problem,
            },
            other => other,
        })?;
        Ok(settings)
    }

    /// Checks the limits and names.
    ///
    /// # Errors
    /// [`DriverError::Settings`] naming the setting.
    pub fn validate(&self) -> Result<(), DriverError> {
        let error = |key: &str, problem: String| DriverError::Settings {
            path: None,
            key: key.to_owned(),
            problem,
        };
        if !(self.voltage_limit_v.is_finite() && self.voltage_limit_v > 0.0) {
            return Err(error(
                "voltage_limit_v",
                format!("must be finite and positive, not {}", self.voltage_limit_v),
            ));
        }
        if !(self.dead_man_s.is_finite() && (0.001..=10.0).contains(&self.dead_man_s)) {
            return Err(error(
                "dead_man_s",
                format!("must be within [0.001, 10] s, not {}", self.dead_man_s),
            ));
        }
        let prefix = &self.ipc.service_prefix;
        if prefix.is_empty()
            || prefix.len() > 200
            || !prefix
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '/' | '.'))
        {
            return Err(error(
                "ipc.service_prefix",
                format!("`{prefix}` must be 1-200 characters of [A-Za-z0-9/_.-]"),
            ));
        }
        if let Some(dir) = &self.ipc.runtime_dir
            && !dir.is_absolute()
        {
            return Err(error(
                "ipc.runtime_dir",
                format!("`{}` must be an absolute path", dir.display()),
            ));
        }
        if self.node_name.is_empty() {
            return Err(error("node_name", "must not be empty".into()));
        }
        Ok(())
    }

    /// The configuration file a driver reads when none is named: the shipped one, when
    /// it exists.
    pub fn default_config_file() -> Option<PathBuf> {
        let shipped = PathBuf::from("/etc/standstill/standstilld.toml");
        shipped.exists().then_some(shipped)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_daemons_file_gives_the_ipc_section_and_the_mode() {
        let text = "rate_hz = 100.0\n[ipc]\nservice_prefix = \"bike\"\nruntime_dir = \"/run/standstill\"\n[sensors]\nmode = \"raw\"\nimu_height_m = 0.4\n[sim]\nstep_s = 0.001\n";
        let settings = DriverSettings::from_text(text, None, 24.0).expect("valid");
        assert_eq!(settings.samples, SampleKind::Raw);
        assert_eq!(settings.ipc.service_prefix, "bike");
        assert_eq!(
            settings.ipc.iceoryx2_root(),
            PathBuf::from("/run/standstill/iceoryx2")
        );
        let defaults = DriverSettings::from_text("", None, 24.0).expect("empty");
        assert_eq!(defaults.samples, SampleKind::State);
        assert_eq!(defaults.ipc, IpcConfig::default());
    }

    #[test]
    fn a_wrong_key_or_value_is_named() {
        let path = Path::new("/etc/standstill/standstilld.toml");
        let cases = [
            ("[ipc]\nservice_prefx = \"x\"\n", "ipc", "service_prefx"),
            ("[sensors]\nmode = \"exact\"\n", "sensors.mode", "exact"),
            ("[sensors]\nmode = 3\n", "sensors.mode", "3"),
            (
                "[ipc]\nservice_prefix = \"a b\"\n",
                "ipc.service_prefix",
                "a b",
            ),
            (
                "[ipc]\nruntime_dir = \"run\"\n",
                "ipc.runtime_dir",
                "absolute",
            ),
        ];
        for (text, key, mentions) in cases {
            match DriverSettings::from_text(text, Some(path), 24.0) {
                Err(DriverError::Settings {
                    path: Some(p),
                    key: k,
                    problem,
                }) => {
                    assert_eq!(p, path);
                    assert_eq!(k, key, "{text}");
                    assert!(problem.contains(mentions), "{text}: {problem}");
                }
                other => panic!("{text}: {other:?}"),
            }
        }
        for limit in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let error = DriverSettings::from_text("", None, limit).expect_err("a bad limit");
            assert!(error.to_string().contains("voltage_limit_v"), "{error}");
        }
    }
}
