//! The closed-loop simulator, its metrics and the recovery search, against closed forms.
#![allow(clippy::unwrap_used)]

use nalgebra::{SMatrix, SVector};
use standstill_control::ControlError;
use standstill_control::metrics::Metrics;
use standstill_control::recovery::{
    Disturbance, Outcome, RecoveryCriteria, RecoverySearch, RecoveryStatus, SimResult,
    max_recoverable, simulate_judged,
};
use standstill_control::simulation::{
    ActuatorKind, SensorModel, SimSettings, StateFeedback, Termination, Trajectory, simulate,
};
use standstill_dynamics::Model;

/// A linear plant `x' = A x + B u`, the oracle's twin.
struct Linear<const N: usize> {
    a: SMatrix<f64, N, N>,
    b: SMatrix<f64, N, 1>,
}

impl<const N: usize> Model<N, 1> for Linear<N> {
    fn f(&self, x: &SVector<f64, N>, u: &SVector<f64, 1>) -> SVector<f64, N> {
        self.a * x + self.b * u
    }
    fn jacobians(
        &self,
        _: &SVector<f64, N>,
        _: &SVector<f64, 1>,
    ) -> (SMatrix<f64, N, N>, SMatrix<f64, N, 1>) {
        (self.a, self.b)
    }
    fn energy(&self, _: &SVector<f64, N>) -> f64 {
        0.0
    }
    fn state_names(&self) -> [&'static str; N] {
        ["x"; N]
    }
    fn input_names(&self) -> [&'static str; 1] {
        ["motor_torque"]
    }
}

/// The linearized inverted pendulum `roll'' = w^2 roll + u` and its exact ZOH
/// discretization (by hand: `exp(A T)` is `[[cosh, sinh/w], [w sinh, cosh]]`,
/// `Bd = int_0^T exp(A s) B ds`).
fn inverted_pendulum(w: f64, period: f64) -> (Linear<2>, SMatrix<f64, 2, 2>, SMatrix<f64, 2, 1>) {
    let plant = Linear {
        a: SMatrix::<f64, 2, 2>::new(0.0, 1.0, w * w, 0.0),
        b: SMatrix::<f64, 2, 1>::new(0.0, 1.0),
    };
    let (c, s) = ((w * period).cosh(), (w * period).sinh());
    let ad = SMatrix::<f64, 2, 2>::new(c, s / w, w * s, c);
    let bd = SMatrix::<f64, 2, 1>::new((c - 1.0) / (w * w), s / w);
    (plant, ad, bd)
}

/// The undamped oscillator `x'' = -w^2 x + u`, with `exp(A T)` by hand.
fn oscillator(w: f64, period: f64) -> (Linear<2>, SMatrix<f64, 2, 2>, SMatrix<f64, 2, 1>) {
    let plant = Linear {
        a: SMatrix::<f64, 2, 2>::new(0.0, 1.0, -w * w, 0.0),
        b: SMatrix::<f64, 2, 1>::new(0.0, 1.0),
    };
    let (c, s) = ((w * period).cos(), (w * period).sin());
    let ad = SMatrix::<f64, 2, 2>::new(c, s / w, -w * s, c);
    let bd = SMatrix::<f64, 2, 1>::new((1.0 - c) / (w * w), s / w);
    (plant, ad, bd)
}

fn unlimited(duration_s: f64) -> SimSettings<2> {
    let mut s = SimSettings::torque_model(duration_s, 1.0);
    s.input_limit = None;
    s.limits.max_roll_rad = None;
    s
}

