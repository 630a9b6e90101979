//! `standstilld`: the bicycle's control-loop daemon, its simulated motor driver, the
//! demo, the configuration check, and a log's replay and report. Exit status: 0
//! success, 1 run-time failure (for `report`, also a file that is not a log),
//! 2 a bad configuration or unstable gains, 3 the demo's bicycle did not balance, 4 a
//! replay of a log through its own controller did not reproduce its commands, 5 the
//! daemon refused an arm request (the message says why).

use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use standstill_controller::config::SensorMode;
use standstill_controller::{ControllerError, gains};
use standstill_daemon::DaemonError;
use standstill_daemon::alloc_count::CountingAllocator;
use standstill_daemon::arming::{self, Action, StatusReport};
use standstill_daemon::config::{DaemonConfig, IpcConfig, PlantConfig};
use standstill_daemon::control_loop::{self, RunOptions};
use standstill_daemon::demo::{DemoOptions, demo};
use standstill_daemon::identify_log::{IdentifyLogOptions, run_identify};
use standstill_daemon::replay_log::{ReplayOptions, reestimate_log, replay_log};
use standstill_daemon::simulated_driver::{RespawnDelay, SimOptions, parse_fault, sim};

/// Where `--live` without an address serves (the live view's default).
const DEFAULT_LIVE_ADDRESS: &str = standstill_daemon::control_loop::DEFAULT_LIVE_ADDRESS;

/// Counts each thread's allocations, so that the loop reports its own (none, by design).
#[global_allocator]
static ALLOCATOR: CountingAllocator = CountingAllocator;

#[derive(Parser, Debug)]
#[command(
    name = "standstilld",
    version,
    about = "Balances a standing bicycle with a lateral pendulum"
)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

/// Overrides shared by `run` and `sim` (the demo uses them to give its children a
/// service prefix of their own).
#[derive(clap::Args, Debug)]
struct Overrides {
    /// The configuration file (TOML); the built-in default when absent.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Override `ipc.service_prefix`.
    #[arg(long)]
    prefix: Option<String>,
    /// Override `rate_hz`.
    #[arg(long)]
    rate_hz: Option<f64>,
    /// Stop after this many seconds (a safety net; normally SIGTERM stops).
    #[arg(long)]
    stop_after_s: Option<f64>,
}

/// Which daemon a tool talks to.
#[derive(clap::Args, Debug)]
struct Target {
    /// The daemon's configuration file, for its `[ipc]` (the prefix and the runtime
    /// directory, where its operators' socket is). Default: the installed
    /// `/etc/standstill/standstilld.toml` when there is one, else the built-in
    /// configuration.
    #[arg(long)]
    config: Option<PathBuf>,
    /// The service prefix (overrides the configuration's).
    #[arg(long)]
    prefix: Option<String>,
    /// How long to wait for the daemon's answer, ms.
    #[arg(long, default_value_t = 1000)]
    timeout_ms: u64,
}

/// Where `deploy/README.md` installs the configuration: what a person at the bike's
/// `standstilld arm` means without `--config`.
const INSTALLED_CONFIG: &str = "/etc/standstill/standstilld.toml";

impl Target {
    /// The daemon's `[ipc]`, with the prefix given on the command line.
    fn ipc(&self) -> Result<IpcConfig, DaemonError> {
        let installed = std::path::Path::new(INSTALLED_CONFIG);
        let config = self
            .config
            .as_deref()
            .or_else(|| installed.is_file().then_some(installed));
        let mut ipc = DaemonConfig::load(config)?.ipc;
        if let Some(prefix) = &self.prefix {
            ipc.service_prefix = prefix.clone();
        }
        Ok(ipc)
    }

