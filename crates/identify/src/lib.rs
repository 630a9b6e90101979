//! # standstill-identify
//!
//! A grey-box fit of the lateral-pendulum bicycle's model to logged rides (`/raw`
//! samples and the `/command` voltages): the physical parameters of a preset, which
//! combinations of them the rides determine (a bicycle kept upright cannot tell its
//! mass from its centre-of-mass height, but it can tell its unstable pole and the
//! pendulum's inertia about its hinge), their 95 % intervals and the residuals; and the
//! fitted bicycle as a preset file that `standstilld check` and `run` accept.
//!
//! The fit is an output error: the nonlinear model with its motor ([`WithMotor`] on
//! [`LateralBike`]) is simulated by RK4 from the logged voltages over segments a
//! fraction of a second long (the bicycle is unstable, so a longer simulation drifts
//! away whatever the parameters), each from its own initial state, and compared with
//! the gyro, the lateral specific force, the encoder and the current (`segments`).
//! The least squares are the `levenberg-marquardt` crate's (`fit`). Identifiability
//! comes from the Jacobian at the optimum (`report`): its null directions are the
//! products of parameters the rides do not see.
//!
//! [`WithMotor`]: standstill_dynamics::WithMotor
//! [`LateralBike`]: standstill_dynamics::LateralBike
#![forbid(unsafe_code)]

mod error;
mod fit;
mod logfile;
mod params;
mod report;
mod ride;
mod segments;
mod simulate;

pub use error::IdentifyError;
pub use logfile::{identify_logs, load_preset, logged_preset, ride_from_log, write_ride_log};
pub use params::{COMBINATIONS, CombinationDef, FITTED, Physical};
pub use report::{
    ChannelResidual, CombinationEstimate, Direction, Identification, ParameterEstimate, Z95,
};
pub use ride::{Ride, RideSample, VoltageStep};
pub use simulate::{RidePlan, simulate_ride};

use standstill_dynamics::{BikeParams, Preset};

use crate::params::N_THETA;
use crate::segments::{CHANNELS, Cutting, Segment};

/// How to fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IdentifyOptions {
    /// Segment length, s. Short enough that the unstable model stays near the ride
    /// from a fitted initial state, long enough that a segment sees the dynamics.
    pub segment_s: f64,
    /// Residual rows a second (the samples are decimated to about this rate).
    pub row_rate_hz: f64,
    /// Time skipped after the daemon starts balancing, s.
    pub settle_s: f64,
    /// The longest RK4 step, s.
    pub max_step_s: f64,
    /// The prior's standard deviation on each parameter's logarithm: it keeps the
    /// directions the rides do not see at the start, and is too weak to move the ones
    /// they see.
    pub prior_log_std: f64,
    /// A segment whose residual RMS exceeds this many times the median is left out
    /// (a push, a hand on the frame: forces the model does not have).
    pub outlier_factor: f64,
    /// A combination whose interval is wider than this (relative) makes the ride
    /// "not exciting enough".
    pub max_relative_width: f64,
}

impl Default for IdentifyOptions {
    fn default() -> Self {
        Self {
            segment_s: 0.5,
            row_rate_hz: 1000.0,
            settle_s: 0.2,
            max_step_s: 0.002,
            prior_log_std: 1.0,
            outlier_factor: 3.0,
            max_relative_width: 0.5,
        }
    }
}

impl IdentifyOptions {
    fn check(&self) -> Result<(), IdentifyError> {
        let positive = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(IdentifyError::input(
                    name,
                    format!("{v} is not a positive number"),
                ))
            }
        };
        positive("segment_s", self.segment_s)?;
        positive("row_rate_hz", self.row_rate_hz)?;
        positive("max_step_s", self.max_step_s)?;
        positive("prior_log_std", self.prior_log_std)?;
        positive("outlier_factor", self.outlier_factor)?;
        positive("max_relative_width", self.max_relative_width)?;
        if !(self.settle_s.is_finite() && self.settle_s >= 0.0) {
            return Err(IdentifyError::input("settle_s", "must be 0 or more"));
        }
        Ok(())
    }
}

