//! `controller = "mpc"` end to end: the demo's two processes with the MPC proposing the
//! voltage while balancing, the DLQR law as its fallback, and the replay of the log
//! bit for bit from the logged proposals (never solving again).

mod common;

use common::*;
use standstill_controller::{FallbackReason, Law};
use standstill_log::{LogContents, read_log};

/// Writes a configuration with `controller = "mpc"` and `extra` into `dir`.
fn mpc_config(dir: &std::path::Path, extra: &str) -> std::path::PathBuf {
    let path = dir.join("mpc.toml");
    std::fs::write(&path, format!("controller = \"mpc\"\n{extra}")).expect("write the config");
    path
}

/// The RMS roll over the last second (100 ticks) of the log, deg: the demo's band
/// criterion, recomputed from the log independently of its summary.
fn last_second_rms_roll_deg(log: &LogContents) -> f64 {
    let roll = floats(channel(log, "/sensor"), "roll_rad");
    let last = &roll[roll.len().saturating_sub(100)..];
    (last.iter().map(|r| r * r).sum::<f64>() / last.len() as f64)
        .sqrt()
        .to_degrees()
}

/// The replay of `log` through its own controller matches every command bit for bit.
fn assert_replays_bit_for_bit(log: &LogContents) {
    let command = channel(log, "/command");
    let voltage = floats(command, "voltage_v");
    let replayed = replay(log);
    assert_eq!(replayed.voltage_v.len(), voltage.len());
    for (i, v) in replayed.voltage_v.iter().enumerate() {
        assert_eq!(
            v.to_bits(),
            voltage[i].to_bits(),
            "tick {i}: {v} vs {}",
            voltage[i]
        );
    }
    assert_eq!(replayed.mismatches, 0);
}

