//! The pipeline every front end uses, across the crates: a preset's nonlinear model,
//! linearized (`standstill-dynamics`), discretized, a DLQR designed on it
//! (`standstill-control`), and that controller run on the nonlinear plant.
//!
//! Each step is checked against something that does not share its code: the
//! discretization against a tight Dormand-Prince integration of the linear model, the
//! nonlinear closed loop from a tiny kick against the linear discrete recursion.

use nalgebra::{DMatrix, SMatrix, SVector};
use standstill_control::analysis::{TimeDomain, is_stable};
use standstill_control::recovery::{RecoveryCriteria, simulate_judged};
use standstill_control::riccati::dlqr;
use standstill_control::simulation::{FeedbackTiming, SimSettings, StateFeedback, simulate};
use standstill_dynamics::{
    BikeParams, DopriOptions, LateralBike, Model, WithMotor, builtin_preset, c2d, dopri5, linearize,
};

const DT_S: f64 = 0.01;

/// `x' = A x + B u`, so that Dormand-Prince can integrate the linearization.
struct Linear5 {
    a: SMatrix<f64, 5, 5>,
    b: SMatrix<f64, 5, 1>,
}

impl Model<5, 1> for Linear5 {
    fn f(&self, x: &SVector<f64, 5>, u: &SVector<f64, 1>) -> SVector<f64, 5> {
        self.a * x + self.b * u
    }
    fn jacobians(
        &self,
        _x: &SVector<f64, 5>,
        _u: &SVector<f64, 1>,
    ) -> (SMatrix<f64, 5, 5>, SMatrix<f64, 5, 1>) {
        (self.a, self.b)
    }
    fn energy(&self, _x: &SVector<f64, 5>) -> f64 {
        0.0
    }
    fn state_names(&self) -> [&'static str; 5] {
        [
            "roll",
            "roll_rate",
            "pendulum_angle",
            "pendulum_rate",
            "motor_torque",
        ]
    }
    fn input_names(&self) -> [&'static str; 1] {
        ["voltage"]
    }
}

fn small_bike_with_motor() -> WithMotor<LateralBike> {
    let preset = builtin_preset("small-bike-lateral").expect("built-in preset");
    let BikeParams::Lateral(params) = preset.bike else {
        panic!("small-bike-lateral is a lateral bike");
    };
    WithMotor::new(LateralBike::new(params), preset.motor)
}

/// Weights by Bryson's rule from the deviations the paper's figures show (roll 5 deg,
/// roll rate 30 deg/s, pendulum 90 deg, pendulum rate 330 deg/s, torque 6 N m) and the
/// 30 V supply: a documented rule, not tuned.
fn bryson_weights() -> (DMatrix<f64>, DMatrix<f64>) {
    let max = [
        5f64.to_radians(),
        30f64.to_radians(),
        90f64.to_radians(),
        330f64.to_radians(),
        6.0,
    ];
    let q = DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(
        5,
        max.iter().map(|m| 1.0 / (m * m)),
    ));
    let r = DMatrix::from_element(1, 1, 1.0 / (30.0 * 30.0));
    (q, r)
}

