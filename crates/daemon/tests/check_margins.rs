//! `standstilld check` prints the loop's margins at the plant input: with ideal sensors
//! and with the raw-mode estimator, for the DLQR and for the MPC's law near upright.
//! The printed figures are checked against oracles computed here: the closed loop
//! with the loop gain scaled just inside a printed gain margin is stable and just
//! outside it is not; the DLQR's return difference bounds the stability margin; the
//! geometry of the Nyquist curve ties the phase margin and the gain margins to the
//! stability margin.

mod common;

use std::process::Command;

use common::*;
use nalgebra::{DMatrix, DVector};
use standstill_control::analysis::spectral_radius;
use standstill_control::margins::LoopTransfer;
use standstill_control::riccati::dlqr;
use standstill_controller::config::{LoadedConfig, SensorMode};
use standstill_controller::estimator_design::design_estimator;
use standstill_controller::gains::synthesize;

/// The printed figures of one loop.
#[derive(Debug)]
struct Printed {
    lower_gm: f64,
    upper_gm: f64,
    pm_deg: f64,
    wc: f64,
    delay_ms: f64,
    sm: f64,
    disk_alpha: f64,
    disk_pm_deg: f64,
}

/// The number after `key` in `line`.
fn number_after(line: &str, key: &str) -> f64 {
    let start = line
        .find(key)
        .unwrap_or_else(|| panic!("`{key}` not in `{line}`"))
        + key.len();
    let text: String = line[start..]
        .trim_start()
        .chars()
        .take_while(|c| c.is_ascii_digit() || matches!(c, '.' | '-' | '+' | 'e' | 'i' | 'n' | 'f'))
        .collect();
    text.parse()
        .unwrap_or_else(|_| panic!("no number after `{key}` in `{line}`"))
}

/// The margins block that follows `heading` in `stdout`.
fn printed(stdout: &str, heading: &str) -> Printed {
    let lines: Vec<&str> = stdout
        .lines()
        .skip_while(|l| !l.starts_with(heading))
        .skip(1)
        .take(5)
        .collect();
    assert_eq!(lines.len(), 5, "no margins after `{heading}` in:\n{stdout}");
    Printed {
        lower_gm: number_after(lines[0], "lower"),
        upper_gm: number_after(lines[0], "upper"),
        pm_deg: number_after(lines[1], "phase margin:"),
        wc: number_after(lines[1], "deg at"),
        delay_ms: number_after(lines[2], "delay margin:"),
        sm: number_after(lines[3], "= "),
        disk_alpha: number_after(lines[4], "alpha = "),
        disk_pm_deg: number_after(lines[4], "phase +-"),
    }
}

fn check(config: &std::path::Path) -> String {
    let output = Command::new(BIN)
        .args(["check", "--config"])
        .arg(config)
        .output()
        .expect("check");
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8_lossy(&output.stdout).into_owned()
}

/// The spectral radius of the loop closed by `-gain`.
fn radius_at(l: &LoopTransfer, gain: f64) -> f64 {
    spectral_radius(&(&l.a - &l.b * &l.c * gain)).expect("eigenvalues")
}

/// The printed gain margins are where the closed loop leaves stability: 0.3 % inside
/// them it is stable, 0.3 % outside unstable (the figures are printed to 4 digits).
fn gain_margins_bound_stability(l: &LoopTransfer, p: &Printed) {
    assert!(radius_at(l, 1.0) < 1.0);
    assert!(p.lower_gm > 0.0 && p.lower_gm < 1.0, "{p:?}");
    assert!(radius_at(l, p.lower_gm * 1.003) < 1.0, "{p:?}");
    assert!(radius_at(l, p.lower_gm * 0.997) > 1.0, "{p:?}");
    if p.upper_gm.is_finite() {
        assert!(radius_at(l, p.upper_gm * 0.997) < 1.0, "{p:?}");
        assert!(radius_at(l, p.upper_gm * 1.003) > 1.0, "{p:?}");
    }
}