/// The least motion over the balancing spans for a fit to be tried: roll rate, rad/s
/// RMS (about its mean), and voltage, V RMS.
const MIN_ROLL_RATE_RMS: f64 = 0.01;
const MIN_VOLTAGE_RMS: f64 = 0.05;
/// The least balancing time, s.
const MIN_BALANCING_S: f64 = 2.0;

/// Fits the bicycle of `start` to `rides`.
///
/// # Errors
/// [`IdentifyError::Input`] for a ride or an option that is wrong (named);
/// [`IdentifyError::NotExciting`] when the rides do not move the bicycle enough, said
/// in words; [`IdentifyError::Fit`] when the optimizer fails.
pub fn identify(
    rides: &[Ride],
    start: &Preset,
    options: &IdentifyOptions,
) -> Result<Identification, IdentifyError> {
    options.check()?;
    if rides.is_empty() {
        return Err(IdentifyError::input("logs", "no ride given"));
    }
    let base = Physical::of(start)?;
    for ride in rides {
        ride.validate()?;
    }
    check_excitation(rides)?;
    let cutting = Cutting {
        segment_s: options.segment_s,
        row_rate_hz: options.row_rate_hz,
        settle_s: options.settle_s,
    };
    let kt = base.motor.torque_constant_nm_per_a;
    let g = base.bike.gravity_m_s2;
    let segments: Vec<Segment> = rides
        .iter()
        .enumerate()
        .flat_map(|(i, r)| segments::cut(i, r, &cutting, kt, g))
        .collect();
    // The first pass, which only has to come near, on a fifth of the rows: the same
    // segments (the same cuts), decimated further.
    let coarse_cutting = Cutting {
        row_rate_hz: options.row_rate_hz / 5.0,
        ..cutting
    };
    let coarse: Vec<Segment> = rides
        .iter()
        .enumerate()
        .flat_map(|(i, r)| segments::cut(i, r, &coarse_cutting, kt, g))
        .collect();
    let coarse = if coarse.len() == segments.len()
        && coarse.iter().zip(&segments).all(|(a, b)| a.t0 == b.t0)
    {
        coarse
    } else {
        segments.clone()
    };
    if segments.len() < 4 {
        return Err(IdentifyError::NotExciting(format!(
            "only {} segments of {} s of balancing; ride longer (at least {MIN_BALANCING_S} s balancing, better 30 s with pushes)",
            segments.len(),
            options.segment_s
        )));
    }
    let theta0 = base.theta(0.0, 0.0);
    let weights = noise_weights(rides);
    let problem = fit::Problem {
        segments: segments.iter().collect(),
        base,
        theta0,
        prior_log_std: options.prior_log_std,
        max_step_s: options.max_step_s,
        weights,
    };
    // The segments the start's model fits at all (not a push, not a hand), each from
    // its best initial state; then the fit on them, the noise figures estimated from
    // the samples.
    let mut x0: Vec<[f64; 5]> = segments.iter().map(|s| s.x0_guess).collect();
    let at_start = problem.solve_states(&theta0, &mut x0);
    let keep = inliers(&at_start, options.outlier_factor);
    let problem1 = fit::Problem {
        segments: keep.iter().map(|&k| &coarse[k]).collect(),
        ..problem.clone()
    };
    let first = problem1.fit(theta0, keep.iter().map(|&k| x0[k]).collect());
    // Again at the first fit: which segments fit, and each channel's weight from its
    // residual there; the second fit on those.
    let mut x1 = x0.clone();
    for (i, &k) in keep.iter().enumerate() {
        x1[k] = first.x0[i];
    }
    let at_first = problem.solve_states(&first.theta, &mut x1);
    let keep = inliers(&at_first, options.outlier_factor);
    let kept_rms = channel_rms(&keep.iter().map(|&k| &at_first[k]).collect::<Vec<_>>());
    let weights2: [f64; 4] = std::array::from_fn(|c| weights[c] / kept_rms[c].max(1e-9));
    let problem2 = fit::Problem {
        segments: keep.iter().map(|&k| &segments[k]).collect(),
        weights: weights2,
        ..problem
    };
    let second = problem2.fit(first.theta, keep.iter().map(|&k| x1[k]).collect());
    if keep.len() < 4 {
        return Err(IdentifyError::NotExciting(format!(
            "only {} of {} segments fit the model (the rest had a hand or a push in them); ride longer, hands off between pushes",
            keep.len(),
            segments.len()
        )));
    }
    if !second.theta.iter().all(|v| v.is_finite()) {
        return Err(IdentifyError::Fit(second.termination));
    }
    let jacobian = problem2.projected_jacobian(&second.theta, &second.x0);
    let sum_of_squares: f64 = second.residuals.iter().flatten().map(|v| v * v).sum();
    let rows: usize = second.residuals.iter().map(|r| r.len() / 4).sum();
    let dof = (4 * rows) as f64 - (5 * keep.len()) as f64 - N_THETA as f64;
    let info = report::Information::of(&jacobian, sum_of_squares, dof);
    let (parameters, combinations) = report::estimates(&base, &theta0, &second.theta, &info);
    let final_rms = channel_rms(&second.residuals.iter().collect::<Vec<_>>());
    let units = ["rad/s", "m/s^2", "rad", "A"];
    let residuals = (0..4)
        .map(|c| ChannelResidual {
            channel: CHANNELS[c].to_owned(),
            unit: units[c].to_owned(),
            rms: final_rms[c] / weights2[c],
        })
        .collect();
    let identification = Identification {
        parameters,
        combinations,
        unidentifiable: info.directions(),
        residuals,
        gyro_bias_rad_s: second.theta[params::GYRO_BIAS],
        current_offset_a: second.theta[params::CURRENT_OFFSET],
        segments_used: keep.len(),
        segments_dropped: segments.len() - keep.len(),
        rows,
        variance_factor: info.variance_factor,
        evaluations: first.evaluations + second.evaluations,
        termination: second.termination,
        converged: second.converged,
        fitted: base.at(&second.theta),
    };
    let vague: Vec<String> = identification
        .combinations
        .iter()
        .filter(|c| {
            c.relative_width
                .is_none_or(|w| w > options.max_relative_width)
        })
        .map(|c| c.name.clone())
        .collect();
    if !vague.is_empty() {
        return Err(IdentifyError::NotExciting(format!(
            "{} {} not determined within {:.0} %: push the bicycle sideways a few times while the daemon balances (docs/identification.md)",
            vague.join(", "),
            if vague.len() == 1 { "is" } else { "are" },
            100.0 * options.max_relative_width
        )));
    }
    Ok(identification)
}

