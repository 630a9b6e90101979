//! Metrics of a closed-loop run, and the paper's two cost functions.
//!
//! Every metric is computed from the recorded trajectory (the samples at the output
//! period), in SI units: rad, rad/s, N m, V, J, s. States a model does not have (a test
//! model with fewer than four states) read as zero.
//!
//! Definitions:
//!
//! - **peak** values are the largest absolute sample;
//! - **overshoot** is how far the roll goes past zero to the side *opposite* the
//!   initial deviation: the initial deviation's sign is that of the initial roll, or of
//!   the initial roll rate where the roll starts at zero (the side the bicycle first
//!   falls to), or of the first non-zero roll sample where both are zero;
//!   `overshoot = max(0, max_k(-sign * roll_k))`;
//! - **2 % settling time** of the roll: the band is 2 % of the peak |roll| of the run;
//!   the settling time is the time of the first sample from which |roll| stays inside
//!   the band up to the end; `None` when the last sample is outside it (not settled, or
//!   the run ended early), `0` when the roll is identically zero;
//! - **mechanical energy used**: `integral |torque * pendulum_rate| dt` (trapezoid over
//!   time) — the work the motor puts into the pendulum, counting braking as spent too;
//! - **cost 1** (the paper's genetic pole-placement target, "the area under the curve
//!   of the bicycle angle and pendulum angular velocity"):
//!   `integral |roll| dt + integral |pendulum_rate| dt`, trapezoid over *time* in rad*s
//!   and rad; the paper calls it an area under the curves, which is a time integral;
//! - **cost 2** (the paper's DLQR target, printed as MATLAB
//!   `0.01*trapz(abs(xr)) + 30*max(abs(ndot)) + 65*max(abs(torque)) +
//!   0.1*trapz(abs(ndot).*abs(torque))`): MATLAB's one-argument `trapz(y)` uses unit
//!   spacing, so the two `trapz` terms are trapezoids over *samples* (one per output
//!   period; the paper's controller period is 0.01 s, so `trapz` over samples is the time
//!   integral divided by 0.01 s). Units are the model's SI units (rad, rad/s, N m): the
//!   paper's model is written in them and the MATLAB signals it would apply `trapz` to
//!   are the simulation's states. The value therefore depends on the output period;
//!   evaluate it at the controller period.

use nalgebra::SVector;
use serde::{Deserialize, Serialize};
use standstill_dynamics::state;

use crate::simulation::{ActuatorKind, SimRun, Trajectory};

/// Metrics of one run; see the module docs for the definitions.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// Time of the last sample, s.
    pub final_time_s: f64,
    /// Peak |roll|, rad.
    pub peak_roll_rad: f64,
    /// Roll overshoot past zero on the side opposite the initial deviation, rad (>= 0).
    pub overshoot_rad: f64,
    /// 2 % settling time of the roll, s; `None` if not settled by the last sample.
    pub settling_time_s: Option<f64>,
    /// Peak |pendulum angle|, rad.
    pub peak_pendulum_angle_rad: f64,
    /// Peak |pendulum rate|, rad/s.
    pub peak_pendulum_rate_rad_s: f64,
    /// Peak |motor torque|, N m.
    pub peak_torque_nm: f64,
    /// Peak |voltage|, V (motor models only).
    pub peak_voltage_v: Option<f64>,
    /// Mechanical energy used, `integral |torque * pendulum_rate| dt`, J.
    pub energy_j: f64,
    /// The paper's first cost, `integral |roll| dt + integral |pendulum_rate| dt`.
    pub cost_area: f64,
    /// The paper's second cost (trapezoids over samples; see the module docs).
    pub cost_dlqr: f64,
}

/// Trapezoidal integral of `y` over the times `t`.
///
/// # Example
/// ```
/// let area = standstill_control::metrics::trapz_time(&[0.0, 1.0, 3.0], &[0.0, 2.0, 2.0]);
/// assert_eq!(area, 1.0 + 4.0);
/// ```
pub fn trapz_time(t: &[f64], y: &[f64]) -> f64 {
    t.windows(2)
        .zip(y.windows(2))
        .map(|(tw, yw)| 0.5 * (yw[0] + yw[1]) * (tw[1] - tw[0]))
        .sum()
}

/// Trapezoidal sum of `y` at unit spacing, MATLAB's one-argument `trapz(y)`.
///
/// # Example
/// ```
/// assert_eq!(standstill_control::metrics::trapz_samples(&[1.0, 3.0, 5.0]), 2.0 + 4.0);
/// ```
pub fn trapz_samples(y: &[f64]) -> f64 {
    y.windows(2).map(|w| 0.5 * (w[0] + w[1])).sum()
}