/// What the least distance `sm` of the Nyquist curve to -1 implies: the curve meets
/// the unit circle at least `2 asin(sm / 2)` from -1, and the real axis outside
/// `(-1/(1 - sm), -1/(1 + sm))`; the disk of the balanced margin lies inside
/// the region the curve avoids, and its phase margin is `2 atan(alpha / 2)`.
fn consistent(p: &Printed) {
    // A discrete loop's |1 + L| has its least value on [0, Nyquist].
    assert!(p.sm.is_finite() && p.sm > 0.0, "{p:?}");
    let tol = 2e-3;
    assert!(
        p.pm_deg.abs() >= 2.0 * (p.sm / 2.0).asin().to_degrees() * (1.0 - tol),
        "{p:?}"
    );
    assert!(p.lower_gm <= 1.0 / (1.0 + p.sm) * (1.0 + tol), "{p:?}");
    if p.sm < 1.0 {
        assert!(p.upper_gm >= 1.0 / (1.0 - p.sm) * (1.0 - tol), "{p:?}");
    }
    assert!(
        (p.disk_pm_deg - 2.0 * (p.disk_alpha / 2.0).atan().to_degrees()).abs() < 0.02,
        "{p:?}"
    );
    assert!(p.delay_ms > 0.0 && p.delay_ms.is_finite(), "{p:?}");
}

#[test]
fn check_prints_the_margins_at_the_plant_input() {
    let dir = scratch_dir("check-margins");
    let path = dir.join("default.toml");
    std::fs::write(&path, "").expect("write");
    let stdout = check(&path);
    assert!(stdout.contains("for the DLQR law K"), "{stdout}");
    let ideal = printed(&stdout, "with ideal sensors");
    let raw = printed(&stdout, "with the raw-mode estimator");

    let loaded = LoadedConfig::from_toml_str("", "default.toml").expect("config");
    let synthesis = synthesize(&loaded).expect("gains");
    // Ideal sensors: the DLQR's own loop. Its return difference bounds |1 + L| from
    // below by sqrt(R / (R + B'SB)), S the Riccati solution of its weights.
    let l = synthesis
        .state_feedback_loop(&synthesis.gains)
        .expect("loop");
    gain_margins_bound_stability(&l, &ideal);
    consistent(&ideal);
    let q = loaded.config.gains.q_diag.expect("weights");
    let r = loaded.config.gains.r.expect("weights");
    let lqr = dlqr(
        &synthesis.a_discrete,
        &synthesis.b_discrete,
        &DMatrix::from_diagonal(&DVector::from_column_slice(&q)),
        &DMatrix::from_element(1, 1, r),
        None,
    )
    .expect("dlqr");
    let bsb = (synthesis.b_discrete.transpose() * &lqr.s * &synthesis.b_discrete)[(0, 0)];
    let bound = (r / (r + bsb)).sqrt();
    assert!(ideal.sm >= bound * (1.0 - 1e-3), "{ideal:?} vs {bound}");
    // The single crossover: the delay margin is its phase margin over its frequency.
    let delay = ideal.pm_deg.to_radians() / ideal.wc * 1e3;
    assert!((ideal.delay_ms - delay).abs() <= 2e-3 * delay, "{ideal:?}");

    // The estimator's loop (a Kalman filter gives no guaranteed margin): checked
    // against the closed loop with the estimator of raw mode, whatever the mode.
    let mut raw_loaded = loaded.clone();
    raw_loaded.config.sensors.mode = SensorMode::Raw;
    let design = design_estimator(&raw_loaded, &synthesis).expect("estimator");
    let l = design.input_loop(&synthesis.gains).expect("loop");
    gain_margins_bound_stability(&l, &raw);
    consistent(&raw);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn check_of_the_mpc_prints_the_margins_of_its_law_near_upright() {
    // With the DLQR's weights the MPC's unconstrained law is the DLQR's: the same
    // figures, said to be the MPC's.
    let dir = scratch_dir("check-margins-mpc");
    let dlqr_path = dir.join("dlqr.toml");
    std::fs::write(&dlqr_path, "").expect("write");
    let mpc_path = dir.join("mpc.toml");
    std::fs::write(&mpc_path, "controller = \"mpc\"\n").expect("write");
    let dlqr = check(&dlqr_path);
    let mpc = check(&mpc_path);
    assert!(
        mpc.contains("the MPC's unconstrained law near upright"),
        "{mpc}"
    );
    let block = |s: &str| {
        s.lines()
            .skip_while(|l| !l.starts_with("with ideal sensors"))
            .collect::<Vec<_>>()
            .join("\n")
    };
    assert_eq!(block(&dlqr), block(&mpc));
    // Other weights, another law: other margins.
    let heavy = dir.join("heavy.toml");
    std::fs::write(&heavy, "controller = \"mpc\"\n[mpc]\nr = 1.0\n").expect("write");
    let other = check(&heavy);
    assert_ne!(block(&dlqr), block(&other));
    let p = printed(&other, "with ideal sensors");
    consistent(&p);
    let _ = std::fs::remove_dir_all(&dir);
}
