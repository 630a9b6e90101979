/*
 * example_driver.c - a motor driver in C on the standstill driver kit.
 *
 * It stands for the bike computer's driver process: it opens its link to standstilld
 * as the daemon's configuration file says, and every millisecond it takes the voltage
 * to apply (the newest command; zero once that command runs out or no command came for
 * the dead-man's time), "applies" it to a motor, closes the arming switch and publishes
 * a measurement. The bicycle here is one held on a stand by a person who sways it
 * gently (a roll of --sway-deg, 0.05 by default, at 0.5 Hz, about --roll-deg, 0 by
 * default), and the pendulum is a first-order model of the motor's response to the
 * voltage applied: enough that what the driver measures moves as a real one does (a
 * daemon drops a driver whose readings repeat exactly: `frozen_sensor`).
 *
 * What it does goes to standard output as one JSON object per line, each with the
 * CLOCK_MONOTONIC stamp of the poll that saw it:
 *   {"event":"open", ...}          the link is open
 *   {"event":"command", ...}       the first command, and each in voltage mode that
 *                                  changes the applied voltage by more than 0.01 V
 *   {"event":"expired", ...}       the newest command ran out: the motor is at zero
 *   {"event":"dead_man", ...}      no command for the dead-man's time
 *   {"event":"stop", ...}          SIGTERM/SIGINT or --seconds elapsed
 *
 *   example_driver [--config FILE] [--prefix P] [--roll-deg R] [--sway-deg A] [--seconds S]
 *
 * Build: cc example_driver.c $(pkg-config --cflags --libs standstill-driver)
 */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "standstill_driver.h"

static volatile sig_atomic_t stop_requested = 0;

static void on_signal(int signal_number) {
    (void)signal_number;
    stop_requested = 1;
}

/* The motor: what the power stage was last told. */
static double applied_voltage_v = 0.0;

static void set_motor_voltage(double voltage_v) { applied_voltage_v = voltage_v; }

/* The pendulum on its motor, as a first-order response (rad/s per volt, time
 * constant, back-EMF and resistance of a small geared motor): a stand-in for the
 * encoder and the current sense of a real driver. */
static double pendulum_angle_rad = 0.0;
static double pendulum_rate_rad_s = 0.0;

static double step_pendulum(double dt_s) {
    const double rate_per_volt = 0.02, time_constant_s = 0.05;
    const double back_emf_v_s = 0.5, resistance_ohm = 2.0;
    pendulum_rate_rad_s +=
        dt_s * (rate_per_volt * applied_voltage_v - pendulum_rate_rad_s) / time_constant_s;
    pendulum_angle_rad += dt_s * pendulum_rate_rad_s;
    return (applied_voltage_v - back_emf_v_s * pendulum_rate_rad_s) / resistance_ohm;
}

static void sleep_until(uint64_t deadline_ns) {
    struct timespec t;
    t.tv_sec = (time_t)(deadline_ns / 1000000000u);
    t.tv_nsec = (long)(deadline_ns % 1000000000u);
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &t, NULL) != 0 && !stop_requested) {
    }
}

