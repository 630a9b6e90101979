//! The optimizers on standard test functions with known minima, their determinism across
//! thread counts, and their bounds.
#![allow(clippy::unwrap_used)]

use std::ops::ControlFlow;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use standstill_control::optimize::{
    Bounds, GaSettings, GenerationStats, HybridResult, PatternSettings, StopReason,
    genetic_algorithm, hybrid, no_progress, pattern_search,
};

/// Minimum 0 at the origin.
fn sphere(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum()
}

/// Minimum 0 at (1, ..., 1).
fn rosenbrock(x: &[f64]) -> f64 {
    x.windows(2)
        .map(|w| 100.0 * (w[1] - w[0] * w[0]).powi(2) + (1.0 - w[0]).powi(2))
        .sum()
}

/// Minimum 0 at the origin; a local minimum near every integer point.
fn rastrigin(x: &[f64]) -> f64 {
    10.0 * x.len() as f64
        + x.iter()
            .map(|v| v * v - 10.0 * (2.0 * std::f64::consts::PI * v).cos())
            .sum::<f64>()
}

fn ga(population: usize, generations: usize, seed: u64) -> GaSettings {
    GaSettings {
        population,
        generations,
        seed,
        ..GaSettings::default()
    }
}

#[test]
fn hybrid_finds_the_sphere_minimum_in_8_dimensions() {
    let bounds = Bounds::uniform(8, -5.0, 5.0).unwrap();
    let r = hybrid(
        &sphere,
        &bounds,
        &ga(50, 60, 3),
        &PatternSettings::default(),
        &mut no_progress,
    )
    .unwrap();
    assert!(r.f() < 1e-12, "f = {}", r.f());
    assert!(r.x().iter().all(|v| v.abs() < 1e-6), "{:?}", r.x());
    // The pattern search never makes the GA's best worse.
    assert!(r.pattern.f <= r.ga.f);
}

#[test]
fn ga_alone_gets_close_on_the_sphere() {
    let bounds = Bounds::uniform(4, -5.0, 5.0).unwrap();
    let r = genetic_algorithm(&sphere, &bounds, &ga(60, 100, 11), &mut no_progress).unwrap();
    assert!(r.f < 1e-4, "f = {}", r.f);
    // The best-so-far history never gets worse.
    assert!(r.history.windows(2).all(|w| w[1].best <= w[0].best));
}

#[test]
fn hybrid_finds_the_rosenbrock_minimum_in_4_dimensions() {
    let bounds = Bounds::uniform(4, -2.0, 2.0).unwrap();
    let ps = PatternSettings {
        max_evaluations: 200_000,
        max_iterations: 50_000,
        ..PatternSettings::default()
    };
    let r = hybrid(&rosenbrock, &bounds, &ga(80, 100, 5), &ps, &mut no_progress).unwrap();
    assert!(r.f() < 1e-8, "f = {} at {:?}", r.f(), r.x());
    assert!(r.x().iter().all(|v| (v - 1.0).abs() < 1e-3), "{:?}", r.x());
}

#[test]
fn hybrid_finds_the_rastrigin_global_minimum_in_4_dimensions() {
    // With 5 elites, population 100 and 150 generations, 9 of seeds 0-9 reached the
    // global basin when measured (a stochastic search: the claim tested is "it can", and
    // the 8-D test below bounds how badly it fails).
    let bounds = Bounds::uniform(4, -5.12, 5.12).unwrap();
    let r = hybrid(
        &rastrigin,
        &bounds,
        &GaSettings {
            elite_count: 5,
            ..ga(100, 150, 2)
        },
        &PatternSettings::default(),
        &mut no_progress,
    )
    .unwrap();
    // The nearest local minimum other than the origin has f of about 1: below 1e-8
    // means the global basin was found and polished.
    assert!(r.f() < 1e-8, "f = {} at {:?}", r.f(), r.x());
    assert!(r.x().iter().all(|v| v.abs() < 1e-5), "{:?}", r.x());
}

#[test]
fn hybrid_ends_in_a_low_rastrigin_minimum_in_8_dimensions() {
    // In 8-D the GA does not reliably find the global basin (0-4 of 10 seeds, measured),
    // but it ends at a local minimum a few unit cells from the origin: every local
    // minimum near k (integer vector) has f of about sum k_i^2, so f < 10 means
    // |k|^2 < 10, against f of about 80 for a random start.
    for seed in [0, 1, 2] {
        let bounds = Bounds::uniform(8, -5.12, 5.12).unwrap();
        let r = hybrid(
            &rastrigin,
            &bounds,
            &GaSettings {
                elite_count: 5,
                ..ga(200, 300, seed)
            },
            &PatternSettings::default(),
            &mut no_progress,
        )
        .unwrap();
        assert!(r.f() < 10.0, "seed {seed}: f = {} at {:?}", r.f(), r.x());
        // And it is a local minimum: every coordinate within 1e-5 of a stationary point
        // near an integer (the pattern search polished it).
        assert!(r.pattern.stop == StopReason::MeshTolerance);
    }
}

#[test]
fn pattern_search_stops_on_mesh_tolerance_at_a_smooth_minimum() {
    let bounds = Bounds::uniform(5, -3.0, 3.0).unwrap();
    let shifted = |x: &[f64]| -> f64 {
        x.iter()
            .enumerate()
            .map(|(i, v)| (i as f64 + 1.0) * (v - 0.1 * i as f64).powi(2))
            .sum()
    };
    let r = pattern_search(
        &shifted,
        &bounds,
        &[2.0; 5],
        None,
        &PatternSettings::default(),
        &mut no_progress,
    )
    .unwrap();
    assert_eq!(r.stop, StopReason::MeshTolerance);
    for (i, v) in r.x.iter().enumerate() {
        assert!((v - 0.1 * i as f64).abs() < 1e-7, "{i}: {v}");
    }
}