fn check_discrete_closed_form(
    plant: &Linear<2>,
    ad: SMatrix<f64, 2, 2>,
    bd: SMatrix<f64, 2, 1>,
    k: SMatrix<f64, 1, 2>,
    period: f64,
) {
    let x0 = SVector::<f64, 2>::new(0.1, -0.3);
    let mut settings = unlimited(3.0);
    settings.internal_step_s = period / 10.0;
    let run = simulate(plant, &StateFeedback::discrete(k, period), &x0, &settings).unwrap();
    assert_eq!(run.termination, Termination::Completed);
    assert_eq!(run.trajectory.len(), (3.0 / period).round() as usize + 1);
    let closed = ad - bd * k;
    let mut x = x0;
    for (i, xs) in run.trajectory.x.iter().enumerate() {
        let err = (xs - x).norm();
        assert!(err < 1e-9, "sample {i}: |x_sim - x_exact| = {err:e}");
        assert!((run.trajectory.t_s[i] - i as f64 * period).abs() < 1e-12);
        // The command recorded at t_k is the law at t_k.
        let u = -(k * x)[0];
        assert!((run.trajectory.u[i][0] - u).abs() < 1e-9);
        x = closed * x;
    }
}

#[test]
fn discrete_feedback_matches_closed_form_unstable_plant() {
    let period = 0.01;
    let (plant, ad, bd) = inverted_pendulum(3.0, period);
    check_discrete_closed_form(&plant, ad, bd, SMatrix::<f64, 1, 2>::new(30.0, 8.0), period);
}

#[test]
fn discrete_feedback_matches_closed_form_oscillator() {
    let period = 0.02;
    let (plant, ad, bd) = oscillator(5.0, period);
    check_discrete_closed_form(&plant, ad, bd, SMatrix::<f64, 1, 2>::new(2.0, 3.0), period);
}

#[test]
fn saturation_is_respected_and_binds() {
    let (plant, _, _) = inverted_pendulum(3.0, 0.01);
    let k = SMatrix::<f64, 1, 2>::new(30.0, 8.0);
    let mut settings = unlimited(2.0);
    settings.input_limit = Some(0.5);
    let x0 = SVector::<f64, 2>::new(0.05, 0.0);
    let run = simulate(&plant, &StateFeedback::discrete(k, 0.01), &x0, &settings).unwrap();
    let peak = run
        .trajectory
        .u
        .iter()
        .fold(0.0_f64, |m, u| m.max(u[0].abs()));
    assert!(peak <= 0.5);
    // The unsaturated law would ask -30 * 0.05 - 0 = -1.5 at t = 0: the limit binds.
    assert_eq!(run.trajectory.u[0][0], -0.5);
    assert_eq!(Metrics::of_run(&run).peak_torque_nm, peak);
}

#[test]
fn noise_is_reproducible_by_seed_and_changes_with_it() {
    let (plant, _, _) = oscillator(5.0, 0.01);
    let k = SMatrix::<f64, 1, 2>::new(2.0, 3.0);
    let mut settings = unlimited(10.0);
    settings.sensor = SensorModel {
        noise_std: Some(SVector::<f64, 2>::new(0.01, 0.05)),
        noise_seed: 7,
        delay_ticks: 0,
    };
    let x0 = SVector::<f64, 2>::new(0.1, 0.0);
    let fb = StateFeedback::discrete(k, 0.01);
    let a = simulate(&plant, &fb, &x0, &settings).unwrap();
    let b = simulate(&plant, &fb, &x0, &settings).unwrap();
    assert_eq!(a.trajectory, b.trajectory);
    settings.sensor.noise_seed = 8;
    let c = simulate(&plant, &fb, &x0, &settings).unwrap();
    assert_ne!(a.trajectory.u, c.trajectory.u);
    // The noise is only on the measurement: the command differs from -K x by K * noise,
    // whose spread matches the stated standard deviations.
    let diffs: Vec<f64> = a
        .trajectory
        .x
        .iter()
        .zip(&a.trajectory.u)
        .map(|(x, u)| u[0] + (k * x)[0])
        .collect();
    let n = diffs.len() as f64;
    let mean = diffs.iter().sum::<f64>() / n;
    let var = diffs.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / (n - 1.0);
    let expected = (2.0_f64 * 0.01).powi(2) + (3.0_f64 * 0.05).powi(2);
    assert!(
        (var / expected - 1.0).abs() < 0.25,
        "var {var}, expected {expected}"
    );
}