#[test]
fn the_mpc_balances_from_10_deg_s_logs_its_solves_and_replays_bit_for_bit() {
    // 6 s after the push: the recovery is over in about 2 s (the main demo test has the
    // long run); the suite runs on two cores.
    //
    // On raw sensors, the demo's default. The MPC's recovery swings the pendulum to
    // about 26 deg with voltage steps of 10-20 V a tick, the hardest case for the
    // estimator's model of when a voltage acts: before the simulated driver switched
    // the voltage at the command's stamp (it rounded the switch to its 1 ms steps),
    // the averaged innovation rose to 14-40 and 2 runs in 29 were declared diverged.
    let dir = scratch_dir("demo-mpc");
    let config = mpc_config(&dir, "");
    let log_path = dir.join("demo.mcap");
    let config_arg = config.to_str().expect("a UTF-8 path");
    let (output, summary) = run_demo(
        &log_path,
        &["--config", config_arg, "--duration", "6", "--kick", "10"],
    );
    assert!(
        output.status.success(),
        "demo failed: {}; {summary}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert_eq!(summary["balanced"], true, "{summary}");
    assert_eq!(summary["controller"], "mpc", "{summary}");
    assert_eq!(
        summary["faults"].as_array().map(Vec::len),
        Some(0),
        "{summary}"
    );
    // The daemon says which law it runs.
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("standstilld: controller mpc: horizon 50 ticks"),
        "{stderr}"
    );

    let log = read_log(&log_path).expect("the demo's log reads back");
    assert!(log.recovery.complete, "{}", log.recovery);
    // The push is gone within about 2 s: the bicycle's true roll over the last second
    // (the simulator's, in the summary) is within half the "balanced" band (1 deg,
    // which would hide a law that only hovers), and so is the estimate the step saw
    // (0.03-0.07 deg measured in release builds).
    let true_rms_deg = summary["final_rms_roll_deg"].as_f64().expect("the truth");
    assert_eq!(summary["roll_source"], "simulator", "{summary}");
    assert!(
        true_rms_deg < 0.5,
        "true RMS roll over the last second {true_rms_deg} deg; {summary}"
    );
    let rms_deg = last_second_rms_roll_deg(&log);
    assert!(rms_deg < 0.5, "RMS roll over the last second {rms_deg} deg");
    // And the filter stays well inside its divergence limit through the recovery: its
    // averaged normalized innovation squared, whose expectation is the number of
    // measurements (4) and whose limit is ten times that, stays below half the limit.
    // Measured: 3.5-4.0 on an idle machine, up to 4.4 beside `stress-ng --cpu 2` (8.5
    // there, and 13 in a loaded clean-clone CI run, before the encoder's gate: the
    // simulated driver then stalls for up to 5 ms); 14-40 at idle, and twice diverged
    // in 29 runs, before the driver switched voltages at the command's stamp.
    let nis = floats(channel(&log, "/estimate"), "nis_average");
    let worst = nis.iter().copied().fold(0.0, f64::max);
    assert!(worst < 20.0, "averaged NIS up to {worst}");
    let startup = log
        .events
        .iter()
        .find(|e| e.kind == "startup")
        .expect("startup event");
    let startup: serde_json::Value = serde_json::from_str(&startup.json).expect("json");
    assert_eq!(startup["controller_kind"], "mpc", "{startup}");
    assert_eq!(startup["mpc"]["horizon"], 50, "{startup}");

    // Every balancing tick ran the MPC (its solve time on /timing), and its proposal
    // acted exactly when that time was within the budget the start-up event records
    // (a solve that fails would be a fallback too, and is none here: near upright the
    // QP is always feasible). How many overran depends on the machine's load, so the
    // oracle is the logged time, and only "most" is asserted of the count.
    let budget_ns = startup["mpc"]["budget_ns"].as_u64().expect("budget_ns");
    let modes = modes(&log);
    let controller = channel(&log, "/controller");
    let laws = ints(controller, "law");
    let proposals = ints(controller, "proposal");
    let mpc_ns = ints(channel(&log, "/timing"), "mpc_ns");
    let balancing: Vec<usize> = (0..modes.len()).filter(|&i| modes[i] == 1).collect();
    // Balancing for the demo's 6 s, by the log's own stamps (a loaded machine skips
    // ticks, not time).
    let (first, last) = (
        *balancing.first().expect("balancing ticks"),
        *balancing.last().expect("balancing ticks"),
    );
    let balanced_s = log_seconds(&log, first, last);
    assert!(balanced_s >= 5.9, "balancing for {balanced_s} s");
    for &i in &balancing {
        assert!(mpc_ns[i] > 0, "tick {i}: no MPC solve time");
        let (law, expected) = if mpc_ns[i] <= budget_ns {
            (Law::Mpc, 1)
        } else {
            (Law::Fallback(FallbackReason::OverBudget), 3)
        };
        assert_eq!(proposals[i], expected, "tick {i}: {} ns", mpc_ns[i]);
        assert_eq!(Law::of_logged(laws[i]), law, "tick {i}");
    }
    let by_mpc = balancing
        .iter()
        .filter(|&&i| Law::of_logged(laws[i]) == Law::Mpc)
        .count();
    assert!(
        by_mpc * 2 > balancing.len(),
        "the MPC acted in only {by_mpc} of {} balancing ticks",
        balancing.len()
    );
    // Before it: no law acted, and the MPC ran only in a tick with an arm request.
    let requests = ints(controller, "request");
    for i in 0..balancing[0] {
        assert_eq!(laws[i], 0, "tick {i} before arming");
        assert!(mpc_ns[i] == 0 || requests[i] == 1, "tick {i} before arming");
    }
    assert_eq!(summary["mpc_ticks"].as_u64(), Some(by_mpc as u64));

    // Each command is stamped when it was formed: its tick's time (by /timing's own
    // deadline and wake latency) plus the logged latency, which holds the MPC's solve
    // and is within the tick's compute time.
    let timing = channel(&log, "/timing");
    let latency = ints(timing, "command_latency_ns");
    let compute = ints(timing, "compute_ns");
    let stamps = ints(channel(&log, "/command"), "stamp_ns");
    for (i, tick_ns) in tick_times_ns(&log).into_iter().enumerate() {
        assert_eq!(stamps[i], tick_ns + latency[i], "tick {i}");
        assert!(
            latency[i] >= mpc_ns[i] && latency[i] <= compute[i],
            "tick {i}"
        );
    }

    assert_replays_bit_for_bit(&log);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_budget_of_zero_makes_every_tick_a_dlqr_fallback_recorded_as_such() {
    let dir = scratch_dir("demo-mpc-budget");
    let config = mpc_config(&dir, "[mpc]\nbudget_ms = 0.0\n");
    let log_path = dir.join("demo.mcap");
    let config_arg = config.to_str().expect("a UTF-8 path");
    let (output, summary) = run_demo(
        &log_path,
        &[
            "--config",
            config_arg,
            "--duration",
            "4",
            "--kick",
            "10",
            "--ideal",
        ],
    );
    assert!(output.status.success(), "demo failed: {summary}");
    // The DLQR law balances in the MPC's place.
    assert_eq!(summary["balanced"], true, "{summary}");
    assert_eq!(summary["mpc_ticks"], 0, "{summary}");

    let log = read_log(&log_path).expect("the demo's log reads back");
    let rms_deg = last_second_rms_roll_deg(&log);
    assert!(
        rms_deg < standstill_daemon::offline::BALANCED_RMS_ROLL_DEG,
        "RMS roll over the last second {rms_deg} deg"
    );
    let modes = modes(&log);
    let controller = channel(&log, "/controller");
    let laws = ints(controller, "law");
    let proposals = ints(controller, "proposal");
    let mpc_ns = ints(channel(&log, "/timing"), "mpc_ns");
    let balancing: Vec<usize> = (0..modes.len()).filter(|&i| modes[i] == 1).collect();
    let (first, last) = (
        *balancing.first().expect("balancing ticks"),
        *balancing.last().expect("balancing ticks"),
    );
    let balanced_s = log_seconds(&log, first, last);
    assert!(balanced_s >= 3.9, "balancing for {balanced_s} s");
    for &i in &balancing {
        // Solved (it took time), too late: the late voltage logged, -K x commanded.
        assert!(mpc_ns[i] > 0, "tick {i}");
        assert_eq!(proposals[i], 3, "tick {i}: over budget");
        assert_eq!(
            Law::of_logged(laws[i]),
            Law::Fallback(FallbackReason::OverBudget),
            "tick {i}"
        );
    }
    assert_eq!(
        summary["mpc_fallback_ticks"].as_u64(),
        Some(balancing.len() as u64)
    );
    assert_replays_bit_for_bit(&log);
    let _ = std::fs::remove_dir_all(&dir);
}
