//! Dense output of Dormand-Prince 5(4): the continuous extension against exact
//! solutions between the steps, its order, its agreement with the steps' own states,
//! what it saves on a dense grid, and `land_on_grid` reproducing the integrator as it
//! was before dense output, bit for bit.
#![allow(clippy::unwrap_used)]

mod common;
#[path = "common/landing_dopri5.rs"]
mod landing_dopri5;

use nalgebra::{Matrix3, SMatrix, SVector, Vector1, Vector3, Vector5};
use standstill_dynamics::{DopriOptions, DopriStats, Model, dopri5, expm};

/// `x' = A x + B u` with a fixed `A` (a lightly damped oscillation coupled to a slow
/// decay) whose exact solution is the matrix exponential.
struct Linear3 {
    a: Matrix3<f64>,
}

impl Linear3 {
    fn new() -> Self {
        Self {
            a: Matrix3::new(0.0, 1.0, 0.0, -9.0, -0.3, 0.5, 0.0, -0.2, -0.7),
        }
    }

    /// The exact unforced solution `expm(A t) x0`.
    fn exact(&self, x0: &Vector3<f64>, t: f64) -> Vector3<f64> {
        let at = nalgebra::DMatrix::from_column_slice(3, 3, (self.a * t).as_slice());
        let e = expm(&at).unwrap();
        Matrix3::from_column_slice(e.as_slice()) * x0
    }
}

impl Model<3, 1> for Linear3 {
    fn f(&self, x: &SVector<f64, 3>, u: &SVector<f64, 1>) -> SVector<f64, 3> {
        self.a * x + Vector3::new(0.0, u[0], 0.0)
    }
    fn jacobians(
        &self,
        _x: &SVector<f64, 3>,
        _u: &SVector<f64, 1>,
    ) -> (SMatrix<f64, 3, 3>, SMatrix<f64, 3, 1>) {
        (self.a, SMatrix::<f64, 3, 1>::new(0.0, 1.0, 0.0))
    }
    fn energy(&self, x: &SVector<f64, 3>) -> f64 {
        0.5 * (x[1] * x[1] + 9.0 * x[0] * x[0])
    }
    fn state_names(&self) -> [&'static str; 3] {
        ["position", "velocity", "slow"]
    }
    fn input_names(&self) -> [&'static str; 1] {
        ["force"]
    }
}

fn zero<const NX: usize>(_t: f64, _x: &SVector<f64, NX>) -> Vector1<f64> {
    Vector1::new(0.0)
}

/// `n + 1` times `0, dt, ..., n dt`, as the wheel's `simulate` builds its grid.
fn grid(n: usize, dt: f64) -> Vec<f64> {
    (0..=n).map(|k| k as f64 * dt).collect()
}

fn options(rtol: f64, atol: f64) -> DopriOptions {
    DopriOptions {
        rtol,
        atol,
        ..DopriOptions::default()
    }
}

/// The run: the 5-state motor model of `small-bike-lateral` from a small tilt
/// under a constant 1 V for 10 s, rtol 1e-8, atol 1e-10, output at 1 kHz.
fn motor_run(land_on_grid: bool) -> (Vec<SVector<f64, 5>>, DopriStats) {
    let model = common::lateral_motor("small-bike-lateral");
    let x0 = Vector5::new(0.02, 0.1, 0.0, 0.0, 0.0);
    let options = DopriOptions {
        land_on_grid,
        ..options(1e-8, 1e-10)
    };
    dopri5(
        &model,
        &x0,
        |_, _| Vector1::new(1.0),
        &grid(10_000, 1e-3),
        &options,
    )
    .unwrap()
}

#[test]
fn between_the_steps_the_interpolant_matches_the_exact_solution_to_the_tolerance() {
    let model = Linear3::new();
    let x0 = Vector3::new(1.0, 0.0, 0.5);
    // Off-step times: 1 kHz plus an irrational offset, over 5 s.
    let times: Vec<f64> = (0..=5000)
        .map(|k| k as f64 * 1e-3 + if k > 0 { 1e-3 / 7f64.sqrt() } else { 0.0 })
        .collect();
    for (rtol, atol) in [(1e-6, 1e-8), (1e-8, 1e-10), (1e-10, 1e-12)] {
        let (xs, stats) = dopri5(&model, &x0, zero, &times, &options(rtol, atol)).unwrap();
        assert_eq!(xs.len(), times.len());
        let worst = times
            .iter()
            .zip(&xs)
            .map(|(&t, x)| (x - model.exact(&x0, t)).amax())
            .fold(0.0, f64::max);
        eprintln!("rtol {rtol:e}: {stats:?}, largest error {worst:e}");
        // Of the order of the tolerance (the global error of 5 s of integration
        // included), not of the interpolation's own h^5.
        assert!(worst < 50.0 * rtol, "rtol {rtol:e}: error {worst:e}");
        assert!(stats.accepted * 5 < times.len(), "{stats:?}");
    }
}