#[test]
fn delay_shifts_the_command_by_whole_ticks() {
    // An open-loop-stable plant with a delayed sensor: the law at tick k sees x(t_{k-d}).
    let (plant, _, _) = oscillator(5.0, 0.01);
    let k = SMatrix::<f64, 1, 2>::new(2.0, 3.0);
    let mut settings = unlimited(1.0);
    settings.sensor.delay_ticks = 3;
    let x0 = SVector::<f64, 2>::new(0.1, 0.2);
    let run = simulate(&plant, &StateFeedback::discrete(k, 0.01), &x0, &settings).unwrap();
    let tr = &run.trajectory;
    for i in 0..tr.len() {
        let seen = tr.x[i.saturating_sub(3)];
        let u = -(k * seen)[0];
        assert!((tr.u[i][0] - u).abs() < 1e-15, "tick {i}");
    }
}

#[test]
fn continuous_feedback_approaches_the_exact_linear_response() {
    // u = -K x evaluated every internal step: the closed loop x' = (A - B K) x, here
    // roll'' = -roll - 2 roll' + ... chosen critically damped: A - B K = [[0,1],[-1,-2]],
    // x(t) = (x0 + (v0 + x0) t) e^-t for x0 = roll, v0 = roll rate.
    let plant = Linear {
        a: SMatrix::<f64, 2, 2>::new(0.0, 1.0, 0.0, 0.0),
        b: SMatrix::<f64, 2, 1>::new(0.0, 1.0),
    };
    let k = SMatrix::<f64, 1, 2>::new(1.0, 2.0);
    let mut settings = unlimited(2.0);
    settings.internal_step_s = 1e-4;
    let (x0, v0) = (0.2, -0.1);
    let run = simulate(
        &plant,
        &StateFeedback::continuous(k),
        &SVector::<f64, 2>::new(x0, v0),
        &settings,
    )
    .unwrap();
    let t_end = *run.trajectory.t_s.last().unwrap();
    assert!((t_end - 2.0).abs() < 1e-12);
    let exact = (x0 + (v0 + x0) * t_end) * (-t_end).exp();
    let got = run.trajectory.x.last().unwrap()[0];
    // The law is held over each 0.1 ms step: a first-order error in the step.
    assert!((got - exact).abs() < 1e-4 * 0.2, "{got} vs {exact}");
}

#[test]
fn controller_period_must_be_a_multiple_of_the_step() {
    let (plant, _, _) = oscillator(5.0, 0.01);
    let k = SMatrix::<f64, 1, 2>::new(2.0, 3.0);
    let err = simulate(
        &plant,
        &StateFeedback::discrete(k, 0.0105),
        &SVector::<f64, 2>::zeros(),
        &unlimited(1.0),
    )
    .unwrap_err();
    assert!(matches!(err, ControlError::InvalidArgument { .. }), "{err}");
}

#[test]
fn roll_limit_stops_the_run() {
    // Open loop (K = 0) on an inverted pendulum: roll grows as 0.01 cosh(3 t), crossing
    // 0.5 rad at t = acosh(50) / 3 = 1.5327 s.
    let (plant, _, _) = inverted_pendulum(3.0, 0.01);
    let mut settings = unlimited(5.0);
    settings.limits.max_roll_rad = Some(0.5);
    let run = simulate(
        &plant,
        &StateFeedback::discrete(SMatrix::<f64, 1, 2>::zeros(), 0.01),
        &SVector::<f64, 2>::new(0.01, 0.0),
        &settings,
    )
    .unwrap();
    let Termination::RollLimit { t_s } = run.termination else {
        panic!("{:?}", run.termination)
    };
    let t_cross = 50.0_f64.acosh() / 3.0;
    assert!(t_s >= t_cross && t_s < t_cross + 1e-3 + 1e-12, "{t_s}");
    let judged = SimResult::judge(run.clone(), &RecoveryCriteria::default());
    assert!(matches!(judged.outcome, Outcome::Fell { .. }));
    assert!(run.trajectory.x.last().unwrap()[0] > 0.5);
}

