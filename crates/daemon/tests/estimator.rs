//! Balancing on raw sensors, in the offline closed loop (nonlinear plant, simulated
//! IMU, encoder and current sense with the datasheet noise, the estimator, the deployed
//! step): the estimate's error stays within the bound the filter's own noise model
//! gives, a bias step is tracked, a stuck, saturated or inconsistent IMU latches the
//! safe state, and the design's whole-loop check refuses an estimator that would
//! destabilize the loop.

use standstill_controller::config::{EstimatorKind, SensorMode};
use standstill_controller::estimator_design::design_estimator;
use standstill_controller::{ControllerError, gains};
use standstill_daemon::config::DaemonConfig;
use standstill_daemon::offline::{ImuFault, OfflineOptions, run_offline};

fn raw_config(kind: EstimatorKind) -> DaemonConfig {
    let mut loaded = DaemonConfig::load(None).expect("the built-in config");
    loaded.controller.config.sensors.mode = SensorMode::Raw;
    loaded.controller.config.sensors.estimator = kind;
    loaded
}

#[test]
fn the_kalman_roll_error_stays_within_its_own_noise_bound_over_a_minute() {
    let loaded = raw_config(EstimatorKind::Kalman);
    let run = run_offline(
        &loaded,
        &OfflineOptions {
            duration_s: 60.0,
            kick_deg_s: 2.0,
            ..OfflineOptions::default()
        },
    )
    .expect("runs");
    assert!(run.recovered(), "{:?}", run.safe_reason());
    let design = run.estimator.as_ref().expect("raw mode");
    // The bound is the filter's own: the posterior standard deviation of roll from the
    // steady-state covariance, which follows from the noise figures and the model's
    // assumed disturbances. The simulated bicycle has no disturbance but has what the
    // filter does not model (the sensors' 1 ms delay, the nonlinearity), so the bound
    // allows twice the predicted RMS and six times it for the largest error.
    let sigma = design.posterior_std.expect("Kalman")[0];
    let (rms, max) = run.roll_error_from(1.0);
    eprintln!(
        "roll error RMS {:.4} deg, max {:.4} deg; predicted sigma {:.4} deg",
        rms.to_degrees(),
        max.to_degrees(),
        sigma.to_degrees()
    );
    assert!(rms <= 2.0 * sigma, "RMS {rms} against sigma {sigma}");
    assert!(max <= 6.0 * sigma, "max {max} against sigma {sigma}");
    // The innovation is consistent on average: its normalized square near its
    // expected value, the number of measurements (4), nowhere near the limit.
    let nis: Vec<f64> = run
        .ticks
        .iter()
        .filter_map(|t| t.estimate.map(|e| e.nis))
        .collect();
    let mean_nis = nis.iter().sum::<f64>() / nis.len() as f64;
    eprintln!("mean normalized innovation squared {mean_nis:.2} (expected 4)");
    assert!(mean_nis < 4.0 * loaded.controller.config.sensors.innovation_limit);
}

#[test]
fn a_step_of_the_gyro_bias_is_tracked() {
    let loaded = raw_config(EstimatorKind::Kalman);
    let step_deg_s = 1.0;
    let run = run_offline(
        &loaded,
        &OfflineOptions {
            duration_s: 30.0,
            kick_deg_s: 2.0,
            bias_step: Some((5.0, step_deg_s)),
            ..OfflineOptions::default()
        },
    )
    .expect("runs");
    assert!(run.recovered(), "{:?}", run.safe_reason());
    let last = run.ticks.last().expect("ticks");
    let estimated = last.estimate.expect("raw").gyro_bias_rad_s;
    let error_deg_s = (estimated - last.true_bias_rad_s).to_degrees();
    // The step is 1 deg/s on top of the initial 0.5 deg/s; 25 s later the estimate is
    // within a tenth of the step (the bias's estimator pole is about 0.994 a tick at
    // 100 Hz: a 1.7 s time constant).
    eprintln!(
        "true bias {:.4} deg/s, estimated {:.4} deg/s",
        last.true_bias_rad_s.to_degrees(),
        estimated.to_degrees()
    );
    assert!(error_deg_s.abs() < 0.1 * step_deg_s, "{error_deg_s} deg/s");
    // Before the step it had converged to the initial bias as well.
    let before = run
        .ticks
        .iter()
        .rev()
        .find(|t| t.t_s < 5.0)
        .expect("a tick before the step");
    let before_error =
        (before.estimate.expect("raw").gyro_bias_rad_s - before.true_bias_rad_s).to_degrees();
    assert!(
        before_error.abs() < 0.1,
        "{before_error} deg/s before the step"
    );
}