/// The segments whose residual RMS is within `factor` times the median.
fn inliers(residuals: &[Vec<f64>], factor: f64) -> Vec<usize> {
    let rms: Vec<f64> = residuals
        .iter()
        .map(|r| (r.iter().map(|v| v * v).sum::<f64>() / r.len().max(1) as f64).sqrt())
        .collect();
    let mut sorted = rms.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted.get(sorted.len() / 2).copied().unwrap_or(0.0);
    (0..rms.len())
        .filter(|&k| rms[k] <= factor * median)
        .collect()
}

/// Refuses rides that hardly move, before any fit, in words a person can act on.
fn check_excitation(rides: &[Ride]) -> Result<(), IdentifyError> {
    let mut balancing = 0.0;
    let (mut rate, mut rate2, mut volt, mut volt2, mut n) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for ride in rides {
        let spans = ride.balancing_spans();
        balancing += spans.iter().map(|(a, b)| b - a).sum::<f64>();
        for s in &ride.samples {
            if spans.iter().any(|(a, b)| s.t_s >= *a && s.t_s < *b) {
                let v = ride.voltage_at(s.t_s);
                rate += s.gyro_x_rad_s;
                rate2 += s.gyro_x_rad_s * s.gyro_x_rad_s;
                volt += v;
                volt2 += v * v;
                n += 1.0;
            }
        }
    }
    if balancing < MIN_BALANCING_S || n < 2.0 {
        return Err(IdentifyError::NotExciting(format!(
            "the daemon balanced for {balancing:.1} s in all (the motor in voltage mode); the fit needs the bicycle free and balanced, at least {MIN_BALANCING_S} s, better 30 s with pushes"
        )));
    }
    let spread = |s: f64, s2: f64| (s2 / n - (s / n).powi(2)).max(0.0).sqrt();
    let (rate_rms, volt_rms) = (spread(rate, rate2), spread(volt, volt2));
    if rate_rms < MIN_ROLL_RATE_RMS || volt_rms < MIN_VOLTAGE_RMS {
        return Err(IdentifyError::NotExciting(format!(
            "over {balancing:.1} s of balancing the roll rate varied by {:.2} deg/s RMS and the voltage by {volt_rms:.3} V RMS (at least {:.2} deg/s and {MIN_VOLTAGE_RMS} V are needed): the bicycle was held or stood still; push it sideways a few times while the daemon balances",
            rate_rms.to_degrees(),
            MIN_ROLL_RATE_RMS.to_degrees()
        )));
    }
    Ok(())
}