int main(int argc, char **argv) {
    const char *config = NULL;
    const char *prefix = NULL;
    double roll_deg = 0.0;
    double sway_deg = 0.05;
    double seconds = 600.0;
    for (int i = 1; i + 1 < argc; i += 2) {
        if (strcmp(argv[i], "--config") == 0) {
            config = argv[i + 1];
        } else if (strcmp(argv[i], "--prefix") == 0) {
            prefix = argv[i + 1];
        } else if (strcmp(argv[i], "--roll-deg") == 0) {
            roll_deg = atof(argv[i + 1]);
        } else if (strcmp(argv[i], "--sway-deg") == 0) {
            sway_deg = atof(argv[i + 1]);
        } else if (strcmp(argv[i], "--seconds") == 0) {
            seconds = atof(argv[i + 1]);
        } else {
            fprintf(stderr, "example_driver: unknown option %s\n", argv[i]);
            return 2;
        }
    }
    struct sigaction action;
    memset(&action, 0, sizeof action);
    action.sa_handler = on_signal;
    sigaction(SIGTERM, &action, NULL);
    sigaction(SIGINT, &action, NULL);

    StandstillDriverOptions options;
    standstill_driver_options_init(&options);
    options.config_path = config;
    options.service_prefix = prefix;
    options.voltage_limit_v = 24.0;
    StandstillDriver *driver = NULL;
    int code = standstill_driver_open(&options, &driver);
    if (code != STANDSTILL_OK) {
        fprintf(stderr, "example_driver: cannot open the link (%d): %s\n", code,
                standstill_driver_last_error());
        return 1;
    }
    uint64_t start_ns = standstill_monotonic_ns();
    printf("{\"event\":\"open\",\"stamp_ns\":%llu}\n", (unsigned long long)start_ns);
    fflush(stdout);

    const uint64_t period_ns = 1000000u; /* 1 kHz */
    uint64_t deadline_ns = start_ns + period_ns;
    uint64_t commands = 0;
    int reported_first = 0;
    double reported_voltage_v = 0.0;
    const double pi = 3.14159265358979323846;
    const double roll_rad = roll_deg * pi / 180.0, sway_rad = sway_deg * pi / 180.0;
    const double sway_rad_s = 2.0 * pi * 0.5; /* 0.5 Hz */
    while (!stop_requested && (double)(deadline_ns - start_ns) * 1e-9 < seconds) {
        sleep_until(deadline_ns);
        deadline_ns += period_ns;
        uint64_t now_ns = standstill_monotonic_ns();

        StandstillActuation act;
        if (standstill_driver_poll(driver, now_ns, &act) != STANDSTILL_OK) {
            fprintf(stderr, "example_driver: poll: %s\n", standstill_driver_last_error());
            break;
        }
        set_motor_voltage(act.voltage_v); /* at once: zero when the command ran out */
        if (act.events & STANDSTILL_EVENT_COMMAND) {
            commands++;
            if (!reported_first || fabs(act.voltage_v - reported_voltage_v) > 0.01) {
                reported_first = 1;
                reported_voltage_v = act.voltage_v;
                printf("{\"event\":\"command\",\"stamp_ns\":%llu,\"seq\":%llu,"
                       "\"command_stamp_ns\":%llu,\"valid_until_ns\":%llu,"
                       "\"applied_voltage_v\":%.9g,\"commands\":%llu}\n",
                       (unsigned long long)now_ns, (unsigned long long)act.command_seq,
                       (unsigned long long)act.command_stamp_ns,
                       (unsigned long long)act.valid_until_ns, applied_voltage_v,
                       (unsigned long long)commands);
            }
        }
        if (act.events & STANDSTILL_EVENT_EXPIRED) {
            printf("{\"event\":\"expired\",\"stamp_ns\":%llu,\"seq\":%llu,"
                   "\"valid_until_ns\":%llu,\"applied_voltage_v\":%.9g}\n",
                   (unsigned long long)now_ns, (unsigned long long)act.command_seq,
                   (unsigned long long)act.valid_until_ns, applied_voltage_v);
        }
        if (act.events & STANDSTILL_EVENT_DEAD_MAN) {
            printf("{\"event\":\"dead_man\",\"stamp_ns\":%llu,\"command_stamp_ns\":%llu,"
                   "\"applied_voltage_v\":%.9g}\n",
                   (unsigned long long)now_ns, (unsigned long long)act.command_stamp_ns,
                   applied_voltage_v);
        }
        if (act.events) {
            fflush(stdout);
        }

        standstill_driver_set_arm_switch(driver, 1);
        StandstillSensorSample sample;
        memset(&sample, 0, sizeof sample);
        sample.stamp_ns = standstill_monotonic_ns(); /* when it was measured */
        double t_s = (double)(sample.stamp_ns - start_ns) * 1e-9;
        sample.roll_rad = roll_rad + sway_rad * sin(sway_rad_s * t_s);
        sample.roll_rate_rad_s = sway_rad * sway_rad_s * cos(sway_rad_s * t_s);
        sample.motor_current_a = step_pendulum((double)period_ns * 1e-9);
        sample.pendulum_angle_rad = pendulum_angle_rad;
        sample.pendulum_rate_rad_s = pendulum_rate_rad_s;
        if (standstill_driver_publish_state(driver, &sample, NULL) != STANDSTILL_OK) {
            fprintf(stderr, "example_driver: publish: %s\n", standstill_driver_last_error());
            break;
        }
    }
    printf("{\"event\":\"stop\",\"stamp_ns\":%llu,\"commands\":%llu,\"applied_voltage_v\":%.9g}\n",
           (unsigned long long)standstill_monotonic_ns(), (unsigned long long)commands,
           applied_voltage_v);
    fflush(stdout);
    standstill_driver_close(driver);
    return 0;
}
