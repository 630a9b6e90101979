//! Constrained control: the MPC against the DLQR, a closed form and the KKT conditions;
//! the invariant ellipsoid against its defining properties; both on the nonlinear bike.

use nalgebra::{DMatrix, DVector, Vector1, Vector5};
use standstill_control::ControlError;
use standstill_control::constrained::{Mpc, MpcSettings, MpcStatus, StateBound};
use standstill_control::riccati::dlqr;
use standstill_dynamics::{BikeParams, LateralBike, WithMotor, builtin_preset, c2d, linearize};

/// The paper's motor-driven small bike, linearized upright and discretized at 0.01 s,
/// with the paper's DLQR weights (preset `small-bike-lateral`).
struct BikeProblem {
    plant: WithMotor<LateralBike>,
    ad: DMatrix<f64>,
    bd: DMatrix<f64>,
    q: DMatrix<f64>,
    r: DMatrix<f64>,
    voltage_limit_v: f64,
}

fn bike() -> BikeProblem {
    let preset = builtin_preset("small-bike-lateral").expect("builtin preset");
    let BikeParams::Lateral(params) = preset.bike else {
        panic!("small-bike-lateral is a lateral bike")
    };
    let plant = WithMotor::new(LateralBike::new(params), preset.motor);
    let (a, b) = linearize(&plant, &Vector5::zeros(), &Vector1::new(0.0));
    let (ad, bd) = c2d(
        &DMatrix::from_column_slice(5, 5, a.as_slice()),
        &DMatrix::from_column_slice(5, 1, b.as_slice()),
        0.01,
    )
    .expect("c2d");
    let dlqr_params = preset.dlqr.expect("the preset has the paper's DLQR study");
    let q = DMatrix::from_diagonal(&DVector::from_vec(dlqr_params.q_diag.clone()));
    let r = DMatrix::from_element(1, 1, dlqr_params.r);
    BikeProblem {
        plant,
        ad,
        bd,
        q,
        r,
        voltage_limit_v: preset.motor.voltage_limit_v,
    }
}

fn roll_rate_kick(rate_deg_s: f64) -> DVector<f64> {
    DVector::from_vec(vec![0.0, rate_deg_s.to_radians(), 0.0, 0.0, 0.0])
}

#[test]
fn unconstrained_first_move_is_the_dlqr_law() {
    let p = bike();
    let lqr = dlqr(&p.ad, &p.bd, &p.q, &p.r, None).expect("dlqr");
    for horizon in [1, 5, 20] {
        let settings = MpcSettings::new(horizon, vec![p.voltage_limit_v]);
        let mut mpc = Mpc::new(&p.ad, &p.bd, &p.q, &p.r, &settings).expect("mpc");
        // Small states in several directions: |K x| is far below 30 V.
        for x in [
            roll_rate_kick(0.05),
            DVector::from_vec(vec![1e-4, 0.0, 0.0, 0.0, 0.0]),
            DVector::from_vec(vec![-2e-4, 1e-3, 5e-3, -1e-2, 1e-3]),
        ] {
            let lqr_u = -(&lqr.k * &x)[0];
            assert!(
                lqr_u.abs() < 0.5 * p.voltage_limit_v,
                "test state too large"
            );
            let step = mpc.control(&x).expect("control");
            assert_eq!(step.status, MpcStatus::Solved);
            let rel = (step.input[0] - lqr_u).abs() / lqr_u.abs();
            assert!(
                rel < 1e-6,
                "N = {horizon}: MPC {} vs -Kx {lqr_u} (relative {rel:e})",
                step.input[0]
            );
            // The predicted cost of the unconstrained optimum with terminal weight S is
            // the LQR value x' S x.
            let plan = step.plan.expect("plan of a solved step");
            let value = x.dot(&(&lqr.s * &x));
            assert!(
                (plan.cost - value).abs() <= 1e-6 * value,
                "N = {horizon}: cost {} vs x'Sx {value}",
                plan.cost
            );
        }
    }
}

