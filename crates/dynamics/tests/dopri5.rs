//! Dormand-Prince 5(4): against closed-form solutions of linear models, landing on the
//! grid (`land_on_grid`), and every error path. Dense output: `dense_output.rs`.
#![allow(clippy::unwrap_used)]

mod common;

use nalgebra::{SMatrix, SVector, Vector1, Vector2};
use standstill_dynamics::{DopriOptions, DynamicsError, Model, dopri5};

/// A damped oscillator driven by a force: `y'' + 2 zeta w y' + w^2 y = u`.
struct Oscillator {
    omega: f64,
    zeta: f64,
}

impl Model<2, 1> for Oscillator {
    fn f(&self, x: &SVector<f64, 2>, u: &SVector<f64, 1>) -> SVector<f64, 2> {
        Vector2::new(
            x[1],
            u[0] - 2.0 * self.zeta * self.omega * x[1] - self.omega.powi(2) * x[0],
        )
    }
    fn jacobians(
        &self,
        _x: &SVector<f64, 2>,
        _u: &SVector<f64, 1>,
    ) -> (SMatrix<f64, 2, 2>, SMatrix<f64, 2, 1>) {
        (
            SMatrix::<f64, 2, 2>::new(0.0, 1.0, -self.omega.powi(2), -2.0 * self.zeta * self.omega),
            SMatrix::<f64, 2, 1>::new(0.0, 1.0),
        )
    }
    fn energy(&self, x: &SVector<f64, 2>) -> f64 {
        0.5 * x[1].powi(2) + 0.5 * self.omega.powi(2) * x[0].powi(2)
    }
    fn state_names(&self) -> [&'static str; 2] {
        ["position", "velocity"]
    }
    fn input_names(&self) -> [&'static str; 1] {
        ["force"]
    }
}

/// Free underdamped response from `(y0, v0)`.
fn free_response(o: &Oscillator, y0: f64, v0: f64, t: f64) -> (f64, f64) {
    let sigma = o.zeta * o.omega;
    let wd = o.omega * (1.0 - o.zeta * o.zeta).sqrt();
    let c1 = y0;
    let c2 = (v0 + sigma * y0) / wd;
    let e = (-sigma * t).exp();
    let (s, c) = (wd * t).sin_cos();
    let y = e * (c1 * c + c2 * s);
    let v = e * (-sigma * (c1 * c + c2 * s) + wd * (-c1 * s + c2 * c));
    (y, v)
}

fn tight() -> DopriOptions {
    DopriOptions {
        rtol: 1e-11,
        atol: 1e-13,
        ..DopriOptions::default()
    }
}

#[test]
fn matches_the_closed_form_of_a_damped_oscillator_on_an_uneven_grid() {
    let o = Oscillator {
        omega: 3.0,
        zeta: 0.1,
    };
    let grid = [0.0, 0.013, 0.5, 0.51, 1.7, 2.0, 4.25, 10.0];
    let x0 = Vector2::new(1.0, -0.5);
    let (xs, stats) = dopri5(&o, &x0, |_, _| Vector1::new(0.0), &grid, &tight()).unwrap();
    assert_eq!(xs.len(), grid.len());
    assert_eq!(xs[0], x0);
    for (t, x) in grid.iter().zip(&xs) {
        let (y, v) = free_response(&o, 1.0, -0.5, *t);
        assert!(
            (x[0] - y).abs() < 1e-9 && (x[1] - v).abs() < 1e-9,
            "t = {t}: {x:?} vs ({y}, {v})"
        );
    }
    assert!(stats.accepted > 10);
    // FSAL: six new evaluations per step, plus the first and the initial-step probe.
    assert_eq!(stats.evaluations, 6 * (stats.accepted + stats.rejected) + 2);
}