fn sample<const N: usize>(values: [f64; N]) -> SVector<f64, N> {
    SVector::<f64, N>::from(values)
}

#[test]
fn metrics_of_a_made_up_trajectory() {
    // Samples every 0.5 s of [roll, roll_rate, n, n', torque] under a voltage input.
    let rows = [
        // t,  roll,  rate,  n,    n',   U,    V
        [0.0, 0.0, 0.3, 0.0, 0.0, 0.0, 10.0],
        [0.5, 0.1, 0.0, -0.2, 2.0, 1.0, -30.0],
        [1.0, -0.02, -0.1, 0.4, -4.0, -2.0, 5.0],
        [1.5, 0.001, 0.0, 0.1, 1.0, 0.5, 0.0],
        [2.0, -0.001, 0.0, 0.0, 0.0, 0.0, 0.0],
    ];
    let mut tr = Trajectory::<5, 1>::default();
    for r in rows {
        tr.push(r[0], sample([r[1], r[2], r[3], r[4], r[5]]), sample([r[6]]));
    }
    let m = Metrics::from_trajectory(&tr, ActuatorKind::MotorVoltage);
    assert_eq!(m.final_time_s, 2.0);
    assert_eq!(m.peak_roll_rad, 0.1);
    // Initial roll 0, roll rate > 0: the first deviation is positive; past zero: 0.02.
    assert_eq!(m.overshoot_rad, 0.02);
    // Band 0.002: the last sample outside is t = 1.0, so settled from t = 1.5.
    assert_eq!(m.settling_time_s, Some(1.5));
    assert_eq!(m.peak_pendulum_angle_rad, 0.4);
    assert_eq!(m.peak_pendulum_rate_rad_s, 4.0);
    assert_eq!(m.peak_torque_nm, 2.0);
    assert_eq!(m.peak_voltage_v, Some(30.0));
    // Power |U n'|: 0, 2, 8, 0.5, 0; trapezoid over time (dt 0.5): 0.5*(1 + 5 + 4.25 + 0.25).
    let energy = 0.5 * (1.0 + 5.0 + 4.25 + 0.25);
    assert!((m.energy_j - energy).abs() < 1e-15);
    // |roll|: 0, .1, .02, .001, .001 -> trapezoid over time 0.5*(.05+.06+.0105+.001)
    let area_roll = 0.5 * (0.05 + 0.06 + 0.0105 + 0.001);
    // |n'|: 0, 2, 4, 1, 0 -> 0.5*(1 + 3 + 2.5 + 0.5)
    let area_rate = 0.5 * (1.0 + 3.0 + 2.5 + 0.5);
    assert!((m.cost_area - (area_roll + area_rate)).abs() < 1e-14);
    // Cost 2, trapezoids over samples (unit spacing): |roll| -> .05+.06+.0105+.001,
    // power -> 1 + 5 + 4.25 + 0.25.
    let cost2 = 0.01 * (0.05 + 0.06 + 0.0105 + 0.001)
        + 30.0 * 4.0
        + 65.0 * 2.0
        + 0.1 * (1.0 + 5.0 + 4.25 + 0.25);
    assert!((m.cost_dlqr - cost2).abs() < 1e-12);

    // The torque model reads the torque from the input instead.
    let m_torque = Metrics::from_trajectory(&tr, ActuatorKind::Torque);
    assert_eq!(m_torque.peak_torque_nm, 30.0);
    assert_eq!(m_torque.peak_voltage_v, None);
}

#[test]
fn settling_is_none_when_the_run_ends_outside_the_band() {
    let mut tr = Trajectory::<2, 1>::default();
    for (k, roll) in [-0.1, -0.2, -0.1].into_iter().enumerate() {
        tr.push(k as f64, sample([roll, 0.0]), sample([0.0]));
    }
    let m = Metrics::from_trajectory(&tr, ActuatorKind::Torque);
    assert_eq!(m.settling_time_s, None);
    assert_eq!(m.overshoot_rad, 0.0);
    assert_eq!(m.peak_roll_rad, 0.2);
}

