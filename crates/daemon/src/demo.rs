//! `standstilld demo`: the main job.
//!
//! Starts `standstilld run` and `standstilld sim` as two child processes of this same
//! binary, talking over iceoryx2 on a service prefix of their own
//! (`standstill-demo-<pid>-<time>`), lets the simulated bicycle go with a push, balances
//! it for the duration, stops both with SIGTERM (the daemon first, so that its log ends
//! balanced), reads the MCAP log back with `standstill_log::read_log` and summarizes
//! it.
//!
//! The summary's rolls (peak, final, the last second's RMS) and its verdict are the
//! bicycle's true ones, from the simulator's last `truth` event
//! ([`crate::simulated_driver::SimTruth`]); the log's `/sensor` channel holds what the
//! daemon balanced on (in raw mode its estimate), which the summary reports beside them
//! ([`DemoSummary::sensor_roll`]) and falls back to, saying so, when the simulator
//! reported no truth. The settling time is the `/sensor` roll's (the simulator reports
//! its truth once a second, too coarse for it). The command at rest
//! ([`CommandAtRest`]) is the log's `/command` from [`AT_REST_AFTER_S`] after the
//! release on.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};
use standstill_control::metrics::{command_spread, settling_time};
use standstill_controller::config::SensorMode;
use standstill_controller::events::{FaultEvent, ModeEvent, ShutdownEvent, StartupEvent};
use standstill_controller::{ModeKind, SafeReasonKind};
use standstill_log::{LogContents, read_log};
use standstill_report::timing::nearest_rank;

use standstill_controller::RequestResult;

use crate::DaemonError;
use crate::arming::{self, Action};
use crate::config::DaemonConfig;
use crate::log_files;
use crate::rt;
use crate::simulated_driver::SimTruth;

/// The demo's options.
#[derive(Debug, Clone, PartialEq)]
pub struct DemoOptions {
    /// A configuration file for both children; `None` uses the built-in default.
    pub config: Option<PathBuf>,
    /// How long to balance after the push, s.
    pub duration_s: f64,
    /// The push: initial roll rate, deg/s.
    pub kick_deg_s: f64,
    /// Control-loop rate, Hz.
    pub rate_hz: f64,
    /// Where the MCAP log goes: this file (the previous one moved aside to
    /// [`previous_log_path`]), or, when this is an existing directory, a new file in it
    /// ([`demo_log_path`]).
    pub log: PathBuf,
    /// Faults for the simulator (`--fault` specs, see `sim`).
    pub faults: Vec<String>,
    /// What the daemon balances on: raw sensors and its estimator (the default, as on
    /// a bike), or the exact state (`--ideal`). Overrides `sensors.mode`.
    pub sensors: SensorMode,
    /// Serve the daemon's live view on this address (`run --live`); `None`: off.
    pub live: Option<std::net::SocketAddr>,
    /// The live view's token file (`run --live-token-file`): required when `live` is
    /// not a loopback address.
    pub live_token_file: Option<PathBuf>,
    /// The simulated bicycle's own make-up (`sim --plant`), in place of the
    /// configuration's `[sim.plant]`; the daemon balances with the configuration's
    /// model regardless.
    pub plant: Option<PathBuf>,
}

impl Default for DemoOptions {
    fn default() -> Self {
        Self {
            config: None,
            duration_s: 10.0,
            kick_deg_s: 10.0,
            rate_hz: 100.0,
            log: PathBuf::from("standstill-demo.mcap"),
            faults: Vec::new(),
            sensors: SensorMode::Raw,
            live: None,
            live_token_file: None,
            plant: None,
        }
    }
}

/// p50, p99 and max of a set of durations, microseconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct Percentiles {
    /// Median, µs.
    pub p50_us: f64,
    /// 99th percentile, µs.
    pub p99_us: f64,
    /// Maximum, µs.
    pub max_us: f64,
}

impl Percentiles {
    /// Nearest-rank percentiles of `values_ns`.
    pub fn of_ns(values_ns: &[u64]) -> Self {
        if values_ns.is_empty() {
            return Self::default();
        }
        let mut sorted: Vec<f64> = values_ns.iter().map(|&ns| ns as f64 / 1000.0).collect();
        sorted.sort_unstable_by(f64::total_cmp);
        Self {
            p50_us: nearest_rank(&sorted, 0.50),
            p99_us: nearest_rank(&sorted, 0.99),
            max_us: nearest_rank(&sorted, 1.0),
        }
    }
}

/// A safe-state transition or an injected fault, as listed in the summary.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FaultEntry {
    /// `daemon` (a mode change of `run`) or `sim` (an injected fault).
    pub source: String,
    /// Seconds after the push.
    pub t_s: f64,
    /// The reason kind (`stale_sample`, ...) or the fault kind (`dropout`, ...).
    pub kind: String,
    /// The message.
    pub detail: String,
}

/// Where the summary's rolls come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RollSource {
    /// The simulator's `truth` event: the bicycle's true roll.
    Simulator,
    /// The log's `/sensor` channel (in raw mode the estimate): the simulator reported no
    /// truth.
    Sensor,
}

/// Peak, final and last-second RMS roll, deg.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RollFigures {
    /// Largest |roll| after the push, deg.
    pub peak_roll_deg: f64,
    /// The last roll, deg.
    pub final_roll_deg: f64,
    /// RMS roll over the last second, deg.
    pub final_rms_roll_deg: f64,
}

/// Seconds after the release from which the command is taken to be at rest (the push
/// recovered): [`CommandAtRest`]'s window starts there.
pub const AT_REST_AFTER_S: f64 = 2.0;