/// The KKT conditions of `min U'HU + (2Fx)'U` s.t. `|U_i| <= u_max`: gradient
/// `g = 2HU + 2Fx` zero on free coordinates, `g <= 0` at the upper bound, `g >= 0` at
/// the lower bound.
fn assert_box_kkt(mpc: &Mpc, x: &DVector<f64>, inputs: &DVector<f64>, u_max: f64) {
    let g = mpc.hessian() * inputs * 2.0 + mpc.linear_term(x).expect("linear term");
    let scale = g.amax().max(1.0);
    let mut active = 0;
    for (i, (&u, &gi)) in inputs.iter().zip(g.iter()).enumerate() {
        assert!(
            u.abs() <= u_max * (1.0 + 1e-7),
            "input {i} = {u} outside the box"
        );
        let at_upper = u > u_max * (1.0 - 1e-6);
        let at_lower = u < -u_max * (1.0 - 1e-6);
        if at_upper {
            active += 1;
            assert!(gi <= 1e-6 * scale, "input {i} at +u_max with gradient {gi}");
        } else if at_lower {
            active += 1;
            assert!(
                gi >= -1e-6 * scale,
                "input {i} at -u_max with gradient {gi}"
            );
        } else {
            assert!(
                gi.abs() <= 1e-5 * scale,
                "free input {i} = {u} with gradient {gi}"
            );
        }
    }
    assert!(active > 0, "the test state should saturate the input");
}

#[test]
fn large_state_respects_the_voltage_box_and_kkt() {
    let p = bike();
    let settings = MpcSettings::new(20, vec![p.voltage_limit_v]);
    let mut mpc = Mpc::new(&p.ad, &p.bd, &p.q, &p.r, &settings).expect("mpc");
    let x = roll_rate_kick(20.0);
    let lqr_u = -(mpc.terminal_gain() * &x)[0];
    assert!(
        lqr_u.abs() > p.voltage_limit_v,
        "-Kx = {lqr_u} should exceed the limit"
    );
    let step = mpc.control(&x).expect("control");
    assert!(step.status.is_solved(), "{:?}", step.status);
    assert!(step.input[0].abs() <= p.voltage_limit_v * (1.0 + 1e-7));
    let plan = step.plan.expect("plan");
    assert_box_kkt(&mpc, &x, &plan.inputs, p.voltage_limit_v);
}

#[test]
fn predicted_states_respect_state_boxes() {
    let p = bike();
    let pendulum_rate_limit = 60f64.to_radians();
    let roll_limit = 3f64.to_radians();
    let mut settings = MpcSettings::new(20, vec![p.voltage_limit_v]);
    settings.state_bounds = vec![
        StateBound {
            state_index: 3,
            limit: pendulum_rate_limit,
        },
        StateBound {
            state_index: 0,
            limit: roll_limit,
        },
    ];
    let mut mpc = Mpc::new(&p.ad, &p.bd, &p.q, &p.r, &settings).expect("mpc");
    let unbounded = {
        let mut free = Mpc::new(
            &p.ad,
            &p.bd,
            &p.q,
            &p.r,
            &MpcSettings::new(20, vec![p.voltage_limit_v]),
        )
        .expect("mpc");
        let x = roll_rate_kick(10.0);
        let plan = free.control(&x).expect("control").plan.expect("plan");
        free.predict(&x, &plan.inputs).expect("predict")
    };
    // Without the box the plan does exceed the pendulum-rate limit, so the box matters.
    let peak_free = unbounded.row(3).amax();
    assert!(peak_free > pendulum_rate_limit, "peak {peak_free} rad/s");

    let x = roll_rate_kick(10.0);
    let step = mpc.control(&x).expect("control");
    assert!(step.status.is_solved(), "{:?}", step.status);
    let plan = step.plan.expect("plan");
    let states = mpc.predict(&x, &plan.inputs).expect("predict");
    for k in 1..=20 {
        assert!(states[(3, k)].abs() <= pendulum_rate_limit * (1.0 + 1e-6));
        assert!(states[(0, k)].abs() <= roll_limit * (1.0 + 1e-6));
    }
    assert!(plan.inputs.amax() <= p.voltage_limit_v * (1.0 + 1e-7));
}

