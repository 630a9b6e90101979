//! The batch calls: the same runs as one by one, in input order, bit for bit on any
//! number of threads.
#![allow(clippy::unwrap_used)]

use nalgebra::SVector;
use standstill_control::ControlError;
use standstill_control::batch::{
    MapAxis, RecoveryMap, RunSummary, max_recoverable_batch, recovery_map, simulate_judged_batch,
};
use standstill_control::design::{DlqrDesignSettings, dlqr_feedback};
use standstill_control::metrics::Metrics;
use standstill_control::recovery::{
    Disturbance, RecoverableLimit, RecoveryCriteria, RecoverySearch, max_recoverable,
    simulate_judged,
};
use standstill_control::simulation::{SimSettings, StateFeedback};
use standstill_dynamics::{LateralBike, WithMotor, builtin_preset, state};

/// The paper's DLQR on the 5-state motor model, with its study's simulation settings.
fn paper_dlqr() -> (
    WithMotor<LateralBike>,
    StateFeedback<5, 1>,
    SimSettings<5>,
    RecoveryCriteria,
) {
    let study = DlqrDesignSettings::paper().unwrap();
    let preset = builtin_preset("small-bike-lateral").unwrap();
    let dlqr = preset.dlqr.unwrap();
    let q: [f64; 5] = dlqr.q_diag.as_slice().try_into().unwrap();
    let model = study.model();
    let feedback = dlqr_feedback(&model, &q, dlqr.r, dlqr.dt_s).unwrap();
    (model, feedback, study.sim_settings(), study.recovery)
}

/// Every bit of a metrics record (NaN compares equal to itself here).
fn metric_bits(m: &Metrics) -> Vec<u64> {
    let opt = |v: Option<f64>| v.map_or(u64::MAX, f64::to_bits);
    vec![
        m.final_time_s.to_bits(),
        m.peak_roll_rad.to_bits(),
        m.overshoot_rad.to_bits(),
        opt(m.settling_time_s),
        m.peak_pendulum_angle_rad.to_bits(),
        m.peak_pendulum_rate_rad_s.to_bits(),
        m.peak_torque_nm.to_bits(),
        opt(m.peak_voltage_v),
        m.energy_j.to_bits(),
        m.cost_area.to_bits(),
        m.cost_dlqr.to_bits(),
    ]
}

/// A run summary as text with its metrics' bits: equal strings are equal runs.
fn fingerprint(s: &RunSummary) -> String {
    format!(
        "{:?} {:?} {:?}",
        s.outcome,
        s.termination,
        metric_bits(&s.metrics)
    )
}

fn limit_fingerprint(l: &RecoverableLimit) -> String {
    format!(
        "{:x} {:?} {:?} {}",
        l.recovered.to_bits(),
        l.failed.map(f64::to_bits),
        l.status,
        l.simulations
    )
}

fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}

fn grid() -> [MapAxis; 2] {
    [
        MapAxis {
            state: state::ROLL,
            values: (0..5)
                .map(|i| (-0.2 + 0.1 * i as f64).to_radians())
                .collect(),
        },
        MapAxis {
            state: state::ROLL_RATE,
            values: (0..6)
                .map(|j| (-3.0 + 1.2 * j as f64).to_radians())
                .collect(),
        },
    ]
}

fn map_on(threads: usize) -> RecoveryMap {
    let (model, feedback, settings, criteria) = paper_dlqr();
    in_pool(threads, || {
        recovery_map(
            &model,
            &feedback,
            &SVector::zeros(),
            grid(),
            &settings,
            &criteria,
        )
        .unwrap()
    })
}

#[test]
fn the_map_is_the_one_by_one_runs_in_grid_order() {
    let (model, feedback, settings, criteria) = paper_dlqr();
    let map = map_on(2);
    let axes = grid();
    assert_eq!(map.shape(), (5, 6));
    assert_eq!(map.axes, axes);
    let (mut recovered, mut failed) = (0, 0);
    for (i, roll) in axes[0].values.iter().enumerate() {
        for (j, rate) in axes[1].values.iter().enumerate() {
            let x0 = SVector::<f64, 5>::new(*roll, *rate, 0.0, 0.0, 0.0);
            let one = simulate_judged(&model, &feedback, &x0, &settings, &criteria).unwrap();
            let cell = map.cell(i, j).unwrap();
            assert_eq!(
                fingerprint(cell),
                fingerprint(&RunSummary {
                    outcome: one.outcome,
                    termination: one.termination,
                    metrics: one.metrics,
                }),
                "cell ({i}, {j})"
            );
            assert_eq!(map.recovered(i, j), one.outcome.is_recovered());
            if one.outcome.is_recovered() {
                recovered += 1;
            } else {
                failed += 1;
            }
        }
    }
    // The grid crosses the boundary: the comparison covers both verdicts.
    assert!(
        recovered > 0 && failed > 0,
        "{recovered} recovered, {failed} not: {:?}",
        map.cells.iter().map(|c| c.outcome).collect::<Vec<_>>()
    );
    assert!(map.cell(5, 0).is_none() && map.cell(0, 6).is_none());
}

#[test]
fn the_map_is_bit_identical_on_one_and_two_threads() {
    let one: Vec<String> = map_on(1).cells.iter().map(fingerprint).collect();
    let two: Vec<String> = map_on(2).cells.iter().map(fingerprint).collect();
    let three: Vec<String> = map_on(3).cells.iter().map(fingerprint).collect();
    assert_eq!(one, two);
    assert_eq!(one, three);
}

