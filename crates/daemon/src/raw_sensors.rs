//! The simulated bike computer's sensors: from the plant's state (and its derivative,
//! for the frame's acceleration) to the [`RawSensorSample`] a real driver would
//! publish, with the `[sensors]` figures' noise (times `sim.noise_scale`), the gyro's
//! bias and its random walk, the encoder's quantization and the current sense's offset.
//! Used by the simulated driver in raw mode and by the offline closed loop.
//!
//! The IMU, the encoder and the current sense are mounted and wired as `[sim.plant]`
//! says ([`SensorMounting`]): the IMU's axes turned from the frame's, each axis's sign,
//! the encoder's direction and zero, the current sense's direction; with nothing given
//! they are the frame's and the model's exactly.
//!
//! The white noise of one sample is the density times `sqrt(sensor_rate_hz / 2)`: the
//! driver low-pass filters its IMU to its own Nyquist frequency (`sim.sensor_rate_hz`),
//! as the estimator's design assumes at `sensors.sample_rate_hz`
//! ([`standstill_controller::estimator_design::measurement_noise_std`]).

use nalgebra::{Matrix3, SVector, Vector3};
use standstill_controller::config::SensorsConfig;
use standstill_controller::contract::{RAW_CURRENT_MEASURED, RawSensorSample};
use standstill_controller::estimator_design::measurement_noise_std;
use standstill_dynamics::sensors::{
    FrameImu, ImuReading, NoiseFigures, SensorNoise, encoder_count,
};
use standstill_dynamics::{GRAVITY_M_S2, state};

use crate::config::DaemonConfig;
use crate::plant_config::PlantConfig;

/// How the simulated bike computer's sensors are mounted and wired.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorMounting {
    /// The IMU's axes are the frame's (no rotation, no sign flipped): readings pass
    /// untouched.
    level: bool,
    /// Frame to IMU axes, with each row's sign: the gyro's and the accelerometer's.
    gyro: Matrix3<f64>,
    accel: Matrix3<f64>,
    encoder_sign: f64,
    encoder_zero_rad: f64,
    /// The current sense's sign against the motor's own current (the motor's lead and
    /// the sense's direction together).
    current_sign: f64,
}

impl SensorMounting {
    /// The mounting `plant` describes.
    pub fn of(plant: &PlantConfig) -> Self {
        let rotation = plant.imu_rotation();
        let signed = |signs: [i8; 3]| {
            Matrix3::from_diagonal(&Vector3::from(signs.map(f64::from))) * rotation
        };
        Self {
            level: plant.imu_mounting_deg == [0.0; 3]
                && plant.gyro_signs == [1; 3]
                && plant.accel_signs == [1; 3],
            gyro: signed(plant.gyro_signs),
            accel: signed(plant.accel_signs),
            encoder_sign: f64::from(plant.encoder_sign),
            encoder_zero_rad: plant.encoder_zero_deg.to_radians(),
            current_sign: f64::from(plant.current_sign) * f64::from(plant.motor_sign),
        }
    }

    /// The frame's exact reading in the IMU's axes, as the driver reports them.
    fn imu(&self, frame: ImuReading) -> ImuReading {
        if self.level {
            return frame;
        }
        ImuReading {
            gyro_rad_s: (self.gyro * Vector3::from(frame.gyro_rad_s)).into(),
            accel_m_s2: (self.accel * Vector3::from(frame.accel_m_s2)).into(),
        }
    }
}

/// The sensors of the simulated bicycle.
#[derive(Debug, Clone)]
pub struct RawSensorSim {
    imu: FrameImu,
    mounting: SensorMounting,
    noise: SensorNoise,
    counts_per_rev: u32,
    current_measured: bool,
    torque_constant_nm_per_a: f64,
    seq: u64,
    last_imu_ns: Option<u64>,
}