/// The motor command once the push is over: the log's `/command` voltages from
/// [`AT_REST_AFTER_S`] after the release (or, without a release event, after arming) to
/// the end. How much the motor is still driven, and how much of that is tick-to-tick
/// chatter (the estimate's noise through the gains) rather than a slow lean.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CommandAtRest {
    /// Where the window starts: the `/command` records stamped at or after this
    /// `CLOCK_MONOTONIC` time, ns.
    pub from_stamp_ns: u64,
    /// Commands in the window.
    pub commands: u64,
    /// RMS voltage, V.
    pub rms_v: f64,
    /// Largest minus smallest voltage, V.
    pub peak_to_peak_v: f64,
    /// RMS of the change between consecutive commands, V.
    pub tick_to_tick_rms_v: f64,
}

impl CommandAtRest {
    /// The figures of `voltages_v` (consecutive commands), their window starting at
    /// `from_stamp_ns`; `None` for fewer than two commands (no change to measure).
    pub fn of(from_stamp_ns: u64, voltages_v: &[f64]) -> Option<Self> {
        if voltages_v.len() < 2 {
            return None;
        }
        let spread = command_spread(voltages_v);
        Some(Self {
            from_stamp_ns,
            commands: voltages_v.len() as u64,
            rms_v: spread.rms_v,
            peak_to_peak_v: spread.peak_to_peak_v,
            tick_to_tick_rms_v: spread.tick_to_tick_rms_v,
        })
    }
}

/// The demo's result.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DemoSummary {
    /// Whether the bicycle balanced: the RMS roll over the last second
    /// ([`Self::final_rms_roll_deg`], the true one when the simulator reported it) below
    /// [`crate::offline::BALANCED_RMS_ROLL_DEG`], the bicycle never fell (by the
    /// simulator's truth), never in the safe state, both children well.
    pub balanced: bool,
    /// The log file written (inside `--log` when that is a directory).
    pub log: String,
    /// The control-loop rate, Hz.
    pub rate_hz: f64,
    /// The push, deg/s.
    pub kick_deg_s: f64,
    /// Seconds balanced after the push (wall clock, from the log).
    pub duration_s: f64,
    /// Ticks the daemon ran (records on `/timing`).
    pub ticks: u64,
    /// Deadlines skipped after overruns.
    pub missed_deadlines: u64,
    /// Records the daemon's logger queue dropped.
    pub dropped_records: u64,
    /// Records per per-tick channel, in the order `/sensor`, `/command`,
    /// `/controller`, `/timing`.
    pub channel_records: [u64; 4],
    /// How late the loop woke after its deadlines.
    pub wake_latency: Percentiles,
    /// From wake to command published.
    pub compute_time: Percentiles,
    /// The part of it in iceoryx2 (taking the sample, publishing the command).
    pub ipc_time: Percentiles,
    /// The part of it in the controller's step (with one clock read).
    pub controller_time: Percentiles,
    /// The law the daemon ran (`dlqr` or `mpc`, from its start-up event).
    pub controller: String,
    /// `controller = "mpc"`: the MPC's solve, over the ticks that solved it (the
    /// `/timing` records with a nonzero `mpc_ns`); zeros for the DLQR.
    pub mpc_time: Percentiles,
    /// Ticks whose voltage was the MPC's proposal.
    pub mpc_ticks: u64,
    /// Balancing ticks of an MPC run in which the DLQR law acted in its place (the
    /// solve failed, overran its budget or was not finite).
    pub mpc_fallback_ticks: u64,
    /// Heap allocations of the loop's thread outside iceoryx2's send, from the
    /// shutdown event; `None` when the log does not say.
    pub loop_allocations: Option<u64>,
    /// Largest |roll| after the push, deg: the true one ([`Self::roll_source`]).
    pub peak_roll_deg: f64,
    /// Roll at the end, deg: the true one as of the newest command the simulator
    /// received ([`SimTruth::as_of_ns`]), or `/sensor`'s at the last tick.
    pub final_roll_deg: f64,
    /// RMS roll over the last second, deg: the true one over the simulator's last
    /// second of steps ([`SimTruth::rms_roll_last_second_deg`]), or `/sensor`'s over
    /// the last second of ticks. Below
    /// [`crate::offline::BALANCED_RMS_ROLL_DEG`] (and no fall, no safe state) is
    /// balanced.
    pub final_rms_roll_deg: f64,
    /// Where the three rolls above come from: `simulator` (its truth) or `sensor` (the
    /// log's `/sensor`, only when the simulator reported no truth).
    pub roll_source: RollSource,
    /// The simulator's last `truth` event, as it reported it; `None` when it reported
    /// none (it never let the bicycle go, or died before its first).
    pub truth: Option<SimTruth>,
    /// The same figures from the log's `/sensor`: what the daemon balanced on, in raw
    /// mode its estimate, in ideal mode the state a sensor delay ago.
    pub sensor_roll: RollFigures,
    /// What the daemon balanced on: `raw` (the estimate) or `ideal` (the exact state);
    /// [`Self::sensor_roll`] and the settling time are of what it used.
    pub sensors: SensorMode,
    /// Time after the push from which the `/sensor` roll (what the daemon used, see
    /// [`Self::sensors`]; not the truth, which the simulator reports only once a second)
    /// stays within 2 % of its peak, or three times its final RMS, s; `None` when it
    /// never does.
    pub settling_time_s: Option<f64>,
    /// The command from [`AT_REST_AFTER_S`] after the release on; `None` when fewer
    /// than two commands were logged then.
    pub command_at_rest: Option<CommandAtRest>,
    /// Largest |pendulum rate| after the push, deg/s.
    pub peak_pendulum_rate_deg_s: f64,
    /// Largest |voltage| commanded, V.
    pub peak_voltage_v: f64,
    /// Safe-state transitions and injected faults, in time order.
    pub faults: Vec<FaultEntry>,
    /// The simulator's dead-man events (seconds after the push).
    pub dead_man_events_s: Vec<f64>,
    /// Exit status of `run` and `sim` (`None` when killed by a signal).
    pub exit_codes: [Option<i32>; 2],
}

