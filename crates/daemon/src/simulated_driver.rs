//! `standstilld sim`: the simulated motor driver.
//!
//! It integrates the simulated bicycle (`sim_plant`'s `SimPlant`: the nonlinear
//! `WithMotor<LateralBike>` of the configured preset, as `[sim.plant]` or `--plant`
//! changes it; the default is the preset's model) in real time with RK4 (step
//! `sim.step_s`), publishes a sample every
//! `1 / sim.sensor_rate_hz`, and applies the newest `MotorCommand` from its stamp on
//! (the step it falls in is integrated in two pieces, the old voltage up to the stamp
//! and the new one after, as a driver that applies a command on arrival would). Like a
//! real driver it zeroes the motor once the newest command's `valid_until_ns` has passed
//! (about two control periods), and, as a last resort, when no command has arrived for
//! `sim.dead_man_s`.
//!
//! The sample (`sensor_chain`, shared with the offline loop) is the plant as
//! it was `sim.sensor_delay_ms` ago: the exact state ([`SensorSample`](standstill_controller::contract::SensorSample) on
//! `<prefix>/sensor`) with `sensors.mode = "ideal"`, or with `"raw"` what a bike
//! computer measures ([`RawSensorSample`](standstill_controller::contract::RawSensorSample) on `<prefix>/raw`, from
//! `raw_sensors`): the IMU on the frame with the datasheet noise, the gyro's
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
//! `respawned`, `truth`, `stop`), each with its `CLOCK_MONOTONIC` stamp and the simulated
//! time, for the demo and the tests to read. A `fault` event says what the bicycle was
//! doing when the fault started (`"bicycle"`: `free`, `held` or `on_ground`).
//!
//! # The truth (`truth` events)
//!
//! What the daemon logs on `/sensor` is what it balanced on: in raw mode its estimate,
//! which after a fall can be anything. The driver alone knows the bicycle's true state,
//! and reports its roll as a [`SimTruth`]: the peak |roll| since the first release, the
//! RMS roll over the last second of its steps (a bicycle on the ground counts at its
//! 80 deg, though simulated time then stops), the roll itself and the falls, all
//! *as of the newest command's arrival*, so that the report covers the stretch the
//! daemon's log covers (the demo stops the daemon first, and the bicycle the driver
//! then holds without commands is no longer the daemon's). A `truth` event comes once
//! per second of steps since the first release (so that a driver killed or exited early
//! still leaves one) and at a clean stop, just before the `stop` event (`at_stop:
//! true`).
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

use std::collections::VecDeque;
use std::str::FromStr;
use std::sync::atomic::Ordering;

use serde::{Deserialize, Serialize};
use standstill_dynamics::state;

use standstill_controller::config::SensorMode;
use standstill_controller::contract::{COMMAND_MODE_VOLTAGE, STATUS_SIMULATED};
use standstill_controller::events::{FaultEvent, LogEvent as _};
use standstill_controller::gains;
use standstill_driver::{DriverLink, DriverSettings, SampleKind};

use crate::DaemonError;
use crate::config::DaemonConfig;
use crate::rt;
use crate::sensor_chain::{SensorChain, SensorFaults, SimSample};
use crate::sim_plant::SimPlant;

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

/// The bicycle's true roll, from the plant's state, as a `truth` event reports it (see
/// the module docs): the figures cover the time from the first release to the arrival
/// of the newest command ([`SimTruth::as_of_ns`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SimTruth {
    /// When the newest command arrived, which the figures are as of: `CLOCK_MONOTONIC`,
    /// ns.
    pub as_of_ns: u64,
    /// Simulated time then, s after the first release.
    pub as_of_t_s: f64,
    /// Largest |roll| since the first release, deg.
    pub peak_roll_deg: f64,
    /// RMS roll over the driver's last second of steps (all of them when less has
    /// passed since the first release; a bicycle on the ground counts at its 80 deg),
    /// deg.
    pub rms_roll_last_second_deg: f64,
    /// The time that RMS is over, s (1 s once a second has passed).
    pub rms_window_s: f64,
    /// The roll, deg.
    pub final_roll_deg: f64,
    /// Falls (|roll| reached 80 deg) since the first release.
    pub falls: u64,
    /// Whether the bicycle fell at all (`falls > 0`).
    pub fell: bool,
    /// `true` for the report of a clean stop, `false` for the periodic ones.
    pub at_stop: bool,
}