/// A force switched off at a grid time: landing on the grid (`land_on_grid`), the
/// integrator resolves the kink in the solution exactly, and the solution after it is
/// the free response from the state at the switch.
#[test]
fn an_input_switched_at_a_grid_time_is_integrated_exactly() {
    let o = Oscillator {
        omega: 2.0,
        zeta: 0.3,
    };
    let force = 4.0; // static deflection force / w^2 = 1
    let t_switch = 1.3;
    let grid: Vec<f64> = (0..=30).map(|i| i as f64 * 0.1).collect();
    let (xs, _) = dopri5(
        &o,
        &Vector2::new(0.0, 0.0),
        |t, _| Vector1::new(if t < t_switch { force } else { 0.0 }),
        &grid,
        &DopriOptions {
            land_on_grid: true,
            ..tight()
        },
    )
    .unwrap();
    // Forced phase: y = 1 + free response from (-1, 0) about the static deflection.
    let (y_s, v_s) = free_response(&o, -1.0, 0.0, t_switch);
    let (y_s, v_s) = (1.0 + y_s, v_s);
    for (t, x) in grid.iter().zip(&xs) {
        let (y, v) = if *t <= t_switch + 1e-12 {
            let (y, v) = free_response(&o, -1.0, 0.0, *t);
            (1.0 + y, v)
        } else {
            free_response(&o, y_s, v_s, t - t_switch)
        };
        assert!(
            (x[0] - y).abs() < 1e-9 && (x[1] - v).abs() < 1e-9,
            "t = {t}: {x:?} vs ({y}, {v})"
        );
    }
}

#[test]
fn tighter_tolerances_cost_more_steps_and_give_smaller_errors() {
    let o = Oscillator {
        omega: 5.0,
        zeta: 0.05,
    };
    let mut last = (0usize, f64::INFINITY);
    for rtol in [1e-4, 1e-7, 1e-10] {
        let options = DopriOptions {
            rtol,
            atol: rtol * 1e-2,
            ..DopriOptions::default()
        };
        let (xs, stats) = dopri5(
            &o,
            &Vector2::new(1.0, 0.0),
            |_, _| Vector1::new(0.0),
            &[0.0, 5.0],
            &options,
        )
        .unwrap();
        let (y, _) = free_response(&o, 1.0, 0.0, 5.0);
        let err = (xs[1][0] - y).abs();
        assert!(
            stats.accepted > last.0 && err < last.1,
            "rtol {rtol}: {stats:?}, error {err}"
        );
        assert!(err < 1e3 * rtol, "rtol {rtol}: error {err}");
        last = (stats.accepted, err);
    }
}

fn invalid(
    result: Result<(Vec<SVector<f64, 2>>, standstill_dynamics::DopriStats), DynamicsError>,
) -> &'static str {
    match result {
        Err(DynamicsError::InvalidArgument { what, .. }) => what,
        other => panic!("expected an invalid argument, got {other:?}"),
    }
}

#[test]
fn bad_options_and_grids_are_errors() {
    let o = Oscillator {
        omega: 1.0,
        zeta: 0.1,
    };
    let x0 = Vector2::new(1.0, 0.0);
    let grid = [0.0, 1.0];
    let zero = |_: f64, _: &SVector<f64, 2>| Vector1::new(0.0);
    let with = |change: fn(&mut DopriOptions)| {
        let mut options = DopriOptions::default();
        change(&mut options);
        options
    };
    type Edit = fn(&mut DopriOptions);
    let cases: [(Edit, &str); 9] = [
        (|o| o.rtol = 0.0, "rtol"),
        (|o| o.rtol = f64::NAN, "rtol"),
        (|o| o.atol = -1e-9, "atol"),
        (|o| o.atol = f64::INFINITY, "atol"),
        (|o| o.h_min = -1.0, "h_min"),
        (|o| o.h_max = 0.0, "h_max"),
        (
            |o| {
                o.h_min = 1.0;
                o.h_max = 0.5
            },
            "h_max",
        ),
        (|o| o.h_init = Some(0.0), "h_init"),
        (|o| o.max_steps = 0, "max_steps"),
    ];
    for (change, name) in cases {
        assert_eq!(invalid(dopri5(&o, &x0, zero, &grid, &with(change))), name);
    }
    let options = DopriOptions::default();
    for bad_grid in [
        &[][..],
        &[0.0, 1.0, 1.0][..],
        &[1.0, 0.0][..],
        &[0.0, f64::NAN][..],
    ] {
        assert_eq!(invalid(dopri5(&o, &x0, zero, bad_grid, &options)), "t_grid");
    }
    let err = dopri5(&o, &Vector2::new(f64::NAN, 0.0), zero, &grid, &options).unwrap_err();
    assert!(
        matches!(err, DynamicsError::NonFinite { what: "x0" }),
        "{err:?}"
    );
    // A single grid time is the initial state, with no work done.
    let (xs, stats) = dopri5(&o, &x0, zero, &[2.0], &options).unwrap();
    assert_eq!((xs, stats.accepted), (vec![x0], 0));
}