impl DemoSummary {
    /// The summary as text, one figure per line.
    pub fn to_text(&self) -> String {
        let p = |x: &Percentiles| {
            format!(
                "p50 {:.1} us, p99 {:.1} us, max {:.1} us",
                x.p50_us, x.p99_us, x.max_us
            )
        };
        let mut out = String::new();
        out.push_str(&format!(
            "standstill demo: {} Hz, push {} deg/s, {:.1} s after the push, on {}\n",
            self.rate_hz,
            self.kick_deg_s,
            self.duration_s,
            match self.sensors {
                SensorMode::Raw => "raw sensors and the estimator",
                SensorMode::Ideal => "the exact state",
            }
        ));
        out.push_str(&format!("  log             {}\n", self.log));
        out.push_str(&format!(
            "  ticks           {} (records per channel: sensor {}, command {}, controller {}, timing {})\n",
            self.ticks,
            self.channel_records[0],
            self.channel_records[1],
            self.channel_records[2],
            self.channel_records[3]
        ));
        out.push_str(&format!("  missed deadlines {}\n", self.missed_deadlines));
        out.push_str(&format!("  dropped records {}\n", self.dropped_records));
        out.push_str(&format!("  wake latency    {}\n", p(&self.wake_latency)));
        out.push_str(&format!("  compute time    {}\n", p(&self.compute_time)));
        out.push_str(&format!("    of it IPC     {}\n", p(&self.ipc_time)));
        out.push_str(&format!("    controller    {}\n", p(&self.controller_time)));
        if self.controller == "mpc" {
            out.push_str(&format!("    MPC solve     {}\n", p(&self.mpc_time)));
            out.push_str(&format!(
                "  controller      mpc: {} ticks its proposal, {} the DLQR fallback\n",
                self.mpc_ticks, self.mpc_fallback_ticks
            ));
        } else {
            out.push_str(&format!("  controller      {}\n", self.controller));
        }
        if let Some(n) = self.loop_allocations {
            out.push_str(&format!(
                "  loop allocations {n} (outside iceoryx2's send)\n"
            ));
        }
        let estimate = match self.sensors {
            SensorMode::Raw => "the estimate",
            SensorMode::Ideal => "the state a sensor delay ago",
        };
        let source = match (self.roll_source, &self.truth) {
            (RollSource::Simulator, Some(truth)) if truth.at_stop => {
                "true roll, from the simulator".to_owned()
            }
            (RollSource::Simulator, Some(truth)) => format!(
                "true roll, from the simulator as of t = {:.2} s: it stopped without its last report",
                truth.as_of_t_s
            ),
            _ => match self.sensors {
                SensorMode::Raw => "estimate: the simulator reported no truth".to_owned(),
                SensorMode::Ideal => {
                    "from /sensor, the state a sensor delay ago: the simulator reported no truth"
                        .to_owned()
                }
            },
        };
        out.push_str(&format!(
            "  peak roll       {:.3} deg ({source})\n",
            self.peak_roll_deg
        ));
        out.push_str(&format!(
            "  final roll      {:.4} deg (RMS over the last second {:.4} deg)\n",
            self.final_roll_deg, self.final_rms_roll_deg
        ));
        if self.roll_source == RollSource::Simulator {
            let s = &self.sensor_roll;
            out.push_str(&format!(
                "  /sensor roll    peak {:.3} deg, final {:.4} deg, RMS over the last second {:.4} deg ({estimate})\n",
                s.peak_roll_deg, s.final_roll_deg, s.final_rms_roll_deg
            ));
        }
        out.push_str(&match self.settling_time_s {
            Some(t) => format!(
                "  settling time   {t:.2} s (of the /sensor roll, {estimate}: |roll| within 2 % of its peak, or 3x its final RMS)\n"
            ),
            None => "  settling time   not settled (the /sensor roll)\n".to_owned(),
        });
        // On the exact state the command at rest is micro-volts: three significant
        // digits, not three decimals.
        let volts = |v: f64| {
            if v == 0.0 || v.abs() >= 0.01 {
                format!("{v:.3}")
            } else {
                format!("{v:.2e}")
            }
        };
        out.push_str(&match &self.command_at_rest {
            Some(c) => format!(
                "  command at rest: RMS {} V, peak to peak {} V, tick-to-tick RMS {} V ({} commands from {AT_REST_AFTER_S} s after the release)\n",
                volts(c.rms_v),
                volts(c.peak_to_peak_v),
                volts(c.tick_to_tick_rms_v),
                c.commands
            ),
            None => format!(
                "  command at rest: fewer than two commands from {AT_REST_AFTER_S} s after the release\n"
            ),
        });
        out.push_str(&format!(
            "  peak pendulum rate {:.1} deg/s, peak voltage {:.2} V\n",
            self.peak_pendulum_rate_deg_s, self.peak_voltage_v
        ));
        if self.faults.is_empty() {
            out.push_str("  faults          none\n");
        } else {
            out.push_str("  faults\n");
            for f in &self.faults {
                out.push_str(&format!(
                    "    t = {:7.3} s  {:6}  {:14} {}\n",
                    f.t_s, f.source, f.kind, f.detail
                ));
            }
        }
        out.push_str(&format!(
            "  result          {}\n",
            if self.balanced {
                "BALANCED"
            } else {
                "NOT BALANCED"
            }
        ));
        out
    }
}

/// An event line of the simulator's standard output.
#[derive(Debug, Clone)]
struct SimEvent {
    event: String,
    stamp_ns: u64,
    t_s: f64,
    json: serde_json::Value,
}

fn spawn(exe: &Path, args: &[String], capture_stdout: bool) -> Result<Child, DaemonError> {
    let mut command = Command::new(exe);
    command
        .args(args)
        .stdin(Stdio::null())
        .stderr(Stdio::inherit());
    command.stdout(if capture_stdout {
        Stdio::piped()
    } else {
        Stdio::null()
    });
    command.spawn().map_err(|source| DaemonError::Os {
        context: format!("starting {} {args:?}", exe.display()),
        source,
    })
}

/// The daemon child, as the demo's errors name it.
const RUN: &str = "standstilld run";
/// The simulator child, as the demo's errors name it.
const SIM: &str = "standstilld sim";

