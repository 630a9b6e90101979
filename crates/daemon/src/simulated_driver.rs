//! `standstilld sim`: the simulated motor driver.
//!
//! It integrates the nonlinear `WithMotor<LateralBike>` of the configured preset in
//! real time with RK4 (step `sim.step_s`, the voltage held over each step), publishes a
//! sample every `1 / sim.sensor_rate_hz`, and applies the newest
//! `MotorCommand`. Like a real driver it zeroes the motor once the newest command's
//! `valid_until_ns` has passed (about two control periods), and, as a last resort,
//! when no command has arrived for `sim.dead_man_s`.
//!
//! The sample ([`crate::sensor_chain`], shared with the offline loop) is the plant as
//! it was `sim.sensor_delay_ms` ago: the exact state ([`SensorSample`] on
//! `<prefix>/sensor`) with `sensors.mode = "ideal"`, or with `"raw"` what a bike
//! computer measures ([`RawSensorSample`] on `<prefix>/raw`, from
//! [`crate::raw_sensors`]): the IMU on the frame with the datasheet noise, the gyro's
//! drifting bias, the quantized encoder, the current sense with its offset, the IMU's
//! instant jittered by up to `sim.sensor_jitter_us`. In raw mode `nan` makes the gyro's
//! roll axis NaN and `freeze` repeats the IMU's readings (a stuck IMU; the encoder and
//! the current stay live).
//!
//! The bicycle starts upright and at rest, held by hand, until the first command in
//! voltage mode arrives; then it is let go with a push of
//! `sim.initial_roll_rate_deg_s` (the demo's `--kick`). Simulated time `t` (for the
//! faults) counts from that moment.
//!
//! Events go to standard output as one JSON object per line (`{"event": "released",
//! ...}`, `fault`, `command_expired`, `dead_man`, `dead_man_cleared`, `fell`,
//! `respawned`, `stop`), each with its `CLOCK_MONOTONIC` stamp and the simulated time,
//! for the demo and the tests to read. A `fault` event says what the bicycle was doing
//! when the fault started (`"bicycle"`: `free`, `held` or `on_ground`).
//!
//! # After a fall (`--respawn S`)
//!
//! By default a bicycle that fell (|roll| reached 80 deg) lies on the ground for the
//! rest of the run: simulated time stops, later faults never start, and every arm is
//! refused (its roll is beyond the limit). With `--respawn S` a person stands it up
//! again `S` seconds (of wall time) after it fell: upright and at rest, held by hand as
//! at the start (a `respawned` event), until the next command in voltage mode lets it
//! go with the same push (another `released` event). Simulated time then runs on from
//! the first release, whether the bicycle is free, on the ground or held, so that
//! fault times stay seconds after the first release; a fault due meanwhile starts on
//! time (a `kick` is not applied to a bicycle that is held or lies on the ground).
//! A long run with faults (`scripts/soak`) uses it to arm again after every fall.
//!
//! # Fault grammar (`--fault SPEC`, repeatable)
//!
//! `SPEC = KIND "@" START [":" ARG]`, `START` in seconds of simulated time:
//!
//! | spec             | effect |
//! |------------------|--------|
//! | `dropout@T:D`    | no sample is published during `[T, T+D)` (the sequence number pauses) |
//! | `nan@T[:D]`      | samples published during `[T, T+D)` carry a NaN roll rate; `D` defaults to two control periods, so the loop sees at least one |
//! | `freeze@T:D`     | during `[T, T+D)` samples keep coming with advancing sequence numbers but repeat the values measured at `T` bit for bit (a stuck sensor behind a live driver) |
//! | `kick@T:R`       | at `T` the roll rate changes by `R` deg/s (an external push) |
//! | `switch@T:D`     | the arming switch is open during `[T, T+D)` (`STATUS_ARM_SWITCH` cleared) |
//! | `exit@T`         | at `T` the driver exits (status 0), as if it crashed |

use std::str::FromStr;
use std::sync::atomic::Ordering;

