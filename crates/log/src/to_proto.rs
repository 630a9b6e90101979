//! The log's records as their protobuf messages: one `From` per channel, used by the
//! writer and by anything else that sends the same messages (the daemon's live view),
//! so that a channel has one encoding wherever it goes.
//!
//! Every `double` is sent (`Some`), even when it is zero: see the .proto on why.

use crate::record::{
    CommandRecord, ControllerRecord, EstimateRecord, RawRecord, SensorRecord, TimingRecord,
};
use crate::schema::proto;

impl From<&SensorRecord> for proto::SensorSample {
    fn from(s: &SensorRecord) -> Self {
        proto::SensorSample {
            seq: s.seq,
            stamp_ns: s.stamp_ns,
            roll_rad: Some(s.roll_rad),
            roll_rate_rad_s: Some(s.roll_rate_rad_s),
            pendulum_angle_rad: Some(s.pendulum_angle_rad),
            pendulum_rate_rad_s: Some(s.pendulum_rate_rad_s),
            motor_current_a: Some(s.motor_current_a),
            status_flags: s.status_flags,
        }
    }
}

impl From<&CommandRecord> for proto::MotorCommand {
    fn from(c: &CommandRecord) -> Self {
        proto::MotorCommand {
            seq: c.seq,
            stamp_ns: c.stamp_ns,
            voltage_v: Some(c.voltage_v),
            mode: c.mode,
        }
    }
}

impl From<&ControllerRecord> for proto::ControllerState {
    fn from(k: &ControllerRecord) -> Self {
        let [roll, roll_rate, pendulum_angle, pendulum_rate, motor_torque] = k.state;
        proto::ControllerState {
            tick: k.tick,
            roll_rad: Some(roll),
            roll_rate_rad_s: Some(roll_rate),
            pendulum_angle_rad: Some(pendulum_angle),
            pendulum_rate_rad_s: Some(pendulum_rate),
            motor_torque_n_m: Some(motor_torque),
            voltage_unsaturated_v: Some(k.voltage_unsaturated_v),
            mode: k.mode,
            sample_age_ticks: k.sample_age_ticks,
            request: k.request,
            request_result: k.request_result,
            seq_regressions: k.seq_regressions,
            law: k.law,
            proposal: k.proposal,
            proposed_voltage_v: Some(k.proposed_voltage_v),
        }
    }
}

impl From<&TimingRecord> for proto::Timing {
    fn from(t: &TimingRecord) -> Self {
        proto::Timing {
            tick: t.tick,
            deadline_ns: t.deadline_ns,
            wake_latency_ns: t.wake_latency_ns,
            compute_ns: t.compute_ns,
            missed_ticks: t.missed_ticks,
            dropped_records: t.dropped_records,
            ipc_ns: t.ipc_ns,
            controller_ns: t.controller_ns,
            sample_age_ns: t.sample_age_ns,
            mpc_ns: t.mpc_ns,
            command_latency_ns: t.command_latency_ns,
        }
    }
}

impl From<&RawRecord> for proto::RawSensorSample {
    fn from(r: &RawRecord) -> Self {
        proto::RawSensorSample {
            seq: r.seq,
            stamp_ns: r.stamp_ns,
            imu_stamp_ns: r.imu_stamp_ns,
            gyro_x_rad_s: Some(r.gyro_rad_s[0]),
            gyro_y_rad_s: Some(r.gyro_rad_s[1]),
            gyro_z_rad_s: Some(r.gyro_rad_s[2]),
            accel_x_m_s2: Some(r.accel_m_s2[0]),
            accel_y_m_s2: Some(r.accel_m_s2[1]),
            accel_z_m_s2: Some(r.accel_m_s2[2]),
            motor_current_a: Some(r.motor_current_a),
            encoder_count: r.encoder_count,
            encoder_counts_per_rev: r.encoder_counts_per_rev,
            status_flags: r.status_flags,
            raw_flags: r.raw_flags,
        }
    }
}

impl From<&EstimateRecord> for proto::Estimate {
    fn from(e: &EstimateRecord) -> Self {
        let [roll, roll_rate, pendulum_angle, pendulum_rate, motor_torque] = e.state;
        let [gyro, accel, encoder, current] = e.innovation;
        proto::Estimate {
            tick: e.tick,
            roll_rad: Some(roll),
            roll_rate_rad_s: Some(roll_rate),
            pendulum_angle_rad: Some(pendulum_angle),
            pendulum_rate_rad_s: Some(pendulum_rate),
            motor_torque_n_m: Some(motor_torque),
            gyro_bias_rad_s: Some(e.gyro_bias_rad_s),
            innovation_gyro: Some(gyro),
            innovation_accel: Some(accel),
            innovation_encoder: Some(encoder),
            innovation_current: Some(current),
            nis: Some(e.nis),
            nis_average: Some(e.nis_average),
            fault: e.fault,
            current_offset_a: Some(e.current_offset_a),
            gyro_bias_std_rad_s: Some(e.gyro_bias_std_rad_s),
            current_offset_std_a: Some(e.current_offset_std_a),
            samples: e.samples,
            dropped_samples: e.dropped_samples,
            pushes: e.pushes,
            converged: u32::from(e.converged),
        }
    }
}
