//! The simulated sensors from the plant to a sample, once for the simulated driver and
//! the offline closed loop: the plant's recent states for the sensors' delay
//! (`sim.sensor_delay_ms`, in whole integration steps), the sample's stamps, the IMU's
//! jittered instant (`sim.sensor_jitter_us`), the measurement itself (the exact state,
//! or with `sensors.mode = "raw"` what [`RawSensorSim`] makes of it), and the sensor
//! faults the two inject.
//!
//! The owner integrates the plant and [`record`](SensorChain::record)s every step; a
//! sample ([`measure`](SensorChain::measure)) sees the plant as it was the delay ago,
//! stamped with that time, in both modes.

use std::collections::VecDeque;

use nalgebra::SVector;
use standstill_controller::Measurement;
use standstill_controller::config::SensorMode;
use standstill_controller::contract::{RawSensorSample, SensorSample};
use standstill_controller::estimator::RawBatch;
use standstill_dynamics::sensors::SensorNoise;
use standstill_dynamics::state;

use crate::config::DaemonConfig;
use crate::raw_sensors::RawSensorSim;

/// The plant's state and its derivative at one integration step.
type PlantPoint = (SVector<f64, 5>, SVector<f64, 5>);

/// Sensor faults in effect for one sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SensorFaults {
    /// The roll rate (the gyro's roll axis in raw mode) reads NaN.
    pub nan_roll_rate: bool,
    /// The readings repeat those of the first frozen sample bit for bit: in raw mode
    /// the IMU's (a stuck IMU; the encoder and the current stay live), in ideal mode
    /// every value.
    pub frozen: bool,
    /// Raw mode: the gyro's roll axis reads its full-scale range.
    pub gyro_saturated: bool,
}

/// One sample, of the configured mode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SimSample {
    /// The exact state (`sensors.mode = "ideal"`).
    State(SensorSample),
    /// Raw measurements (`sensors.mode = "raw"`).
    Raw(RawSensorSample),
}

/// The samples published between two ticks, as the controller is given them: the
/// newest state sample, or every raw sample.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PublishedSamples {
    state: Option<SensorSample>,
    raw: RawBatch,
}

impl PublishedSamples {
    /// Adds a published sample.
    pub fn push(&mut self, sample: SimSample) {
        match sample {
            SimSample::State(state) => self.state = Some(state),
            SimSample::Raw(raw) => self.raw.push(raw),
        }
    }

    /// What the controller is given for the tick, emptying the collection.
    pub fn take(&mut self) -> Measurement {
        let taken = std::mem::take(self);
        match (taken.state, taken.raw.is_empty()) {
            (Some(state), _) => Measurement::State(state),
            (None, false) => Measurement::Raw(taken.raw),
            (None, true) => Measurement::Nothing,
        }
    }
}

/// The simulated sensor chain (see the module docs).
#[derive(Debug, Clone)]
pub struct SensorChain {
    mode: SensorMode,
    raw: RawSensorSim,
    torque_constant_nm_per_a: f64,
    gyro_range_rad_s: f64,
    delay_steps: usize,
    delay_ns: u64,
    jitter_ns: f64,
    /// The plant at the last `delay_steps + 1` steps, newest last.
    history: VecDeque<PlantPoint>,
    seq: u64,
    frozen_raw: Option<RawSensorSample>,
    frozen_state: Option<[f64; 5]>,
}

impl SensorChain {
    /// The sensors of `config` in `mode`, for a plant integrated at `step_s` with a
    /// motor of `torque_constant_nm_per_a`, starting upright and at rest.
    pub fn new(
        config: &DaemonConfig,
        mode: SensorMode,
        step_s: f64,
        torque_constant_nm_per_a: f64,
    ) -> Self {
        let delay_steps = (config.sim.sensor_delay_ms * 1e-3 / step_s).round() as usize;
        Self {
            mode,
            raw: RawSensorSim::new(config, torque_constant_nm_per_a),
            torque_constant_nm_per_a,
            gyro_range_rad_s: config.config().sensors.gyro_range_deg_s.to_radians(),
            delay_steps,
            delay_ns: (config.sim.sensor_delay_ms * 1e6).round() as u64,
            jitter_ns: config.sim.sensor_jitter_us * 1e3,
            history: VecDeque::from([(SVector::zeros(), SVector::zeros())]),
            seq: 0,
            frozen_raw: None,
            frozen_state: None,
        }
    }

    /// Records the plant after one integration step: its state and derivative.
    pub fn record(&mut self, x: SVector<f64, 5>, x_dot: SVector<f64, 5>) {
        self.history.push_back((x, x_dot));
        while self.history.len() > self.delay_steps + 1 {
            self.history.pop_front();
        }
    }

    /// Replaces the newest record (a push changes the state between two steps).
    pub fn overwrite_newest(&mut self, x: SVector<f64, 5>, x_dot: SVector<f64, 5>) {
        if let Some(newest) = self.history.back_mut() {
            *newest = (x, x_dot);
        }
    }

