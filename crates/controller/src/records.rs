//! The contract's payloads as the log records them, and back.
//!
//! The log ([`standstill_log`]) has its own record types so that it does not depend on
//! the contract; these conversions are the one place where the two meet. Every field
//! crosses unchanged, so a sample read back from a log is bit-identical to the one the
//! loop saw (except `reserved`, which is always zero and not logged).

use standstill_log::{CommandRecord, EstimateRecord, RawRecord, SensorRecord};

use crate::contract::{MotorCommand, RawSensorSample, SensorSample};
use crate::estimator::Estimate;

/// The sensor record of a sample.
pub fn sensor_record(s: &SensorSample) -> SensorRecord {
    SensorRecord {
        seq: s.seq,
        stamp_ns: s.stamp_ns,
        roll_rad: s.roll_rad,
        roll_rate_rad_s: s.roll_rate_rad_s,
        pendulum_angle_rad: s.pendulum_angle_rad,
        pendulum_rate_rad_s: s.pendulum_rate_rad_s,
        motor_current_a: s.motor_current_a,
        status_flags: s.status_flags,
    }
}

/// The sample a sensor record was made from.
pub fn sample_of_record(r: &SensorRecord) -> SensorSample {
    SensorSample {
        seq: r.seq,
        stamp_ns: r.stamp_ns,
        roll_rad: r.roll_rad,
        roll_rate_rad_s: r.roll_rate_rad_s,
        pendulum_angle_rad: r.pendulum_angle_rad,
        pendulum_rate_rad_s: r.pendulum_rate_rad_s,
        motor_current_a: r.motor_current_a,
        status_flags: r.status_flags,
        reserved: 0,
    }
}

/// The raw record of a raw sample.
pub fn raw_record(s: &RawSensorSample) -> RawRecord {
    RawRecord {
        seq: s.seq,
        stamp_ns: s.stamp_ns,
        imu_stamp_ns: s.imu_stamp_ns,
        gyro_rad_s: s.gyro_rad_s,
        accel_m_s2: s.accel_m_s2,
        motor_current_a: s.motor_current_a,
        encoder_count: s.encoder_count,
        encoder_counts_per_rev: s.encoder_counts_per_rev,
        status_flags: s.status_flags,
        raw_flags: s.raw_flags,
    }
}

/// The raw sample a raw record was made from.
pub fn raw_sample_of_record(r: &RawRecord) -> RawSensorSample {
    RawSensorSample {
        seq: r.seq,
        stamp_ns: r.stamp_ns,
        imu_stamp_ns: r.imu_stamp_ns,
        gyro_rad_s: r.gyro_rad_s,
        accel_m_s2: r.accel_m_s2,
        motor_current_a: r.motor_current_a,
        encoder_count: r.encoder_count,
        encoder_counts_per_rev: r.encoder_counts_per_rev,
        status_flags: r.status_flags,
        raw_flags: r.raw_flags,
        reserved: 0,
    }
}

/// The estimate record of tick `tick`.
pub fn estimate_record(tick: u64, e: &Estimate) -> EstimateRecord {
    EstimateRecord {
        tick,
        state: e.state,
        gyro_bias_rad_s: e.gyro_bias_rad_s,
        innovation: e.innovation,
        nis: e.nis,
        nis_average: e.nis_average,
        fault: e.fault.map_or(0, |f| f.code()),
        current_offset_a: e.current_offset_a,
        gyro_bias_std_rad_s: e.gyro_bias_std_rad_s(),
        current_offset_std_a: e.current_offset_std_a(),
        samples: e.samples,
        dropped_samples: e.dropped_samples,
        pushes: e.pushes,
        converged: e.converged,
    }
}

/// The command record of a command.
pub fn command_record(c: &MotorCommand) -> CommandRecord {
    CommandRecord {
        seq: c.seq,
        stamp_ns: c.stamp_ns,
        voltage_v: c.voltage_v,
        mode: c.mode,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sample_survives_its_record_bit_for_bit() {
        let s = SensorSample {
            seq: 7,
            stamp_ns: 123,
            roll_rad: -0.1,
            roll_rate_rad_s: f64::MIN_POSITIVE,
            pendulum_angle_rad: 1.0 / 3.0,
            pendulum_rate_rad_s: -0.0,
            motor_current_a: 1e300,
            status_flags: 5,
            reserved: 0,
        };
        let back = sample_of_record(&sensor_record(&s));
        assert_eq!(back, s);
        assert_eq!(back.pendulum_rate_rad_s.to_bits(), (-0.0f64).to_bits());
    }

    #[test]
    fn a_raw_sample_survives_its_record_and_fault_codes_round_trip() {
        let s = RawSensorSample {
            seq: 3,
            stamp_ns: 10,
            imu_stamp_ns: 9,
            gyro_rad_s: [0.1, -0.0, 1e-300],
            accel_m_s2: [0.0, 1.5, 9.8],
            motor_current_a: -0.25,
            encoder_count: -12_345,
            encoder_counts_per_rev: 4096,
            status_flags: 16,
            raw_flags: 1,
            reserved: 0,
        };
        assert_eq!(raw_sample_of_record(&raw_record(&s)), s);
        for fault in [
            crate::estimator::EstimatorFault::Diverged,
            crate::estimator::EstimatorFault::ImuStuck,
            crate::estimator::EstimatorFault::ImuSaturated,
            crate::estimator::EstimatorFault::NonFinite,
        ] {
            assert_eq!(
                crate::estimator::EstimatorFault::from_code(fault.code()),
                Some(fault)
            );
        }
        assert_eq!(crate::estimator::EstimatorFault::from_code(0), None);
    }
}