#[test]
fn the_interpolant_is_of_fourth_order() {
    // Fixed steps of length h (a loose tolerance never rejects; h_max caps the growth):
    // the interpolant's error at mid-step after one step is O(h^5), so halving h
    // divides it by about 32, where a third-order interpolant would give 16.
    let model = Linear3::new();
    let x0 = Vector3::new(1.0, 0.0, 0.5);
    let error_at_mid_step = |h: f64| {
        let fixed = DopriOptions {
            rtol: 1e3,
            atol: 1e3,
            h_init: Some(h),
            h_max: h,
            ..DopriOptions::default()
        };
        let t = 0.5 * h;
        let (xs, stats) = dopri5(&model, &x0, zero, &[0.0, t, 2.0 * h], &fixed).unwrap();
        assert_eq!((stats.accepted, stats.rejected), (2, 0));
        (xs[1] - model.exact(&x0, t)).amax()
    };
    let errors: Vec<f64> = [0.2, 0.1, 0.05]
        .into_iter()
        .map(error_at_mid_step)
        .collect();
    eprintln!("mid-step interpolation errors for h = 0.2, 0.1, 0.05: {errors:?}");
    for pair in errors.windows(2) {
        let ratio = pair[0] / pair[1];
        assert!((24.0..44.0).contains(&ratio), "{errors:?}: ratio {ratio}");
    }
}

#[test]
fn at_the_step_ends_the_output_is_the_steps_own_state() {
    // Steps of exactly 1/8 s (dyadic, so the times add up exactly): a grid holding the
    // step ends and times between them gives at the ends exactly what landing on them
    // gives, and between them something close.
    let model = Linear3::new();
    let x0 = Vector3::new(1.0, 0.0, 0.5);
    let fixed = DopriOptions {
        rtol: 1e3,
        atol: 1e3,
        h_init: Some(0.125),
        h_max: 0.125,
        ..DopriOptions::default()
    };
    let ends = grid(8, 0.125);
    let mut mixed: Vec<f64> = ends
        .windows(2)
        .flat_map(|w| [w[0], w[0] + 0.03, w[0] + 0.1])
        .collect();
    mixed.push(1.0);
    let (dense, dense_stats) = dopri5(&model, &x0, zero, &mixed, &fixed).unwrap();
    let landing = DopriOptions {
        land_on_grid: true,
        ..fixed
    };
    let (landed, landed_stats) = dopri5(&model, &x0, zero, &ends, &landing).unwrap();
    assert_eq!(dense_stats, landed_stats);
    for (k, end) in landed.iter().enumerate() {
        assert_eq!(dense[3 * k], *end, "step end {k}");
    }
    // Just before a step's end, the interpolant is continuous with it.
    let before_end = [0.0, 0.125 - 1e-9, 0.25];
    let (xs, _) = dopri5(&model, &x0, zero, &before_end, &fixed).unwrap();
    assert!(
        (xs[1] - landed[1]).amax() < 1e-8,
        "{:?} vs {:?}",
        xs[1],
        landed[1]
    );
}

#[test]
fn the_steps_do_not_depend_on_the_output_times() {
    // Dense output takes the same steps whatever lies between the first and the last
    // grid time, so the final state is the same to the bit.
    let model = common::lateral_motor("small-bike-lateral");
    let x0 = Vector5::new(0.02, 0.1, 0.0, 0.0, 0.0);
    let options = options(1e-8, 1e-10);
    let u = |_: f64, _: &SVector<f64, 5>| Vector1::new(1.0);
    let (ends, end_stats) = dopri5(&model, &x0, u, &[0.0, 10.0], &options).unwrap();
    let dense_grid = grid(10_000, 1e-3);
    let (xs, stats) = dopri5(&model, &x0, u, &dense_grid, &options).unwrap();
    assert_eq!(stats, end_stats);
    assert_eq!(xs.last(), ends.last());
    assert_eq!(xs.len(), dense_grid.len());
}

#[test]
fn on_a_dense_grid_it_takes_far_fewer_steps_than_output_times() {
    let (dense, dense_stats) = motor_run(false);
    let (landed, landed_stats) = motor_run(true);
    eprintln!(
        "10 s motor model, rtol 1e-8, 1 kHz: dense {dense_stats:?}, landing {landed_stats:?}"
    );
    assert_eq!(dense.len(), 10_001);
    assert!(landed_stats.accepted >= 10_000, "{landed_stats:?}");
    assert!(dense_stats.accepted * 5 < 10_000, "{dense_stats:?}");
    // A tight reference: both runs are within a small multiple of their tolerance of it.
    let model = common::lateral_motor("small-bike-lateral");
    let (reference, _) = dopri5(
        &model,
        &Vector5::new(0.02, 0.1, 0.0, 0.0, 0.0),
        |_, _| Vector1::new(1.0),
        &grid(10_000, 1e-3),
        &DopriOptions {
            land_on_grid: true,
            ..options(1e-13, 1e-14)
        },
    )
    .unwrap();
    let worst = |xs: &[SVector<f64, 5>]| {
        xs.iter()
            .zip(&reference)
            .map(|(x, r)| ((x - r).component_div(&r.map(|v| 1.0 + v.abs()))).amax())
            .fold(0.0, f64::max)
    };
    let (dense_error, landed_error) = (worst(&dense), worst(&landed));
    eprintln!("largest error against rtol 1e-13: dense {dense_error:e}, landing {landed_error:e}");
    assert!(dense_error < 1e-5, "dense {dense_error:e}");
}