#[test]
fn the_step_budget_and_the_step_floor_end_the_integration() {
    let o = Oscillator {
        omega: 10.0,
        zeta: 0.0,
    };
    let x0 = Vector2::new(1.0, 0.0);
    let zero = |_: f64, _: &SVector<f64, 2>| Vector1::new(0.0);
    let budget = DopriOptions {
        max_steps: 20,
        ..tight()
    };
    match dopri5(&o, &x0, zero, &[0.0, 100.0], &budget) {
        Err(DynamicsError::TooManySteps { t, max_steps: 20 }) => assert!(t > 0.0 && t < 100.0),
        other => panic!("expected TooManySteps, got {other:?}"),
    }
    // A floor above what the tolerance needs.
    let floor = DopriOptions {
        h_min: 0.5,
        ..tight()
    };
    assert!(matches!(
        dopri5(&o, &x0, zero, &[0.0, 10.0], &floor),
        Err(DynamicsError::StepTooSmall { h_min, .. }) if h_min == 0.5
    ));
}

/// `y' = y^2` from `y(0) = 1` is `1 / (1 - t)`: it blows up at `t = 1`. Asked to go past
/// it, the integrator must stop with an error, never loop or return garbage.
struct Blowup;

impl Model<2, 1> for Blowup {
    fn f(&self, x: &SVector<f64, 2>, _u: &SVector<f64, 1>) -> SVector<f64, 2> {
        Vector2::new(x[0] * x[0], 0.0)
    }
    fn jacobians(
        &self,
        x: &SVector<f64, 2>,
        _u: &SVector<f64, 1>,
    ) -> (SMatrix<f64, 2, 2>, SMatrix<f64, 2, 1>) {
        (
            SMatrix::<f64, 2, 2>::new(2.0 * x[0], 0.0, 0.0, 0.0),
            SMatrix::zeros(),
        )
    }
    fn energy(&self, _x: &SVector<f64, 2>) -> f64 {
        0.0
    }
    fn state_names(&self) -> [&'static str; 2] {
        ["y", "unused"]
    }
    fn input_names(&self) -> [&'static str; 1] {
        ["unused"]
    }
}

#[test]
fn a_blow_up_is_an_error() {
    let zero = |_: f64, _: &SVector<f64, 2>| Vector1::new(0.0);
    let x0 = Vector2::new(1.0, 0.0);
    // Before the singularity the solution is right.
    let (xs, _) = dopri5(&Blowup, &x0, zero, &[0.0, 0.5, 0.9], &tight()).unwrap();
    assert!((xs[1][0] - 2.0).abs() < 1e-8 && (xs[2][0] - 10.0).abs() < 1e-7);
    let result = dopri5(
        &Blowup,
        &x0,
        zero,
        &[0.0, 2.0],
        &DopriOptions {
            h_min: 1e-10,
            ..tight()
        },
    );
    match result {
        Err(DynamicsError::StepTooSmall { t, .. }) | Err(DynamicsError::NonFiniteState { t }) => {
            assert!((t - 1.0).abs() < 1e-2, "stopped at t = {t}")
        }
        Err(DynamicsError::TooManySteps { t, .. }) => assert!((t - 1.0).abs() < 1e-2),
        other => panic!("expected an error at the singularity, got {other:?}"),
    }
}