/// What the driver keeps of the true roll to report a [`SimTruth`]: every step since
/// the first release, whatever the bicycle does, goes through [`TruthTracker::record`].
#[derive(Debug, Clone)]
struct TruthTracker {
    /// The roll of each step of the last second of simulated time, rad, oldest first.
    last_second_rad: VecDeque<f64>,
    /// Steps in a second of simulated time.
    steps_per_second: usize,
    /// The integration step, s.
    step_s: f64,
    /// Largest |roll| recorded, rad.
    peak_rad: f64,
    /// Falls since the first release.
    falls: u64,
    /// Steps recorded.
    steps: u64,
    /// [`TruthTracker::steps`] when [`TruthTracker::second_passed`] last said so.
    steps_at_last_second: u64,
    /// The report as of the newest command; `None` before the first recorded step.
    as_of_command: Option<SimTruth>,
}

impl TruthTracker {
    /// An empty tracker for steps of `step_s` (its second's buffer allocated now).
    fn new(step_s: f64) -> Self {
        let steps_per_second = (1.0 / step_s).round().max(1.0) as usize;
        Self {
            last_second_rad: VecDeque::with_capacity(steps_per_second),
            steps_per_second,
            step_s,
            peak_rad: 0.0,
            falls: 0,
            steps: 0,
            steps_at_last_second: 0,
            as_of_command: None,
        }
    }

    /// One step's roll, rad; one not finite (the integration blew up, which is a fall)
    /// counts as lying on the ground, and none goes beyond the ground's 80 deg.
    fn record(&mut self, roll_rad: f64) {
        let roll = if roll_rad.is_finite() {
            roll_rad.clamp(-ON_THE_GROUND_RAD, ON_THE_GROUND_RAD)
        } else {
            ON_THE_GROUND_RAD
        };
        if self.last_second_rad.len() == self.steps_per_second {
            self.last_second_rad.pop_front();
        }
        self.last_second_rad.push_back(roll);
        self.peak_rad = self.peak_rad.max(roll.abs());
        self.steps += 1;
    }

    /// Whether a second of steps was recorded since it last said so (the periodic
    /// `truth` event is due).
    fn second_passed(&mut self) -> bool {
        let due = self.steps - self.steps_at_last_second >= self.steps_per_second as u64;
        if due {
            self.steps_at_last_second = self.steps;
        }
        due
    }

    /// The bicycle fell.
    fn fell(&mut self) {
        self.falls += 1;
    }

    /// The report now (`now_ns`, simulated time `t_s`); `None` before any step.
    fn report(&self, now_ns: u64, t_s: f64) -> Option<SimTruth> {
        let last = *self.last_second_rad.back()?;
        let n = self.last_second_rad.len();
        let mean_square = self.last_second_rad.iter().map(|r| r * r).sum::<f64>() / n as f64;
        Some(SimTruth {
            as_of_ns: now_ns,
            as_of_t_s: t_s,
            peak_roll_deg: self.peak_rad.to_degrees(),
            rms_roll_last_second_deg: mean_square.sqrt().to_degrees(),
            rms_window_s: n as f64 * self.step_s,
            final_roll_deg: last.to_degrees(),
            falls: self.falls,
            fell: self.falls > 0,
            at_stop: false,
        })
    }

    /// A command arrived at `now_ns`: the report as of it is the one to give.
    fn command_arrived(&mut self, now_ns: u64, t_s: f64) {
        if let Some(report) = self.report(now_ns, t_s) {
            self.as_of_command = Some(report);
        }
    }
}

