/*
 * standstill_ipc.h - the shared-memory contract between standstilld and a motor driver.
 *
 * Mirrors crates/contract/src/lib.rs (the payloads) and crates/driver/src/transport.rs
 * (the services) (the reference; a test compiles this header and compares every size
 * and offset with the Rust layout). Open the iceoryx2 (0.10)
 * publish-subscribe services "<prefix>/sensor" (payload StandstillSensorSample, type
 * name STANDSTILL_SENSOR_SAMPLE_TYPE_NAME; the driver publishes) and "<prefix>/command"
 * (payload StandstillMotorCommand, type name STANDSTILL_MOTOR_COMMAND_TYPE_NAME; the
 * driver subscribes); a driver that gives raw measurements for the daemon's estimator
 * publishes "<prefix>/raw" (StandstillRawSensorSample,
 * STANDSTILL_RAW_SENSOR_SAMPLE_TYPE_NAME) instead of "<prefix>/sensor". All with safe overflow, no history and a subscriber buffer of
 * STANDSTILL_SUBSCRIBER_BUFFER_SIZE, and at most one publisher each: one driver and one
 * daemon per bike (a second of either fails to create its publisher). The default
 * prefix is "standstill". Create the iceoryx2 node with the root path
 * "<runtime_dir>/iceoryx2/" (iceoryx2's config global.root-path; "/run/standstill" is
 * the shipped runtime_dir), as the daemon's user and in the units' private /dev/shm
 * (docs/daemon/contract.md, "Where the services live"): the daemon opens no other root.
 *
 * Frame (ISO 8855): x forward along the rear-wheel ground line, y left, z up.
 *   roll            rotation of the frame about +x (right-handed): positive = top of the
 *                   bicycle moves right. Zero = upright.
 *   pendulum angle  angle of the arm about its hinge relative to the bicycle frame (not
 *                   to gravity), zero at the centre position, positive in the direction
 *                   a positive motor torque drives it.
 *   motor current   armature current; positive current = positive torque k_t * i.
 *   voltage         armature voltage; positive voltage drives positive current.
 * Timestamps are CLOCK_MONOTONIC in nanoseconds. Sequence numbers start at 1 (0 means
 * "no sample") and advance by one per measured sample.
 */
#ifndef STANDSTILL_IPC_H
#define STANDSTILL_IPC_H

#include <stdint.h>

#define STANDSTILL_SENSOR_SAMPLE_TYPE_NAME "standstill.SensorSample.v1"
#define STANDSTILL_RAW_SENSOR_SAMPLE_TYPE_NAME "standstill.RawSensorSample.v1"
#define STANDSTILL_MOTOR_COMMAND_TYPE_NAME "standstill.MotorCommand.v2"
#define STANDSTILL_SENSOR_SERVICE_SUFFIX "/sensor"
#define STANDSTILL_RAW_SERVICE_SUFFIX "/raw"
#define STANDSTILL_COMMAND_SERVICE_SUFFIX "/command"
#define STANDSTILL_SUBSCRIBER_BUFFER_SIZE 32 /* the daemon takes every raw sample since its last tick */

/* SensorSample.status_flags */
#define STANDSTILL_STATUS_SENSOR_FAULT (1u << 0)    /* values unusable */
#define STANDSTILL_STATUS_MOTOR_FAULT (1u << 1)     /* power stage fault */
#define STANDSTILL_STATUS_SIMULATED (1u << 2)       /* from `standstilld sim` */
#define STANDSTILL_STATUS_DEAD_MAN_ACTIVE (1u << 3) /* driver zeroed the motor: no command */
#define STANDSTILL_STATUS_ARM_SWITCH      (1u << 4) /* the bicycle's arming switch is closed */

/* RawSensorSample.raw_flags */
#define STANDSTILL_RAW_CURRENT_MEASURED (1u << 0) /* motor_current_a is valid */

/* MotorCommand.mode */
#define STANDSTILL_COMMAND_MODE_OFF 0u     /* zero volts whatever voltage_v says */
#define STANDSTILL_COMMAND_MODE_VOLTAGE 1u /* apply voltage_v */

/* One measurement from the driver. 64 bytes, 8-byte aligned, no implicit padding. */
typedef struct StandstillSensorSample {
    uint64_t seq;                /* sequence number, +1 per sample */
    uint64_t stamp_ns;           /* measurement time, CLOCK_MONOTONIC, ns */
    double roll_rad;             /* roll angle, rad */
    double roll_rate_rad_s;      /* roll rate, rad/s */
    double pendulum_angle_rad;   /* pendulum angle relative to the frame, rad */
    double pendulum_rate_rad_s;  /* pendulum rate relative to the frame, rad/s */
    double motor_current_a;      /* armature current, A */
    uint32_t status_flags;       /* STANDSTILL_STATUS_* bits */
    uint32_t reserved;           /* padding, always 0 */
} StandstillSensorSample;