fn comp<const N: usize>(x: &SVector<f64, N>, i: usize) -> f64 {
    if i < N { x[i] } else { 0.0 }
}

impl Metrics {
    /// The metrics of a run of [`crate::simulation::simulate`], by its actuator.
    pub fn of_run<const NX: usize, const NU: usize>(run: &SimRun<NX, NU>) -> Self {
        Self::from_trajectory(&run.trajectory, run.actuator)
    }

    /// The metrics of a recorded trajectory whose input is `actuator`.
    ///
    /// # Example
    /// ```
    /// # use standstill_control::metrics::Metrics;
    /// # use standstill_control::simulation::{ActuatorKind, Trajectory};
    /// # use standstill_dynamics::nalgebra::SVector;
    /// let mut run = Trajectory::<4, 1>::default();
    /// for (k, roll) in [0.1, 0.05, -0.01, 0.0].into_iter().enumerate() {
    ///     run.push(k as f64 * 0.5, SVector::<f64, 4>::new(roll, 0.0, 0.0, 0.0),
    ///              SVector::<f64, 1>::new(0.0));
    /// }
    /// let m = Metrics::from_trajectory(&run, ActuatorKind::Torque);
    /// assert_eq!(m.peak_roll_rad, 0.1);
    /// assert_eq!(m.overshoot_rad, 0.01);
    /// assert_eq!(m.settling_time_s, Some(1.5));
    /// ```
    pub fn from_trajectory<const NX: usize, const NU: usize>(
        trajectory: &Trajectory<NX, NU>,
        actuator: ActuatorKind,
    ) -> Self {
        // One pass over the samples, no allocation: this runs once per fitness
        // evaluation of the optimizers.
        let t = &trajectory.t_s;
        let xs = &trajectory.x;
        let us = &trajectory.u;
        let roll = |k: usize| comp(&xs[k], state::ROLL);
        let rate = |k: usize| comp(&xs[k], state::PENDULUM_RATE);
        let torque = |k: usize| match actuator {
            ActuatorKind::Torque => comp(&us[k], 0),
            ActuatorKind::MotorVoltage => comp(&xs[k], state::MOTOR_TORQUE),
        };
        let n = t.len().min(xs.len()).min(us.len());

        // The side of the initial deviation.
        let side = if n == 0 {
            0.0
        } else {
            let r0 = roll(0);
            let rr0 = comp(&xs[0], state::ROLL_RATE);
            if r0 != 0.0 {
                r0.signum()
            } else if rr0 != 0.0 {
                rr0.signum()
            } else {
                (0..n)
                    .map(roll)
                    .find(|r| *r != 0.0)
                    .map_or(0.0, f64::signum)
            }
        };

        let mut peak_roll_rad = 0.0_f64;
        let mut overshoot_rad = 0.0_f64;
        let mut peak_pendulum_angle_rad = 0.0_f64;
        let mut peak_pendulum_rate_rad_s = 0.0_f64;
        let mut peak_torque_nm = 0.0_f64;
        let mut peak_voltage = 0.0_f64;
        let (mut energy_j, mut area_roll, mut area_rate) = (0.0, 0.0, 0.0);
        let (mut sum_roll, mut sum_power) = (0.0, 0.0);
        let mut prev: Option<(f64, f64, f64, f64)> = None; // t, |roll|, |rate|, power
        for k in 0..n {
            let (r, w, tq) = (roll(k), rate(k), torque(k));
            peak_roll_rad = peak_roll_rad.max(r.abs());
            overshoot_rad = overshoot_rad.max(-side * r);
            peak_pendulum_angle_rad =
                peak_pendulum_angle_rad.max(comp(&xs[k], state::PENDULUM_ANGLE).abs());
            peak_pendulum_rate_rad_s = peak_pendulum_rate_rad_s.max(w.abs());
            peak_torque_nm = peak_torque_nm.max(tq.abs());
            peak_voltage = peak_voltage.max(comp(&us[k], 0).abs());
            let power = (tq * w).abs();
            if let Some((t0, r0, w0, p0)) = prev {
                let dt = t[k] - t0;
                area_roll += 0.5 * (r0 + r.abs()) * dt;
                area_rate += 0.5 * (w0 + w.abs()) * dt;
                energy_j += 0.5 * (p0 + power) * dt;
                sum_roll += 0.5 * (r0 + r.abs());
                sum_power += 0.5 * (p0 + power);
            }
            prev = Some((t[k], r.abs(), w.abs(), power));
        }

        let rolls: Vec<f64> = (0..n).map(roll).collect();
        let settling_time_s =
            settling_time(&t[..n], &rolls, 0.02 * peak_roll_rad).or((n == 0).then_some(0.0));

        Self {
            final_time_s: if n == 0 { 0.0 } else { t[n - 1] },
            peak_roll_rad,
            overshoot_rad,
            settling_time_s,
            peak_pendulum_angle_rad,
            peak_pendulum_rate_rad_s,
            peak_torque_nm,
            peak_voltage_v: match actuator {
                ActuatorKind::Torque => None,
                ActuatorKind::MotorVoltage => Some(peak_voltage),
            },
            energy_j,
            cost_area: area_roll + area_rate,
            cost_dlqr: 0.01 * sum_roll
                + 30.0 * peak_pendulum_rate_rad_s
                + 65.0 * peak_torque_nm
                + 0.1 * sum_power,
        }
    }
}