/// Prints a `truth` event, when there is a report to give.
fn emit_truth(truth: Option<SimTruth>, now_ns: u64, t_s: f64) {
    if let Some(truth) = truth {
        emit(
            "truth",
            now_ns,
            t_s,
            serde_json::to_value(truth).unwrap_or_default(),
        );
    }
}

/// Roll at which the bicycle lies on the ground and the simulation stops moving it.
const ON_THE_GROUND_RAD: f64 = 80.0 * std::f64::consts::PI / 180.0;

/// Runs the simulated driver until SIGTERM/SIGINT, an `exit` fault or `stop_after_s`.
///
/// # Errors
/// A bad configuration, IPC set-up.
pub fn sim(config: &DaemonConfig, options: &SimOptions) -> Result<(), DaemonError> {
    let mut driver = Driver::start(config, options)?;
    loop {
        match driver.advance() {
            Progress::Continue => {}
            Progress::Stop(reason) => {
                driver.finish(reason);
                return Ok(());
            }
            // An `exit` fault: the driver is gone, as if it crashed (its stop event said so).
            Progress::Exited => return Ok(()),
        }
    }
}

/// What one iteration of the driver's loop ended with.
enum Progress {
    /// Go on.
    Continue,
    /// Stop cleanly, for this reason (`signal`, `stop_after`).
    Stop(&'static str),
    /// An `exit` fault fired.
    Exited,
}

/// The faults in effect in one iteration.
#[derive(Debug, Default)]
struct ActiveFaults {
    publish_blocked: bool,
    nan_roll_rate: bool,
    freeze: bool,
    switch_open: bool,
}

/// The running simulated driver: the plant, the sensors, the motor, the faults, the
/// services.
struct Driver {
    /// The bicycle itself: the preset's model as `[sim.plant]` changes it.
    plant: SimPlant,
    /// The driver kit's link to the daemon: the services, the commands with their
    /// dead-man and validity, the samples' numbers and flags.
    link: DriverLink,
    sensors: SensorChain,
    step_s: f64,
    step_ns: u64,
    publish_every: u64,
    control_period_s: f64,
    kick_deg_s: f64,
    arm_switch: bool,
    faults: Vec<Fault>,
    started: Vec<bool>,
    respawn: Option<RespawnDelay>,
    stop: &'static std::sync::atomic::AtomicBool,
    stop_at_ns: Option<u64>,
    deadline_ns: u64,
    bicycle: Bicycle,
    /// Simulated time starts at the first release (and, with `--respawn`, never stops).
    released_once: bool,
    respawns: u64,
    steps_since_release: u64,
    /// The true roll since the first release, for the `truth` events.
    truth: TruthTracker,
    step_count: u64,
}

impl Driver {
    /// The plant of the configured preset, upright and held; the services; the `start`
    /// event.
    fn start(config: &DaemonConfig, options: &SimOptions) -> Result<Self, DaemonError> {
        let loaded = &config.controller;
        rt::install_termination_handlers().map_err(|source| DaemonError::Os {
            context: "installing the SIGTERM/SIGINT handlers".into(),
            source,
        })?;
        let preset = gains::load_preset(loaded)?;
        let plant = SimPlant::new(&preset, &config.sim.plant, &loaded.origin)?;
        // The sensors measure the plant's own current.
        let torque_constant = plant.torque_constant_nm_per_a();

        let mode = loaded.config.sensors.mode;
        let sim = &config.sim;
        let settings = DriverSettings {
            ipc: config.ipc.clone(),
            samples: match mode {
                SensorMode::Ideal => SampleKind::State,
                SensorMode::Raw => SampleKind::Raw,
            },
            voltage_limit_v: preset.motor.voltage_limit_v,
            dead_man_s: sim.dead_man_s,
            node_name: "standstilld-sim".to_owned(),
        };
        let mut link = DriverLink::open(&settings)?;
        link.set_flag(STATUS_SIMULATED, true);
        eprintln!(
            "standstilld sim: cleaned up {} dead iceoryx2 node(s) at start-up",
            link.dead_nodes_cleaned()
        );
        let prefix = &config.ipc.service_prefix;
        let step_s = sim.step_s;
        let step_ns = (step_s * 1e9).round() as u64;
        let start_ns = rt::monotonic_ns();
        emit(
            "start",
            start_ns,
            0.0,
            serde_json::json!({
                "preset": preset.name,
                "service_prefix": prefix,
                "runtime": link.runtime(),
                "step_s": step_s,
                "sensor_rate_hz": sim.sensor_rate_hz,
                "dead_man_s": sim.dead_man_s,
                "faults": options.faults.iter().map(|f| f.name()).collect::<Vec<_>>(),
                "respawn_after_s": options.respawn.map(RespawnDelay::seconds),
                // The bicycle simulated, where it is not the controller's model.
                "plant_is_model": config.sim.plant.is_model(),
                "plant": serde_json::to_value(&config.sim.plant).unwrap_or_default(),
            }),
        );
        Ok(Self {
            link,
            // The bike computer's sensors, with their delay in whole integration steps.
            sensors: SensorChain::new(config, mode, step_s, torque_constant),
            step_s,
            step_ns,
            publish_every: ((1.0 / sim.sensor_rate_hz) / step_s).round().max(1.0) as u64,
            control_period_s: 1.0 / loaded.config.rate_hz,
            kick_deg_s: sim.initial_roll_rate_deg_s,
            arm_switch: sim.arm_switch,
            faults: options.faults.clone(),
            started: vec![false; options.faults.len()],
            respawn: options.respawn,
            stop: rt::termination_flag(),
            stop_at_ns: options.stop_after_s.map(|s| start_ns + (s * 1e9) as u64),
            deadline_ns: start_ns + step_ns,
            bicycle: Bicycle::Held,
            released_once: false,
            respawns: 0,
            steps_since_release: 0,
            truth: TruthTracker::new(step_s),
            step_count: 0,
            plant,
        })
    }