#[test]
fn a_batch_of_states_is_the_one_by_one_runs_on_any_pool() {
    let (model, feedback, settings, criteria) = paper_dlqr();
    let x0s: Vec<SVector<f64, 5>> = (0..7)
        .map(|k| {
            let k = k as f64;
            SVector::<f64, 5>::new(0.02 * (k - 3.0), 0.3 * k, 0.01 * k, -0.1 * k, 0.0)
        })
        .collect();
    let batch = |threads| {
        in_pool(threads, || {
            simulate_judged_batch(&model, &feedback, &x0s, &settings, &criteria).unwrap()
        })
    };
    let (one, two) = (batch(1), batch(2));
    assert_eq!(one.len(), x0s.len());
    for (k, x0) in x0s.iter().enumerate() {
        let r = simulate_judged(&model, &feedback, x0, &settings, &criteria).unwrap();
        let want = fingerprint(&RunSummary {
            outcome: r.outcome,
            termination: r.termination,
            metrics: r.metrics,
        });
        assert_eq!(fingerprint(&one[k]), want, "run {k}");
        assert_eq!(fingerprint(&two[k]), want, "run {k}");
    }
}

#[test]
fn max_recoverable_of_many_gains_is_each_search_on_any_pool() {
    let (model, feedback, settings, criteria) = paper_dlqr();
    // The paper's gain scaled: weaker and stronger designs recover from different kicks.
    let feedbacks: Vec<StateFeedback<5, 1>> = [0.6, 1.0, 1.5]
        .iter()
        .map(|s| StateFeedback {
            gain: feedback.gain * *s,
            timing: feedback.timing,
        })
        .collect();
    let search = RecoverySearch {
        tolerance: 0.5_f64.to_radians(),
        ..RecoverySearch::default()
    };
    let run = |threads| {
        in_pool(threads, || {
            max_recoverable_batch(
                &model,
                &feedbacks,
                &SVector::zeros(),
                Disturbance::RollRate,
                &settings,
                &criteria,
                &search,
            )
            .unwrap()
        })
    };
    let (one, two) = (run(1), run(2));
    for (k, f) in feedbacks.iter().enumerate() {
        let want = max_recoverable(
            &model,
            f,
            &SVector::zeros(),
            Disturbance::RollRate,
            &settings,
            &criteria,
            &search,
        )
        .unwrap();
        assert_eq!(
            limit_fingerprint(&one[k]),
            limit_fingerprint(&want),
            "gain {k}"
        );
        assert_eq!(
            limit_fingerprint(&two[k]),
            limit_fingerprint(&want),
            "gain {k}"
        );
    }
}

#[test]
fn the_map_agrees_with_max_recoverable_along_its_axis() {
    let (model, feedback, settings, criteria) = paper_dlqr();
    let search = RecoverySearch {
        tolerance: 0.2_f64.to_radians(),
        ..RecoverySearch::default()
    };
    let limit = max_recoverable(
        &model,
        &feedback,
        &SVector::zeros(),
        Disturbance::RollRate,
        &settings,
        &criteria,
        &search,
    )
    .unwrap();
    let failed = limit.failed.unwrap();
    // The search's own last bracket, on the map: its probes are cells of the map.
    let axes = [
        MapAxis {
            state: state::ROLL,
            values: vec![0.0],
        },
        MapAxis {
            state: state::ROLL_RATE,
            values: vec![0.5 * limit.recovered, limit.recovered, failed, 1.5 * failed],
        },
    ];
    let map = recovery_map(
        &model,
        &feedback,
        &SVector::zeros(),
        axes,
        &settings,
        &criteria,
    )
    .unwrap();
    assert!(map.recovered(0, 1), "{limit:?}");
    assert!(!map.recovered(0, 2), "{limit:?}");
}

#[test]
fn bad_inputs_name_themselves() {
    let (model, feedback, settings, criteria) = paper_dlqr();
    let invalid = |r: Result<RecoveryMap, ControlError>| match r {
        Err(ControlError::InvalidArgument { what, .. }) => what,
        other => panic!("{other:?}"),
    };
    let axis = |state, values: Vec<f64>| MapAxis { state, values };
    let base = SVector::<f64, 5>::zeros();
    let map = |axes| recovery_map(&model, &feedback, &base, axes, &settings, &criteria);
    assert_eq!(
        invalid(map([axis(7, vec![0.0]), axis(1, vec![0.0])])),
        "axes[0]"
    );
    assert_eq!(
        invalid(map([axis(0, vec![0.0]), axis(1, vec![f64::NAN])])),
        "axes[1]"
    );
    assert_eq!(
        invalid(map([axis(1, vec![0.0]), axis(1, vec![0.0])])),
        "axes"
    );
    // An empty axis is an empty map.
    assert!(
        map([axis(0, vec![]), axis(1, vec![0.0])])
            .unwrap()
            .cells
            .is_empty()
    );
    let x0s = [
        SVector::<f64, 5>::zeros(),
        SVector::from_element(f64::INFINITY),
    ];
    match simulate_judged_batch(&model, &feedback, &x0s, &settings, &criteria) {
        Err(ControlError::InvalidArgument {
            what: "x0s",
            reason,
        }) => {
            assert!(reason.contains("entry 1"), "{reason}");
        }
        other => panic!("{other:?}"),
    }
}