use nalgebra::SVector;
use standstill_dynamics::{LateralBike, Model, WithMotor, rk4_step, state};

use standstill_controller::config::SensorMode;
use standstill_controller::contract::{
    COMMAND_MODE_VOLTAGE, RawSensorSample, STATUS_ARM_SWITCH, STATUS_DEAD_MAN_ACTIVE,
    STATUS_SIMULATED, SensorSample,
};
use standstill_controller::events::{FaultEvent, LogEvent as _};
use standstill_controller::gains;

use crate::DaemonError;
use crate::config::DaemonConfig;
use crate::ipc;
use crate::rt;
use crate::sensor_chain::{SensorChain, SensorFaults, SimSample};

/// What a fault does.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FaultKind {
    /// No samples for `duration_s`.
    Dropout {
        /// How long, s.
        duration_s: f64,
    },
    /// NaN roll rate for `duration_s`.
    Nan {
        /// How long, s; `None` for two control periods.
        duration_s: Option<f64>,
    },
    /// Values frozen for `duration_s`, sequence numbers advancing.
    Freeze {
        /// How long, s.
        duration_s: f64,
    },
    /// A push: the roll rate changes by this much, deg/s.
    Kick {
        /// The change of roll rate, deg/s.
        roll_rate_deg_s: f64,
    },
    /// The driver exits.
    Exit,
    /// The arming switch is open for `duration_s` (a person opens it).
    SwitchOpen {
        /// How long, s.
        duration_s: f64,
    },
}

/// One injected fault.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fault {
    /// Simulated time at which it starts, s.
    pub at_s: f64,
    /// What it does.
    pub kind: FaultKind,
}

impl Fault {
    /// The fault's kind as a word (`dropout`, `nan`, `freeze`, `kick`, `exit`).
    pub fn name(&self) -> &'static str {
        match self.kind {
            FaultKind::Dropout { .. } => "dropout",
            FaultKind::Nan { .. } => "nan",
            FaultKind::Freeze { .. } => "freeze",
            FaultKind::Kick { .. } => "kick",
            FaultKind::Exit => "exit",
            FaultKind::SwitchOpen { .. } => "switch",
        }
    }

    /// The end of the fault's window, s (equal to the start for instantaneous ones).
    fn end_s(&self, control_period_s: f64) -> f64 {
        match self.kind {
            FaultKind::Dropout { duration_s }
            | FaultKind::Freeze { duration_s }
            | FaultKind::SwitchOpen { duration_s } => self.at_s + duration_s,
            FaultKind::Nan { duration_s } => {
                self.at_s + duration_s.unwrap_or(2.0 * control_period_s)
            }
            FaultKind::Kick { .. } | FaultKind::Exit => self.at_s,
        }
    }
}

/// Parses one `--fault` specification (grammar in the module docs).
///
/// # Errors
/// [`DaemonError::FaultSpec`] saying what is wrong and the expected form.
pub fn parse_fault(spec: &str) -> Result<Fault, DaemonError> {
    let bad = |reason: &str| DaemonError::FaultSpec {
        spec: spec.to_owned(),
        reason: format!(
            "{reason}; expected dropout@T:D, nan@T[:D], freeze@T:D, kick@T:DEG_PER_S, switch@T:D or exit@T"
        ),
    };
    let (kind, rest) = spec
        .split_once('@')
        .ok_or_else(|| bad("missing `@START`"))?;
    let (start, arg) = match rest.split_once(':') {
        Some((s, a)) => (s, Some(a)),
        None => (rest, None),
    };
    let number = |text: &str, what: &str| -> Result<f64, DaemonError> {
        text.trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| bad(&format!("{what} `{text}` is not a finite number")))
    };
    let at_s = number(start, "start time")?;
    if at_s < 0.0 {
        return Err(bad("the start time must not be negative"));
    }
    let duration = |arg: Option<&str>| -> Result<f64, DaemonError> {
        let text = arg.ok_or_else(|| bad("missing `:DURATION`"))?;
        let d = number(text, "duration")?;
        if d > 0.0 {
            Ok(d)
        } else {
            Err(bad("the duration must be positive"))
        }
    };
    let kind = match kind.trim() {
        "dropout" => FaultKind::Dropout {
            duration_s: duration(arg)?,
        },
        "nan" => FaultKind::Nan {
            duration_s: match arg {
                Some(_) => Some(duration(arg)?),
                None => None,
            },
        },
        "freeze" => FaultKind::Freeze {
            duration_s: duration(arg)?,
        },
        "kick" => FaultKind::Kick {
            roll_rate_deg_s: number(arg.ok_or_else(|| bad("missing `:DEG_PER_S`"))?, "roll rate")?,
        },
        "switch" => FaultKind::SwitchOpen {
            duration_s: duration(arg)?,
        },
        "exit" => {
            if arg.is_some() {
                return Err(bad("`exit` takes no argument"));
            }
            FaultKind::Exit
        }
        other => return Err(bad(&format!("unknown fault kind `{other}`"))),
    };
    Ok(Fault { at_s, kind })
}