/// Sends SIGTERM to `child` (named `name`) and waits up to `grace` for the exit; kills
/// it after that.
fn terminate(
    child: &mut Child,
    name: &'static str,
    grace: Duration,
) -> Result<ExitStatus, DaemonError> {
    if let Ok(Some(status)) = child.try_wait() {
        return Ok(status);
    }
    let _ = rt::send_signal(child.id(), libc::SIGTERM);
    let start = Instant::now();
    loop {
        match child.try_wait() {
            Ok(Some(status)) => return Ok(status),
            Ok(None) if start.elapsed() < grace => std::thread::sleep(Duration::from_millis(10)),
            Ok(None) => {
                let _ = child.kill();
                let status = child.wait().map_err(|source| DaemonError::Os {
                    context: "waiting for a child".into(),
                    source,
                })?;
                return Err(DaemonError::DemoChildKilled {
                    child: name,
                    grace,
                    status,
                });
            }
            Err(source) => {
                return Err(DaemonError::Os {
                    context: "waiting for a child".into(),
                    source,
                });
            }
        }
    }
}

/// Runs the demo and returns its summary.
///
/// # Errors
/// A child that cannot start, fails early or does not stop; a log that cannot be
/// read. A bicycle that falls is not an error: the summary says `balanced: false`.
pub fn demo(options: &DemoOptions) -> Result<DemoSummary, DaemonError> {
    let exe = std::env::current_exe().map_err(|source| DaemonError::Os {
        context: "finding this executable".into(),
        source,
    })?;
    // Check the configuration here, so that a bad one fails before any child starts.
    let mut daemon = DaemonConfig::load(options.config.as_deref())?;
    daemon.sim.initial_roll_rate_deg_s = options.kick_deg_s;
    if let Some(path) = &options.plant {
        daemon.sim.plant = crate::plant_config::PlantConfig::load(path)?;
    }
    let loaded = &mut daemon.controller;
    let config = &mut loaded.config;
    config.rate_hz = options.rate_hz;
    config.sensors.mode = options.sensors;
    // A preset file named relative to the configuration stays the same file.
    if config.preset.ends_with(".toml") && Path::new(&config.preset).is_relative() {
        config.preset = loaded.base_dir.join(&config.preset).display().to_string();
    }
    config.validate(&loaded.origin)?;
    daemon.validate()?;
    for spec in &options.faults {
        crate::simulated_driver::parse_fault(spec)?;
    }
    // The daemon child checks the same, but a refusal here is the demo's configuration
    // error (exit 2) rather than a child that exited early.
    if let Some(address) = options.live {
        crate::live_gate::live_token(address, options.live_token_file.as_deref())?;
    }

    let unique = format!(
        "standstill-demo-{}-{}",
        std::process::id(),
        rt::monotonic_ns() % 1_000_000_000_000
    );
    daemon.ipc.service_prefix = unique.clone();
    let log = demo_log_path(&options.log)?;
    daemon.log.path = Some(log.clone());
    // Both children read the same effective configuration from one file.
    let config_text = daemon
        .to_table()
        .and_then(|table| toml::to_string(&table))
        .map_err(DaemonError::DemoConfig)?;
    let config_path = std::env::temp_dir().join(format!("{unique}.toml"));
    std::fs::write(&config_path, config_text).map_err(|source| DaemonError::Os {
        context: format!("writing {}", config_path.display()),
        source,
    })?;
    let result = demo_with_config(options, &exe, &config_path, &daemon.ipc, &log);
    let _ = std::fs::remove_file(&config_path);
    result
}

/// The file the demo's log goes to for `--log PATH`. An existing directory gets a new
/// file, named as `run` names the files of its log directory
/// ([`log_files::new_file_path`]), so that every demo run keeps its log there. Any
/// other path is the file itself: its directory is created when missing, and a
/// previous log there is moved aside to [`previous_log_path`].
///
/// # Errors
/// A directory that cannot be created, a previous log that cannot be moved, a log
/// directory whose every name is taken.
pub fn demo_log_path(path: &Path) -> Result<PathBuf, DaemonError> {
    if path.is_dir() {
        return Ok(log_files::new_file_path(path)?);
    }
    if let Some(parent) = path.parent()
        && !parent.as_os_str().is_empty()
    {
        std::fs::create_dir_all(parent).map_err(|source| DaemonError::Os {
            context: format!("creating the directory of {}", path.display()),
            source,
        })?;
    }
    rotate_previous_demo_log(path)?;
    Ok(path.to_path_buf())
}

/// Where the demo moves the previous log at `log`: `NAME.prev.mcap` beside it.
pub fn previous_log_path(log: &Path) -> PathBuf {
    let stem = log
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    log.with_file_name(format!("{stem}.prev.mcap"))
}

/// `standstilld run` never overwrites a log, so a demo run again on the same `--log`
/// (`scripts/demo` always writes `standstill-demo.mcap`) first moves its previous log
/// aside to [`previous_log_path`], replacing the one before, and says so: the demo
/// keeps its last two logs, explicitly.
fn rotate_previous_demo_log(log: &Path) -> Result<(), DaemonError> {
    if !log.exists() {
        return Ok(());
    }
    let previous = previous_log_path(log);
    std::fs::rename(log, &previous).map_err(|source| DaemonError::Os {
        context: format!(
            "moving the previous demo log {} to {}",
            log.display(),
            previous.display()
        ),
        source,
    })?;
    eprintln!(
        "standstill demo: moved the previous log {} to {}",
        log.display(),
        previous.display()
    );
    Ok(())
}

