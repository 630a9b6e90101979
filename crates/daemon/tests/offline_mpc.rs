//! `controller = "mpc"` on the offline closed loop (no processes, no clocks): where no
//! limit is active the MPC commands the DLQR law (its terminal weight is the DLQR's
//! Riccati solution), and the largest-push search finds a boundary: the push it reports
//! recovers and the next one, within the tolerance, does not.

use standstill_control::recovery::RecoverySearch;
use standstill_controller::config::{ControllerKind, SensorMode};
use standstill_controller::{Law, Mode};
use standstill_daemon::config::DaemonConfig;
use standstill_daemon::offline::{OfflineOptions, largest_recovered_kick, run_offline};

fn loaded(kind: ControllerKind) -> DaemonConfig {
    let mut config = DaemonConfig::from_toml_str("", "test.toml").expect("the default");
    config.controller.config.controller = kind;
    config
        .controller
        .config
        .validate("test.toml")
        .expect("valid");
    config
}

fn ideal(kick_deg_s: f64) -> OfflineOptions {
    OfflineOptions {
        duration_s: 3.0,
        hold_s: 0.5,
        kick_deg_s,
        mode: Some(SensorMode::Ideal),
        ..OfflineOptions::default()
    }
}

#[test]
fn with_no_limit_active_the_mpc_commands_the_dlqr_law() {
    // A 1 deg/s push: the voltage stays far inside its limit.
    let dlqr = run_offline(&loaded(ControllerKind::Dlqr), &ideal(1.0)).expect("dlqr run");
    let mpc = run_offline(&loaded(ControllerKind::Mpc), &ideal(1.0)).expect("mpc run");
    assert!(dlqr.recovered() && mpc.recovered());
    assert_eq!(dlqr.ticks.len(), mpc.ticks.len());
    let peak = dlqr.peak(|t| t.voltage_v.abs());
    assert!(
        peak > 0.1 && peak < 15.0,
        "peak {peak} V: not a linear case"
    );
    for (d, m) in dlqr.ticks.iter().zip(&mpc.ticks) {
        assert_eq!(d.mode, Mode::Balancing);
        assert_eq!(d.law, Law::Dlqr);
        assert_eq!(m.law, Law::Mpc, "t = {} s", m.t_s);
        // The solver's tolerance, not a model difference.
        assert!(
            (d.voltage_v - m.voltage_v).abs() < 1e-3 * peak,
            "t = {} s: DLQR {} V, MPC {} V",
            d.t_s,
            d.voltage_v,
            m.voltage_v
        );
    }
}

#[test]
fn the_largest_recovered_push_is_a_boundary_of_recovery() {
    let search = RecoverySearch {
        initial_guess: 10.0,
        max_magnitude: 200.0,
        min_magnitude: 0.5,
        tolerance: 2.0,
        max_simulations: 40,
    };
    for kind in [ControllerKind::Dlqr, ControllerKind::Mpc] {
        let loaded = loaded(kind);
        let options = ideal(0.0);
        let limit = largest_recovered_kick(&loaded, &options, &search).expect("search");
        let failed = limit.failed.expect("some push fails");
        assert!(failed - limit.recovered <= search.tolerance, "{limit:?}");
        let at = |kick_deg_s| {
            run_offline(
                &loaded,
                &OfflineOptions {
                    kick_deg_s,
                    ..options.clone()
                },
            )
            .expect("run")
            .recovered()
        };
        assert!(at(limit.recovered), "{kind:?}: {limit:?}");
        assert!(!at(failed), "{kind:?}: {limit:?}");
    }
    // Bad search settings are the control crate's error, not a panic.
    let bad = RecoverySearch {
        tolerance: 0.0,
        ..search
    };
    assert!(largest_recovered_kick(&loaded(ControllerKind::Dlqr), &ideal(0.0), &bad).is_err());
}