/// Scalar plant `x+ = a x + b u`, `N = 1`: `J(u) = q x^2 + r u^2 + s (a x + b u)^2` is a
/// convex parabola in `u`, so the box-constrained optimum is the clipped vertex
/// `clip(-s a b x / (r + s b^2))`, and `s` solves the scalar DARE
/// `s = q + a^2 s - (a b s)^2 / (r + b^2 s)`.
#[test]
fn scalar_horizon_one_is_the_clipped_vertex() {
    let (a, b, q, r): (f64, f64, f64, f64) = (1.2, 0.5, 1.0, 0.3);
    let m = |v: f64| DMatrix::from_element(1, 1, v);
    // Closed form of the scalar DARE: b^2 s^2 + (r - a^2 r - q b^2) s - q r = 0.
    let (qa, qb, qc) = (b * b, r - a * a * r - q * b * b, -q * r);
    let s = (-qb + (qb * qb - 4.0 * qa * qc).sqrt()) / (2.0 * qa);
    let u_max = 0.4;
    let mut mpc = Mpc::new(
        &m(a),
        &m(b),
        &m(q),
        &m(r),
        &MpcSettings::new(1, vec![u_max]),
    )
    .expect("mpc");
    assert!((mpc.terminal_weight()[(0, 0)] - s).abs() < 1e-9 * s);
    for x0 in [-3.0, -0.5, -0.1, 0.0, 0.05, 0.2, 1.0, 4.0] {
        let vertex = -s * a * b * x0 / (r + s * b * b);
        let expected = vertex.clamp(-u_max, u_max);
        let step = mpc.control(&DVector::from_element(1, x0)).expect("control");
        assert!(step.status.is_solved());
        assert!(
            (step.input[0] - expected).abs() < 1e-7,
            "x0 = {x0}: MPC {} vs clipped vertex {expected}",
            step.input[0]
        );
        let cost = q * x0 * x0 + r * expected * expected + s * (a * x0 + b * expected).powi(2);
        let plan = step.plan.expect("plan");
        assert!((plan.cost - cost).abs() < 1e-7 * cost.max(1.0));
    }
}

/// `N = 2` on the scalar plant, against brute force: a fine grid of the box, refined
/// around its best point.
#[test]
fn scalar_horizon_two_matches_brute_force() {
    let (a, b, q, r): (f64, f64, f64, f64) = (1.1, 1.0, 2.0, 0.5);
    let m = |v: f64| DMatrix::from_element(1, 1, v);
    let u_max = 0.6;
    let mut mpc = Mpc::new(
        &m(a),
        &m(b),
        &m(q),
        &m(r),
        &MpcSettings::new(2, vec![u_max]),
    )
    .expect("mpc");
    let s = mpc.terminal_weight()[(0, 0)];
    let cost = |x0: f64, u0: f64, u1: f64| {
        let x1 = a * x0 + b * u0;
        let x2 = a * x1 + b * u1;
        q * x0 * x0 + r * u0 * u0 + q * x1 * x1 + r * u1 * u1 + s * x2 * x2
    };
    for x0 in [-2.0, 0.3, 1.5] {
        let (mut best, mut best_u) = (f64::INFINITY, (0.0, 0.0));
        let (mut lo0, mut hi0, mut lo1, mut hi1) = (-u_max, u_max, -u_max, u_max);
        for _ in 0..6 {
            let n = 200;
            for i in 0..=n {
                for j in 0..=n {
                    let u0 = lo0 + (hi0 - lo0) * i as f64 / n as f64;
                    let u1 = lo1 + (hi1 - lo1) * j as f64 / n as f64;
                    let c = cost(x0, u0, u1);
                    if c < best {
                        best = c;
                        best_u = (u0, u1);
                    }
                }
            }
            let w0 = (hi0 - lo0) / 20.0;
            let w1 = (hi1 - lo1) / 20.0;
            lo0 = (best_u.0 - w0).max(-u_max);
            hi0 = (best_u.0 + w0).min(u_max);
            lo1 = (best_u.1 - w1).max(-u_max);
            hi1 = (best_u.1 + w1).min(u_max);
        }
        let step = mpc.control(&DVector::from_element(1, x0)).expect("control");
        let plan = step.plan.expect("plan");
        assert!(
            (plan.inputs[0] - best_u.0).abs() < 1e-5 && (plan.inputs[1] - best_u.1).abs() < 1e-5,
            "x0 = {x0}: MPC {:?} vs brute force {best_u:?}",
            plan.inputs.as_slice()
        );
        assert!(plan.cost <= best + 1e-7 * best.abs().max(1.0));
    }
}