/// The settling time of `roll` sampled at times `t` within `band`: the time of the
/// first sample from which |roll| stays within `band` to the end (a NaN counts as
/// outside), the first sample's time when it never leaves it, `None` when the last
/// sample is outside. The one definition of settling for the simulations' metrics,
/// the offline loop and the demo's summary (which differ only in the band).
///
/// ```
/// use standstill_control::metrics::settling_time;
/// let t = [0.0, 0.1, 0.2, 0.3];
/// assert_eq!(settling_time(&t, &[1.0, 0.5, 0.01, -0.01], 0.02), Some(0.2));
/// assert_eq!(settling_time(&t, &[0.0, 0.0, 0.0, 1.0], 0.02), None);
/// assert_eq!(settling_time(&t, &[0.0, f64::NAN, 0.0, 0.0], 0.02), Some(0.2));
/// ```
pub fn settling_time(t: &[f64], roll: &[f64], band: f64) -> Option<f64> {
    let n = t.len().min(roll.len());
    // A NaN is outside every band.
    let outside = |k: usize| roll[k].is_nan() || roll[k].abs() > band;
    match (0..n).rev().find(|&k| outside(k)) {
        None => t.first().copied(),
        Some(j) if j + 1 < n => Some(t[j + 1]),
        Some(_) => None,
    }
}

/// How much a run of consecutive commands drives the motor: the one definition of the
/// command at rest for the offline loop and the demo's summary.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CommandSpread {
    /// RMS of the voltage, V.
    pub rms_v: f64,
    /// Its largest minus its smallest, V.
    pub peak_to_peak_v: f64,
    /// RMS of its change from one command to the next, V: the tick-to-tick chatter
    /// (the estimate's noise through the gains) rather than a slow lean.
    pub tick_to_tick_rms_v: f64,
}

/// The spread of `voltages_v`, consecutive commands (all zero for none; no change for
/// one).
///
/// ```
/// use standstill_control::metrics::command_spread;
/// // 0, 3, 4, 1 V: RMS sqrt(26 / 4), peak to peak 4, the changes 3, 1, -3.
/// let c = command_spread(&[0.0, 3.0, 4.0, 1.0]);
/// assert!((c.rms_v - 6.5_f64.sqrt()).abs() < 1e-12);
/// assert_eq!(c.peak_to_peak_v, 4.0);
/// assert!((c.tick_to_tick_rms_v - (19.0_f64 / 3.0).sqrt()).abs() < 1e-12);
/// assert_eq!(command_spread(&[]).rms_v, 0.0);
/// ```
pub fn command_spread(voltages_v: &[f64]) -> CommandSpread {
    let rms = |values: &mut dyn Iterator<Item = f64>, n: usize| {
        if n == 0 {
            0.0
        } else {
            (values.map(|v| v * v).sum::<f64>() / n as f64).sqrt()
        }
    };
    let (lo, hi) = voltages_v
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    let n = voltages_v.len();
    CommandSpread {
        rms_v: rms(&mut voltages_v.iter().copied(), n),
        peak_to_peak_v: if n == 0 { 0.0 } else { hi - lo },
        tick_to_tick_rms_v: rms(
            &mut voltages_v.windows(2).map(|w| w[1] - w[0]),
            n.saturating_sub(1),
        ),
    }
}