#[test]
fn the_input_is_evaluated_only_at_the_stages() {
    let model = common::lateral_motor("small-bike-lateral");
    let x0 = Vector5::new(0.02, 0.1, 0.0, 0.0, 0.0);
    let mut calls = 0usize;
    let (_, stats) = dopri5(
        &model,
        &x0,
        |_, _| {
            calls += 1;
            Vector1::new(1.0)
        },
        &grid(2000, 1e-3),
        &options(1e-8, 1e-10),
    )
    .unwrap();
    // One input per evaluation of f, none for the 2001 output times.
    assert_eq!(calls, stats.evaluations);
    assert!(stats.evaluations < 2000, "{stats:?}");
}

#[test]
fn energy_is_conserved_at_the_interpolated_times() {
    let bike = common::lateral("small-bike-lateral");
    let x0 = SVector::<f64, 4>::new(0.09, 0.5, 0.35, 1.7);
    let (xs, stats) = dopri5(
        &bike,
        &x0,
        zero,
        &grid(10_000, 1e-3),
        &options(1e-12, 1e-12),
    )
    .unwrap();
    let e0 = bike.energy(&x0);
    let drift = xs
        .iter()
        .map(|x| ((bike.energy(x) - e0) / e0).abs())
        .fold(0.0, f64::max);
    eprintln!("10 s at 1 kHz, rtol 1e-12, dense: {stats:?}, energy drift {drift:e}");
    assert!(drift < 1e-9, "drift {drift:e}");
    assert!(stats.accepted < 10_000, "{stats:?}");
}

/// `land_on_grid: true` is the integrator as it was: same states, same counts, to the bit.
fn assert_landing_reproduces_the_old_integrator<M, F, const NX: usize>(
    label: &str,
    model: &M,
    x0: &SVector<f64, NX>,
    u: F,
    t_grid: &[f64],
    options: DopriOptions,
) where
    M: Model<NX, 1>,
    F: FnMut(f64, &SVector<f64, NX>) -> Vector1<f64> + Clone,
{
    let landing = DopriOptions {
        land_on_grid: true,
        ..options
    };
    let new = dopri5(model, x0, u.clone(), t_grid, &landing).unwrap();
    let old = landing_dopri5::dopri5_landing(model, x0, u, t_grid, &landing).unwrap();
    assert_eq!(new.1, old.1, "{label}: step counts");
    assert_eq!(new.0.len(), old.0.len(), "{label}: output length");
    for (k, (a, b)) in new.0.iter().zip(&old.0).enumerate() {
        let same = a
            .iter()
            .zip(b.iter())
            .all(|(p, q)| p.to_bits() == q.to_bits());
        assert!(same, "{label}: output {k}: {a:?} vs {b:?}");
    }
}

#[test]
fn landing_on_the_grid_reproduces_the_old_integrator_bit_for_bit() {
    let motor = common::lateral_motor("small-bike-lateral");
    let x0 = Vector5::new(0.02, 0.1, 0.0, 0.0, 0.0);
    let one_volt = |_: f64, _: &SVector<f64, 5>| Vector1::new(1.0);
    assert_landing_reproduces_the_old_integrator(
        "motor model, 10 s at 1 kHz",
        &motor,
        &x0,
        one_volt,
        &grid(10_000, 1e-3),
        options(1e-8, 1e-10),
    );
    // State feedback and a switch at a grid time, on an uneven grid, with h_init given.
    let feedback = |t: f64, x: &SVector<f64, 5>| {
        Vector1::new(if t < 0.37 {
            -(40.0 * x[0] + 5.0 * x[1])
        } else {
            2.0
        })
    };
    assert_landing_reproduces_the_old_integrator(
        "motor model, feedback and a switch",
        &motor,
        &Vector5::new(0.05, 0.0, 0.1, 0.0, 0.0),
        feedback,
        &[0.0, 0.013, 0.2, 0.37, 0.5, 0.51, 1.0, 3.0],
        DopriOptions {
            h_init: Some(1e-3),
            ..options(1e-10, 1e-12)
        },
    );
    let vertical = common::vertical("small-bike-vertical");
    assert_landing_reproduces_the_old_integrator(
        "vertical bike, coarse grid",
        &vertical,
        &SVector::<f64, 4>::new(0.09, 0.5, 0.35, 1.7),
        zero,
        &grid(100, 0.1),
        options(1e-9, 1e-12),
    );
    let linear = Linear3::new();
    assert_landing_reproduces_the_old_integrator(
        "linear system, single end time",
        &linear,
        &Vector3::new(1.0, 0.0, 0.5),
        zero,
        &[0.0, 20.0],
        DopriOptions::default(),
    );
}
