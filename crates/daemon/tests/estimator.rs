//! Balancing on raw sensors, in the offline closed loop (nonlinear plant, simulated
//! IMU, encoder and current sense with the datasheet noise, the estimator on every
//! sample, the deployed step): the filter is consistent (its normalized innovation
//! squared inside the chi-square band of its degrees of freedom, each innovation
//! white) at rest and through a push, at the datasheet noise and at three times it;
//! the command at rest is quiet; an arm waits for the estimator and the first one it
//! allows starts smoothly; the estimate's error stays within the filter's own bound, a
//! bias step is tracked, a stuck, saturated or inconsistent IMU latches the safe
//! state, and the design's whole-loop check agrees with the separation principle.

use standstill_controller::config::SensorMode;
use standstill_controller::estimator_design::design_estimator;
use standstill_controller::gains;
use standstill_daemon::config::DaemonConfig;
use standstill_daemon::offline::{
    ImuFault, OfflineOptions, OfflineRun, consistency, run_offline, with_noise_scaled,
};

fn raw_config() -> DaemonConfig {
    let mut loaded = DaemonConfig::load(None).expect("the built-in config");
    loaded.controller.config.sensors.mode = SensorMode::Raw;
    loaded
}

fn run(config: &DaemonConfig, kick_deg_s: f64, duration_s: f64) -> OfflineRun {
    run_offline(
        config,
        &OfflineOptions {
            duration_s,
            kick_deg_s,
            ..OfflineOptions::default()
        },
    )
    .expect("runs")
}

/// The filter's model of the sensors is the simulator's (the noise per sample at the
/// driver's rate, the bias's walk, the current's offset, the encoder's edges, the
/// delay), so over a minute at rest and a minute from a 10 deg/s push its innovations
/// are what it predicts: the mean normalized innovation squared within the 95 %
/// chi-square band of all its degrees of freedom, and the gyro's, the accelerometer's
/// and the current's normalized innovations not correlated with the next beyond 0.1
/// (the encoder's edges beyond 0.25). At the datasheet noise and at three times it
/// (the filter told so), on both lateral presets.
#[test]
fn the_filter_is_consistent_and_its_innovations_white_at_rest_and_through_a_push() {
    for preset in ["small-bike-lateral", "large-bike-lateral"] {
        for factor in [1.0, 3.0] {
            let mut config = with_noise_scaled(&raw_config(), factor);
            config.controller.config.preset = preset.to_owned();
            for kick in [0.0, 10.0] {
                let r = run(&config, kick, 60.0);
                assert!(
                    r.recovered(),
                    "{preset} x{factor} kick {kick}: {:?}",
                    r.safe_reason()
                );
                let c = consistency(&r, 0.0).expect("raw mode");
                eprintln!(
                    "{preset} x{factor} kick {kick}: mean NIS {:.4} (dof {:.4}, band {:.4}-{:.4}), lag-1 {:?}",
                    c.mean_nis, c.mean_dof, c.band.0, c.band.1, c.lag1
                );
                assert!(c.samples > 55_000, "{} samples", c.samples);
                assert!(c.in_band(), "{preset} x{factor} kick {kick}: {c:?}");
                // The gyro, the accelerometer and the current at every sample.
                for i in [0, 1, 3] {
                    assert!(
                        c.lag1[i].abs() < 0.1,
                        "{preset} x{factor} kick {kick}: {c:?}"
                    );
                }
                // The encoder at its edges: a pendulum that dithers across an edge
                // makes one crossing's innovation tell a little of the next; 0.05 to
                // 0.2 measured (BENCHMARKS.md), short of the 0.1 the others meet.
                assert!(
                    c.lag1[2].abs() < 0.25,
                    "{preset} x{factor} kick {kick}: {c:?}"
                );
            }
        }
    }
}

/// What the person next to the bicycle hears: the motor at rest, from 2 s after the
/// arm, quiet (BENCHMARKS.md has the figures; these are the limits, three
/// times wider at three times the noise), and the bicycle itself still.
#[test]
fn the_command_at_rest_is_quiet_and_the_bicycle_still() {
    for preset in ["small-bike-lateral", "large-bike-lateral"] {
        for factor in [1.0, 3.0] {
            let mut config = with_noise_scaled(&raw_config(), factor);
            config.controller.config.preset = preset.to_owned();
            let r = run(&config, 0.0, 20.0);
            assert!(r.recovered(), "{:?}", r.safe_reason());
            let command = r.command_at_rest(2.0);
            let roll_rms_deg = r.rms_from(2.0, |t| t.truth[0]).to_degrees();
            eprintln!("{preset} x{factor}: {command:?}, true roll RMS {roll_rms_deg:.4} deg");
            assert!(
                command.rms_v <= 0.5 * factor,
                "{preset} x{factor}: {command:?}"
            );
            assert!(
                command.tick_to_tick_rms_v <= 0.5 * factor,
                "{preset} x{factor}: {command:?}"
            );
            assert!(
                roll_rms_deg <= 0.05 * factor,
                "{preset} x{factor}: {roll_rms_deg} deg"
            );
        }
    }
}

