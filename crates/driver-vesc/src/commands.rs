//! The VESC commands this driver sends and the one reply it reads, by the firmware's
//! command ids: `COMM_GET_VALUES` (4) and its reply, `COMM_SET_DUTY` (5). Every number
//! on the wire is big-endian, a fixed-point integer with the scale named at each field.

/// `COMM_GET_VALUES`: ask for the telemetry.
pub const COMM_GET_VALUES: u8 = 4;
/// `COMM_SET_DUTY`: set the duty cycle (int32, duty x 100 000).
pub const COMM_SET_DUTY: u8 = 5;

/// The largest duty cycle this driver asks for (the firmware's own limit is 0.95).
pub const MAX_DUTY: f64 = 0.95;

/// The payload of a telemetry request.
pub fn get_values() -> Vec<u8> {
    vec![COMM_GET_VALUES]
}

/// The payload setting the duty cycle to `duty` (clamped to +-[`MAX_DUTY`]; a
/// non-finite duty is zero).
pub fn set_duty(duty: f64) -> Vec<u8> {
    let duty = if duty.is_finite() {
        duty.clamp(-MAX_DUTY, MAX_DUTY)
    } else {
        0.0
    };
    let mut payload = vec![COMM_SET_DUTY];
    payload.extend_from_slice(&((duty * 100_000.0).round() as i32).to_be_bytes());
    payload
}

/// The duty cycle a `COMM_SET_DUTY` payload asks for, if it is one.
pub fn parse_set_duty(payload: &[u8]) -> Option<f64> {
    match payload {
        [COMM_SET_DUTY, a, b, c, d] => {
            Some(f64::from(i32::from_be_bytes([*a, *b, *c, *d])) / 100_000.0)
        }
        _ => None,
    }
}

/// The telemetry of a `COMM_GET_VALUES` reply, the fields this driver reads and the
/// ones before them (the firmware appends more after `fault_code`; they are ignored).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Values {
    /// The power stage's temperature, deg C (int16, x 10).
    pub temp_fet_c: f64,
    /// The motor's temperature, deg C (int16, x 10).
    pub temp_motor_c: f64,
    /// The motor current, A (int32, x 100), signed with the torque.
    pub motor_current_a: f64,
    /// The supply current, A (int32, x 100).
    pub input_current_a: f64,
    /// The d-axis current, A (int32, x 100).
    pub id_a: f64,
    /// The q-axis current, A (int32, x 100).
    pub iq_a: f64,
    /// The duty cycle now (int16, x 1000).
    pub duty: f64,
    /// The electrical speed, rpm (int32).
    pub erpm: f64,
    /// The supply voltage, V (int16, x 10).
    pub input_voltage_v: f64,
    /// The tachometer: signed steps of the motor's commutation (6 per electrical turn)
    /// since it started (int32).
    pub tachometer: i32,
    /// The firmware's fault code (0 = none).
    pub fault_code: u8,
}

/// Bytes of a reply up to and including `fault_code`, with its command id.
pub const VALUES_LENGTH: usize = 1 + 2 + 2 + 4 * 4 + 2 + 4 + 2 + 4 * 4 + 4 + 4 + 1;

impl Values {
    /// The telemetry in a `COMM_GET_VALUES` reply; `None` for another payload or one
    /// too short.
    pub fn parse(payload: &[u8]) -> Option<Self> {
        if payload.len() < VALUES_LENGTH || payload[0] != COMM_GET_VALUES {
            return None;
        }
        let mut at = 1;
        let mut i16_of = |scale: f64| {
            let v = i16::from_be_bytes([payload[at], payload[at + 1]]);
            at += 2;
            f64::from(v) / scale
        };
        let temp_fet_c = i16_of(10.0);
        let temp_motor_c = i16_of(10.0);
        let i32_at = |at: &mut usize| {
            let v = i32::from_be_bytes([
                payload[*at],
                payload[*at + 1],
                payload[*at + 2],
                payload[*at + 3],
            ]);
            *at += 4;
            v
        };
        let motor_current_a = f64::from(i32_at(&mut at)) / 100.0;
        let input_current_a = f64::from(i32_at(&mut at)) / 100.0;
        let id_a = f64::from(i32_at(&mut at)) / 100.0;
        let iq_a = f64::from(i32_at(&mut at)) / 100.0;
        let duty = f64::from(i16::from_be_bytes([payload[at], payload[at + 1]])) / 1000.0;
        at += 2;
        let erpm = f64::from(i32_at(&mut at));
        let input_voltage_v = f64::from(i16::from_be_bytes([payload[at], payload[at + 1]])) / 10.0;
        at += 2;
        // Amp-hours and watt-hours, drawn and charged: not used.
        at += 16;
        let tachometer = i32_at(&mut at);
        let _tachometer_abs = i32_at(&mut at);
        let fault_code = payload[at];
        Some(Self {
            temp_fet_c,
            temp_motor_c,
            motor_current_a,
            input_current_a,
            id_a,
            iq_a,
            duty,
            erpm,
            input_voltage_v,
            tachometer,
            fault_code,
        })
    }