fn demo_with_config(
    options: &DemoOptions,
    exe: &Path,
    config_path: &Path,
    ipc: &crate::config::IpcConfig,
    log: &Path,
) -> Result<DemoSummary, DaemonError> {
    let unique = &ipc.service_prefix;
    let safety_net_s = options.duration_s + 60.0;
    let common = [
        "--config".to_owned(),
        config_path.display().to_string(),
        "--stop-after-s".to_owned(),
        safety_net_s.to_string(),
    ];
    let mut run_args = vec!["run".to_owned()];
    run_args.extend(common.iter().cloned());
    if let Some(live) = options.live {
        run_args.extend(["--live".to_owned(), live.to_string()]);
        if let Some(token_file) = &options.live_token_file {
            run_args.extend([
                "--live-token-file".to_owned(),
                token_file.display().to_string(),
            ]);
        }
    }
    let mut sim_args = vec!["sim".to_owned()];
    sim_args.extend(common.iter().cloned());
    for spec in &options.faults {
        sim_args.extend(["--fault".to_owned(), spec.clone()]);
    }

    eprintln!(
        "standstill demo: services under `{unique}`, log {}",
        log.display()
    );
    // The driver first, as on a bike: the daemon then connects to it before its first
    // tick (iceoryx2's connection set-up, which maps memory and allocates, stays out of
    // the loop; the summary's loop allocations say so).
    let mut sim_child = spawn(exe, &sim_args, true)?;
    let (events_tx, events_rx) = mpsc::channel::<SimEvent>();
    let reader = sim_child.stdout.take().map(|stdout| {
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                let Ok(json) = serde_json::from_str::<serde_json::Value>(&line) else {
                    continue;
                };
                let event = SimEvent {
                    event: json["event"].as_str().unwrap_or("").to_owned(),
                    stamp_ns: json["stamp_ns"].as_u64().unwrap_or(0),
                    t_s: json["t_s"].as_f64().unwrap_or(0.0),
                    json,
                };
                if events_tx.send(event).is_err() {
                    break;
                }
            }
        })
    });
    // Its `start` event comes once its ports are open; a driver that never says so is
    // waited for no longer than this, and the daemon connects to it when it comes.
    let mut early_events = Vec::new();
    let waited = Instant::now();
    while waited.elapsed() < Duration::from_secs(10) {
        match events_rx.recv_timeout(Duration::from_millis(50)) {
            Ok(event) => {
                let started = event.event == "start";
                early_events.push(event);
                if started {
                    break;
                }
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        }
    }
    let mut run_child = match spawn(exe, &run_args, false) {
        Ok(c) => c,
        Err(e) => {
            let _ = terminate(&mut sim_child, SIM, Duration::from_secs(5));
            return Err(e);
        }
    };

    let result = supervise(options, ipc, &mut run_child, &mut sim_child, &events_rx);
    // Whatever happened, stop both: the daemon first, then the driver.
    let run_status = terminate(&mut run_child, RUN, Duration::from_secs(15));
    let sim_status = terminate(&mut sim_child, SIM, Duration::from_secs(5));
    if let Some(reader) = reader {
        let _ = reader.join();
    }
    let mut sim_events = early_events;
    sim_events.extend(result?);
    sim_events.extend(events_rx.try_iter());
    let run_status = run_status?;
    let sim_status = sim_status?;
    if !run_status.success() {
        return Err(DaemonError::DemoChildFailed {
            child: RUN,
            status: run_status,
        });
    }
    let exit_fault = options.faults.iter().any(|f| f.starts_with("exit@"));
    if !sim_status.success() && !exit_fault {
        return Err(DaemonError::DemoChildFailed {
            child: SIM,
            status: sim_status,
        });
    }
    let contents = read_log(log)?;
    Ok(summarize(
        &contents,
        &sim_events,
        options,
        log,
        [run_status.code(), sim_status.code()],
    ))
}

/// How long the demo holds the bicycle still before arming on raw sensors.
const RAW_HOLD: Duration = Duration::from_secs(3);

/// Arms the daemon as a person would once both children are up (retrying while the
/// daemon is not yet there or has no sample yet), waits for the release, then for the
/// duration, watching both children.
fn supervise(
    options: &DemoOptions,
    ipc: &crate::config::IpcConfig,
    run_child: &mut Child,
    sim_child: &mut Child,
    events: &mpsc::Receiver<SimEvent>,
) -> Result<Vec<SimEvent>, DaemonError> {
    let mut received = Vec::new();
    let start_timeout = Duration::from_secs(30);
    let started = Instant::now();
    let mut released_at: Option<Instant> = None;
    let sim_may_exit = options.faults.iter().any(|f| f.starts_with("exit@"));
    let mut armed = false;
    let mut last_refusal = None;
    // On raw sensors a person holds the bicycle still a moment before arming, so that
    // the estimator learns the gyro's bias (its pole's time constant is about 1.7 s).
    let hold = match options.sensors {
        SensorMode::Raw => RAW_HOLD,
        SensorMode::Ideal => Duration::ZERO,
    };
    loop {
        if !armed && started.elapsed() >= hold {
            match arming::request(ipc, Action::Arm, Duration::from_millis(200)) {
                Ok((RequestResult::Accepted, _)) => {
                    eprintln!("standstill demo: armed");
                    armed = true;
                }
                Ok((refused, status)) => {
                    last_refusal = Some(arming::describe(Action::Arm, refused, &status));
                    std::thread::sleep(Duration::from_millis(50));
                }
                // The daemon is not up yet.
                Err(DaemonError::NoDaemon { .. }) => {}
                Err(e) => return Err(e),
            }
        }
        while let Ok(event) = events.try_recv() {
            if event.event == "released" && released_at.is_none() {
                released_at = Some(Instant::now());
            }
            received.push(event);
        }
        if let Ok(Some(status)) = run_child.try_wait() {
            return Err(DaemonError::DemoChildExited { child: RUN, status });
        }
        if let Ok(Some(status)) = sim_child.try_wait()
            && !(sim_may_exit && released_at.is_some())
        {
            return Err(DaemonError::DemoChildExited { child: SIM, status });
        }
        match released_at {
            None if started.elapsed() > start_timeout => {
                return Err(DaemonError::DemoNotBalancing {
                    waited: start_timeout,
                    last_answer: last_refusal,
                });
            }
            Some(t) if t.elapsed().as_secs_f64() >= options.duration_s => return Ok(received),
            _ => std::thread::sleep(Duration::from_millis(20)),
        }
    }
}