#[test]
fn infeasible_state_box_is_a_status_with_a_bounded_fallback() {
    let m = |v: f64| DMatrix::from_element(1, 1, v);
    // x1 = 2 x0 + u with |u| <= 1 cannot meet |x1| <= 1 from x0 = 10.
    let mut settings = MpcSettings::new(3, vec![1.0]);
    settings.state_bounds = vec![StateBound {
        state_index: 0,
        limit: 1.0,
    }];
    let mut mpc = Mpc::new(&m(2.0), &m(1.0), &m(1.0), &m(1.0), &settings).expect("mpc");
    let step = mpc
        .control(&DVector::from_element(1, 10.0))
        .expect("control");
    assert_eq!(step.status, MpcStatus::Infeasible);
    assert!(step.plan.is_none());
    assert_eq!(step.input[0], -1.0, "fallback is the clipped -K x");
    // From a feasible state the same controller solves again.
    let step = mpc
        .control(&DVector::from_element(1, 0.1))
        .expect("control");
    assert!(step.status.is_solved());
}

#[test]
fn bad_arguments_are_errors() {
    let p = bike();
    let ok = MpcSettings::new(10, vec![30.0]);
    let wrong_b = DMatrix::zeros(4, 1);
    assert!(matches!(
        Mpc::new(&p.ad, &wrong_b, &p.q, &p.r, &ok),
        Err(ControlError::Shape { .. })
    ));
    let wrong_q = DMatrix::identity(4, 4);
    assert!(matches!(
        Mpc::new(&p.ad, &p.bd, &wrong_q, &p.r, &ok),
        Err(ControlError::Shape { .. })
    ));
    let mut nan_a = p.ad.clone();
    nan_a[(1, 2)] = f64::NAN;
    assert!(matches!(
        Mpc::new(&nan_a, &p.bd, &p.q, &p.r, &ok),
        Err(ControlError::NonFinite { what: "A" })
    ));
    assert!(matches!(
        Mpc::new(&p.ad, &p.bd, &p.q, &p.r, &MpcSettings::new(0, vec![30.0])),
        Err(ControlError::InvalidArgument {
            what: "horizon",
            ..
        })
    ));
    assert!(matches!(
        Mpc::new(&p.ad, &p.bd, &p.q, &p.r, &MpcSettings::new(10, vec![-1.0])),
        Err(ControlError::InvalidArgument {
            what: "input_limit",
            ..
        })
    ));
    assert!(matches!(
        Mpc::new(
            &p.ad,
            &p.bd,
            &p.q,
            &p.r,
            &MpcSettings::new(10, vec![30.0, 30.0])
        ),
        Err(ControlError::Shape { .. })
    ));
    let mut bad_bound = ok.clone();
    bad_bound.state_bounds = vec![StateBound {
        state_index: 5,
        limit: 1.0,
    }];
    assert!(matches!(
        Mpc::new(&p.ad, &p.bd, &p.q, &p.r, &bad_bound),
        Err(ControlError::InvalidArgument { .. })
    ));
    assert!(matches!(
        Mpc::new(&p.ad, &p.bd, &p.q, &DMatrix::from_element(1, 1, -1.0), &ok),
        Err(ControlError::RNotPositiveDefinite)
    ));
    let mut mpc = Mpc::new(&p.ad, &p.bd, &p.q, &p.r, &ok).expect("mpc");
    assert!(matches!(
        mpc.control(&DVector::zeros(4)),
        Err(ControlError::Shape { .. })
    ));
    let mut nan_x = roll_rate_kick(1.0);
    nan_x[2] = f64::INFINITY;
    assert!(matches!(
        mpc.control(&nan_x),
        Err(ControlError::NonFinite { .. })
    ));
    let _ = &p.plant;
}

mod invariant {
    use super::*;
    use standstill_control::constrained::{
        ComparisonSettings, WeightRule, invariant_ellipsoid, run_dlqr, run_mpc, solve_stein,
    };
    use standstill_dynamics::state;

    /// A small deterministic generator for sample directions (xorshift), so that the
    /// test needs no seed plumbing.
    fn directions(n: usize, count: usize) -> Vec<DVector<f64>> {
        let mut s: u64 = 0x9E37_79B9_7F4A_7C15;
        let mut next = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        (0..count)
            .map(|_| DVector::from_fn(n, |_, _| next()))
            .collect()
    }