    /// Simulated time since the first release, s.
    fn t_s(&self) -> f64 {
        self.steps_since_release as f64 * self.step_s
    }

    /// One iteration: sleep to the next step's deadline, take the newest command, watch
    /// its limits, apply the faults due, stand a fallen bicycle up when due, integrate
    /// the steps due, publish a sample when one is due.
    fn advance(&mut self) -> Progress {
        rt::sleep_until_ns(self.deadline_ns, self.stop);
        let now_ns = rt::monotonic_ns();
        if self.stop.load(Ordering::Relaxed) {
            return Progress::Stop("signal");
        }
        if self.stop_at_ns.is_some_and(|t| now_ns >= t) {
            return Progress::Stop("stop_after");
        }
        // Steps due: one, plus any the process was too late for, so that simulated time
        // keeps up with the wall clock.
        let due = 1 + now_ns.saturating_sub(self.deadline_ns) / self.step_ns;
        // The first due step began a step before the deadline slept to.
        let first_step_start_ns = self.deadline_ns.saturating_sub(self.step_ns);
        self.deadline_ns += due * self.step_ns;
        // The voltage held before this iteration's command, and that command's stamp
        // (the time it was formed, just before it was sent): the steps integrated now
        // began before it arrived, and are driven by the voltage before it up to its
        // stamp and by its own after, as the motor was. (Rounding the switch to the
        // nearest step boundary put it up to half a step off the time the estimator
        // lets the voltage act from; with the MPC's steps of 10-20 V a tick, that
        // mismatch drove its innovations past their limit.)
        let previous_voltage_v = self.link.voltage_v();
        let t_s = self.t_s();
        let command_stamp_ns = self.follow_commands(now_ns, t_s);
        let Some(active) = self.apply_faults(now_ns, t_s) else {
            return Progress::Exited;
        };
        self.respawn_if_due(now_ns, t_s);
        let voltage_v = self.link.voltage_v();
        match command_stamp_ns {
            Some(stamp_ns) => self.plant.schedule(stamp_ns, voltage_v),
            // Zeroed (expired, dead-man) without a command: for every step due now.
            None if voltage_v != previous_voltage_v => {
                self.plant.schedule(first_step_start_ns, voltage_v);
            }
            None => {}
        }
        self.integrate(due, first_step_start_ns, now_ns, t_s);
        // The plant is now at the end of the last step integrated, not at the time this
        // iteration woke: a sample is stamped by the plant's time (stamped by the wake, it
        // was late by the wake's latency, which a loaded machine makes hundreds of us).
        let plant_ns = first_step_start_ns + due * self.step_ns;
        self.publish_if_due(due, plant_ns, &active);
        Progress::Continue
    }