fn summarize(
    contents: &LogContents,
    sim_events: &[SimEvent],
    options: &DemoOptions,
    log: &Path,
    exit_codes: [Option<i32>; 2],
) -> DemoSummary {
    let release = sim_events
        .iter()
        .find(|e| e.event == "released")
        .map(|e| e.stamp_ns);
    summarize_inner(contents, release, sim_events, options, log, exit_codes)
}

fn summarize_inner(
    contents: &LogContents,
    release_stamp_ns: Option<u64>,
    sim_events: &[SimEvent],
    options: &DemoOptions,
    log: &Path,
    exit_codes: [Option<i32>; 2],
) -> DemoSummary {
    let empty = standstill_log::ChannelColumns::default();
    let channel = |name: &str| contents.channels.get(name).unwrap_or(&empty);
    let sensor = channel(standstill_log::CHANNEL_SENSOR);
    let command = channel(standstill_log::CHANNEL_COMMAND);
    let controller = channel(standstill_log::CHANNEL_CONTROLLER);
    let timing = channel(standstill_log::CHANNEL_TIMING);
    let ints = |c: &standstill_log::ChannelColumns, name: &str| -> Vec<u64> {
        c.integers.get(name).cloned().unwrap_or_default()
    };
    let floats = |c: &standstill_log::ChannelColumns, name: &str| -> Vec<f64> {
        c.fields.get(name).cloned().unwrap_or_default()
    };

    let deadlines = ints(timing, "deadline_ns");
    let missed: u64 = ints(timing, "missed_ticks").iter().sum();
    let dropped_in_records = ints(timing, "dropped_records").last().copied().unwrap_or(0);
    let shutdown = ShutdownEvent::of(contents).unwrap_or_default();
    let dropped_at_shutdown = shutdown.dropped_records.unwrap_or(dropped_in_records);
    let controller_kind = StartupEvent::of(contents)
        .and_then(|s| s.controller_kind)
        .unwrap_or_default()
        .name()
        .to_owned();
    let laws = ints(controller, "law");
    let count_law = |pred: fn(standstill_controller::Law) -> bool| {
        laws.iter()
            .filter(|&&code| pred(standstill_controller::Law::of_logged(code)))
            .count() as u64
    };
    let mpc_ticks = count_law(|l| l == standstill_controller::Law::Mpc);
    let mpc_fallback_ticks = count_law(|l| matches!(l, standstill_controller::Law::Fallback(_)));
    let mpc_ns: Vec<u64> = ints(timing, "mpc_ns")
        .into_iter()
        .filter(|&ns| ns > 0)
        .collect();
    let loop_allocations = shutdown
        .timing
        .filter(|_| shutdown.allocation_counting == Some(true))
        .map(|t| t.loop_allocations);
    let command_stamps = ints(command, "stamp_ns");
    let modes = ints(controller, "mode");
    // Without the simulator's release event: the first balancing tick's command (the
    // one that would have released it), else the first tick.
    let armed_ns = modes
        .iter()
        .position(|&m| m == u64::from(ModeKind::Balancing.code()))
        .and_then(|i| command_stamps.get(i).copied());
    let release_ns = release_stamp_ns
        .or(armed_ns)
        .or_else(|| deadlines.first().copied())
        .unwrap_or(0);
    let t_of = |stamp_ns: u64| (stamp_ns as f64 - release_ns as f64) * 1e-9;

    let roll = floats(sensor, "roll_rad");
    let pendulum_rate = floats(sensor, "pendulum_rate_rad_s");
    let voltage = floats(command, "voltage_v");
    let after: Vec<usize> = (0..roll.len().min(deadlines.len()))
        .filter(|&i| deadlines[i] >= release_ns)
        .collect();
    let peak_roll = after.iter().map(|&i| roll[i].abs()).fold(0.0, f64::max);
    let final_roll = roll.last().copied().unwrap_or(f64::NAN);
    // The RMS roll over the last second: on raw sensors the roll wobbles with the
    // noise, so one tick's value would judge the noise rather than the balance.
    let last_second: Vec<f64> = after
        .iter()
        .filter(|&&i| {
            deadlines
                .last()
                .is_some_and(|&end| end - deadlines[i] < 1_000_000_000)
        })
        .map(|&i| roll[i])
        .collect();
    let final_rms_roll = if last_second.is_empty() {
        f64::NAN
    } else {
        (last_second.iter().map(|r| r * r).sum::<f64>() / last_second.len() as f64).sqrt()
    };
    let sensor_roll = RollFigures {
        peak_roll_deg: peak_roll.to_degrees(),
        final_roll_deg: final_roll.to_degrees(),
        final_rms_roll_deg: final_rms_roll.to_degrees(),
    };
    // The simulator's newest report of the truth: the last `truth` event it printed.
    let truth = sim_events
        .iter()
        .rev()
        .filter(|e| e.event == "truth")
        .find_map(|e| SimTruth::deserialize(&e.json).ok());
    let (rolls, roll_source) = match &truth {
        Some(t) => (
            RollFigures {
                peak_roll_deg: t.peak_roll_deg,
                final_roll_deg: t.final_roll_deg,
                final_rms_roll_deg: t.rms_roll_last_second_deg,
            },
            RollSource::Simulator,
        ),
        None => (sensor_roll, RollSource::Sensor),
    };
    let rest_from_ns = release_ns.saturating_add((AT_REST_AFTER_S * 1e9).round() as u64);
    let at_rest: Vec<f64> = command_stamps
        .iter()
        .zip(&voltage)
        .filter(|&(&stamp, _)| stamp >= rest_from_ns)
        .map(|(_, &v)| v)
        .collect();
    let command_at_rest = CommandAtRest::of(rest_from_ns, &at_rest);
    // Settled: within 2 % of the peak, or within three times that RMS when the noise
    // keeps the roll wider than 2 % of the peak.
    let band = (0.02 * peak_roll).max(3.0 * final_rms_roll);
    let after_t: Vec<f64> = after.iter().map(|&i| t_of(deadlines[i]).max(0.0)).collect();
    let after_roll: Vec<f64> = after.iter().map(|&i| roll[i]).collect();
    let settling_time_s = settling_time(&after_t, &after_roll, band);
    let peak_pendulum_rate = after
        .iter()
        .filter_map(|&i| pendulum_rate.get(i))
        .map(|v| v.abs())
        .fold(0.0, f64::max);
    let peak_voltage = voltage.iter().map(|v| v.abs()).fold(0.0, f64::max);

    let mut faults = Vec::new();
    for (stamp_ns, event) in ModeEvent::all(contents) {
        if event.to == ModeKind::Safe {
            faults.push(FaultEntry {
                source: "daemon".into(),
                t_s: t_of(stamp_ns),
                kind: event
                    .reason_kind
                    .map_or("", SafeReasonKind::name)
                    .to_owned(),
                detail: event.reason.unwrap_or_default(),
            });
        }
    }
    let mut dead_man_events_s = Vec::new();
    for event in sim_events {
        match event.event.as_str() {
            "fault" => {
                if let Ok(fault) = FaultEvent::deserialize(&event.json) {
                    faults.push(FaultEntry {
                        source: "sim".into(),
                        t_s: event.t_s,
                        kind: fault.kind,
                        detail: format!("injected at t = {} s", fault.at_s),
                    });
                }
            }
            "fell" => faults.push(FaultEntry {
                source: "sim".into(),
                t_s: event.t_s,
                kind: "fell".into(),
                detail: "the bicycle lies on the ground".into(),
            }),
            "dead_man" => dead_man_events_s.push(t_of(event.stamp_ns)),
            _ => {}
        }
    }
    faults.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
    let duration_s = deadlines
        .last()
        .map(|&last| t_of(last).max(0.0))
        .unwrap_or(0.0);
    let went_safe = faults.iter().any(|f| f.source == "daemon");
    let balanced = rolls.final_rms_roll_deg.is_finite()
        && rolls.final_rms_roll_deg < crate::offline::BALANCED_RMS_ROLL_DEG
        && !truth.is_some_and(|t| t.fell)
        && !went_safe
        && !roll.is_empty();

    DemoSummary {
        balanced,
        log: log.display().to_string(),
        rate_hz: options.rate_hz,
        kick_deg_s: options.kick_deg_s,
        duration_s,
        ticks: timing.len() as u64,
        missed_deadlines: missed,
        dropped_records: dropped_at_shutdown,
        channel_records: [
            sensor.len() as u64,
            command.len() as u64,
            controller.len() as u64,
            timing.len() as u64,
        ],
        wake_latency: Percentiles::of_ns(&ints(timing, "wake_latency_ns")),
        compute_time: Percentiles::of_ns(&ints(timing, "compute_ns")),
        ipc_time: Percentiles::of_ns(&ints(timing, "ipc_ns")),
        controller_time: Percentiles::of_ns(&ints(timing, "controller_ns")),
        controller: controller_kind,
        mpc_time: Percentiles::of_ns(&mpc_ns),
        mpc_ticks,
        mpc_fallback_ticks,
        loop_allocations,
        peak_roll_deg: rolls.peak_roll_deg,
        final_roll_deg: rolls.final_roll_deg,
        final_rms_roll_deg: rolls.final_rms_roll_deg,
        roll_source,
        truth,
        sensor_roll,
        sensors: options.sensors,
        settling_time_s,
        command_at_rest,
        peak_pendulum_rate_deg_s: peak_pendulum_rate.to_degrees(),
        peak_voltage_v: peak_voltage,
        faults,
        dead_man_events_s,
        exit_codes,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_percentiles() {
        let values: Vec<u64> = (1..=100).map(|v| v * 1000).collect();
        let p = Percentiles::of_ns(&values);
        assert_eq!((p.p50_us, p.p99_us, p.max_us), (50.0, 99.0, 100.0));
        let p = Percentiles::of_ns(&[7000]);
        assert_eq!((p.p50_us, p.p99_us, p.max_us), (7.0, 7.0, 7.0));
        assert_eq!(Percentiles::of_ns(&[]), Percentiles::default());
    }

    #[test]
    fn the_command_at_rest_by_hand() {
        // 0, 3, 4, 1 V: RMS sqrt((0 + 9 + 16 + 1) / 4) = sqrt(6.5); peak to peak 4 - 0;
        // the changes 3, 1, -3: RMS sqrt((9 + 1 + 9) / 3) = sqrt(19 / 3).
        let c = CommandAtRest::of(42, &[0.0, 3.0, 4.0, 1.0]).expect("four commands");
        assert_eq!((c.from_stamp_ns, c.commands), (42, 4));
        assert!((c.rms_v - 6.5_f64.sqrt()).abs() < 1e-12, "{c:?}");
        assert!((c.peak_to_peak_v - 4.0).abs() < 1e-12, "{c:?}");
        assert!(
            (c.tick_to_tick_rms_v - (19.0_f64 / 3.0).sqrt()).abs() < 1e-12,
            "{c:?}"
        );
        // A constant command: its RMS is its value, with no spread and no change.
        let c = CommandAtRest::of(0, &[-2.0; 5]).expect("five commands");
        assert_eq!(
            (c.rms_v, c.peak_to_peak_v, c.tick_to_tick_rms_v),
            (2.0, 0.0, 0.0)
        );
        // Alternating +-1 V: RMS 1, peak to peak 2, every change 2.
        let c = CommandAtRest::of(0, &[1.0, -1.0, 1.0, -1.0]).expect("four commands");
        assert_eq!(
            (c.rms_v, c.peak_to_peak_v, c.tick_to_tick_rms_v),
            (1.0, 2.0, 2.0)
        );
        // One command has no change.
        assert_eq!(CommandAtRest::of(0, &[1.0]), None);
        assert_eq!(CommandAtRest::of(0, &[]), None);
    }

    /// A log of `n` ticks at 100 Hz from 1 s (`CLOCK_MONOTONIC`), the roll on `/sensor`
    /// `roll(i)` rad, the command `voltage(i)` V stamped at the tick's deadline.
    fn synthetic_log(
        n: usize,
        roll: impl Fn(usize) -> f64,
        voltage: impl Fn(usize) -> f64,
    ) -> LogContents {
        let stamps: Vec<u64> = (0..n as u64)
            .map(|i| 1_000_000_000 + i * 10_000_000)
            .collect();
        let columns = |fields: Vec<(&str, Vec<f64>)>, integers: Vec<(&str, Vec<u64>)>| {
            standstill_log::ChannelColumns {
                log_time_ns: stamps.clone(),
                fields: fields.into_iter().map(|(k, v)| (k.to_owned(), v)).collect(),
                integers: integers
                    .into_iter()
                    .map(|(k, v)| (k.to_owned(), v))
                    .collect(),
            }
        };
        let mut channels = std::collections::BTreeMap::new();
        channels.insert(
            standstill_log::CHANNEL_SENSOR.to_owned(),
            columns(vec![("roll_rad", (0..n).map(&roll).collect())], vec![]),
        );
        channels.insert(
            standstill_log::CHANNEL_COMMAND.to_owned(),
            columns(
                vec![("voltage_v", (0..n).map(&voltage).collect())],
                vec![("stamp_ns", stamps.clone())],
            ),
        );
        channels.insert(
            standstill_log::CHANNEL_CONTROLLER.to_owned(),
            columns(vec![], vec![("mode", vec![1; n])]),
        );
        channels.insert(
            standstill_log::CHANNEL_TIMING.to_owned(),
            columns(vec![], vec![("deadline_ns", stamps.clone())]),
        );
        LogContents {
            channels,
            events: Vec::new(),
            recovery: standstill_log::Recovery {
                complete: true,
                messages: 0,
                chunks: 0,
                bytes_read: 0,
                bytes_total: 0,
                stop_reason: None,
            },
            clock_offset_ns: None,
            clock: None,
        }
    }

    fn event(name: &str, stamp_ns: u64, json: serde_json::Value) -> SimEvent {
        SimEvent {
            event: name.to_owned(),
            stamp_ns,
            t_s: 0.0,
            json,
        }
    }

    #[test]
    fn the_rolls_are_the_simulators_truth_and_the_sensor_only_without_it() {
        // 3 s of ticks; the logged roll (an estimate gone wild) 100 deg throughout.
        let log = synthetic_log(
            300,
            |_| 100_f64.to_radians(),
            |i| if i % 2 == 0 { 1.0 } else { -1.0 },
        );
        let options = DemoOptions::default();
        let path = Path::new("synthetic.mcap");
        let released = event("released", 1_000_000_000, serde_json::json!({}));
        let truth = |fell: bool| SimTruth {
            as_of_ns: 3_990_000_000,
            as_of_t_s: 2.99,
            peak_roll_deg: 5.0,
            rms_roll_last_second_deg: 0.25,
            rms_window_s: 1.0,
            final_roll_deg: -0.125,
            falls: u64::from(fell),
            fell,
            at_stop: true,
        };
        let truth_event = |t: SimTruth| {
            event(
                "truth",
                t.as_of_ns,
                serde_json::to_value(t).unwrap_or_default(),
            )
        };
        // An older periodic report, then the last one: the last is taken.
        let older = SimTruth {
            peak_roll_deg: 1.0,
            at_stop: false,
            ..truth(false)
        };
        let events = [
            released.clone(),
            truth_event(older),
            truth_event(truth(false)),
        ];
        let summary = summarize_inner(
            &log,
            Some(1_000_000_000),
            &events,
            &options,
            path,
            [Some(0); 2],
        );
        assert_eq!(summary.roll_source, RollSource::Simulator);
        assert_eq!(summary.truth, Some(truth(false)));
        assert_eq!(
            (
                summary.peak_roll_deg,
                summary.final_roll_deg,
                summary.final_rms_roll_deg
            ),
            (5.0, -0.125, 0.25)
        );
        assert!((summary.sensor_roll.peak_roll_deg - 100.0).abs() < 1e-9);
        assert!(summary.balanced, "{}", summary.to_text());
        let text = summary.to_text();
        assert!(
            text.contains("peak roll       5.000 deg (true roll, from the simulator)"),
            "{text}"
        );
        // From 2 s after the release: the ticks from 3 s on, +-1 V alternating.
        let rest = summary.command_at_rest.expect("the command at rest");
        assert_eq!((rest.from_stamp_ns, rest.commands), (3_000_000_000, 100));
        assert_eq!(
            (rest.rms_v, rest.peak_to_peak_v, rest.tick_to_tick_rms_v),
            (1.0, 2.0, 2.0)
        );
        assert!(
            text.contains(
                "command at rest: RMS 1.000 V, peak to peak 2.000 V, tick-to-tick RMS 2.000 V"
            ),
            "{text}"
        );

        // A bicycle that fell did not balance, whatever its last second.
        let events = [released.clone(), truth_event(truth(true))];
        let summary = summarize_inner(
            &log,
            Some(1_000_000_000),
            &events,
            &options,
            path,
            [Some(0); 2],
        );
        assert!(!summary.balanced, "{}", summary.to_text());

        // No truth: the logged roll, and the text says it is the estimate.
        let summary = summarize_inner(
            &log,
            Some(1_000_000_000),
            &[released],
            &options,
            path,
            [Some(0); 2],
        );
        assert_eq!(
            (summary.roll_source, summary.truth),
            (RollSource::Sensor, None)
        );
        assert!((summary.peak_roll_deg - 100.0).abs() < 1e-9);
        assert!(!summary.balanced);
        let text = summary.to_text();
        assert!(
            text.contains("(estimate: the simulator reported no truth)"),
            "{text}"
        );
    }
}
