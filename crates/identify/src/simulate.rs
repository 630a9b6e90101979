//! A simulated ride of a known bicycle: what the fit is tested on, and what a person
//! can try the command on before a real ride.
//!
//! The true bicycle (any preset) is balanced by a given state-feedback gain on its
//! exact state at the control rate (the gain designed for another bicycle, the
//! nominal one, as on a real ride), pushed sideways now and then (a step of the roll
//! rate), and sampled by the dynamics crate's sensor models with their noise: a frame
//! IMU, an encoder, a current sense.

use std::f64::consts::TAU;

use standstill_dynamics::nalgebra::{Vector1, Vector5};
use standstill_dynamics::sensors::{FrameImu, NoiseFigures, SensorNoise, encoder_count};
use standstill_dynamics::{Model, Preset, rk4_step};

use crate::{IdentifyError, Physical, Ride, RideSample, VoltageStep};

/// What to simulate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RidePlan {
    /// Seconds of balancing.
    pub duration_s: f64,
    /// The control rate, Hz.
    pub control_hz: f64,
    /// The raw sample rate, Hz (a multiple of the control rate).
    pub sample_hz: f64,
    /// A push every this many seconds (the first one at half of it), s.
    pub push_every_s: f64,
    /// Each push's roll rate step, deg/s, alternating in sign.
    pub push_deg_s: f64,
    /// The sensors' noise.
    pub noise: NoiseFigures,
    /// Its seed.
    pub seed: u64,
    /// The IMU's height above the ground line, m.
    pub imu_height_m: f64,
    /// The encoder's counts a turn.
    pub counts_per_rev: u32,
}

impl Default for RidePlan {
    fn default() -> Self {
        Self {
            duration_s: 30.0,
            control_hz: 100.0,
            sample_hz: 1000.0,
            push_every_s: 2.0,
            push_deg_s: 10.0,
            noise: NoiseFigures {
                gyro_std_rad_s: 0.002,
                accel_std_m_s2: 0.02,
                gyro_bias_walk_rad_s_rt_s: 0.0,
                initial_gyro_bias_rad_s: 0.003,
                current_std_a: 0.005,
                current_offset_a: 0.002,
            },
            seed: 1,
            imu_height_m: 0.5,
            counts_per_rev: 4096,
        }
    }
}

/// The ride of `truth` balanced by `u = -gain x` (saturated at its voltage limit).
///
/// # Errors
/// [`IdentifyError::Input`] for a vertical preset or a plan out of range (named).
pub fn simulate_ride(
    truth: &Preset,
    gain: &[f64; 5],
    plan: &RidePlan,
) -> Result<Ride, IdentifyError> {
    let physical = Physical::of(truth)?;
    let ratio = plan.sample_hz / plan.control_hz;
    if !(plan.control_hz > 0.0 && ratio >= 1.0 && (ratio - ratio.round()).abs() < 1e-9) {
        return Err(IdentifyError::input(
            "plan.sample_hz",
            "must be a whole multiple of plan.control_hz",
        ));
    }
    if !(plan.duration_s > 0.0 && plan.push_every_s > 0.0 && plan.counts_per_rev > 0) {
        return Err(IdentifyError::input(
            "plan",
            "duration_s, push_every_s and counts_per_rev must be positive",
        ));
    }
    let model = physical.model();
    let kt = physical.motor.torque_constant_nm_per_a;
    let limit = physical.motor.voltage_limit_v;
    let imu = FrameImu {
        height_m: plan.imu_height_m,
        gravity_m_s2: physical.bike.gravity_m_s2,
    };
    let mut noise = SensorNoise::new(plan.noise, plan.seed);
    let dt = 1.0 / plan.sample_hz;
    let per_tick = ratio.round() as usize;
    let steps = (plan.duration_s * plan.sample_hz).round() as usize;
    let mut x = Vector5::<f64>::zeros();
    let mut u = Vector1::new(0.0);
    let mut samples = Vec::with_capacity(steps);
    let mut commands = Vec::with_capacity(steps / per_tick + 1);
    let mut next_push = 0.5 * plan.push_every_s;
    let mut sign = 1.0;
    for k in 0..steps {
        let t = k as f64 * dt;
        if t >= next_push {
            x[1] += sign * plan.push_deg_s.to_radians();
            sign = -sign;
            next_push += plan.push_every_s;
        }
        let acc = model.f(&x, &u)[1];
        let reading = noise.corrupt_imu(&imu.reading(x[0], x[1], acc), dt);
        let count = encoder_count(x[2], plan.counts_per_rev);
        samples.push(RideSample {
            t_s: t,
            imu_t_s: t,
            gyro_x_rad_s: reading.gyro_rad_s[0],
            accel_y_m_s2: reading.accel_m_s2[1],
            pendulum_angle_rad: count as f64 / f64::from(plan.counts_per_rev) * TAU,
            current_a: noise.corrupt_current(x[4] / kt),
        });
        if k % per_tick == 0 {
            let v: f64 = -(0..5).map(|i| gain[i] * x[i]).sum::<f64>();
            u[0] = v.clamp(-limit, limit);
            commands.push(VoltageStep {
                t_s: t,
                voltage_v: u[0],
                balancing: true,
            });
        }
        x = rk4_step(&model, &x, &u, dt);
        if !x.iter().all(|v| v.is_finite()) || x[0].abs() > 1.0 {
            return Err(IdentifyError::input(
                "gain",
                format!("does not balance the true bicycle: it fell at {t:.2} s"),
            ));
        }
    }
    Ok(Ride {
        name: format!("simulated {}", truth.name),
        samples,
        commands,
        imu_height_m: plan.imu_height_m,
        encoder_resolution_rad: TAU / f64::from(plan.counts_per_rev),
    })
}
