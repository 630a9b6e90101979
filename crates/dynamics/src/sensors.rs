//! What sensors fixed to the bicycle measure, for simulating a bike computer: an IMU
//! on the frame, an encoder on the pendulum, a current sense, and their noise.
//!
//! The frame rolls about the ground line, so a point of it at height `h` on its centre
//! plane moves on a circle: its specific force (acceleration minus gravity) in the body
//! frame (ISO 8855: `x` forward, `y` left, `z` up; roll positive with the top moving to
//! `-y`) is
//!
//! ```text
//! f_x = 0,  f_y = g sin(roll) - h roll_acc,  f_z = g cos(roll) - h roll_rate^2
//! ```
//!
//! and its angular rate is `(roll_rate, 0, 0)`. The pendulum swings in the frame's
//! plane and does not rotate the frame, so it reaches the IMU only through the roll
//! acceleration its reaction causes, which the model's `f` gives.

use std::f64::consts::TAU;

/// An IMU fixed to the frame on its centre plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameImu {
    /// Height above the ground line, m.
    pub height_m: f64,
    /// Gravity, m/s^2.
    pub gravity_m_s2: f64,
}

/// One IMU reading in the body frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ImuReading {
    /// Angular rate `[x, y, z]`, rad/s.
    pub gyro_rad_s: [f64; 3],
    /// Specific force `[x, y, z]`, m/s^2.
    pub accel_m_s2: [f64; 3],
}

impl FrameImu {
    /// The exact reading of the frame at `roll`, `roll_rate` and `roll_acc` (rad,
    /// rad/s, rad/s^2).
    pub fn reading(&self, roll: f64, roll_rate: f64, roll_acc: f64) -> ImuReading {
        let (h, g) = (self.height_m, self.gravity_m_s2);
        ImuReading {
            gyro_rad_s: [roll_rate, 0.0, 0.0],
            accel_m_s2: [
                0.0,
                g * roll.sin() - h * roll_acc,
                g * roll.cos() - h * roll_rate * roll_rate,
            ],
        }
    }
}

/// The count of an encoder with `counts_per_rev` counts a turn at `angle_rad` (the
/// nearest count: an ideal quadrature decoder).
pub fn encoder_count(angle_rad: f64, counts_per_rev: u32) -> i64 {
    (angle_rad / TAU * f64::from(counts_per_rev)).round() as i64
}

/// The noise figures of the sensors, per sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseFigures {
    /// Gyro white noise, standard deviation per sample, rad/s.
    pub gyro_std_rad_s: f64,
    /// Accelerometer white noise per sample, m/s^2.
    pub accel_std_m_s2: f64,
    /// The gyro bias's random walk, rad/s per sqrt(s).
    pub gyro_bias_walk_rad_s_rt_s: f64,
    /// The gyro bias at the start (on all three axes), rad/s.
    pub initial_gyro_bias_rad_s: f64,
    /// Current-sense white noise per sample, A.
    pub current_std_a: f64,
    /// Current-sense offset, A.
    pub current_offset_a: f64,
}

/// A reproducible source of sensor noise: the same seed gives the same noise.
#[derive(Debug, Clone)]
pub struct SensorNoise {
    figures: NoiseFigures,
    rng: SplitMix64,
    gyro_bias: [f64; 3],
}

impl SensorNoise {
    /// Noise of `figures`, drawn from `seed`.
    pub fn new(figures: NoiseFigures, seed: u64) -> Self {
        Self {
            figures,
            rng: SplitMix64(seed),
            gyro_bias: [figures.initial_gyro_bias_rad_s; 3],
        }
    }

    /// The gyro's bias now, rad/s.
    pub fn gyro_bias(&self) -> [f64; 3] {
        self.gyro_bias
    }

    /// Adds `delta` to the gyro's bias on every axis (a step, as after a knock).
    pub fn step_gyro_bias(&mut self, delta_rad_s: f64) {
        self.gyro_bias.iter_mut().for_each(|b| *b += delta_rad_s);
    }

    /// The reading as the IMU gives it, `elapsed_s` after the previous one: the bias
    /// walks by that long, then bias and white noise are added.
    pub fn corrupt_imu(&mut self, exact: &ImuReading, elapsed_s: f64) -> ImuReading {
        let walk = self.figures.gyro_bias_walk_rad_s_rt_s * elapsed_s.max(0.0).sqrt();
        let mut reading = *exact;
        for axis in 0..3 {
            self.gyro_bias[axis] += walk * self.rng.normal();
            reading.gyro_rad_s[axis] +=
                self.gyro_bias[axis] + self.figures.gyro_std_rad_s * self.rng.normal();
            reading.accel_m_s2[axis] += self.figures.accel_std_m_s2 * self.rng.normal();
        }
        reading
    }

    /// The current as the sense gives it.
    pub fn corrupt_current(&mut self, current_a: f64) -> f64 {
        current_a + self.figures.current_offset_a + self.figures.current_std_a * self.rng.normal()
    }

    /// A uniform draw in `[0, 1)`, for a sampling instant's jitter.
    pub fn uniform(&mut self) -> f64 {
        self.rng.uniform()
    }
}

/// SplitMix64 (Steele, Lea and Flood, 2014): small, fast and statistically sound for
/// simulation noise.
#[derive(Debug, Clone)]
struct SplitMix64(u64);

