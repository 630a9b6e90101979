//! `standstill-vesc`: the VESC reference driver's process.
//!
//! ```text
//! standstill-vesc --config /etc/standstill/vesc.toml [--seconds S]
//! ```
//!
//! Events go to standard output as one JSON object per line with the
//! `CLOCK_MONOTONIC` stamp: `start`, `expired` (the newest command ran out: the duty is
//! zero), `dead_man`, `dead_man_cleared`, `vesc_silent` (a telemetry request got no
//! reply; once until one comes again), `vesc_fault`, `stop`. SIGTERM or SIGINT stop it
//! with the motor at zero. Exit status 2 for a configuration error, 1 for any other.

use std::path::PathBuf;
use std::time::Duration;

use clap::Parser;
use nix::sys::signal::{SigSet, Signal};
use nix::sys::signalfd::{SfdFlags, SignalFd};
use standstill_driver::monotonic_ns;
use standstill_driver_vesc::VescError;
use standstill_driver_vesc::config::VescConfig;
use standstill_driver_vesc::driver::VescDriver;

/// The VESC reference driver for standstilld.
#[derive(Debug, Parser)]
#[command(version)]
struct Cli {
    /// The driver's file (`vesc.toml`).
    #[arg(long)]
    config: PathBuf,
    /// Stop after this many seconds (default: run until SIGTERM).
    #[arg(long)]
    seconds: Option<f64>,
}

fn emit(event: &str, detail: serde_json::Value) {
    let mut object = serde_json::json!({ "event": event, "stamp_ns": monotonic_ns() });
    if let (Some(map), serde_json::Value::Object(extra)) = (object.as_object_mut(), detail) {
        map.extend(extra);
    }
    println!("{object}");
}

fn run(cli: &Cli) -> Result<(), VescError> {
    // SIGTERM and SIGINT arrive on a descriptor the loop reads, not in a handler.
    let mut signals = SigSet::empty();
    signals.add(Signal::SIGTERM);
    signals.add(Signal::SIGINT);
    let os = |context: &str, e: nix::errno::Errno| {
        VescError::Driver(standstill_driver::DriverError::Os {
            context: context.into(),
            source: e.into(),
        })
    };
    signals
        .thread_block()
        .map_err(|e| os("blocking SIGTERM/SIGINT", e))?;
    let signal_fd = SignalFd::with_flags(&signals, SfdFlags::SFD_NONBLOCK)
        .map_err(|e| os("creating the signal descriptor", e))?;

    let config = VescConfig::load(&cli.config)?;
    let mut driver = VescDriver::open(config)?;
    emit(
        "start",
        serde_json::json!({ "runtime": driver.link().runtime(), "period_s": driver.period_s() }),
    );
    let period_ns = (driver.period_s() * 1e9).round() as u64;
    let start_ns = monotonic_ns();
    let stop_ns = cli.seconds.map(|s| start_ns + (s * 1e9) as u64);
    let mut deadline_ns = start_ns;
    let mut silent = false;
    let mut reason = "signal";
    loop {
        if matches!(signal_fd.read_signal(), Ok(Some(_))) {
            break;
        }
        let now_ns = monotonic_ns();
        if stop_ns.is_some_and(|t| now_ns >= t) {
            reason = "seconds";
            break;
        }
        let period = driver.period(now_ns)?;
        if let Some(expired) = period.events.expired {
            emit(
                "expired",
                serde_json::json!({ "valid_until_ns": expired.valid_until_ns, "duty": period.duty }),
            );
        }
        if let Some(dead_man) = period.events.dead_man {
            emit(
                "dead_man",
                serde_json::json!({ "since_last_command_s": dead_man.since_last_command_s, "duty": period.duty }),
            );
        }
        if period.events.dead_man_cleared {
            emit("dead_man_cleared", serde_json::json!({}));
        }
        if period.missed_reply && !silent {
            emit(
                "vesc_silent",
                serde_json::json!({ "missed_replies": driver.missed_replies() }),
            );
        }
        silent = period.missed_reply;
        if period.fault_code != 0 {
            emit(
                "vesc_fault",
                serde_json::json!({ "fault_code": period.fault_code }),
            );
        }
        deadline_ns += period_ns;
        let now_ns = monotonic_ns();
        if deadline_ns > now_ns {
            std::thread::sleep(Duration::from_nanos(deadline_ns - now_ns));
        } else {
            // Late: the next period starts now rather than catching up in a burst.
            deadline_ns = now_ns;
        }
    }
    driver.stop_motor()?;
    emit(
        "stop",
        serde_json::json!({ "reason": reason, "missed_replies": driver.missed_replies() }),
    );
    Ok(())
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    match run(&cli) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("standstill-vesc: {error}");
            std::process::ExitCode::from(if error.is_config_error() { 2 } else { 1 })
        }
    }
}