    /// The sample assembled at `now_ns` with the driver's `status_flags`: the plant as
    /// it was the sensors' delay ago, stamped with that time (the IMU a jittered
    /// instant before it), with `faults` applied.
    pub fn measure(&mut self, now_ns: u64, status_flags: u32, faults: SensorFaults) -> SimSample {
        let (x, x_dot) = self.history.front().copied().unwrap_or_default();
        let stamp_ns = now_ns.saturating_sub(self.delay_ns);
        match self.mode {
            SensorMode::Raw => {
                let jitter_ns = (self.jitter_ns * self.raw.noise_mut().uniform()) as u64;
                let imu_stamp_ns = stamp_ns.saturating_sub(jitter_ns);
                let mut raw = self
                    .raw
                    .measure(&x, &x_dot, imu_stamp_ns, stamp_ns, status_flags);
                if faults.frozen {
                    let held = *self.frozen_raw.get_or_insert(raw);
                    raw.gyro_rad_s = held.gyro_rad_s;
                    raw.accel_m_s2 = held.accel_m_s2;
                } else {
                    self.frozen_raw = None;
                }
                if faults.gyro_saturated {
                    raw.gyro_rad_s[0] = self.gyro_range_rad_s;
                }
                if faults.nan_roll_rate {
                    raw.gyro_rad_s[0] = f64::NAN;
                }
                SimSample::Raw(raw)
            }
            SensorMode::Ideal => {
                let exact = [
                    x[state::ROLL],
                    x[state::ROLL_RATE],
                    x[state::PENDULUM_ANGLE],
                    x[state::PENDULUM_RATE],
                    x[state::MOTOR_TORQUE] / self.torque_constant_nm_per_a,
                ];
                let values = if faults.frozen {
                    *self.frozen_state.get_or_insert(exact)
                } else {
                    self.frozen_state = None;
                    exact
                };
                self.seq += 1;
                SimSample::State(SensorSample {
                    seq: self.seq,
                    stamp_ns,
                    roll_rad: values[0],
                    roll_rate_rad_s: if faults.nan_roll_rate {
                        f64::NAN
                    } else {
                        values[1]
                    },
                    pendulum_angle_rad: values[2],
                    pendulum_rate_rad_s: values[3],
                    motor_current_a: values[4],
                    status_flags,
                    reserved: 0,
                })
            }
        }
    }

    /// The raw sensors' noise source (to step the gyro's bias).
    pub fn noise_mut(&mut self) -> &mut SensorNoise {
        self.raw.noise_mut()
    }

    /// The true gyro bias on the roll axis now, rad/s (0 in ideal mode).
    pub fn gyro_bias_rad_s(&self) -> f64 {
        match self.mode {
            SensorMode::Raw => self.raw.gyro_bias_rad_s(),
            SensorMode::Ideal => 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use standstill_controller::config::SensorsConfig;

    fn chain(mode: SensorMode) -> SensorChain {
        let mut config = DaemonConfig::from_toml_str("", "test.toml").expect("the default");
        config.sim.sensor_delay_ms = 2.0;
        SensorChain::new(&config, mode, 1e-3, 5.5)
    }

    fn plant(roll: f64) -> SVector<f64, 5> {
        SVector::from([roll, 0.5, 0.0, 0.0, 1.1])
    }

    /// A sample sees the plant two steps (the 2 ms delay at 1 ms) before the newest,
    /// stamped 2 ms before its assembly.
    #[test]
    fn a_sample_sees_the_plant_a_delay_ago() {
        let mut chain = chain(SensorMode::Ideal);
        for i in 1..=5 {
            chain.record(plant(0.01 * f64::from(i)), SVector::zeros());
        }
        let SimSample::State(sample) = chain.measure(10_000_000, 0, SensorFaults::default()) else {
            panic!("an ideal sample");
        };
        assert_eq!(sample.roll_rad, 0.03);
        assert_eq!(sample.stamp_ns, 8_000_000);
        assert_eq!(sample.motor_current_a, 1.1 / 5.5);
        assert_eq!(sample.seq, 1);
    }

    /// Frozen repeats the first frozen sample's values bit for bit, and ends with the
    /// fault; NaN and saturation set the roll axis.
    #[test]
    fn faults_act_on_the_documented_values() {
        let mut chain = chain(SensorMode::Raw);
        let frozen = SensorFaults {
            frozen: true,
            ..SensorFaults::default()
        };
        chain.record(plant(0.01), SVector::zeros());
        let SimSample::Raw(first) = chain.measure(1_000_000, 0, frozen) else {
            panic!("a raw sample");
        };
        chain.record(plant(0.2), SVector::zeros());
        chain.record(plant(0.3), SVector::zeros());
        let SimSample::Raw(second) = chain.measure(2_000_000, 0, frozen) else {
            panic!("a raw sample");
        };
        assert_eq!(
            first.gyro_rad_s.map(f64::to_bits),
            second.gyro_rad_s.map(f64::to_bits)
        );
        assert_eq!(
            first.accel_m_s2.map(f64::to_bits),
            second.accel_m_s2.map(f64::to_bits)
        );
        assert!(second.seq > first.seq);
        let SimSample::Raw(live) = chain.measure(3_000_000, 0, SensorFaults::default()) else {
            panic!("a raw sample");
        };
        assert_ne!(live.accel_m_s2, first.accel_m_s2);
        let faults = SensorFaults {
            gyro_saturated: true,
            ..SensorFaults::default()
        };
        let SimSample::Raw(saturated) = chain.measure(4_000_000, 0, faults) else {
            panic!("a raw sample");
        };
        assert_eq!(
            saturated.gyro_rad_s[0],
            SensorsConfig::default().gyro_range_deg_s.to_radians()
        );
        let faults = SensorFaults {
            nan_roll_rate: true,
            ..SensorFaults::default()
        };
        let SimSample::Raw(nan) = chain.measure(5_000_000, 0, faults) else {
            panic!("a raw sample");
        };
        assert!(nan.gyro_rad_s[0].is_nan());
    }
}
