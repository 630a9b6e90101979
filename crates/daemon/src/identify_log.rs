//! `standstilld identify`: logged rides to a fitted preset file and a report.
//!
//! The fit is the `standstill-identify` crate's; this reads the logs, picks the
//! starting preset (given, or the one the first log's start-up event names), writes
//! the fitted preset beside nothing (never over a file) and returns the report.

use std::path::{Path, PathBuf};

use standstill_controller::events::StartupEvent;
use standstill_dynamics::{Preset, builtin_preset};
use standstill_identify::{
    Identification, IdentifyError, IdentifyOptions, fitted_preset, identify, preset_toml,
    ride_from_log,
};
use standstill_log::read_log;

/// What to identify.
#[derive(Debug, Clone, PartialEq)]
pub struct IdentifyLogOptions {
    /// The logs (raw-sensor rides).
    pub logs: Vec<PathBuf>,
    /// Where to write the fitted preset (must not exist).
    pub out: PathBuf,
    /// The preset to start from: a built-in name or a `.toml` path; `None` takes the
    /// one the first log's start-up event names.
    pub preset: Option<String>,
    /// The IMU's height, m; `None` takes the logs' configuration.
    pub imu_height_m: Option<f64>,
}

/// The outcome: the report and where the preset went.
#[derive(Debug, Clone, serde::Serialize)]
pub struct IdentifyOutcome {
    /// The fitted preset's file.
    pub preset_file: PathBuf,
    /// The preset the fit started from.
    pub start: String,
    /// The fit.
    pub identification: Identification,
}

/// The starting preset: `name` (built-in, or a `.toml` path), else the first log's.
fn start_preset(name: Option<&str>, first_log: &standstill_log::LogContents) -> Result<Preset, IdentifyError> {
    let name = match name {
        Some(n) => n.to_owned(),
        None => StartupEvent::of(first_log)
            .and_then(|e| e.preset_name())
            .ok_or_else(|| {
                IdentifyError::input(
                    "--preset",
                    "the log names no preset in a start-up event; give the one to start from",
                )
            })?,
    };
    Ok(if name.ends_with(".toml") {
        Preset::load(Path::new(&name))?
    } else {
        builtin_preset(&name)?
    })
}

/// Fits the rides of `options.logs` and writes the fitted preset to `options.out`.
///
/// # Errors
/// A log that does not read or has no raw samples, a preset that does not load, a
/// ride that does not excite enough, an output file that exists or cannot be written;
/// each named.
pub fn identify_logs(options: &IdentifyLogOptions) -> Result<IdentifyOutcome, IdentifyError> {
    if options.logs.is_empty() {
        return Err(IdentifyError::input("LOG", "give at least one log"));
    }
    if options.out.exists() {
        return Err(IdentifyError::input(
            format!("-o {}", options.out.display()),
            "exists; identify never writes over a file",
        ));
    }
    let mut rides = Vec::with_capacity(options.logs.len());
    let mut start = None;
    for path in &options.logs {
        let log = read_log(path)?;
        if start.is_none() {
            start = Some(start_preset(options.preset.as_deref(), &log)?);
        }
        rides.push(ride_from_log(&log, &path.display().to_string(), options.imu_height_m)?);
    }
    let start = start.ok_or_else(|| IdentifyError::input("LOG", "give at least one log"))?;
    let identification = identify(&rides, &start, &IdentifyOptions::default())?;
    let name = options
        .out
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("identified")
        .to_owned();
    let preset = fitted_preset(&start, &identification, &name);
    let text = preset_toml(&preset, &identification)?;
    // `create_new`: a file that appeared since the check above is not written over.
    let write = || -> std::io::Result<()> {
        use std::io::Write as _;
        let mut file = std::fs::File::options()
            .write(true)
            .create_new(true)
            .open(&options.out)?;
        file.write_all(text.as_bytes())
    };
    write().map_err(|e| {
        IdentifyError::input(format!("-o {}", options.out.display()), e.to_string())
    })?;
    Ok(IdentifyOutcome {
        preset_file: options.out.clone(),
        start: start.name,
        identification,
    })
}
