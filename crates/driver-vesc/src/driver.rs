//! The driver's loop: each period, the voltage the daemon's newest command allows (the
//! driver kit's obligations) goes to the VESC as a duty cycle of its supply voltage,
//! the VESC's telemetry and the IMU are read, and one raw sample is published.

use standstill_driver::contract::{
    RAW_CURRENT_MEASURED, RawSensorSample, STATUS_MOTOR_FAULT, STATUS_SENSOR_FAULT,
};
use standstill_driver::{DriverLink, DriverSettings, SampleKind, monotonic_ns};

use crate::VescError;
use crate::commands::{self, COMM_GET_VALUES, Values};
use crate::config::VescConfig;
use crate::imu::IioImu;
use crate::serial::SerialLine;

/// Below this supply voltage the VESC's duty cannot be computed: the motor gets none.
const MIN_SUPPLY_V: f64 = 1.0;

/// The running driver.
pub struct VescDriver {
    config: VescConfig,
    link: DriverLink,
    line: SerialLine,
    imu: IioImu,
    /// The newest supply voltage the VESC reported, V.
    supply_v: Option<f64>,
    /// Telemetry requests that got no reply.
    missed_replies: u64,
}

/// What one period did, for the driver's events.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Period {
    /// The voltage the kit allowed, V.
    pub voltage_v: f64,
    /// The duty cycle sent.
    pub duty: f64,
    /// The kit's events in this period.
    pub events: standstill_driver::CommandEvents,
    /// The VESC did not reply in time.
    pub missed_reply: bool,
    /// The VESC's fault code (0 = none).
    pub fault_code: u8,
    /// The IMU could not be read.
    pub imu_failed: bool,
}

impl VescDriver {
    /// Opens the link (raw samples only: the daemon estimates the state), the serial
    /// line and the IMU.
    ///
    /// # Errors
    /// [`VescError::Driver`] (the link), [`VescError::Config`] when the daemon's
    /// `sensors.mode` is not `raw`, [`VescError::Serial`], [`VescError::Imu`].
    pub fn open(config: VescConfig) -> Result<Self, VescError> {
        let mut settings = DriverSettings::load(&config.daemon_config, config.voltage_limit_v)?;
        if settings.samples != SampleKind::Raw {
            return Err(VescError::Config {
                path: config.daemon_config.clone(),
                key: "sensors.mode".into(),
                problem: "must be \"raw\": this driver measures, the daemon estimates".into(),
            });
        }
        settings.node_name = "standstill-vesc".into();
        let line = SerialLine::open(&config.serial_port, config.baud)?;
        let imu = IioImu::open(&config.iio_device, config.imu_axis_signs)?;
        let link = DriverLink::open(&settings)?;
        Ok(Self {
            config,
            link,
            line,
            imu,
            supply_v: None,
            missed_replies: 0,
        })
    }

    /// The link, for its runtime report.
    pub fn link(&self) -> &DriverLink {
        &self.link
    }

    /// Telemetry requests that got no reply so far.
    pub fn missed_replies(&self) -> u64 {
        self.missed_replies
    }

    /// The duty cycle for `voltage_v` on the reported supply (zero while none is
    /// known), with the motor's sign.
    fn duty_of(&self, voltage_v: f64) -> f64 {
        match self.supply_v {
            Some(supply_v) if supply_v >= MIN_SUPPLY_V => {
                self.config.motor_sign * voltage_v / supply_v
            }
            _ => 0.0,
        }
    }

    /// One period at `now_ns`: the command, the duty, the telemetry, the IMU, the
    /// sample.
    ///
    /// # Errors
    /// [`VescError::Serial`] when the line fails (not when the VESC is silent, which
    /// is a motor fault in the sample).
    pub fn period(&mut self, now_ns: u64) -> Result<Period, VescError> {
        let poll = self.link.poll(now_ns);
        let duty = self.duty_of(poll.voltage_v);
        self.line.send(&commands::set_duty(duty))?;
        let asked_ns = monotonic_ns();
        self.line.send(&commands::get_values())?;
        let reply = self
            .line
            .receive(COMM_GET_VALUES, self.config.reply_timeout_ms)?;
        let answered_ns = monotonic_ns();
        let values = reply.as_deref().and_then(Values::parse);
        let imu_ns = monotonic_ns();
        let imu = self.imu.read();
        let mut period = Period {
            voltage_v: poll.voltage_v,
            duty,
            events: poll.events,
            missed_reply: values.is_none(),
            fault_code: values.map_or(0, |v| v.fault_code),
            imu_failed: imu.is_err(),
        };
        let switch = std::fs::read(&self.config.arm_switch_file)
            .is_ok_and(|bytes| bytes.first() == Some(&b'1'));
        self.link.set_arm_switch(switch);
        self.link.set_flag(
            STATUS_MOTOR_FAULT,
            period.missed_reply || period.fault_code != 0,
        );
        self.link.set_flag(STATUS_SENSOR_FAULT, period.imu_failed);
        let Some(values) = values else {
            // Nothing to publish without the encoder: the daemon sees the samples stop
            // (a stale sample) and goes safe; the motor keeps its obligations.
            self.missed_replies += 1;
            period.missed_reply = true;
            return Ok(period);
        };
        self.supply_v = Some(values.input_voltage_v);
        let reading = imu.unwrap_or(crate::imu::ImuReading {
            gyro_rad_s: [f64::NAN; 3],
            accel_m_s2: [f64::NAN; 3],
        });
        let sample = RawSensorSample {
            // The encoder and the current as of halfway through the request.
            stamp_ns: asked_ns + (answered_ns - asked_ns) / 2,
            imu_stamp_ns: imu_ns,
            gyro_rad_s: reading.gyro_rad_s,
            accel_m_s2: reading.accel_m_s2,
            motor_current_a: self.config.motor_sign * values.motor_current_a,
            encoder_count: (self.config.encoder_sign
                * (i64::from(values.tachometer) - self.config.encoder_zero_counts) as f64)
                as i64,
            encoder_counts_per_rev: self.config.counts_per_rev,
            raw_flags: RAW_CURRENT_MEASURED,
            ..RawSensorSample::default()
        };
        // A failed send (no daemon yet) is not the driver's failure.
        let _ = self.link.publish_raw(sample);
        Ok(period)
    }

    /// The period, s.
    pub fn period_s(&self) -> f64 {
        1.0 / self.config.rate_hz
    }

    /// Zeroes the motor (a duty of zero), as at a stop.
    ///
    /// # Errors
    /// [`VescError::Serial`].
    pub fn stop_motor(&mut self) -> Result<(), VescError> {
        self.line.send(&commands::set_duty(0.0))
    }
}
