/*
 * standstill_driver.h - the driver kit for a motor driver written in C or C++.
 *
 * Declares libstandstill_driver (.so and .a, crate standstill-driver-c; `pkg-config
 * --cflags --libs standstill-driver`), the C face of the Rust kit standstill-driver
 * that the simulated driver uses too. A test compiles this header and compares every
 * size, offset and constant with the Rust definitions.
 *
 * A driver's loop (see crates/driver-c/examples/example_driver.c):
 *
 *   StandstillDriverOptions options;
 *   standstill_driver_options_init(&options);
 *   options.config_path = "/etc/standstill/standstilld.toml"; // the daemon's own file
 *   options.voltage_limit_v = 24.0;                           // the supply
 *   StandstillDriver *driver;
 *   if (standstill_driver_open(&options, &driver) != STANDSTILL_OK)
 *       fprintf(stderr, "%s\n", standstill_driver_last_error());
 *   for (;;) {                                    // every millisecond or so
 *       uint64_t now = standstill_monotonic_ns();
 *       StandstillActuation act;
 *       standstill_driver_poll(driver, now, &act);
 *       set_motor_voltage(act.voltage_v);           // at once: zero when it ran out
 *       standstill_driver_set_arm_switch(driver, read_arm_switch());
 *       StandstillSensorSample s = measure();       // stamp_ns: when it was measured
 *       standstill_driver_publish_state(driver, &s, NULL);
 *   }
 *   standstill_driver_close(driver);
 *
 * The kit numbers the samples (seq) and adds the link's status flags; the motor's
 * obligations (the newest command only, clamped to voltage_limit_v, zero once its
 * valid_until_ns passes or when no command came for dead_man_s) are applied in
 * standstill_driver_poll. Every function returns STANDSTILL_OK (0) or a negative
 * STANDSTILL_ERR_* code, and keeps the message for standstill_driver_last_error (per
 * thread). A link is used from one thread at a time.
 */
#ifndef STANDSTILL_DRIVER_H
#define STANDSTILL_DRIVER_H

#include <stdint.h>

#include "standstill_ipc.h"

#ifdef __cplusplus
extern "C" {
#endif

#define STANDSTILL_OK 0
#define STANDSTILL_ERR_NULL (-1)           /* a required pointer was null */
#define STANDSTILL_ERR_SETTINGS (-2)       /* a setting or the file is wrong: the message names the key */
#define STANDSTILL_ERR_UNSAFE_RUNTIME (-3) /* the runtime directory or /dev/shm is not the user's own */
#define STANDSTILL_ERR_ALREADY_RUNNING (-4) /* another driver publishes on the services */
#define STANDSTILL_ERR_IPC (-5)            /* iceoryx2 failed */
#define STANDSTILL_ERR_WRONG_KIND (-6)     /* a sample of the other kind than sensors.mode asks */
#define STANDSTILL_ERR_OS (-7)             /* a system call failed (a file could not be read) */
#define STANDSTILL_ERR_PANIC (-8)          /* a bug in the kit: do not use the link again */

/* StandstillDriverOptions.sample_kind */
#define STANDSTILL_SAMPLES_FROM_CONFIG 0u /* as the file's sensors.mode ("ideal" without a file) */
#define STANDSTILL_SAMPLES_STATE 1u       /* StandstillSensorSample on "<prefix>/sensor" */
#define STANDSTILL_SAMPLES_RAW 2u         /* StandstillRawSensorSample on "<prefix>/raw" */

/* StandstillActuation.events: what happened in this poll */
#define STANDSTILL_EVENT_COMMAND (1u << 0)          /* a new command was taken */
#define STANDSTILL_EVENT_DEAD_MAN (1u << 1)         /* the dead-man engaged */
#define STANDSTILL_EVENT_EXPIRED (1u << 2)          /* the newest command ran out */
#define STANDSTILL_EVENT_DEAD_MAN_CLEARED (1u << 3) /* a command cleared the dead-man */

/* StandstillActuation.state: the motor after this poll */
#define STANDSTILL_MOTOR_DEAD_MAN (1u << 0)   /* the dead-man holds it at zero */
#define STANDSTILL_MOTOR_EXPIRED (1u << 1)    /* the newest command has run out */
#define STANDSTILL_MOTOR_NO_COMMAND (1u << 2) /* no command has come yet */

/* How to open a link; standstill_driver_options_init fills the defaults. 48 bytes. */
typedef struct StandstillDriverOptions {
    const char *config_path;    /* the daemon's file ([ipc], sensors.mode); NULL: defaults */
    const char *service_prefix; /* overrides ipc.service_prefix; NULL: the file's */
    const char *runtime_dir;    /* overrides ipc.runtime_dir; NULL: the file's */
    uint32_t sample_kind;       /* STANDSTILL_SAMPLES_* */
    uint32_t reserved;          /* 0 */
    double voltage_limit_v;     /* the hardware's limit, V: must be set (finite, > 0) */
    double dead_man_s;          /* no command for this long zeroes the motor; 0: 0.05 s */
} StandstillDriverOptions;

/* What the motor must do after a poll. 40 bytes. */
typedef struct StandstillActuation {
    double voltage_v;          /* apply from now on, V */
    uint64_t command_seq;      /* the newest command's seq (0: none yet) */
    uint64_t command_stamp_ns; /* its stamp, CLOCK_MONOTONIC, ns */
    uint64_t valid_until_ns;   /* its limit, CLOCK_MONOTONIC, ns (0: none) */
    uint32_t events;           /* STANDSTILL_EVENT_* */
    uint32_t state;            /* STANDSTILL_MOTOR_* */
} StandstillActuation;

/* An open link (opaque). */
typedef struct StandstillDriver StandstillDriver;

int standstill_driver_options_init(StandstillDriverOptions *options);
int standstill_driver_open(const StandstillDriverOptions *options, StandstillDriver **out);
void standstill_driver_close(StandstillDriver *driver);
int standstill_driver_poll(StandstillDriver *driver, uint64_t now_ns, StandstillActuation *out);
int standstill_driver_publish_state(StandstillDriver *driver, const StandstillSensorSample *sample,
                                    uint64_t *seq);
int standstill_driver_publish_raw(StandstillDriver *driver, const StandstillRawSensorSample *sample,
                                  uint64_t *seq);
int standstill_driver_set_arm_switch(StandstillDriver *driver, int closed);
int standstill_driver_set_flag(StandstillDriver *driver, uint32_t flag, int on);
uint32_t standstill_driver_status_flags(StandstillDriver *driver);
uint64_t standstill_monotonic_ns(void);
const char *standstill_driver_last_error(void);

#ifdef __cplusplus
}
#endif

#endif /* STANDSTILL_DRIVER_H */
