//! The contract's payloads as the log records them, and back.
//!
//! The log ([`standstill_log`]) has its own record types so that it does not depend on
//! the contract; these conversions are the one place where the two meet. Every field
//! crosses unchanged, so a sample read back from a log is bit-identical to the one the
//! loop saw (except `reserved`, which is always zero and not logged).

use standstill_log::{CommandRecord, SensorRecord};

use crate::contract::{MotorCommand, SensorSample};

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
}
