//! Rides of a bicycle 10-20 % off the preset, fitted back from the preset: the oracle is
//! the simulated plant's true parameters.

use standstill_control::digital::digital_lqr;
use standstill_control::recovery::{
    Disturbance, RecoveryCriteria, RecoverySearch, max_recoverable,
};
use standstill_control::simulation::{SimSettings, StateFeedback};
use standstill_dynamics::nalgebra::{SMatrix, SVector, Vector1, Vector5};
use standstill_dynamics::{BikeParams, Preset, builtin_preset};
use standstill_identify::{
    COMBINATIONS, IdentifyError, IdentifyOptions, Physical, RidePlan, Z95, fitted_preset, identify,
    preset_toml, ride_from_log, simulate_ride, write_ride_log,
};

/// The nominal preset's DLQR gain (its `[dlqr]` weights), as the daemon would run it.
fn nominal_gain(preset: &Preset) -> [f64; 5] {
    let BikeParams::Lateral(bike) = preset.bike else {
        panic!("a lateral preset")
    };
    gain_for(
        &Physical {
            bike,
            motor: preset.motor,
        },
        preset,
    )
}

/// The DLQR gain of `weights`' `[dlqr]` synthesized for `bike`.
fn gain_for(bike: &Physical, weights: &Preset) -> [f64; 5] {
    let model = bike.model();
    let dlqr = weights.dlqr.as_ref().expect("the preset has [dlqr]");
    let q = SMatrix::<f64, 5, 5>::from_diagonal(&SVector::from_column_slice(&dlqr.q_diag));
    let r = SMatrix::<f64, 1, 1>::new(dlqr.r);
    let k = digital_lqr(
        &model,
        &Vector5::zeros(),
        &Vector1::new(0.0),
        dlqr.dt_s,
        &q,
        &r,
    )
    .expect("the nominal DLQR")
    .k;
    std::array::from_fn(|i| k[(0, i)])
}

/// The nominal bicycle with several parameters 10-20 % off.
fn off_by_ten_to_twenty_percent(nominal: &Preset) -> Preset {
    let mut truth = nominal.clone();
    let BikeParams::Lateral(b) = &mut truth.bike else {
        panic!("a lateral preset")
    };
    b.bike_mass_kg *= 1.15;
    b.bike_com_height_m *= 0.88;
    b.bike_roll_inertia_kg_m2 *= 1.12;
    b.pendulum_mass_kg *= 0.85;
    b.pendulum_length_m *= 1.18;
    b.pendulum_inertia_zz_kg_m2 *= 1.2;
    truth.motor.resistance_ohm *= 1.15;
    truth.motor.inductance_h *= 0.9;
    truth.motor.torque_constant_nm_per_a *= 0.88;
    truth.name = "truth".into();
    truth
}

/// One 30 s ride (the plan's seed 1). Each interval is a marginal 95 % one, so another
/// seed's noise may put one of the ten just outside (seeds 3 and 4 do, by 2.2 and 2.5
/// standard deviations); how often is what
/// `the_intervals_cover_the_truth_as_often_as_they_say` checks.
#[test]
fn a_ride_of_a_bicycle_off_the_preset_is_fitted_back_within_its_intervals() {
    let nominal = builtin_preset("small-bike-lateral").expect("preset");
    let truth = off_by_ten_to_twenty_percent(&nominal);
    let ride = simulate_ride(&truth, &nominal_gain(&nominal), &RidePlan::default()).expect("ride");
    let fit = identify(&[ride], &nominal, &IdentifyOptions::default()).expect("fit");
    println!("{}", fit.text());
    let true_bike = Physical::of(&truth).expect("lateral");
    for c in COMBINATIONS {
        let estimate = fit.combination(c.name).expect("reported");
        let truth_value = (c.value)(&true_bike);
        let [lo, hi] = estimate.interval.expect("identifiable");
        assert!(
            lo <= truth_value && truth_value <= hi,
            "{}: true {truth_value} outside [{lo}, {hi}]",
            c.name
        );
        let width = estimate.relative_width.expect("identifiable");
        assert!(width <= 0.05, "{}: {:.2} % wide", c.name, 100.0 * width);
    }
    // Mass and centre-of-mass height enter only as their product: neither alone is
    // identifiable, and a direction the ride does not see moves them oppositely.
    for name in ["bike.bike_mass_kg", "bike.bike_com_height_m"] {
        assert!(
            !fit.parameter(name).expect("reported").identifiable,
            "{name}"
        );
    }
    assert!(
        fit.unidentifiable.iter().any(|d| {
            let w = |n: &str| d.components.iter().find(|(m, _)| m == n).map(|(_, w)| *w);
            matches!((w("bike.bike_mass_kg"), w("bike.bike_com_height_m")), (Some(a), Some(b)) if a * b < 0.0)
        }),
        "{:?}",
        fit.unidentifiable
    );
    // The gains synthesized for the fitted bicycle recover the true bicycle from at
    // least 90 % of the largest push the gains synthesized for the true one recover
    // from (the largest initial roll rate balanced, on the nonlinear true plant).
    let largest_push = |gain: [f64; 5]| {
        let k = SMatrix::<f64, 1, 5>::from_row_slice(&gain);
        max_recoverable(
            &true_bike.model(),
            &StateFeedback::discrete(k, 0.01),
            &Vector5::zeros(),
            Disturbance::RollRate,
            // 15 s: this DLQR brings the pendulum home slowly, and a run counts only
            // when it is upright over its last second.
            &SimSettings::motor_model(15.0, truth.motor.voltage_limit_v),
            &RecoveryCriteria::default(),
            &RecoverySearch::default(),
        )
        .expect("search")
        .recovered
    };
    let with_true = largest_push(gain_for(&true_bike, &nominal));
    let with_fitted = largest_push(gain_for(&fit.fitted, &nominal));
    println!(
        "largest push recovered: {:.2} deg/s with the true gains, {:.2} deg/s with the fitted",
        with_true.to_degrees(),
        with_fitted.to_degrees()
    );
    assert!(with_true > 0.0);
    assert!(
        with_fitted >= 0.9 * with_true,
        "{with_fitted} < 0.9 * {with_true}"
    );
    // The fitted preset reads back as a preset.
    let preset = fitted_preset(&nominal, &fit, "fitted");
    let text = preset_toml(&preset, &fit).expect("toml");
    let back = Preset::from_toml_str(&text, "fitted.toml").expect("the fitted preset loads");
    assert_eq!(back.bike, preset.bike);
}