fn bits(r: &HybridResult) -> Vec<u64> {
    let mut out: Vec<u64> = Vec::new();
    for stage in [&r.ga, &r.pattern] {
        out.extend(stage.x.iter().map(|v| v.to_bits()));
        out.push(stage.f.to_bits());
        out.push(stage.evaluations as u64);
        for h in &stage.history {
            out.extend([h.best.to_bits(), h.mean.to_bits(), h.evaluations as u64]);
        }
    }
    out
}

#[test]
fn same_seed_same_result_bit_for_bit_at_any_thread_count() {
    let bounds = Bounds::uniform(5, -5.12, 5.12).unwrap();
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            hybrid(
                &rastrigin,
                &bounds,
                &ga(40, 30, 99),
                &PatternSettings::default(),
                &mut no_progress,
            )
            .unwrap()
        })
    };
    let one = run(1);
    let reference = bits(&one);
    for threads in [2, 4] {
        assert_eq!(bits(&run(threads)), reference, "{threads} threads");
    }
    // And a different seed gives a different search.
    let other = hybrid(
        &rastrigin,
        &bounds,
        &ga(40, 30, 100),
        &PatternSettings::default(),
        &mut no_progress,
    )
    .unwrap();
    assert_ne!(bits(&other), reference);
}

#[test]
fn every_evaluated_point_respects_the_bounds() {
    // The unconstrained minimum (10, -10, 10, -10) lies outside the box: the optimum is
    // the corner nearest to it.
    let bounds = Bounds::new(vec![-1.0, -2.0, 0.0, -4.0], vec![3.0, 2.0, 1.0, 4.0]).unwrap();
    let outside = AtomicBool::new(false);
    let f = |x: &[f64]| -> f64 {
        if !bounds.contains(x) {
            outside.store(true, Ordering::Relaxed);
        }
        x.iter()
            .enumerate()
            .map(|(i, v)| (v - if i % 2 == 0 { 10.0 } else { -10.0 }).powi(2))
            .sum()
    };
    let r = hybrid(
        &f,
        &bounds,
        &ga(30, 40, 1),
        &PatternSettings::default(),
        &mut no_progress,
    )
    .unwrap();
    assert!(!outside.load(Ordering::Relaxed));
    assert_eq!(r.x(), &[3.0, -2.0, 1.0, -4.0]);
}

#[test]
fn progress_is_reported_per_generation_and_can_stop_the_run() {
    let bounds = Bounds::uniform(4, -5.0, 5.0).unwrap();
    let calls = AtomicUsize::new(0);
    let mut seen: Vec<GenerationStats> = Vec::new();
    let mut progress = |s: &GenerationStats| {
        calls.fetch_add(1, Ordering::Relaxed);
        seen.push(*s);
        if s.generation == 9 {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    };
    let r = genetic_algorithm(&sphere, &bounds, &ga(20, 100, 4), &mut progress).unwrap();
    assert_eq!(r.stop, StopReason::Cancelled);
    assert_eq!(calls.load(Ordering::Relaxed), 10);
    assert_eq!(seen, r.history);
    // 20 evaluated first, then 17 per generation (3 elites kept).
    assert_eq!(r.evaluations, 20 + 9 * 17);
    assert_eq!(r.history.last().unwrap().evaluations, r.evaluations);
}

#[test]
fn non_finite_objective_values_count_as_worst() {
    let bounds = Bounds::uniform(3, -5.0, 5.0).unwrap();
    let f = |x: &[f64]| if x[0] < 0.0 { f64::NAN } else { sphere(x) };
    let r = hybrid(
        &f,
        &bounds,
        &ga(30, 40, 8),
        &PatternSettings::default(),
        &mut no_progress,
    )
    .unwrap();
    assert!(r.f().is_finite() && r.f() < 1e-10);
    assert!(r.x()[0] >= 0.0);
}

#[test]
fn bad_settings_are_errors() {
    assert!(Bounds::new(vec![0.0, 1.0], vec![1.0]).is_err());
    assert!(Bounds::new(vec![2.0], vec![1.0]).is_err());
    assert!(Bounds::new(vec![f64::NEG_INFINITY], vec![1.0]).is_err());
    let bounds = Bounds::uniform(2, -1.0, 1.0).unwrap();
    let bad = GaSettings {
        elite_count: 50,
        ..GaSettings::default()
    };
    assert!(genetic_algorithm(&sphere, &bounds, &bad, &mut no_progress).is_err());
    let bad_ps = PatternSettings {
        contraction: 1.5,
        ..PatternSettings::default()
    };
    assert!(
        pattern_search(
            &sphere,
            &bounds,
            &[0.0, 0.0],
            None,
            &bad_ps,
            &mut no_progress
        )
        .is_err()
    );
    assert!(
        pattern_search(
            &sphere,
            &bounds,
            &[0.0],
            None,
            &PatternSettings::default(),
            &mut no_progress
        )
        .is_err()
    );
}

#[test]
fn reflection_folds_back_into_the_box() {
    let b = Bounds::uniform(1, 0.0, 1.0).unwrap();
    for (v, want) in [
        (1.25, 0.75),
        (-0.25, 0.25),
        (2.25, 0.25),
        (0.5, 0.5),
        (-1.75, 0.25),
    ] {
        let mut x = [v];
        b.reflect(&mut x);
        assert!((x[0] - want).abs() < 1e-15, "{v} -> {}", x[0]);
    }
}
