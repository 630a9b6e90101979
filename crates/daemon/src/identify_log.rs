//! `standstilld identify`: logged rides to a fitted preset file and a report.
//!
//! The fit and the reading of the logs are the `standstill-identify` crate's; this
//! writes the fitted preset, never over a file, and returns the report.

use std::io::Write as _;
use std::path::PathBuf;

use standstill_identify::{
    Identification, IdentifyError, IdentifyOptions, fitted_preset, identify_logs, preset_toml,
};

/// What to identify.
#[derive(Debug, Clone, PartialEq)]
pub struct IdentifyLogOptions {
    /// The logs (raw-sensor rides).
    pub logs: Vec<PathBuf>,
    /// Where to write the fitted preset (must not exist).
    pub out: PathBuf,
    /// The preset to start from: a built-in name or a `.toml` path; `None` takes the
    /// one the first log records.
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

/// Fits the rides of `options.logs` and writes the fitted preset to `options.out`,
/// named after the file's stem.
///
/// # Errors
/// A log that does not read or has no raw samples, a preset that does not load, a
/// ride that does not excite enough, an output file that exists or cannot be written;
/// each named.
pub fn run_identify(options: &IdentifyLogOptions) -> Result<IdentifyOutcome, IdentifyError> {
    let target = || format!("-o {}", options.out.display());
    if options.out.exists() {
        return Err(IdentifyError::input(
            target(),
            "exists; identify never writes over a file",
        ));
    }
    let (start, identification) = identify_logs(
        &options.logs,
        options.preset.as_deref(),
        options.imu_height_m,
        &IdentifyOptions::default(),
    )?;
    let name = options
        .out
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("identified")
        .to_owned();
    let text = preset_toml(
        &fitted_preset(&start, &identification, &name),
        &identification,
    )?;
    // `create_new`: a file that appeared since the check above is not written over.
    std::fs::File::options()
        .write(true)
        .create_new(true)
        .open(&options.out)
        .and_then(|mut file| file.write_all(text.as_bytes()))
        .map_err(|e| IdentifyError::input(target(), e.to_string()))?;
    Ok(IdentifyOutcome {
        preset_file: options.out.clone(),
        start: start.name,
        identification,
    })
}