/// How long a fallen bicycle lies on the ground before it is stood up again
/// (`sim --respawn S`, see the module docs): a finite number of seconds, at least 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RespawnDelay(f64);

impl RespawnDelay {
    /// The delay, s.
    pub fn seconds(self) -> f64 {
        self.0
    }
}

/// A `--respawn` value that is not a finite, non-negative number of seconds.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("bad --respawn `{text}`: expected a finite number of seconds, at least 0")]
pub struct RespawnDelayError {
    /// The value as given.
    pub text: String,
}

impl FromStr for RespawnDelay {
    type Err = RespawnDelayError;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        text.trim()
            .parse::<f64>()
            .ok()
            .filter(|s| s.is_finite() && *s >= 0.0)
            .map(Self)
            .ok_or_else(|| RespawnDelayError {
                text: text.to_owned(),
            })
    }
}

/// Options of `sim` besides the configuration.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SimOptions {
    /// Faults to inject.
    pub faults: Vec<Fault>,
    /// Stop after this much wall time, s (a safety net when run by the demo).
    pub stop_after_s: Option<f64>,
    /// Stand a fallen bicycle up again after this delay; `None` (the default) leaves it
    /// on the ground.
    pub respawn: Option<RespawnDelay>,
}

/// What the simulated bicycle is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Bicycle {
    /// Held upright by hand, waiting for a command in voltage mode.
    Held,
    /// Let go: integrated in real time.
    Free,
    /// Fell; lying on the ground since this `CLOCK_MONOTONIC` time, ns.
    OnGround {
        /// When it fell, ns.
        since_ns: u64,
    },
}

impl Bicycle {
    /// The word the `fault` event uses.
    fn name(self) -> &'static str {
        match self {
            Self::Held => "held",
            Self::Free => "free",
            Self::OnGround { .. } => "on_ground",
        }
    }

    /// Whether a bicycle on the ground since its fall is due to be stood up at `now_ns`.
    fn respawn_due(self, respawn: Option<RespawnDelay>, now_ns: u64) -> bool {
        match (self, respawn) {
            (Self::OnGround { since_ns }, Some(delay)) => {
                now_ns.saturating_sub(since_ns) as f64 * 1e-9 >= delay.seconds()
            }
            _ => false,
        }
    }
}

/// Prints one event line on standard output.
fn emit(event: &str, stamp_ns: u64, t_s: f64, detail: serde_json::Value) {
    let mut object = serde_json::json!({ "event": event, "stamp_ns": stamp_ns, "t_s": t_s });
    if let (Some(map), serde_json::Value::Object(extra)) = (object.as_object_mut(), detail) {
        map.extend(extra);
    }
    println!("{object}");
}

/// The sensor publisher of the configured `sensors.mode`.
enum SimPublisher {
    /// The exact state on `<prefix>/sensor`.
    Ideal(ipc::Pub<SensorSample>),
    /// Raw measurements on `<prefix>/raw`.
    Raw(ipc::Pub<RawSensorSample>),
}