#[test]
fn a_still_ride_is_refused_as_not_exciting() {
    let nominal = builtin_preset("small-bike-lateral").expect("preset");
    let plan = RidePlan {
        duration_s: 5.0,
        push_deg_s: 0.0,
        ..RidePlan::default()
    };
    let ride = simulate_ride(&nominal, &nominal_gain(&nominal), &plan).expect("ride");
    match identify(&[ride], &nominal, &IdentifyOptions::default()) {
        Err(IdentifyError::NotExciting(message)) => {
            assert!(message.contains("push"), "{message}")
        }
        other => panic!("expected NotExciting, got {other:?}"),
    }
}

#[test]
fn a_ride_survives_its_log_and_a_log_without_raw_samples_is_named() {
    let nominal = builtin_preset("small-bike-lateral").expect("preset");
    let plan = RidePlan {
        duration_s: 1.0,
        ..RidePlan::default()
    };
    let ride = simulate_ride(&nominal, &nominal_gain(&nominal), &plan).expect("ride");
    let dir = std::env::temp_dir().join(format!("standstill-identify-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let path = dir.join("ride.mcap");
    let _ = std::fs::remove_file(&path);
    write_ride_log(&ride, &path, plan.counts_per_rev, 5_000_000_000).expect("log");
    let log = standstill_log::read_log(&path).expect("reads");
    let back = ride_from_log(&log, "ride.mcap", Some(plan.imu_height_m)).expect("ride");
    // Every sample up to the last command, to the nanosecond of its stamp.
    assert_eq!(back.commands.len(), ride.commands.len());
    for (a, b) in back.samples.iter().zip(&ride.samples) {
        assert!((a.t_s - b.t_s).abs() < 2e-9 && a.gyro_x_rad_s == b.gyro_x_rad_s);
        assert!((a.pendulum_angle_rad - b.pendulum_angle_rad).abs() < 1e-12);
    }
    assert!(back.samples.len() + 10 >= ride.samples.len());
    // No height given and none recorded: the field is named.
    let err = ride_from_log(&log, "ride.mcap", None).expect_err("no height");
    assert!(err.to_string().contains("imu_height_m"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

/// The intervals say 95 %: over rides that differ only in their sensor noise, the true
/// combinations fall outside about one time in twenty, and the fitted values scatter
/// about the truth by the standard deviations the intervals imply. Eight 10 s rides of
/// the bicycle off the preset, ten combinations each: 80 checks, 4 misses expected
/// (binomially; the ten of a ride are correlated, so the bound is loose).
#[test]
fn the_intervals_cover_the_truth_as_often_as_they_say() {
    let nominal = builtin_preset("small-bike-lateral").expect("preset");
    let truth = off_by_ten_to_twenty_percent(&nominal);
    let true_bike = Physical::of(&truth).expect("lateral");
    let gain = nominal_gain(&nominal);
    let (mut misses, mut checks, mut sum_z2) = (0, 0, 0.0);
    for seed in 1..=8 {
        let plan = RidePlan {
            duration_s: 10.0,
            seed,
            ..RidePlan::default()
        };
        let ride = simulate_ride(&truth, &gain, &plan).expect("ride");
        let fit = identify(&[ride], &nominal, &IdentifyOptions::default()).expect("fit");
        for c in COMBINATIONS {
            let estimate = fit.combination(c.name).expect("reported");
            let [lo, hi] = estimate.interval.expect("identifiable");
            let truth_value = (c.value)(&true_bike);
            // The interval is symmetric in the logarithm: its standard deviation.
            let std = (hi / lo).ln() / (2.0 * Z95);
            sum_z2 += ((estimate.value / truth_value).ln() / std).powi(2);
            checks += 1;
            if !(lo <= truth_value && truth_value <= hi) {
                misses += 1;
            }
        }
    }
    let rms_z = (sum_z2 / f64::from(checks)).sqrt();
    println!("{misses} of {checks} outside; RMS z {rms_z:.2}");
    assert!(
        misses <= 10,
        "{misses} of {checks} outside their 95 % intervals"
    );
    assert!((0.6..1.5).contains(&rms_z), "RMS z {rms_z}");
}