/// `roll' = a roll + u` with `|u| <= u_max`, `u = -k roll`, `k > a > 0`: the saturated
/// loop recovers exactly from `|roll0| < u_max / a` (where `a roll - u_max` changes sign).
/// The second state decays on its own.
struct SaturatedScalar {
    a: f64,
}

impl Model<2, 1> for SaturatedScalar {
    fn f(&self, x: &SVector<f64, 2>, u: &SVector<f64, 1>) -> SVector<f64, 2> {
        SVector::<f64, 2>::new(self.a * x[0] + u[0], -x[1])
    }
    fn jacobians(
        &self,
        _: &SVector<f64, 2>,
        _: &SVector<f64, 1>,
    ) -> (SMatrix<f64, 2, 2>, SMatrix<f64, 2, 1>) {
        (
            SMatrix::<f64, 2, 2>::new(self.a, 0.0, 0.0, -1.0),
            SMatrix::<f64, 2, 1>::new(1.0, 0.0),
        )
    }
    fn energy(&self, _: &SVector<f64, 2>) -> f64 {
        0.0
    }
    fn state_names(&self) -> [&'static str; 2] {
        ["roll", "other"]
    }
    fn input_names(&self) -> [&'static str; 1] {
        ["motor_torque"]
    }
}

#[test]
fn max_recoverable_brackets_the_analytic_limit() {
    let model = SaturatedScalar { a: 2.0 };
    let u_max = 0.6;
    let mut settings = SimSettings::torque_model(12.0, u_max);
    settings.internal_step_s = 0.005;
    settings.limits.max_roll_rad = Some(0.7);
    let fb = StateFeedback::continuous(SMatrix::<f64, 1, 2>::new(6.0, 0.0));
    for guess in [0.01, 0.2, 0.65] {
        let search = RecoverySearch {
            initial_guess: guess,
            max_magnitude: 0.69,
            min_magnitude: 1e-4,
            tolerance: 1e-6,
            max_simulations: 100,
        };
        let limit = max_recoverable(
            &model,
            &fb,
            &SVector::<f64, 2>::zeros(),
            Disturbance::Roll,
            &settings,
            &RecoveryCriteria::default(),
            &search,
        )
        .unwrap();
        assert_eq!(limit.status, RecoveryStatus::Converged, "{limit:?}");
        let exact = u_max / model.a;
        assert!(
            limit.recovered <= exact && limit.failed.unwrap() >= exact,
            "{limit:?}"
        );
        assert!(limit.failed.unwrap() - limit.recovered <= 1e-6);
    }
}

#[test]
fn max_recoverable_reports_none_and_max() {
    let model = SaturatedScalar { a: 2.0 };
    let mut settings = SimSettings::torque_model(12.0, 0.6);
    settings.internal_step_s = 0.005;
    settings.limits.max_roll_rad = Some(0.7);
    let fb = StateFeedback::continuous(SMatrix::<f64, 1, 2>::new(6.0, 0.0));
    let base = SVector::<f64, 2>::zeros();
    let criteria = RecoveryCriteria::default();
    let above = RecoverySearch {
        initial_guess: 0.4,
        max_magnitude: 0.69,
        min_magnitude: 0.35,
        tolerance: 1e-6,
        max_simulations: 100,
    };
    let none = max_recoverable(
        &model,
        &fb,
        &base,
        Disturbance::Roll,
        &settings,
        &criteria,
        &above,
    )
    .unwrap();
    assert_eq!(none.status, RecoveryStatus::NoneRecovers);
    assert_eq!(none.recovered, 0.0);
    let below = RecoverySearch {
        initial_guess: 0.01,
        max_magnitude: 0.25,
        min_magnitude: 1e-3,
        tolerance: 1e-6,
        max_simulations: 100,
    };
    let max = max_recoverable(
        &model,
        &fb,
        &base,
        Disturbance::Roll,
        &settings,
        &criteria,
        &below,
    )
    .unwrap();
    assert_eq!(max.status, RecoveryStatus::RecoversAtMax);
    assert_eq!(max.recovered, 0.25);
}