#[test]
fn a_stuck_or_saturated_imu_latches_the_safe_state_at_once() {
    let loaded = raw_config(EstimatorKind::Kalman);
    let stuck_after = loaded.controller.config.sensors.imu_stuck_samples;
    for (fault, kind, within_ticks) in [
        (ImuFault::Stuck, "imu_stuck", stuck_after),
        (ImuFault::Saturated, "imu_saturated", 1),
    ] {
        let run = run_offline(
            &loaded,
            &OfflineOptions {
                duration_s: 3.0,
                kick_deg_s: 2.0,
                imu_fault: Some((1.0, fault)),
                ..OfflineOptions::default()
            },
        )
        .expect("runs");
        let (at, reason) = run.safe_reason().expect("went safe");
        assert_eq!(reason, kind);
        let dt = 1.0 / loaded.controller.config.rate_hz;
        assert!(
            at >= 1.0 - 1e-9 && at <= 1.0 + f64::from(within_ticks) * dt + 1e-9,
            "{kind} at {at} s"
        );
        // Latched: safe to the end, motor off.
        let after: Vec<_> = run.ticks.iter().filter(|t| t.t_s >= at).collect();
        assert!(after.iter().all(|t| t.voltage_v == 0.0));
        assert!(after.iter().all(|t| t.mode.name() == "safe"));
    }
}

#[test]
fn an_innovation_the_model_cannot_explain_latches_the_safe_state() {
    // A gyro bias that jumps by 30 deg/s: far outside the random walk the filter
    // assumes, so its innovation stays large until the average passes the limit.
    let loaded = raw_config(EstimatorKind::Kalman);
    let run = run_offline(
        &loaded,
        &OfflineOptions {
            duration_s: 5.0,
            kick_deg_s: 2.0,
            bias_step: Some((1.0, 30.0)),
            ..OfflineOptions::default()
        },
    )
    .expect("runs");
    let (at, reason) = run.safe_reason().expect("went safe");
    assert_eq!(reason, "estimator_diverged");
    // One tick's innovation of some 300 standard deviations moves the average past
    // the limit at once: the tick of the jump.
    assert!((1.0 - 1e-9..1.1).contains(&at), "{at}");
    // Without the jump the same run stays balancing (the check is not trigger-happy).
    let calm = run_offline(
        &loaded,
        &OfflineOptions {
            duration_s: 5.0,
            kick_deg_s: 2.0,
            ..OfflineOptions::default()
        },
    )
    .expect("runs");
    assert!(calm.recovered(), "{:?}", calm.safe_reason());
}

#[test]
fn the_whole_loop_check_accepts_both_estimators_and_refuses_a_fast_complementary_filter() {
    for (kind, current) in [
        (EstimatorKind::Kalman, true),
        (EstimatorKind::Kalman, false),
        (EstimatorKind::Complementary, true),
        (EstimatorKind::Complementary, false),
    ] {
        let mut loaded = raw_config(kind);
        loaded.controller.config.sensors.current_measured = current;
        let synthesis = gains::synthesize(&loaded.controller).expect("gains");
        let design = design_estimator(&loaded.controller, &synthesis).expect("a stable loop");
        assert!(design.spectral_radius < 1.0);
        assert_eq!(design.closed_loop_eigenvalues.len(), 11);
        assert!(design.estimator_eigenvalues.iter().all(|z| z.norm() < 1.0));
        // Separation: for the Kalman filter the whole loop's eigenvalues are the
        // controller's and the estimator's (an independent check of the 11 x 11
        // matrix the design builds).
        if kind == EstimatorKind::Kalman {
            for z in synthesis
                .closed_loop_eigenvalues
                .iter()
                .chain(&design.estimator_eigenvalues)
            {
                let nearest = design
                    .closed_loop_eigenvalues
                    .iter()
                    .map(|w| (w - z).norm())
                    .fold(f64::INFINITY, f64::min);
                assert!(nearest < 1e-6, "{z} is not an eigenvalue of the whole loop");
            }
        }
    }
    // With the accelerometer 0.5 m up, a complementary filter of 0.5 s feeds the roll
    // acceleration back into the loop: refused, with the spectral radius.
    let mut loaded = raw_config(EstimatorKind::Complementary);
    loaded
        .controller
        .config
        .sensors
        .complementary_time_constant_s = 0.5;
    let synthesis = gains::synthesize(&loaded.controller).expect("gains");
    match design_estimator(&loaded.controller, &synthesis) {
        Err(ControllerError::UnstableClosedLoop {
            spectral_radius, ..
        }) => assert!(spectral_radius > 1.0),
        other => panic!("expected an unstable loop, got {other:?}"),
    }
}

#[test]
fn the_complementary_filter_balances_a_small_push() {
    let loaded = raw_config(EstimatorKind::Complementary);
    let run = run_offline(
        &loaded,
        &OfflineOptions {
            duration_s: 10.0,
            kick_deg_s: 2.0,
            ..OfflineOptions::default()
        },
    )
    .expect("runs");
    // It does not fall and does not go safe; how far it wobbles is the table's
    // business (BENCHMARKS.md).
    assert!(!run.fell);
    assert!(run.safe_reason().is_none(), "{:?}", run.safe_reason());
    assert!(run.peak(|t| t.truth[0].abs()) < 10f64.to_radians());
}