    #[test]
    fn stein_matches_closed_form_and_series() {
        let (p, residual) = solve_stein(
            &DMatrix::from_element(1, 1, -0.8),
            &DMatrix::from_element(1, 1, 2.0),
        )
        .expect("stein");
        assert!((p[(0, 0)] - 2.0 / (1.0 - 0.64)).abs() < 1e-12);
        assert!(residual < 1e-14);
        // P = sum_k (A')^k Q A^k, summed until the terms vanish.
        let a = DMatrix::from_row_slice(3, 3, &[0.5, 0.3, 0.0, -0.2, 0.6, 0.1, 0.0, 0.4, -0.7]);
        let q = DMatrix::from_row_slice(3, 3, &[2.0, 0.5, 0.0, 0.5, 1.0, 0.2, 0.0, 0.2, 3.0]);
        let mut series = DMatrix::zeros(3, 3);
        let mut ak = DMatrix::identity(3, 3);
        for _ in 0..400 {
            series += ak.transpose() * &q * &ak;
            ak = &a * ak;
        }
        let (p, residual) = solve_stein(&a, &q).expect("stein");
        assert!((&p - &series).norm() < 1e-10 * series.norm());
        assert!(residual < 1e-13);
        assert!(matches!(
            solve_stein(&DMatrix::from_element(1, 1, 1.5), &DMatrix::identity(1, 1)),
            Err(ControlError::InvalidArgument { .. })
        ));
    }

    #[test]
    fn ellipsoid_of_the_bike_dlqr_is_certified() {
        let p = bike();
        let lqr = dlqr(&p.ad, &p.bd, &p.q, &p.r, None).expect("dlqr");
        let qp = &p.q + lqr.k.transpose() * &p.r * &lqr.k;
        let set = invariant_ellipsoid(&p.ad, &p.bd, &lqr.k, &qp, &[p.voltage_limit_v], &[])
            .expect("ellipsoid");
        assert!(set.lyapunov_residual < 1e-12, "{}", set.lyapunov_residual);
        // With Q_p = Q + K'RK the Lyapunov matrix is the DARE solution.
        assert!((&set.p - &lqr.s).norm() < 1e-7 * lqr.s.norm());
        assert_eq!(set.binding_input, Some(0));

        let acl = &p.ad - &p.bd * &lqr.k;
        let mut largest_input: f64 = 0.0;
        // Boundary points spread in the ellipsoid's own coordinates: with P = L L',
        // x = sqrt(c) L^-T z / |z| has x'Px = c.
        let chol = nalgebra::Cholesky::new(set.p.clone()).expect("P positive definite");
        let lt = chol.l().transpose();
        for z in directions(5, 300) {
            let d = lt.solve_upper_triangular(&z).expect("triangular solve");
            let x = &d * set.extent_along(&d).expect("extent");
            assert!((set.value(&x).expect("value") - set.level).abs() < 1e-9 * set.level);
            let u = (&lqr.k * &x)[0].abs();
            assert!(
                u <= p.voltage_limit_v * (1.0 + 1e-9),
                "|Kx| = {u} on the boundary"
            );
            largest_input = largest_input.max(u);
            // The linear loop from the boundary: x'Px never increases and the input
            // never saturates.
            let mut xk = x;
            let mut v = set.value(&xk).expect("value");
            for _ in 0..300 {
                xk = &acl * &xk;
                let next = set.value(&xk).expect("value");
                assert!(
                    next <= v * (1.0 + 1e-12) + 1e-300,
                    "x'Px rose from {v} to {next}"
                );
                assert!((&lqr.k * &xk)[0].abs() <= p.voltage_limit_v * (1.0 + 1e-9));
                v = next;
            }
            // The paper weights leave a slow mode, so only a strict decrease is asserted.
            assert!(
                v < 0.9 * set.level,
                "the linear loop should approach the origin"
            );
        }
        // The bound is tight: the direction P^-1 K' reaches |Kx| = u_max exactly.
        let p_inv = set.p.clone().try_inverse().expect("P invertible");
        let worst = &p_inv * lqr.k.transpose().column(0);
        let x = &worst * set.extent_along(&worst).expect("extent");
        assert!(((&lqr.k * &x)[0].abs() - p.voltage_limit_v).abs() < 1e-6 * p.voltage_limit_v);
        assert!(largest_input > 0.5 * p.voltage_limit_v);

        // The certified roll rate alone is sqrt(c / P_11).
        let rate = set.extent_along_state(state::ROLL_RATE).expect("extent");
        assert!((rate - (set.level / set.p[(1, 1)]).sqrt()).abs() < 1e-15);
    }