/* Raw measurements from the driver, for the daemon's estimator (sensors.mode = "raw"),
 * on "<prefix>/raw". 104 bytes, 8-byte aligned, no implicit padding. The IMU is fixed to
 * the frame on its centre plane, sensors.imu_height_m above the ground line, its axes
 * along the body frame; the accelerometer gives the specific force (+g along z when
 * upright and at rest). */
typedef struct StandstillRawSensorSample {
    uint64_t seq;                    /* sequence number, +1 per sample */
    uint64_t stamp_ns;               /* encoder and current read, CLOCK_MONOTONIC, ns */
    uint64_t imu_stamp_ns;           /* the IMU's sampling time, CLOCK_MONOTONIC, ns */
    double gyro_rad_s[3];            /* angular rate of the frame, body x y z, rad/s */
    double accel_m_s2[3];            /* specific force at the IMU, body x y z, m/s^2 */
    double motor_current_a;          /* armature current, A (STANDSTILL_RAW_CURRENT_MEASURED) */
    int64_t encoder_count;           /* pendulum encoder, zero at the centre position */
    uint32_t encoder_counts_per_rev; /* counts per turn (4 x lines for quadrature) */
    uint32_t status_flags;           /* STANDSTILL_STATUS_* bits */
    uint32_t raw_flags;              /* STANDSTILL_RAW_* bits */
    uint32_t reserved;               /* padding, always 0 */
} StandstillRawSensorSample;

/* One command from standstilld. 40 bytes, 8-byte aligned, no implicit padding.
 * The driver's obligation: apply it only until valid_until_ns (CLOCK_MONOTONIC) and
 * zero the motor after that unless a newer command has arrived (0 = no limit). A
 * stalled or dead daemon so stops the motor within about two control periods. */
typedef struct StandstillMotorCommand {
    uint64_t seq;            /* the daemon's tick number */
    uint64_t stamp_ns;       /* publication time, CLOCK_MONOTONIC, ns */
    uint64_t valid_until_ns; /* zero the motor after this, CLOCK_MONOTONIC, ns (0 = none) */
    double voltage_v;   /* armature voltage, V, already saturated */
    uint32_t mode;      /* STANDSTILL_COMMAND_MODE_* */
    uint32_t reserved;  /* padding, always 0 */
} StandstillMotorCommand;

/* StandstillArmRequest.action */
#define STANDSTILL_ARM_ACTION_ARM 1u
#define STANDSTILL_ARM_ACTION_DISARM 2u

/* An operator's request to arm or disarm, as the daemon's operator thread hands it to
 * the loop (with the socket's peer credentials) and logs it. Operators' tools do not
 * send it over shared memory: they ask on the daemon's Unix socket
 * ("<runtime_dir>/<prefix>.sock") with one JSON line, {"action":"arm"}, "disarm" or
 * "status"; the answer is one JSON line with "result" and "status" (a
 * StandstillDaemonStatus's fields by name) or "error". 32 bytes. */
typedef struct StandstillArmRequest {
    uint64_t id;        /* the request's identifier (non-zero) */
    uint64_t stamp_ns;  /* time of the request, CLOCK_MONOTONIC, ns */
    uint32_t action;    /* STANDSTILL_ARM_ACTION_* */
    uint32_t pid;       /* the requesting process */
    uint32_t uid;       /* the requesting user (the socket's peer credentials) */
    uint32_t reserved;  /* 0 */
} StandstillArmRequest;

/* The daemon's state after a tick, as the operators' socket answers it (as JSON, by
 * field name). 128 bytes. */
typedef struct StandstillDaemonStatus {
    uint64_t tick;                 /* the tick this status is of */
    uint64_t stamp_ns;             /* its time, CLOCK_MONOTONIC, ns */
    uint64_t last_request_id;      /* the last arm request handled (0: none) */
    uint64_t safe_ticks;           /* ticks in the safe state since the start */
    uint64_t faults;               /* transitions into the safe state */
    uint64_t missed_ticks;         /* deadlines skipped after overruns */
    uint64_t seq_regressions;      /* new samples whose seq went back */
    uint64_t dropped_records;      /* tick records the logger dropped */
    uint64_t log_errors;           /* errors writing, syncing, rotating the log */
    uint64_t log_lost;             /* records, events and stats lost to them */
    uint32_t mode;                 /* 0 disarmed, 1 balancing, 2 safe */
    uint32_t reason;               /* the safe state's reason code, or the fault present */
    uint32_t last_request_result;  /* the result code of the last arm request */
    uint32_t driver_flags;         /* the newest sample's STANDSTILL_STATUS_* bits */
    uint64_t dropped_samples;      /* raw mode: samples the estimator dropped */
    double gyro_bias_std_rad_s;    /* raw mode: the gyro bias estimate's std, rad/s */
    double current_offset_std_a;   /* raw mode: the current offset estimate's std, A */
    uint32_t estimator_converged;  /* 1 converged (or ideal mode), 0 converging */
    uint32_t reserved;             /* 0 */
} StandstillDaemonStatus;

#endif /* STANDSTILL_IPC_H */