/// One over each channel's noise, from the samples themselves: the spread of
/// consecutive differences (the signals hardly move between two samples, the white
/// noise does), robustly by the median; the encoder's by its quantization.
fn noise_weights(rides: &[Ride]) -> [f64; 4] {
    let mut diffs: [Vec<f64>; 3] = Default::default();
    let mut resolution = f64::INFINITY;
    for ride in rides {
        resolution = resolution.min(ride.encoder_resolution_rad);
        for w in ride.samples.windows(2) {
            diffs[0].push((w[1].gyro_x_rad_s - w[0].gyro_x_rad_s).abs());
            diffs[1].push((w[1].accel_y_m_s2 - w[0].accel_y_m_s2).abs());
            diffs[2].push((w[1].current_a - w[0].current_a).abs());
        }
    }
    let sigma = |d: &mut Vec<f64>, floor: f64| {
        d.sort_by(f64::total_cmp);
        let median = d.get(d.len() / 2).copied().unwrap_or(0.0);
        // For white noise of std s, |difference| has median 0.954 s (a normal of std
        // s sqrt 2: its half-normal median is 0.6745 s sqrt 2).
        (median / 0.954).max(floor)
    };
    let [g, a, c] = &mut diffs;
    [
        1.0 / sigma(g, 1e-5),
        1.0 / sigma(a, 1e-4),
        1.0 / (resolution / 12f64.sqrt()).max(1e-6),
        1.0 / sigma(c, 1e-5),
    ]
}

/// Each channel's RMS of the (weighted) residuals.
fn channel_rms(residuals: &[&Vec<f64>]) -> [f64; 4] {
    let mut sum = [0.0; 4];
    let mut n = 0.0;
    for r in residuals {
        for row in r.chunks_exact(4) {
            for c in 0..4 {
                sum[c] += row[c] * row[c];
            }
            n += 1.0;
        }
    }
    sum.map(|s| if n > 0.0 { (s / n).sqrt() } else { f64::NAN })
}

/// The fitted bicycle as a preset: `start` with the fitted parameters, named `name`,
/// its description saying where it came from. `Preset::from_toml_str` accepts its
/// TOML (see [`preset_toml`]).
pub fn fitted_preset(start: &Preset, identification: &Identification, name: &str) -> Preset {
    let mut preset = start.clone();
    preset.name = name.to_owned();
    preset.description = format!(
        "{} identified from {} segments of ride (standstilld identify)",
        start.name, identification.segments_used
    );
    preset.bike = BikeParams::Lateral(identification.fitted.bike);
    preset.motor = identification.fitted.motor;
    // The paper's printed plant belongs to the paper's bicycle, not to this one.
    if let Some(dlqr) = &mut preset.dlqr {
        dlqr.printed_plant = None;
        dlqr.reported = None;
    }
    preset.design.reported = None;
    preset
}

/// The preset's TOML, with the identification's summary as comments at the top.
///
/// # Errors
/// [`IdentifyError::Fit`] if the preset does not serialize (it always does).
pub fn preset_toml(
    preset: &Preset,
    identification: &Identification,
) -> Result<String, IdentifyError> {
    let body = toml::to_string(preset).map_err(|e| IdentifyError::Fit(e.to_string()))?;
    let mut out = String::from("# Written by `standstilld identify`. What the rides determine:\n");
    for line in identification.text().lines() {
        out.push_str("# ");
        out.push_str(line);
        out.push('\n');
    }
    out.push('\n');
    out.push_str(&body);
    Ok(out)
}