    /// The newest command, if one arrived, and the driver's obligations (the driver
    /// kit's [`DriverLink::poll`]): its voltage (clamped; zero unless in voltage mode),
    /// zeroed when it runs out (`valid_until_ns`) or when none came for
    /// `sim.dead_man_s`, each with its event. The first command in voltage mode lets a
    /// held bicycle go. Returns the command's stamp.
    fn follow_commands(&mut self, now_ns: u64, t_s: f64) -> Option<u64> {
        let poll = self.link.poll(now_ns);
        if let Some(command) = poll.command {
            if self.released_once {
                self.truth.command_arrived(now_ns, t_s);
            }
            if poll.events.dead_man_cleared {
                emit("dead_man_cleared", now_ns, t_s, serde_json::json!({}));
            }
            if self.bicycle == Bicycle::Held && command.mode == COMMAND_MODE_VOLTAGE {
                self.bicycle = Bicycle::Free;
                self.released_once = true;
                self.plant.push(self.kick_deg_s.to_radians());
                emit(
                    "released",
                    now_ns,
                    t_s,
                    serde_json::json!({ "roll_rate_deg_s": self.kick_deg_s }),
                );
            }
        }
        if let Some(dead_man) = poll.events.dead_man {
            emit(
                "dead_man",
                now_ns,
                t_s,
                serde_json::json!({
                    "last_command_stamp_ns": dead_man.last_command_ns,
                    "since_last_command_s": dead_man.since_last_command_s,
                    "voltage_v": poll.voltage_v,
                }),
            );
        }
        if let Some(expired) = poll.events.expired {
            emit(
                "command_expired",
                now_ns,
                t_s,
                serde_json::json!({
                    "valid_until_ns": expired.valid_until_ns,
                    "since_last_command_s": expired.since_last_command_s,
                }),
            );
        }
        poll.command.map(|command| command.stamp_ns)
    }

    /// The faults by simulated time: each starts with its event (a kick pushes a free
    /// bicycle; `exit` stops the driver: `None`), and those whose window is open act on
    /// this iteration.
    fn apply_faults(&mut self, now_ns: u64, t_s: f64) -> Option<ActiveFaults> {
        let mut active = ActiveFaults::default();
        for (fault, started) in self.faults.iter().zip(self.started.iter_mut()) {
            if !self.released_once || t_s < fault.at_s {
                continue;
            }
            if !*started {
                *started = true;
                let event = FaultEvent {
                    kind: fault.name().to_owned(),
                    at_s: fault.at_s,
                    bicycle: self.bicycle.name().to_owned(),
                };
                emit(
                    event.kind(),
                    now_ns,
                    t_s,
                    serde_json::to_value(&event).unwrap_or_default(),
                );
                match fault.kind {
                    FaultKind::Kick { roll_rate_deg_s } if self.bicycle == Bicycle::Free => {
                        self.plant.push(roll_rate_deg_s.to_radians());
                    }
                    FaultKind::Exit => {
                        emit(
                            "stop",
                            now_ns,
                            t_s,
                            serde_json::json!({ "reason": "exit_fault" }),
                        );
                        return None;
                    }
                    _ => {}
                }
            }
            if t_s < fault.end_s(self.control_period_s) {
                match fault.kind {
                    FaultKind::Dropout { .. } => active.publish_blocked = true,
                    FaultKind::Nan { .. } => active.nan_roll_rate = true,
                    FaultKind::Freeze { .. } => active.freeze = true,
                    FaultKind::SwitchOpen { .. } => active.switch_open = true,
                    FaultKind::Kick { .. } | FaultKind::Exit => {}
                }
            }
        }
        Some(active)
    }