/// Roll at which the bicycle lies on the ground and the simulation stops moving it.
const ON_THE_GROUND_RAD: f64 = 80.0 * std::f64::consts::PI / 180.0;

/// Runs the simulated driver until SIGTERM/SIGINT, an `exit` fault or `stop_after_s`.
///
/// # Errors
/// A bad configuration, IPC set-up.
pub fn sim(config: &DaemonConfig, options: &SimOptions) -> Result<(), DaemonError> {
    let loaded = &config.controller;
    rt::install_termination_handlers().map_err(|source| DaemonError::Os {
        context: "installing the SIGTERM/SIGINT handlers".into(),
        source,
    })?;
    let stop = rt::termination_flag();
    let preset = gains::load_preset(loaded)?;
    let model: WithMotor<LateralBike> = gains::plant(&preset, &loaded.origin)?;
    let torque_constant = preset.motor.torque_constant_nm_per_a;
    let voltage_limit = preset.motor.voltage_limit_v;

    let endpoint = ipc::create_node("standstilld-sim")?;
    eprintln!(
        "standstilld sim: cleaned up {} dead iceoryx2 node(s) at start-up",
        endpoint.dead_nodes_cleaned
    );
    let prefix = &config.ipc.service_prefix;
    let publisher = match loaded.config.sensors.mode {
        SensorMode::Ideal => SimPublisher::Ideal(ipc::SENSOR.publisher(&endpoint.node, prefix)?),
        SensorMode::Raw => SimPublisher::Raw(ipc::RAW.publisher(&endpoint.node, prefix)?),
    };
    let subscriber = ipc::COMMAND.subscriber(&endpoint.node, prefix)?;
    let step_s = config.sim.step_s;
    // The bike computer's sensors, with their delay in whole integration steps.
    let mut sensors = SensorChain::new(config, loaded.config.sensors.mode, step_s, torque_constant);
    let step_ns = (step_s * 1e9).round() as u64;
    let publish_every = ((1.0 / config.sim.sensor_rate_hz) / step_s)
        .round()
        .max(1.0) as u64;
    let dead_man_ns = (config.sim.dead_man_s * 1e9).round() as u64;
    let control_period_s = 1.0 / loaded.config.rate_hz;
    let kick_rad_s = config.sim.initial_roll_rate_deg_s.to_radians();

    let start_ns = rt::monotonic_ns();
    emit(
        "start",
        start_ns,
        0.0,
        serde_json::json!({
            "preset": preset.name,
            "service_prefix": prefix,
            "step_s": step_s,
            "sensor_rate_hz": config.sim.sensor_rate_hz,
            "dead_man_s": config.sim.dead_man_s,
            "faults": options.faults.iter().map(|f| f.name()).collect::<Vec<_>>(),
            "respawn_after_s": options.respawn.map(RespawnDelay::seconds),
        }),
    );
    let stop_at_ns = options.stop_after_s.map(|s| start_ns + (s * 1e9) as u64);

    let mut x = SVector::<f64, 5>::zeros();
    let mut bicycle = Bicycle::Held;
    // Simulated time starts at the first release (and, with `--respawn`, never stops).
    let mut released_once = false;
    let mut respawns: u64 = 0;
    let mut steps_since_release: u64 = 0;
    let mut step_count: u64 = 0;
    let mut seq: u64 = 0;
    let mut voltage_v = 0.0;
    let mut last_command_ns: Option<u64> = None;
    let mut dead_man_active = false;
    // The newest command's own limit (`valid_until_ns`; 0 = none), and whether it ran out.
    let mut valid_until_ns = 0u64;
    let mut expired = false;
    let mut started = vec![false; options.faults.len()];
    let mut deadline_ns = start_ns + step_ns;

    let exit_reason = loop {
        rt::sleep_until_ns(deadline_ns, stop);
        let now_ns = rt::monotonic_ns();
        if stop.load(Ordering::Relaxed) {
            break "signal";
        }
        if stop_at_ns.is_some_and(|t| now_ns >= t) {
            break "stop_after";
        }
        // Steps due: one, plus any the process was too late for, so that simulated time
        // keeps up with the wall clock.
        let due = 1 + now_ns.saturating_sub(deadline_ns) / step_ns;
        // The first due step began a step before the deadline slept to.
        let first_step_start_ns = deadline_ns.saturating_sub(step_ns);
        deadline_ns += due * step_ns;
        // The voltage held before this iteration's command, and that command's stamp:
        // after a late wake-up the steps caught up on began before the command was sent,
        // and are driven by the voltage then (to the nearest step boundary), as the
        // motor was.
        let previous_voltage_v = voltage_v;
        let mut command_stamp_ns = None;
        let t_s = steps_since_release as f64 * step_s;

        if let Some(command) = ipc::drain_newest(&subscriber) {
            last_command_ns = Some(now_ns);
            command_stamp_ns = Some(command.stamp_ns);
            valid_until_ns = command.valid_until_ns;
            expired = false;
            voltage_v = if command.mode == COMMAND_MODE_VOLTAGE && command.voltage_v.is_finite() {
                command.voltage_v.clamp(-voltage_limit, voltage_limit)
            } else {
                0.0
            };
            if dead_man_active {
                dead_man_active = false;
                emit("dead_man_cleared", now_ns, t_s, serde_json::json!({}));
            }
            if bicycle == Bicycle::Held && command.mode == COMMAND_MODE_VOLTAGE {
                bicycle = Bicycle::Free;
                released_once = true;
                x[state::ROLL_RATE] = kick_rad_s;
                emit(
                    "released",
                    now_ns,
                    t_s,
                    serde_json::json!({ "roll_rate_deg_s": config.sim.initial_roll_rate_deg_s }),
                );
            }
        }
        if let Some(last) = last_command_ns
            && !dead_man_active
            && now_ns.saturating_sub(last) > dead_man_ns
        {
            dead_man_active = true;
            voltage_v = 0.0;
            emit(
                "dead_man",
                now_ns,
                t_s,
                serde_json::json!({
                    "last_command_stamp_ns": last,
                    "since_last_command_s": (now_ns - last) as f64 * 1e-9,
                    "voltage_v": voltage_v,
                }),
            );
        }
        if dead_man_active {
            voltage_v = 0.0;
        }
        // The driver's obligation: a command holds only until its `valid_until_ns`.
        if valid_until_ns != 0 && now_ns > valid_until_ns {
            if !expired {
                expired = true;
                emit(
                    "command_expired",
                    now_ns,
                    t_s,
                    serde_json::json!({
                        "valid_until_ns": valid_until_ns,
                        "since_last_command_s": last_command_ns
                            .map_or(0.0, |last| now_ns.saturating_sub(last) as f64 * 1e-9),
                    }),
                );
            }
            voltage_v = 0.0;
        }

        // Faults by simulated time.
        let mut publish_blocked = false;
        let mut nan_roll_rate = false;
        let mut freeze_now = false;
        let mut switch_open = false;
        for (fault, started) in options.faults.iter().zip(started.iter_mut()) {
            if !released_once || t_s < fault.at_s {
                continue;
            }
            if !*started {
                *started = true;
                let event = FaultEvent {
                    kind: fault.name().to_owned(),
                    at_s: fault.at_s,
                    bicycle: bicycle.name().to_owned(),
                };
                emit(
                    event.kind(),
                    now_ns,
                    t_s,
                    serde_json::to_value(&event).unwrap_or_default(),
                );
                match fault.kind {
                    FaultKind::Kick { roll_rate_deg_s } if bicycle == Bicycle::Free => {
                        x[state::ROLL_RATE] += roll_rate_deg_s.to_radians();
                    }
                    FaultKind::Exit => {
                        emit(
                            "stop",
                            now_ns,
                            t_s,
                            serde_json::json!({ "reason": "exit_fault" }),
                        );
                        return Ok(());
                    }
                    _ => {}
                }
            }
            if t_s < fault.end_s(control_period_s) {
                match fault.kind {
                    FaultKind::Dropout { .. } => publish_blocked = true,
                    FaultKind::Nan { .. } => nan_roll_rate = true,
                    FaultKind::Freeze { .. } => freeze_now = true,
                    FaultKind::SwitchOpen { .. } => switch_open = true,
                    FaultKind::Kick { .. } | FaultKind::Exit => {}
                }
            }
        }

        if bicycle.respawn_due(options.respawn, now_ns) {
            let lay_s = match bicycle {
                Bicycle::OnGround { since_ns } => now_ns.saturating_sub(since_ns) as f64 * 1e-9,
                _ => 0.0,
            };
            bicycle = Bicycle::Held;
            x = SVector::<f64, 5>::zeros();
            respawns += 1;
            emit(
                "respawned",
                now_ns,
                t_s,
                serde_json::json!({ "on_the_ground_s": lay_s, "respawns": respawns }),
            );
        }

        let voltage_of_step = |j: u64| {
            let start_ns = first_step_start_ns + j * step_ns;
            match command_stamp_ns {
                Some(stamp) if start_ns + step_ns / 2 < stamp => previous_voltage_v,
                _ => voltage_v,
            }
        };
        if bicycle == Bicycle::Free {
            // One step at a time, each recorded: the sensors' delay is in steps of
            // simulated time, also across a catch-up.
            for j in 0..due {
                let u = SVector::<f64, 1>::new(voltage_of_step(j));
                x = rk4_step(&model, &x, &u, step_s);
                if j + 1 < due {
                    sensors.record(x, model.f(&x, &u));
                }
            }
            steps_since_release += due;
            if !x.iter().all(|v| v.is_finite()) || x[state::ROLL].abs() >= ON_THE_GROUND_RAD {
                bicycle = Bicycle::OnGround { since_ns: now_ns };
                let roll = if x[state::ROLL].is_finite() {
                    x[state::ROLL].clamp(-ON_THE_GROUND_RAD, ON_THE_GROUND_RAD)
                } else {
                    ON_THE_GROUND_RAD
                };
                x = SVector::<f64, 5>::zeros();
                x[state::ROLL] = roll;
                emit(
                    "fell",
                    now_ns,
                    t_s,
                    serde_json::json!({ "roll_deg": roll.to_degrees() }),
                );
            }
        } else if released_once && options.respawn.is_some() {
            // Held again or on the ground: with `--respawn` the clock of the faults runs on.
            steps_since_release += due;
        }

        // This iteration's last step (a held or fallen bicycle: one record per step too,
        // it does not move).
        if bicycle != Bicycle::Free {
            for _ in 1..due {
                sensors.record(x, model.f(&x, &SVector::<f64, 1>::new(voltage_v)));
            }
        }
        sensors.record(x, model.f(&x, &SVector::<f64, 1>::new(voltage_v)));
        let previous_count = step_count;
        step_count += due;
        let publish = previous_count / publish_every != step_count / publish_every;
        if publish && !publish_blocked {
            seq += 1;
            let mut status = STATUS_SIMULATED;
            if dead_man_active {
                status |= STATUS_DEAD_MAN_ACTIVE;
            }
            if config.sim.arm_switch && !switch_open {
                status |= STATUS_ARM_SWITCH;
            }
            let faults = SensorFaults {
                nan_roll_rate,
                frozen: freeze_now,
                gyro_saturated: false,
            };
            // A failed send (no subscriber yet) is not an error for a driver.
            match (&publisher, sensors.measure(now_ns, status, faults)) {
                (SimPublisher::Ideal(publisher), SimSample::State(sample)) => {
                    let _ = publisher.send_copy(sample);
                }
                (SimPublisher::Raw(publisher), SimSample::Raw(raw)) => {
                    let _ = publisher.send_copy(raw);
                }
                // The chain measures in the publisher's mode.
                _ => {}
            }
        }
    };
    let t_s = steps_since_release as f64 * step_s;
    emit(
        "stop",
        rt::monotonic_ns(),
        t_s,
        serde_json::json!({
            "reason": exit_reason,
            "roll_deg": x[state::ROLL].to_degrees(),
            "voltage_v": voltage_v,
            "samples": seq,
            "energy_j": model.energy(&x),
            "respawns": respawns,
        }),
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_every_documented_form() {
        assert_eq!(
            parse_fault("dropout@2.0:0.5").ok(),
            Some(Fault {
                at_s: 2.0,
                kind: FaultKind::Dropout { duration_s: 0.5 }
            })
        );
        assert_eq!(
            parse_fault("nan@3").ok(),
            Some(Fault {
                at_s: 3.0,
                kind: FaultKind::Nan { duration_s: None }
            })
        );
        assert_eq!(
            parse_fault("nan@3:0.1").map(|f| f.kind).ok(),
            Some(FaultKind::Nan {
                duration_s: Some(0.1)
            })
        );
        assert_eq!(
            parse_fault("freeze@2.0:1.0").map(|f| f.kind).ok(),
            Some(FaultKind::Freeze { duration_s: 1.0 })
        );
        assert_eq!(
            parse_fault("kick@1.0:-20").map(|f| f.kind).ok(),
            Some(FaultKind::Kick {
                roll_rate_deg_s: -20.0
            })
        );
        assert_eq!(
            parse_fault("exit@4.0").map(|f| f.kind).ok(),
            Some(FaultKind::Exit)
        );
    }

    #[test]
    fn rejects_malformed_specs_with_the_grammar() {
        for spec in [
            "dropout",
            "dropout@2.0",
            "dropout@2.0:0",
            "freeze@x:1",
            "kick@1.0",
            "exit@1:2",
            "boom@1",
            "nan@-1",
            "nan@inf",
        ] {
            match parse_fault(spec) {
                Ok(f) => panic!("accepted `{spec}` as {f:?}"),
                Err(e) => {
                    let text = e.to_string();
                    assert!(
                        text.contains(spec) && text.contains("dropout@T:D"),
                        "{text}"
                    );
                }
            }
        }
    }

    #[test]
    fn a_respawn_delay_is_a_finite_non_negative_number_of_seconds() {
        assert_eq!(
            "0.5".parse::<RespawnDelay>().map(RespawnDelay::seconds),
            Ok(0.5)
        );
        assert_eq!(
            " 0 ".parse::<RespawnDelay>().map(RespawnDelay::seconds),
            Ok(0.0)
        );
        for text in ["-1", "nan", "inf", "soon", ""] {
            let error = text.parse::<RespawnDelay>().err();
            assert_eq!(
                error.map(|e| e.to_string()),
                Some(format!(
                    "bad --respawn `{text}`: expected a finite number of seconds, at least 0"
                ))
            );
        }
    }

    #[test]
    fn only_a_fallen_bicycle_is_stood_up_and_only_once_its_delay_passed() {
        let delay = "0.25".parse::<RespawnDelay>().ok();
        let fell = Bicycle::OnGround {
            since_ns: 1_000_000_000,
        };
        assert!(!fell.respawn_due(delay, 1_249_999_999));
        assert!(fell.respawn_due(delay, 1_250_000_000));
        // Without --respawn it stays down; a held or free bicycle is never stood up.
        assert!(!fell.respawn_due(None, u64::MAX));
        assert!(!Bicycle::Held.respawn_due(delay, u64::MAX));
        assert!(!Bicycle::Free.respawn_due(delay, u64::MAX));
        assert_eq!(
            [Bicycle::Held.name(), Bicycle::Free.name(), fell.name()],
            ["held", "free", "on_ground"]
        );
    }

    #[test]
    fn windows_end_where_documented() {
        let f = |s: &str| parse_fault(s).map(|f| f.end_s(0.01)).unwrap_or(f64::NAN);
        assert_eq!(f("dropout@2.0:0.5"), 2.5);
        assert_eq!(f("nan@3.0"), 3.02);
        assert_eq!(f("kick@1.0:20"), 1.0);
    }
}