    /// The reply a VESC would send with these values (the energy counters zero, the
    /// absolute tachometer the tachometer's magnitude): for a simulated VESC.
    pub fn encode(&self) -> Vec<u8> {
        let mut p = vec![COMM_GET_VALUES];
        let i16_of = |v: f64| ((v).round() as i16).to_be_bytes();
        let i32_of = |v: f64| ((v).round() as i32).to_be_bytes();
        p.extend_from_slice(&i16_of(self.temp_fet_c * 10.0));
        p.extend_from_slice(&i16_of(self.temp_motor_c * 10.0));
        p.extend_from_slice(&i32_of(self.motor_current_a * 100.0));
        p.extend_from_slice(&i32_of(self.input_current_a * 100.0));
        p.extend_from_slice(&i32_of(self.id_a * 100.0));
        p.extend_from_slice(&i32_of(self.iq_a * 100.0));
        p.extend_from_slice(&i16_of(self.duty * 1000.0));
        p.extend_from_slice(&i32_of(self.erpm));
        p.extend_from_slice(&i16_of(self.input_voltage_v * 10.0));
        p.extend_from_slice(&[0; 16]);
        p.extend_from_slice(&self.tachometer.to_be_bytes());
        p.extend_from_slice(&self.tachometer.unsigned_abs().to_be_bytes());
        p.push(self.fault_code);
        p
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_reply_laid_out_by_hand_parses_field_by_field() {
        let mut p = vec![4u8];
        p.extend_from_slice(&352i16.to_be_bytes()); // 35.2 C
        p.extend_from_slice(&(-15i16).to_be_bytes()); // -1.5 C
        p.extend_from_slice(&(-1234i32).to_be_bytes()); // -12.34 A
        p.extend_from_slice(&250i32.to_be_bytes()); // 2.5 A
        p.extend_from_slice(&1i32.to_be_bytes());
        p.extend_from_slice(&(-2i32).to_be_bytes());
        p.extend_from_slice(&(-500i16).to_be_bytes()); // duty -0.5
        p.extend_from_slice(&(-4200i32).to_be_bytes()); // erpm
        p.extend_from_slice(&241i16.to_be_bytes()); // 24.1 V
        p.extend_from_slice(&[9; 16]); // energy counters
        p.extend_from_slice(&(-77i32).to_be_bytes()); // tachometer
        p.extend_from_slice(&77i32.to_be_bytes());
        p.push(3); // a fault code
        p.extend_from_slice(&[1, 2, 3]); // newer firmware's further fields
        let v = Values::parse(&p).expect("a reply");
        assert_eq!(v.temp_fet_c, 35.2);
        assert_eq!(v.temp_motor_c, -1.5);
        assert_eq!(v.motor_current_a, -12.34);
        assert_eq!(v.input_current_a, 2.5);
        assert_eq!(v.duty, -0.5);
        assert_eq!(v.erpm, -4200.0);
        assert_eq!(v.input_voltage_v, 24.1);
        assert_eq!(v.tachometer, -77);
        assert_eq!(v.fault_code, 3);
        assert!(
            Values::parse(&p[..VALUES_LENGTH - 1]).is_none(),
            "too short"
        );
        assert_eq!(
            Values::parse(&v.encode()),
            Some(v),
            "what encode writes parses back"
        );
    }

    #[test]
    fn the_duty_is_fixed_point_and_clamped() {
        assert_eq!(set_duty(0.5), vec![5, 0x00, 0x00, 0xC3, 0x50]); // 50 000
        assert_eq!(parse_set_duty(&set_duty(-0.123_45)), Some(-0.123_45));
        assert_eq!(parse_set_duty(&set_duty(3.0)), Some(MAX_DUTY));
        assert_eq!(parse_set_duty(&set_duty(f64::NAN)), Some(0.0));
        assert_eq!(parse_set_duty(&get_values()), None);
    }
}