    /// `--respawn`: a bicycle on the ground long enough is stood up, held, at rest.
    fn respawn_if_due(&mut self, now_ns: u64, t_s: f64) {
        if !self.bicycle.respawn_due(self.respawn, now_ns) {
            return;
        }
        let lay_s = match self.bicycle {
            Bicycle::OnGround { since_ns } => now_ns.saturating_sub(since_ns) as f64 * 1e-9,
            _ => 0.0,
        };
        self.bicycle = Bicycle::Held;
        self.plant.rest_at(0.0);
        self.respawns += 1;
        emit(
            "respawned",
            now_ns,
            t_s,
            serde_json::json!({ "on_the_ground_s": lay_s, "respawns": self.respawns }),
        );
    }

    /// The `due` steps from `first_step_start_ns`: a free bicycle integrated one step
    /// at a time, each with the voltages at its terminals (a fall ends it on the
    /// ground); each step recorded for the sensors' delay, whatever the bicycle does,
    /// and each step since the first release for the truth (a `truth` event whenever a
    /// second of them has passed).
    fn integrate(&mut self, due: u64, first_step_start_ns: u64, now_ns: u64, t_s: f64) {
        let step_ns = self.step_ns;
        if self.bicycle == Bicycle::Free {
            // One step at a time, each recorded: the sensors' delay is in steps of
            // simulated time, also across a catch-up.
            for j in 0..due {
                self.plant
                    .step(first_step_start_ns + j * step_ns, step_ns, self.step_s);
                self.truth.record(self.plant.state()[state::ROLL]);
                if j + 1 < due {
                    let (x, x_dot) = self.plant.sensed();
                    self.sensors.record(x, x_dot);
                }
            }
            self.steps_since_release += due;
            let x = self.plant.state();
            if !x.iter().all(|v| v.is_finite()) || x[state::ROLL].abs() >= ON_THE_GROUND_RAD {
                self.bicycle = Bicycle::OnGround { since_ns: now_ns };
                let roll = if x[state::ROLL].is_finite() {
                    x[state::ROLL].clamp(-ON_THE_GROUND_RAD, ON_THE_GROUND_RAD)
                } else {
                    ON_THE_GROUND_RAD
                };
                self.plant.rest_at(roll);
                self.truth.fell();
                emit(
                    "fell",
                    now_ns,
                    t_s,
                    serde_json::json!({ "roll_deg": roll.to_degrees() }),
                );
            }
        } else {
            // Held or on the ground, it does not move; the terminals still follow the
            // voltage.
            self.plant.hold_until(first_step_start_ns + due * step_ns);
            if self.released_once {
                // On the ground (or held again after a respawn): the truth's last
                // second is of the driver's steps, so a bicycle lying there counts at
                // its roll.
                for _ in 0..due {
                    self.truth.record(self.plant.state()[state::ROLL]);
                }
                // With `--respawn` the clock of the faults runs on.
                if self.respawn.is_some() {
                    self.steps_since_release += due;
                }
            }
        }
        if self.truth.second_passed() {
            emit_truth(self.truth.as_of_command, now_ns, self.t_s());
        }
        // This iteration's last step (a held or fallen bicycle: one record per step too,
        // it does not move).
        let (x, x_dot) = self.plant.sensed();
        if self.bicycle != Bicycle::Free {
            for _ in 1..due {
                self.sensors.record(x, x_dot);
            }
        }
        self.sensors.record(x, x_dot);
    }