#[test]
fn pendulum_limit_stops_the_run_and_output_period_thins_the_record() {
    // pendulum_angle' = pendulum_rate, which stays 1 rad/s: the angle is t and crosses
    // a 0.5 rad stop at t = 0.5 s.
    let mut a = SMatrix::<f64, 4, 4>::zeros();
    a[(2, 3)] = 1.0;
    let plant = Linear {
        a,
        b: SMatrix::<f64, 4, 1>::zeros(),
    };
    let mut settings = SimSettings::<4>::torque_model(2.0, 1.0);
    settings.output_period_s = Some(0.01);
    let fb = StateFeedback::continuous(SMatrix::<f64, 1, 4>::zeros());
    let x0 = SVector::<f64, 4>::new(0.0, 0.0, 0.0, 1.0);
    let free = simulate(&plant, &fb, &x0, &settings).unwrap();
    assert_eq!(free.termination, Termination::Completed);
    assert_eq!(free.trajectory.len(), 201);
    assert!((free.trajectory.t_s[200] - 2.0).abs() < 1e-12);
    settings.limits.max_pendulum_angle_rad = Some(0.5);
    let stopped = simulate(&plant, &fb, &x0, &settings).unwrap();
    let Termination::PendulumLimit { t_s } = stopped.termination else {
        panic!("{:?}", stopped.termination)
    };
    // Detected at the first step whose angle exceeds the stop (rounding may put it at 0.5).
    assert!((0.5 - 1e-9..=0.5 + 1e-3 + 1e-12).contains(&t_s), "{t_s}");
    let verdict = RecoveryCriteria::default().judge(&stopped.trajectory, stopped.termination);
    assert!(matches!(verdict, Outcome::Fell { .. }));
    // The violating sample is recorded even off the output grid.
    assert_eq!(*stopped.trajectory.t_s.last().unwrap(), t_s);
    settings.output_period_s = Some(0.0105);
    assert!(simulate(&plant, &fb, &x0, &settings).is_err());
}

#[test]
fn judging_is_applied_after_the_run_and_checks_its_criteria() {
    // The inverted pendulum under a stabilizing digital law recovers; the judged run is
    // the plain run plus its metrics and verdict.
    let (plant, _, _) = inverted_pendulum(3.0, 0.01);
    let k = SMatrix::<f64, 1, 2>::new(30.0, 8.0);
    let fb = StateFeedback::discrete(k, 0.01);
    let x0 = SVector::<f64, 2>::new(0.05, 0.0);
    let settings = unlimited(5.0);
    let criteria = RecoveryCriteria::default();
    let run = simulate(&plant, &fb, &x0, &settings).unwrap();
    assert_eq!(run.actuator, ActuatorKind::Torque);
    let judged = simulate_judged(&plant, &fb, &x0, &settings, &criteria).unwrap();
    assert_eq!(judged, SimResult::judge(run.clone(), &criteria));
    assert_eq!(judged.trajectory, run.trajectory);
    assert_eq!(judged.metrics, Metrics::of_run(&run));
    assert_eq!(judged.outcome, Outcome::Recovered);
    // A criterion the run could not meet turns the same run into "not settled".
    let strict = RecoveryCriteria {
        roll_tolerance_rad: 0.0,
        roll_rate_tolerance_rad_s: 0.0,
        ..criteria
    };
    assert_eq!(SimResult::judge(run, &strict).outcome, Outcome::NotSettled);
    // Bad criteria are an error of the judging call, before anything runs.
    let bad = RecoveryCriteria {
        final_window_s: f64::NAN,
        ..criteria
    };
    assert!(matches!(
        simulate_judged(&plant, &fb, &x0, &settings, &bad),
        Err(ControlError::InvalidArgument {
            what: "recovery.final_window_s",
            ..
        })
    ));
}