#[test]
fn zero_order_hold_matches_integrating_the_linearization() {
    let model = small_bike_with_motor();
    let (a, b) = linearize(&model, &SVector::zeros(), &SVector::zeros());
    let (ad, bd) = c2d(
        &DMatrix::from_column_slice(5, 5, a.as_slice()),
        &DMatrix::from_column_slice(5, 1, b.as_slice()),
        DT_S,
    )
    .expect("c2d of the linearized motor model");
    let linear = Linear5 { a, b };
    let options = DopriOptions {
        rtol: 1e-12,
        atol: 1e-14,
        ..DopriOptions::default()
    };
    // Column j of Ad is the free response from e_j; Bd is the response to a unit step
    // held over the period from rest.
    for j in 0..5 {
        let x0 = SVector::<f64, 5>::from_fn(|i, _| if i == j { 1.0 } else { 0.0 });
        let (xs, _) = dopri5(
            &linear,
            &x0,
            |_, _| SVector::zeros(),
            &[0.0, DT_S],
            &options,
        )
        .expect("integration");
        for i in 0..5 {
            let err = (xs[1][i] - ad[(i, j)]).abs();
            assert!(
                err < 1e-9 * (1.0 + ad[(i, j)].abs()),
                "Ad[{i},{j}]: {err:e}"
            );
        }
    }
    let (xs, _) = dopri5(
        &linear,
        &SVector::zeros(),
        |_, _| SVector::from_element(1.0),
        &[0.0, DT_S],
        &options,
    )
    .expect("integration");
    for i in 0..5 {
        let err = (xs[1][i] - bd[(i, 0)]).abs();
        assert!(err < 1e-9 * (1.0 + bd[(i, 0)].abs()), "Bd[{i}]: {err:e}");
    }
}

#[test]
fn dlqr_on_the_discretized_model_balances_the_nonlinear_bike() {
    let model = small_bike_with_motor();
    let (a, b) = linearize(&model, &SVector::zeros(), &SVector::zeros());
    let (ad, bd) = c2d(
        &DMatrix::from_column_slice(5, 5, a.as_slice()),
        &DMatrix::from_column_slice(5, 1, b.as_slice()),
        DT_S,
    )
    .expect("c2d");
    let (q, r) = bryson_weights();
    let design = dlqr(&ad, &bd, &q, &r, None).expect("dlqr");
    let closed = &ad - &bd * &design.k;
    assert!(is_stable(&closed, TimeDomain::Discrete).expect("eigenvalues"));
    // The upright bike alone is unstable: the controller is doing the work.
    assert!(!is_stable(&ad, TimeDomain::Discrete).expect("eigenvalues"));

    let feedback =
        StateFeedback::<5, 1>::from_dmatrix(&design.k, FeedbackTiming::Discrete { period_s: DT_S })
            .expect("gain shape");

    // A tiny kick: the nonlinear closed loop must follow the linear discrete recursion
    // (Ad - Bd K)^k x0 up to second-order terms.
    let kick_rad_s = 0.05f64.to_radians();
    let x0 = SVector::<f64, 5>::from_column_slice(&[0.0, kick_rad_s, 0.0, 0.0, 0.0]);
    let settings = SimSettings::<5>::motor_model(2.0, 30.0);
    let run = simulate(&model, &feedback, &x0, &settings).expect("simulation");
    let mut x_lin = nalgebra::DVector::from_column_slice(x0.as_slice());
    let peak_roll = run
        .trajectory
        .x
        .iter()
        .map(|x| x[0].abs())
        .fold(0.0, f64::max);
    for (k, x) in run.trajectory.x.iter().enumerate() {
        let err = (x[0] - x_lin[0]).abs();
        assert!(
            err < 2e-3 * peak_roll,
            "tick {k}: nonlinear roll {} vs linear {}",
            x[0],
            x_lin[0]
        );
        x_lin = &closed * x_lin;
    }

    // A real kick, 10 deg/s (the demo's): recovered on the nonlinear plant under the
    // 30 V limit.
    let x0 = SVector::<f64, 5>::from_column_slice(&[0.0, 10f64.to_radians(), 0.0, 0.0, 0.0]);
    let settings = SimSettings::<5>::motor_model(10.0, 30.0);
    let run = simulate_judged(
        &model,
        &feedback,
        &x0,
        &settings,
        &RecoveryCriteria::default(),
    )
    .expect("simulation");
    assert!(run.outcome.is_recovered(), "outcome {:?}", run.outcome);
    let last = run.trajectory.x.last().expect("a sample");
    assert!(
        last[0].abs() < 0.5f64.to_radians(),
        "final roll {} rad",
        last[0]
    );
    assert!(run.metrics.peak_voltage_v.expect("motor model") <= 30.0 + 1e-12);
}