    #[test]
    fn state_boxes_shrink_the_ellipsoid_into_the_box() {
        let p = bike();
        let lqr = dlqr(&p.ad, &p.bd, &p.q, &p.r, None).expect("dlqr");
        let qp = &p.q + lqr.k.transpose() * &p.r * &lqr.k;
        let free = invariant_ellipsoid(&p.ad, &p.bd, &lqr.k, &qp, &[p.voltage_limit_v], &[])
            .expect("ellipsoid");
        // A box on the pendulum angle at a tenth of its extent in the free ellipsoid.
        let limit = 0.1
            * free
                .extent_along_state(state::PENDULUM_ANGLE)
                .expect("extent");
        let p_inv = free.p.clone().try_inverse().expect("P invertible");
        let reach = (free.level * p_inv[(2, 2)]).sqrt();
        assert!(reach > limit);
        let bounded = invariant_ellipsoid(
            &p.ad,
            &p.bd,
            &lqr.k,
            &qp,
            &[p.voltage_limit_v],
            &[StateBound {
                state_index: state::PENDULUM_ANGLE,
                limit,
            }],
        )
        .expect("ellipsoid");
        assert_eq!(bounded.binding_state, Some(state::PENDULUM_ANGLE));
        assert!(bounded.level < free.level);
        for d in directions(5, 300) {
            let x = &d * bounded.extent_along(&d).expect("extent");
            assert!(x[state::PENDULUM_ANGLE].abs() <= limit * (1.0 + 1e-9));
            assert!((&lqr.k * &x)[0].abs() <= p.voltage_limit_v * (1.0 + 1e-9));
        }
    }

    #[test]
    fn bad_ellipsoid_arguments_are_errors() {
        let p = bike();
        let zero_gain = DMatrix::zeros(1, 5);
        // The open loop is unstable (the bike falls): no Lyapunov matrix.
        assert!(matches!(
            invariant_ellipsoid(&p.ad, &p.bd, &zero_gain, &p.q, &[30.0], &[]),
            Err(ControlError::InvalidArgument { .. })
        ));
        let lqr = dlqr(&p.ad, &p.bd, &p.q, &p.r, None).expect("dlqr");
        assert!(matches!(
            invariant_ellipsoid(&p.ad, &p.bd, &lqr.k, &p.q, &[0.0], &[]),
            Err(ControlError::InvalidArgument { .. })
        ));
        assert!(matches!(
            invariant_ellipsoid(&p.ad, &p.bd, &lqr.k.transpose(), &p.q, &[30.0], &[]),
            Err(ControlError::Shape { .. })
        ));
    }

    /// Empirical, not a proof: the certificate is for the linearized plant; here the
    /// nonlinear motor-driven bike under the clipped DLQR is started at the certified
    /// roll rate alone (and just inside it) and must recover.
    #[test]
    fn nonlinear_bike_recovers_from_the_certified_roll_rate() {
        let preset = builtin_preset("small-bike-lateral").expect("preset");
        for rule in [WeightRule::Paper, WeightRule::bryson_from_paper_figures()] {
            let settings = ComparisonSettings::new(preset.clone(), rule.clone());
            let p = bike();
            let (q, r) = match &rule {
                WeightRule::Paper => (p.q.clone(), p.r.clone()),
                WeightRule::Bryson {
                    state_maxima,
                    voltage_max_v,
                } => (
                    DMatrix::from_diagonal(&DVector::from_iterator(
                        5,
                        state_maxima.iter().map(|m| 1.0 / (m * m)),
                    )),
                    DMatrix::from_element(1, 1, 1.0 / (voltage_max_v * voltage_max_v)),
                ),
            };
            let lqr = dlqr(&p.ad, &p.bd, &q, &r, None).expect("dlqr");
            let qp = &q + lqr.k.transpose() * &r * &lqr.k;
            let set = invariant_ellipsoid(&p.ad, &p.bd, &lqr.k, &qp, &[p.voltage_limit_v], &[])
                .expect("ellipsoid");
            let certified = set.extent_along_state(state::ROLL_RATE).expect("extent");
            for kick in [certified, 0.999 * certified, -certified] {
                let run = run_dlqr(&settings, kick).expect("run");
                assert!(run.recovered, "{rule:?}: kick {kick} rad/s: {run:?}");
                // Inside the ellipsoid the linear loop never saturates; the nonlinear
                // run stays close to that.
                assert!(run.peak_voltage_v <= 1.05 * p.voltage_limit_v);
                let mpc = run_mpc(&settings, kick).expect("run");
                assert!(
                    mpc.recovered,
                    "{rule:?}: MPC from kick {kick} rad/s: {mpc:?}"
                );
                assert!(mpc.peak_voltage_v <= p.voltage_limit_v);
            }
        }
    }