    fn timeout(&self) -> std::time::Duration {
        std::time::Duration::from_millis(self.timeout_ms)
    }
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// The daemon: read sensor samples, publish motor commands, log every tick.
    Run {
        #[command(flatten)]
        overrides: Overrides,
        /// Write the log to this one file (`log.path`; it must not exist) instead of a
        /// new file in `log.dir`.
        #[arg(long)]
        log: Option<PathBuf>,
        /// Serve the live view over the Foxglove WebSocket protocol, read-only: the
        /// bicycle's scene, the events and the per-tick messages (on raw sensors also
        /// the raw samples and the estimate). `--live` alone serves on 127.0.0.1:8765,
        /// this machine only; `--live ADDR:PORT` on that address, e.g. `0.0.0.0:8765`,
        /// which needs --live-token-file unless it is a loopback address. Off by
        /// default.
        #[arg(
            long,
            value_name = "ADDR:PORT",
            num_args = 0..=1,
            default_missing_value = DEFAULT_LIVE_ADDRESS
        )]
        live: Option<SocketAddr>,
        /// The live view's token: the first line of this file (at least 16 printable
        /// characters; the file readable by its owner only, mode 0600). Clients then
        /// give it, on any address, as `ws://BIKE:8765/?token=TOKEN` or the header
        /// `Authorization: Bearer TOKEN`. It is not encrypted on the way (no TLS).
        #[arg(long, value_name = "PATH", requires = "live")]
        live_token_file: Option<PathBuf>,
    },
    /// The simulated motor driver, with fault injection.
    Sim {
        #[command(flatten)]
        overrides: Overrides,
        /// Override `sim.initial_roll_rate_deg_s`: the push when the bicycle is let go.
        #[arg(long)]
        kick: Option<f64>,
        /// A fault to inject (repeatable): dropout@T:D, nan@T or nan@T:D, freeze@T:D,
        /// kick@T:DEG_PER_S, switch@T:D, exit@T (T, D in seconds after the push).
        #[arg(long = "fault")]
        faults: Vec<String>,
        /// Stand the bicycle up again this many seconds after it fell (upright, at
        /// rest, held until the next arm lets it go with the push); simulated time then
        /// runs on from the first release. Off by default: a fallen bicycle stays down.
        #[arg(long, value_name = "S")]
        respawn: Option<RespawnDelay>,
        /// The simulated bicycle's true make-up: a file of `[sim.plant]`'s keys at its
        /// top level, in place of the configuration's `[sim.plant]` (other parameters,
        /// the IMU's mounting, flipped signs, friction, backlash, delay).
        #[arg(long, value_name = "FILE")]
        plant: Option<PathBuf>,
    },
    /// The main job: sim and run as two processes, a push, a summary.
    Demo {
        /// Seconds to balance after the push.
        #[arg(long, default_value_t = 10.0)]
        duration: f64,
        /// The push: initial roll rate, deg/s.
        #[arg(long, default_value_t = 10.0)]
        kick: f64,
        /// Control-loop rate, Hz.
        #[arg(long, default_value_t = 100.0)]
        rate: f64,
        /// Where to write the MCAP log: a file (a previous one there is moved to
        /// NAME.prev.mcap), or an existing directory (a new file in it each run, named
        /// as `run` names its log directory's files; the summary names it).
        #[arg(long, default_value = "standstill-demo.mcap")]
        log: PathBuf,
        /// Print the summary as one JSON object.
        #[arg(long)]
        json: bool,
        /// A configuration file for both processes.
        #[arg(long)]
        config: Option<PathBuf>,
        /// A fault for the simulator (repeatable; see `sim --help`).
        #[arg(long = "fault")]
        faults: Vec<String>,
        /// Balance on the exact state instead of raw sensors and the estimator.
        #[arg(long)]
        ideal: bool,
        /// Serve the daemon's live view (see `run --live`): `--live` alone on
        /// 127.0.0.1:8765, `--live ADDR:PORT` on that address.
        #[arg(
            long,
            value_name = "ADDR:PORT",
            num_args = 0..=1,
            default_missing_value = DEFAULT_LIVE_ADDRESS
        )]
        live: Option<SocketAddr>,
        /// The live view's token file (see `run --live-token-file`).
        #[arg(long, value_name = "PATH", requires = "live")]
        live_token_file: Option<PathBuf>,
        /// The simulated bicycle's true make-up (see `sim --plant`).
        #[arg(long, value_name = "FILE")]
        plant: Option<PathBuf>,
    },
    /// Arm the running daemon: it engages if the bicycle is inside the engage envelope
    /// and nothing is latched, and says why not otherwise (exit 5).
    Arm {
        #[command(flatten)]
        target: Target,
    },
    /// Disarm the running daemon: motor off, a latched fault cleared.
    Disarm {
        #[command(flatten)]
        target: Target,
    },
    /// Print the running daemon's mode, reason and counts.
    Status {
        #[command(flatten)]
        target: Target,
        /// Print it as one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Replay a log: its samples through the controller it records (every command must
    /// match, bit for bit; exit 4 otherwise), or through another configuration's. With
    /// --reestimate, its raw samples through the estimator instead (every estimate must
    /// match the logged one, bit for bit; exit 4 otherwise, and with another
    /// configuration's estimator).
    Replay {
        /// The MCAP log.
        log: PathBuf,
        /// Run this configuration's controller (or estimator) instead of the log's own.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Run the estimator again on the logged raw samples, not the controller.
        #[arg(long, conflicts_with = "out")]
        reestimate: bool,
        /// Write the replay as a new log here.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print the report as one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Write a log's report: one self-contained HTML page with the run's identity, its
    /// state, voltage and current against time (limits drawn, modes shaded), every
    /// event and fault, and the loop's timing.
    Report {
        /// The MCAP log.
        log: PathBuf,
        /// Where to write the page; the log's path with `.html` by default.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Another log to draw beside it on the same axes (e.g. its replay, or a
        /// simulated run).
        #[arg(long)]
        compare: Option<PathBuf>,
    },
    /// Fit the bicycle's model to logged rides (raw sensors): write the fitted preset
    /// (a file `check` and `run` accept as `preset = "PATH"`) and print which
    /// combinations of parameters the rides determine, with 95 % intervals, and the
    /// residuals. Exit 6 when the rides do not excite the bicycle enough (the message
    /// says what to do; docs/identification.md).
    Identify {
        /// The MCAP logs of rides on raw sensors.
        #[arg(required = true)]
        logs: Vec<PathBuf>,
        /// Where to write the fitted preset (a new file).
        #[arg(short = 'o', long = "out")]
        out: PathBuf,
        /// The preset to start from (a built-in name or a .toml path); by default the
        /// one the first log names.
        #[arg(long)]
        preset: Option<String>,
        /// The IMU's height above the ground line, m; by default the logs' own
        /// configuration's `sensors.imu_height_m`.
        #[arg(long)]
        imu_height_m: Option<f64>,
        /// Print the report as one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Validate a configuration, synthesize the gains, print them with the closed-loop
    /// eigenvalues, the raw mode's estimator with its eigenvalues and those of plant,
    /// estimator and gain together (exit 2 when that loop is unstable), and the loop's
    /// margins at the motor's input with ideal sensors and with the estimator.
    Check {
        /// The configuration file (TOML).
        #[arg(long)]
        config: PathBuf,
    },
}

fn load(overrides: &Overrides) -> Result<DaemonConfig, DaemonError> {
    let mut loaded = DaemonConfig::load(overrides.config.as_deref())?;
    if let Some(prefix) = &overrides.prefix {
        loaded.ipc.service_prefix = prefix.clone();
    }
    if let Some(rate) = overrides.rate_hz {
        loaded.controller.config.rate_hz = rate;
    }
    Ok(loaded)
}

/// Checks a configuration changed by the command line, as a file is checked.
fn validate(config: &DaemonConfig) -> Result<(), ControllerError> {
    let loaded = &config.controller;
    loaded.config.validate(&loaded.origin)?;
    config.validate()
}

/// `arm` / `disarm`: the request, the daemon's answer printed, exit 5 when refused.
fn arm_or_disarm(action: Action, target: &Target) -> anyhow::Result<ExitCode> {
    let (result, status) = arming::request(&target.ipc()?, action, target.timeout())?;
    println!("{}", arming::describe(action, result, &status));
    Ok(if result.is_refusal() {
        ExitCode::from(5)
    } else {
        ExitCode::SUCCESS
    })
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match dispatch(cli.command) {
        Ok(code) => code,
        Err(error) => {
            let config_error = error
                .downcast_ref::<DaemonError>()
                .is_some_and(DaemonError::is_config_error)
                || error
                    .downcast_ref::<ControllerError>()
                    .is_some_and(ControllerError::is_config_error);
            // Every error of the workspace names its cause in its own message, so the
            // chain of sources is not printed again.
            eprintln!("standstilld: error: {error}");
            ExitCode::from(if config_error { 2 } else { 1 })
        }
    }
}

fn dispatch(command: Cmd) -> anyhow::Result<ExitCode> {
    match command {
        Cmd::Run {
            overrides,
            log,
            live,
            live_token_file,
        } => {
            let mut loaded = load(&overrides)?;
            if let Some(log) = log {
                loaded.log.path = Some(log);
            }
            validate(&loaded)?;
            control_loop::run(
                &loaded,
                &RunOptions {
                    stop_after_s: overrides.stop_after_s,
                    live,
                    live_token_file,
                },
            )?;
            Ok(ExitCode::SUCCESS)
        }
        Cmd::Sim {
            overrides,
            kick,
            faults,
            respawn,
            plant,
        } => {
            let mut loaded = load(&overrides)?;
            if let Some(kick) = kick {
                loaded.sim.initial_roll_rate_deg_s = kick;
            }
            if let Some(path) = plant {
                loaded.sim.plant = PlantConfig::load(&path)?;
            }
            validate(&loaded)?;
            let faults = faults
                .iter()
                .map(|s| parse_fault(s))
                .collect::<Result<Vec<_>, _>>()?;
            sim(
                &loaded,
                &SimOptions {
                    faults,
                    stop_after_s: overrides.stop_after_s,
                    respawn,
                },
            )?;
            Ok(ExitCode::SUCCESS)
        }
        Cmd::Demo {
            duration,
            kick,
            rate,
            log,
            json,
            config,
            faults,
            ideal,
            live,
            live_token_file,
            plant,
        } => {
            if !(duration.is_finite() && duration > 0.0 && duration <= 3600.0) {
                anyhow::bail!("--duration {duration} must be in (0, 3600] s");
            }
            let options = DemoOptions {
                config,
                duration_s: duration,
                kick_deg_s: kick,
                rate_hz: rate,
                log,
                faults,
                sensors: if ideal {
                    SensorMode::Ideal
                } else {
                    SensorMode::Raw
                },
                live,
                live_token_file,
                plant,
            };
            let summary = demo(&options)?;
            if json {
                println!("{}", serde_json::to_string(&summary)?);
            } else {
                print!("{}", summary.to_text());
            }
            Ok(if summary.balanced {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(3)
            })
        }
        Cmd::Arm { target } => arm_or_disarm(Action::Arm, &target),
        Cmd::Disarm { target } => arm_or_disarm(Action::Disarm, &target),
        Cmd::Status { target, json } => {
            let status = arming::status(&target.ipc()?, target.timeout())?;
            let report = StatusReport::of(&status);
            if json {
                println!("{}", serde_json::to_string(&report)?);
            } else {
                print!("{}", report.to_text());
            }
            Ok(ExitCode::SUCCESS)
        }
        Cmd::Replay {
            log,
            config,
            reestimate: true,
            json,
            ..
        } => {
            let report = reestimate_log(&log, config.as_deref())?;
            if json {
                println!("{}", serde_json::to_string(&report)?);
            } else {
                print!("{}", report.to_text());
            }
            Ok(if report.confirms_the_log() {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(4)
            })
        }
        Cmd::Replay {
            log,
            config,
            out,
            json,
            ..
        } => {
            let report = replay_log(&ReplayOptions { log, config, out })?;
            if json {
                println!("{}", serde_json::to_string(&report)?);
            } else {
                print!("{}", report.to_text());
            }
            Ok(if report.controller != "log" || report.confirms_the_log() {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(4)
            })
        }
        Cmd::Report { log, out, compare } => {
            let (report, out) =
                standstill_report::write_report(&log, compare.as_deref(), out.as_deref())
                    .map_err(DaemonError::from)?;
            println!(
                "standstilld report: {} ({} figures, {} events, {} faults)",
                out.display(),
                report.figures.len(),
                report.events.len(),
                report.events.iter().filter(|e| e.fault).count()
            );
            for missing in &report.missing {
                println!("  missing: {missing}");
            }
            Ok(ExitCode::SUCCESS)
        }
        Cmd::Identify {
            logs,
            out,
            preset,
            imu_height_m,
            json,
        } => {
            let options = IdentifyLogOptions {
                logs,
                out,
                preset,
                imu_height_m,
            };
            match run_identify(&options) {
                Ok(outcome) => {
                    if json {
                        println!("{}", serde_json::to_string(&outcome)?);
                    } else {
                        println!(
                            "standstilld identify: {} (from {})",
                            outcome.preset_file.display(),
                            outcome.start
                        );
                        print!("{}", outcome.identification.text());
                    }
                    Ok(ExitCode::SUCCESS)
                }
                Err(error @ standstill_identify::IdentifyError::NotExciting(_)) => {
                    eprintln!("standstilld identify: {error}");
                    Ok(ExitCode::from(6))
                }
                Err(error) => Err(error.into()),
            }
        }
        Cmd::Check { config } => {
            // The whole file, the daemon's sections too.
            let loaded = DaemonConfig::load(Some(&config))?.controller;
            let synthesis = gains::synthesize(&loaded)?;
            println!("{}: configuration is valid", loaded.origin);
            println!("{}", synthesis.report());
            // The law: with `controller = "mpc"` the MPC's problem is set up, and so
            // checked, as `run` sets it up. Its margins are those of its law near upright,
            // where no constraint is active: its terminal DLQR law.
            let (law_gains, law) =
                if loaded.config.controller == standstill_controller::config::ControllerKind::Mpc {
                    let mpc = standstill_controller::MpcController::new(&loaded, &synthesis)?;
                    println!("controller = mpc; {}", mpc.describe());
                    (
                        mpc.unconstrained_gains(),
                        "the MPC's unconstrained law near upright (the DLQR law of its weights)",
                    )
                } else {
                    println!(
                        "controller = dlqr: V = -K x, saturated at +-{} V",
                        synthesis.voltage_limit_v()
                    );
                    (synthesis.gains, "the DLQR law K")
                };
            // The estimator of raw mode, designed and checked with the whole loop
            // whatever `sensors.mode` says, so that a configuration can be checked
            // before the bicycle's driver is switched to raw samples.
            let mut raw = loaded.clone();
            raw.config.sensors.mode = SensorMode::Raw;
            let design =
                standstill_controller::estimator_design::design_estimator(&raw, &synthesis)?;
            println!(
                "sensors.mode = {}; in raw mode:\n{}",
                serde_json::to_value(loaded.config.sensors.mode)?
                    .as_str()
                    .unwrap_or("?"),
                design.report()
            );
            println!(
                "margins at the plant input (the motor voltage), loop broken there and closed by -1, for {law}:\nwith ideal sensors (state feedback, L = K (zI - A)^-1 B):\n{}\nwith the raw-mode estimator ({} samples a tick):\n{}",
                gains::margin_lines(&synthesis.state_feedback_loop(&law_gains)?)?,
                design.samples_per_tick,
                gains::margin_lines(&design.input_loop(&law_gains)?)?,
            );
            Ok(ExitCode::SUCCESS)
        }
    }
}