impl SplitMix64 {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)` with 53 random bits.
    fn uniform(&mut self) -> f64 {
        (self.next() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Standard normal, by Box-Muller (one of the pair).
    fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform(); // (0, 1]
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (TAU * u2).cos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn upright_at_rest_reads_gravity_up_and_a_tilt_reads_its_sine() {
        let imu = FrameImu {
            height_m: 0.5,
            gravity_m_s2: 9.81,
        };
        let r = imu.reading(0.0, 0.0, 0.0);
        assert_eq!(r.accel_m_s2, [0.0, 0.0, 9.81]);
        // Rolled right by 10 deg, at rest: gravity's component along body y is
        // +g sin(10 deg) (y points left, and the top has moved right).
        let roll = 10f64.to_radians();
        let r = imu.reading(roll, 0.0, 0.0);
        assert!((r.accel_m_s2[1] - 9.81 * roll.sin()).abs() < 1e-12);
        assert!((r.accel_m_s2[1].atan2(r.accel_m_s2[2]) - roll).abs() < 1e-12);
        // The magnitude is g whatever the tilt (a point at rest).
        let norm = (r.accel_m_s2[1].powi(2) + r.accel_m_s2[2].powi(2)).sqrt();
        assert!((norm - 9.81).abs() < 1e-12);
    }

    #[test]
    fn the_specific_force_is_the_second_derivative_of_the_point_minus_gravity() {
        // Oracle: differentiate the IMU point's world position twice numerically along
        // a roll trajectory, subtract gravity, rotate into the body frame.
        let imu = FrameImu {
            height_m: 0.7,
            gravity_m_s2: 9.81,
        };
        let roll = |t: f64| 0.3 * (2.0 * t).sin();
        let position = |t: f64| {
            let r = roll(t);
            (-imu.height_m * r.sin(), imu.height_m * r.cos())
        };
        let (t, dt) = (0.4, 1e-4);
        let (y0, z0) = position(t - dt);
        let (y1, z1) = position(t);
        let (y2, z2) = position(t + dt);
        let (ay, az) = (
            (y2 - 2.0 * y1 + y0) / (dt * dt),
            (z2 - 2.0 * z1 + z0) / (dt * dt),
        );
        let (fy, fz) = (ay, az + 9.81); // minus gravity (0, 0, -g)
        let r = roll(t);
        // World to body: body y is (cos r, sin r), body z is (-sin r, cos r) in (y, z).
        let body = (fy * r.cos() + fz * r.sin(), -fy * r.sin() + fz * r.cos());
        let rate = 0.6 * (2.0 * t).cos();
        let acc = -1.2 * (2.0 * t).sin();
        let reading = imu.reading(r, rate, acc);
        assert!(
            (reading.accel_m_s2[1] - body.0).abs() < 1e-5,
            "{reading:?} {body:?}"
        );
        assert!(
            (reading.accel_m_s2[2] - body.1).abs() < 1e-5,
            "{reading:?} {body:?}"
        );
    }

    #[test]
    fn the_encoder_rounds_to_the_nearest_count() {
        let cpr = 4096;
        let count = TAU / 4096.0;
        assert_eq!(encoder_count(0.0, cpr), 0);
        assert_eq!(encoder_count(0.49 * count, cpr), 0);
        assert_eq!(encoder_count(0.51 * count, cpr), 1);
        assert_eq!(encoder_count(-10.6 * count, cpr), -11);
    }

    #[test]
    fn the_noise_has_its_stated_moments_and_repeats_with_its_seed() {
        let figures = NoiseFigures {
            gyro_std_rad_s: 0.01,
            accel_std_m_s2: 0.02,
            gyro_bias_walk_rad_s_rt_s: 0.0,
            initial_gyro_bias_rad_s: 0.005,
            current_std_a: 0.1,
            current_offset_a: 0.0,
        };
        let mut noise = SensorNoise::new(figures, 7);
        let n = 20_000;
        let (mut sum, mut sum2) = (0.0, 0.0);
        for _ in 0..n {
            let r = noise.corrupt_imu(&ImuReading::default(), 0.001);
            sum += r.gyro_rad_s[0];
            sum2 += (r.gyro_rad_s[0] - 0.005).powi(2);
        }
        let mean = sum / n as f64;
        let std = (sum2 / n as f64).sqrt();
        // The mean is the bias within 4 standard errors; the spread within 3 %.
        assert!(
            (mean - 0.005).abs() < 4.0 * 0.01 / (n as f64).sqrt(),
            "{mean}"
        );
        assert!((std / 0.01 - 1.0).abs() < 0.03, "{std}");
        let mut again = SensorNoise::new(figures, 7);
        let mut first = SensorNoise::new(figures, 7);
        assert_eq!(
            again.corrupt_imu(&ImuReading::default(), 0.001),
            first.corrupt_imu(&ImuReading::default(), 0.001)
        );
    }

    #[test]
    fn the_bias_walks_with_the_square_root_of_time() {
        let figures = NoiseFigures {
            gyro_std_rad_s: 0.0,
            accel_std_m_s2: 0.0,
            gyro_bias_walk_rad_s_rt_s: 0.001,
            initial_gyro_bias_rad_s: 0.0,
            current_std_a: 0.0,
            current_offset_a: 0.0,
        };
        // Over 100 s in 1 ms steps, the bias of many independent runs spreads as
        // 0.001 * sqrt(100) = 0.01 rad/s.
        let runs = 400;
        let mut sum2 = 0.0;
        for seed in 0..runs {
            let mut noise = SensorNoise::new(figures, seed);
            for _ in 0..1000 {
                noise.corrupt_imu(&ImuReading::default(), 0.1);
            }
            sum2 += noise.gyro_bias()[0].powi(2);
        }
        let spread = (sum2 / runs as f64).sqrt();
        assert!((spread / 0.01 - 1.0).abs() < 0.15, "{spread}");
    }
}