/// An arm at the first tick the daemon allows, from a still bicycle: refused while
/// the estimator converges (not at once, and under 2 s at the datasheet noise), then
/// a start with a peak roll under 0.3 deg.
#[test]
fn an_arm_waits_for_the_estimator_and_the_first_allowed_one_starts_smoothly() {
    let config = raw_config();
    let first = run_offline(
        &config,
        &OfflineOptions {
            duration_s: 5.0,
            kick_deg_s: 0.0,
            hold_s: 0.0,
            arm_when_allowed: true,
            ..OfflineOptions::default()
        },
    )
    .expect("runs");
    assert!(first.recovered(), "{:?}", first.safe_reason());
    eprintln!(
        "armed after {:.2} s, peak roll {:.3} deg",
        first.armed_after_s,
        first.peak(|t| t.truth[0].abs()).to_degrees()
    );
    assert!(
        first.armed_after_s > 0.2,
        "armed after {} s",
        first.armed_after_s
    );
    assert!(
        first.armed_after_s < 2.0,
        "armed after {} s",
        first.armed_after_s
    );
    assert!(first.peak(|t| t.truth[0].abs()).to_degrees() < 0.3);
    // The design predicts the time from the covariance alone: the run agrees with it
    // within the first tick and the innovation's share of the test.
    let design = first.estimator.as_ref().expect("raw mode");
    let predicted = design.convergence_time_s.expect("converges");
    assert!(
        (first.armed_after_s - predicted).abs() < 0.1 + 1.0 / config.controller.config.rate_hz,
        "armed after {} s, the design says {predicted} s",
        first.armed_after_s
    );
}

#[test]
fn the_roll_error_stays_within_the_filters_own_bound_over_a_minute() {
    let loaded = raw_config();
    let run = run(&loaded, 2.0, 60.0);
    assert!(run.recovered(), "{:?}", run.safe_reason());
    let design = run.estimator.as_ref().expect("raw mode");
    // The bound is the filter's own: the steady-state posterior standard deviation of
    // roll. The step sees the estimate predicted on to its tick, which adds the
    // prediction's little uncertainty: twice the predicted RMS, six times for the
    // largest error.
    let sigma = design.posterior_std[0];
    let (rms, max) = run.roll_error_from(1.0);
    eprintln!(
        "roll error RMS {:.4} deg, max {:.4} deg; predicted sigma {:.4} deg",
        rms.to_degrees(),
        max.to_degrees(),
        sigma.to_degrees()
    );
    assert!(rms <= 2.0 * sigma, "RMS {rms} against sigma {sigma}");
    assert!(max <= 6.0 * sigma, "max {max} against sigma {sigma}");
}

#[test]
fn a_step_of_the_gyro_bias_is_tracked() {
    let loaded = raw_config();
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
    // within a tenth of the step.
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
    let loaded = raw_config();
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
    let loaded = raw_config();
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
    // The first samples after the jump look like a push (the filter follows the gyro
    // at once), and then nothing the filter does explains the accelerometer and the
    // encoder: the pushes it needs and its innovations latch the safe state within a
    // fifth of a second.
    assert!((1.0 - 1e-9..1.2).contains(&at), "{at}");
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
fn the_whole_loop_check_agrees_with_the_separation_principle() {
    for current in [true, false] {
        let mut loaded = raw_config();
        loaded.controller.config.sensors.current_measured = current;
        let synthesis = gains::synthesize(&loaded.controller).expect("gains");
        let design = design_estimator(&loaded.controller, &synthesis).expect("a stable loop");
        assert!(design.spectral_radius < 1.0);
        assert_eq!(design.closed_loop_eigenvalues.len(), 12);
        assert!(design.estimator_eigenvalues.iter().all(|z| z.norm() < 1.0));
        // Over a tick the estimator's error runs `samples_per_tick` of its own steps:
        // the whole loop's eigenvalues are the controller's and the estimator's to
        // that power (an independent check of the 12 x 12 matrix the design builds).
        let m = design.samples_per_tick as i32;
        assert_eq!(m, 10);
        for z in synthesis
            .closed_loop_eigenvalues
            .iter()
            .copied()
            .chain(design.estimator_eigenvalues.iter().map(|z| z.powi(m)))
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

#[test]
fn the_complementary_filter_is_gone_and_the_configuration_says_so() {
    let err = DaemonConfig::from_toml_str(
        "[sensors]\nmode = \"raw\"\nestimator = \"complementary\"\n",
        "test.toml",
    )
    .expect_err("refused");
    let text = err.to_string();
    assert!(
        text.contains("estimator") && text.contains("kalman"),
        "{text}"
    );
}