/// The noise figures of `sensors` at `rate_hz`, scaled by `scale`, with the simulator's
/// initial bias and current offset.
pub fn noise_figures(config: &DaemonConfig, scale: f64) -> NoiseFigures {
    let sensors: &SensorsConfig = &config.config().sensors;
    let [gyro, accel, _, current] = measurement_noise_std(sensors, config.sim.sensor_rate_hz);
    NoiseFigures {
        gyro_std_rad_s: scale * gyro,
        accel_std_m_s2: scale * accel,
        gyro_bias_walk_rad_s_rt_s: scale * sensors.gyro_bias_walk_deg_s_rt_s.to_radians(),
        initial_gyro_bias_rad_s: config.sim.gyro_bias_deg_s.to_radians(),
        current_std_a: scale * current,
        current_offset_a: config.sim.current_offset_a,
    }
}

impl RawSensorSim {
    /// The sensors `config` describes (mounted as its `[sim.plant]` says), for a motor
    /// with `torque_constant_nm_per_a`.
    pub fn new(config: &DaemonConfig, torque_constant_nm_per_a: f64) -> Self {
        Self {
            imu: FrameImu {
                height_m: config.config().sensors.imu_height_m,
                gravity_m_s2: GRAVITY_M_S2,
            },
            mounting: SensorMounting::of(&config.sim.plant),
            noise: SensorNoise::new(
                noise_figures(config, config.sim.noise_scale),
                config.sim.seed,
            ),
            counts_per_rev: 4 * config.config().sensors.encoder_lines,
            current_measured: config.config().sensors.current_measured,
            torque_constant_nm_per_a,
            seq: 0,
            last_imu_ns: None,
        }
    }

    /// The noise source (to step the gyro's bias, or to read it as the truth).
    pub fn noise_mut(&mut self) -> &mut SensorNoise {
        &mut self.noise
    }

    /// The true gyro bias on the roll axis now, rad/s.
    pub fn gyro_bias_rad_s(&self) -> f64 {
        self.noise.gyro_bias()[0]
    }

    /// One sample of the plant at state `x` with derivative `x_dot`: the IMU sampled at
    /// `imu_stamp_ns`, the encoder and current read and the sample assembled at
    /// `stamp_ns`, with the driver's `status_flags`.
    pub fn measure(
        &mut self,
        x: &SVector<f64, 5>,
        x_dot: &SVector<f64, 5>,
        imu_stamp_ns: u64,
        stamp_ns: u64,
        status_flags: u32,
    ) -> RawSensorSample {
        let exact = self.mounting.imu(self.imu.reading(
            x[state::ROLL],
            x[state::ROLL_RATE],
            x_dot[state::ROLL_RATE],
        ));
        let elapsed_s = self
            .last_imu_ns
            .map_or(0.0, |last| imu_stamp_ns.saturating_sub(last) as f64 * 1e-9);
        self.last_imu_ns = Some(imu_stamp_ns);
        let reading = self.noise.corrupt_imu(&exact, elapsed_s);
        let (motor_current_a, raw_flags) = if self.current_measured {
            let current =
                self.mounting.current_sign * x[state::MOTOR_TORQUE] / self.torque_constant_nm_per_a;
            (self.noise.corrupt_current(current), RAW_CURRENT_MEASURED)
        } else {
            (0.0, 0)
        };
        self.seq += 1;
        RawSensorSample {
            seq: self.seq,
            stamp_ns,
            imu_stamp_ns,
            gyro_rad_s: reading.gyro_rad_s,
            accel_m_s2: reading.accel_m_s2,
            motor_current_a,
            encoder_count: encoder_count(
                self.mounting.encoder_sign * x[state::PENDULUM_ANGLE]
                    + self.mounting.encoder_zero_rad,
                self.counts_per_rev,
            ),
            encoder_counts_per_rev: self.counts_per_rev,
            status_flags,
            raw_flags,
            reserved: 0,
        }
    }
}