    /// The comparison is self-consistent: the bisection's two ends behave as reported,
    /// the MPC never exceeds the supply, and the certified kick (linear certificate) is
    /// below the empirically recovered one of the DLQR.
    #[test]
    fn comparison_is_consistent() {
        let preset = builtin_preset("small-bike-lateral").expect("preset");
        let mut settings = ComparisonSettings::new(preset, WeightRule::bryson_from_paper_figures());
        settings.kick_tolerance_rad_s = 1f64.to_radians();
        settings.max_kick_rad_s = 60f64.to_radians();
        let c = standstill_control::constrained::compare_mpc_dlqr(&settings).expect("comparison");
        for (name, cmp) in [("DLQR", &c.dlqr), ("MPC", &c.mpc)] {
            assert!(cmp.largest_run.recovered, "{name}");
            let failed = cmp.failed_run.as_ref().expect("60 deg/s should fail");
            assert!(!failed.recovered, "{name}");
            let hi = cmp.smallest_failed_kick_rad_s.expect("a failed kick");
            assert!(hi - cmp.largest_recovered_kick_rad_s <= settings.kick_tolerance_rad_s);
            for run in [&cmp.study_run, &cmp.largest_run, failed] {
                assert!(run.peak_voltage_v <= 30.0 + 1e-9, "{name}: {run:?}");
            }
        }
        assert!(c.certified_roll_rate_rad_s <= c.dlqr.largest_recovered_kick_rad_s);
        assert_eq!(
            c.mpc.study_run.fallback_ticks, 0,
            "voltage box only: always feasible"
        );
    }

    /// The admissible extent is the exact largest non-saturating start of the linear
    /// loop: from it no step saturates, from 1 % more some step does; it contains the
    /// ellipsoid's extent. On the nonlinear bike it is checked empirically.
    #[test]
    fn admissible_roll_rate_is_maximal_for_the_linear_loop() {
        let p = bike();
        let preset = builtin_preset("small-bike-lateral").expect("preset");
        let settings = ComparisonSettings::new(preset, WeightRule::bryson_from_paper_figures());
        let WeightRule::Bryson {
            state_maxima,
            voltage_max_v,
        } = settings.weights
        else {
            panic!("Bryson weights")
        };
        let q = DMatrix::from_diagonal(&DVector::from_iterator(
            5,
            state_maxima.iter().map(|m| 1.0 / (m * m)),
        ));
        let r = DMatrix::from_element(1, 1, 1.0 / (voltage_max_v * voltage_max_v));
        let lqr = dlqr(&p.ad, &p.bd, &q, &r, None).expect("dlqr");
        let qp = &q + lqr.k.transpose() * &r * &lqr.k;
        let set = invariant_ellipsoid(&p.ad, &p.bd, &lqr.k, &qp, &[p.voltage_limit_v], &[])
            .expect("ellipsoid");
        let mut d = DVector::zeros(5);
        d[state::ROLL_RATE] = 1.0;
        let t = set.admissible_extent_along(&d, 100_000).expect("extent");
        assert!(t >= set.extent_along(&d).expect("extent") * (1.0 - 1e-12));
        let acl = &p.ad - &p.bd * &lqr.k;
        let peak_input = |scale: f64| {
            let mut x = &d * scale;
            let mut peak: f64 = 0.0;
            for _ in 0..3000 {
                peak = peak.max((&lqr.k * &x)[0].abs());
                x = &acl * x;
            }
            peak
        };
        assert!(peak_input(t) <= p.voltage_limit_v * (1.0 + 1e-9));
        assert!(peak_input(1.01 * t) > p.voltage_limit_v);
        // Empirical, on the nonlinear plant: report, and require recovery.
        let run = run_dlqr(&settings, t).expect("run");
        println!(
            "admissible roll rate {:.2} deg/s, ellipsoid {:.2} deg/s, nonlinear run {run:?}",
            t.to_degrees(),
            set.extent_along_state(state::ROLL_RATE)
                .expect("extent")
                .to_degrees()
        );
        assert!(run.recovered, "{run:?}");
    }
}