    /// A sample of the plant as it is at `plant_ns` (less the sensors' delay), when the
    /// steps just integrated crossed a publishing instant and no dropout blocks it. A
    /// failed send (no subscriber yet) is not an error for a driver.
    fn publish_if_due(&mut self, due: u64, plant_ns: u64, active: &ActiveFaults) {
        let previous_count = self.step_count;
        self.step_count += due;
        let publish = previous_count / self.publish_every != self.step_count / self.publish_every;
        if !publish || active.publish_blocked {
            return;
        }
        self.link
            .set_arm_switch(self.arm_switch && !active.switch_open);
        let faults = SensorFaults {
            nan_roll_rate: active.nan_roll_rate,
            frozen: active.freeze,
            gyro_saturated: false,
        };
        let status = self.link.status_flags();
        // The kit numbers the sample and adds the flags again (the chain measures in
        // the link's kind). A failed send (no subscriber yet) is not an error for a
        // driver.
        let _ = match self.sensors.measure(plant_ns, status, faults) {
            SimSample::State(sample) => self.link.publish_state(sample),
            SimSample::Raw(raw) => self.link.publish_raw(raw),
        };
    }

    /// The last `truth` event (`at_stop`), then the `stop` event, with the bicycle's
    /// last state.
    fn finish(self, reason: &'static str) {
        let now_ns = rt::monotonic_ns();
        let truth = self.truth.as_of_command.map(|truth| SimTruth {
            at_stop: true,
            ..truth
        });
        emit_truth(truth, now_ns, self.t_s());
        emit(
            "stop",
            now_ns,
            self.t_s(),
            serde_json::json!({
                "reason": reason,
                "roll_deg": self.plant.state()[state::ROLL].to_degrees(),
                "voltage_v": self.link.voltage_v(),
                "samples": self.link.published(),
                "energy_j": self.plant.energy(),
                "respawns": self.respawns,
            }),
        );
    }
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
    fn the_truth_keeps_the_peak_and_the_rms_of_the_last_second() {
        // Steps of 0.25 s: a second is 4 steps.
        let mut truth = TruthTracker::new(0.25);
        assert_eq!(truth.report(0, 0.0), None, "no step, no report");
        for deg in [10.0_f64, -20.0, 2.0, 2.0, -2.0, 2.0] {
            truth.record(deg.to_radians());
        }
        let report = truth.report(7, 1.5).expect("a report");
        let close = |a: f64, b: f64| (a - b).abs() < 1e-9;
        // The peak is since the first step; the RMS over the last 4 steps (all 2 deg).
        assert!(close(report.peak_roll_deg, 20.0), "{report:?}");
        assert!(close(report.rms_roll_last_second_deg, 2.0), "{report:?}");
        assert!(close(report.rms_window_s, 1.0), "{report:?}");
        assert!(close(report.final_roll_deg, 2.0), "{report:?}");
        assert_eq!((report.as_of_ns, report.falls, report.fell), (7, 0, false));
        // A blown-up state lies on the ground, 80 deg, and a fall is counted.
        truth.record(f64::NAN);
        truth.fell();
        let report = truth.report(8, 1.75).expect("a report");
        assert!(close(report.peak_roll_deg, 80.0), "{report:?}");
        assert!(close(report.final_roll_deg, 80.0), "{report:?}");
        let rms = ((3.0 * 4.0 + 6400.0) / 4.0_f64).sqrt();
        assert!(close(report.rms_roll_last_second_deg, rms), "{report:?}");
        assert_eq!((report.falls, report.fell), (1, true));
        // The report the events give is the one of the newest command.
        truth.command_arrived(9, 2.0);
        assert_eq!(truth.as_of_command.map(|t| t.as_of_ns), Some(9));
        // 7 steps: a second passed (once), the next one after 4 more.
        assert!(truth.second_passed());
        assert!(!truth.second_passed());
        truth.record(0.0);
        assert!(!truth.second_passed());
        for _ in 0..3 {
            truth.record(0.0);
        }
        assert!(truth.second_passed());
    }

    #[test]
    fn windows_end_where_documented() {
        let f = |s: &str| parse_fault(s).map(|f| f.end_s(0.01)).unwrap_or(f64::NAN);
        assert_eq!(f("dropout@2.0:0.5"), 2.5);
        assert_eq!(f("nan@3.0"), 3.02);
        assert_eq!(f("kick@1.0:20"), 1.0);
    }
}
