//! The benchmark bicycle with a lateral pendulum, against independent oracles: its
//! roll-pendulum block with the steer locked is the linearization of `LateralBike`
//! (a different code path: the nonlinear model's Jacobians), a vanishing pendulum leaves
//! the benchmark's own eigenvalues at standstill, and the unforced motion conserves the
//! energy.

use nalgebra::{Matrix2, SVector, Vector1, Vector2};
use standstill_dynamics::{
    BikeParams, DynamicsError, LateralBike, LateralParams, Model, WhippleActuator, WhippleBike,
    WhippleParams, WhipplePendulum, builtin_preset, linearize, rk4_step,
};

fn large_pendulum() -> LateralParams {
    let BikeParams::Lateral(p) = builtin_preset("large-bike-lateral").expect("preset").bike else {
        panic!("a lateral preset")
    };
    p
}

#[test]
fn with_the_steer_locked_it_is_the_lateral_pendulum_bicycle() {
    let pendulum = large_pendulum();
    let bike = WhippleParams::benchmark();
    let model = WhipplePendulum::standstill(&bike, &pendulum, [WhippleActuator::PendulumTorque])
        .expect("model");
    let w = bike.matrices().expect("matrices");
    // The lateral-pendulum bicycle whose own frame is the benchmark's at locked steer:
    // its roll inertia about the ground line is M_w,rr and g M H = -g K0_rr.
    let lateral = LateralBike::new(LateralParams {
        bike_mass_kg: 1.0,
        bike_com_height_m: -w.k0[(0, 0)],
        bike_roll_inertia_kg_m2: w.m[(0, 0)],
        gravity_m_s2: w.g,
        ..pendulum
    });
    let (a, b) = linearize(&lateral, &SVector::zeros(), &Vector1::zeros());
    // [roll, pendulum] block of M q'' = -K q + B u, steer dropped (locked at zero).
    let m = model.mass_matrix();
    let k = model.stiffness_matrix();
    let m2 = Matrix2::new(m[(0, 0)], m[(0, 1)], m[(1, 0)], m[(1, 1)]);
    let k2 = Matrix2::new(k[(0, 0)], k[(0, 1)], k[(1, 0)], k[(1, 1)]);
    let m2_inv = m2.try_inverse().expect("invertible");
    let acc = -(m2_inv * k2);
    let input = m2_inv * Vector2::new(0.0, 1.0);
    for (i, row) in [1usize, 3].into_iter().enumerate() {
        for (j, col) in [0usize, 2].into_iter().enumerate() {
            let ours = acc[(i, j)];
            let theirs = a[(row, col)];
            assert!(
                (ours - theirs).abs() <= 1e-9 * theirs.abs().max(1.0),
                "d(acc {i})/d(q {j}): {ours} vs LateralBike {theirs}"
            );
        }
        assert!((input[i] - b[(row, 0)]).abs() <= 1e-12 * b[(row, 0)].abs().max(1.0));
    }
}

#[test]
fn a_vanishing_pendulum_leaves_the_benchmark_eigenvalues() {
    let tiny = LateralParams {
        pendulum_mass_kg: 1e-9,
        pendulum_inertia_yy_kg_m2: 1e-9,
        pendulum_inertia_zz_kg_m2: 1e-3,
        ..large_pendulum()
    };
    let model = WhipplePendulum::standstill(
        &WhippleParams::benchmark(),
        &tiny,
        [WhippleActuator::SteerTorque],
    )
    .expect("model");
    let ours = model.state_matrix().complex_eigenvalues();
    let benchmark = WhippleBike::benchmark(0.0)
        .expect("bike")
        .state_matrix()
        .complex_eigenvalues();
    for e in benchmark.iter() {
        let nearest = ours
            .iter()
            .map(|o| (o - e).norm())
            .fold(f64::INFINITY, f64::min);
        assert!(nearest < 1e-6 * e.norm().max(1.0), "{e}: nearest {nearest}");
    }
    // And the handlebar's column is the benchmark's B in the roll and steer rows.
    let b = model.input_matrix();
    let theirs = WhippleBike::benchmark(0.0).expect("bike");
    let theirs = theirs.input_matrix();
    assert!((b[(1, 0)] - theirs[2]).abs() < 1e-6 * theirs[2].abs());
    assert!((b[(5, 0)] - theirs[3]).abs() < 1e-6 * theirs[3].abs());
}

#[test]
fn unforced_motion_conserves_the_energy() {
    let model = WhipplePendulum::standstill(
        &WhippleParams::benchmark(),
        &large_pendulum(),
        [
            WhippleActuator::PendulumTorque,
            WhippleActuator::SteerTorque,
        ],
    )
    .expect("model");
    assert_eq!(model.input_names(), ["pendulum_torque", "steer_torque"]);
    let zero = SVector::<f64, 2>::zeros();
    assert_eq!(
        model.f(&SVector::zeros(), &zero),
        SVector::<f64, 6>::zeros()
    );
    // A small lean with the pendulum swinging, 0.3 s: the energy stays while it moves
    // from the swing and the lean into the roll and steer.
    let x0 = SVector::<f64, 6>::from_column_slice(&[1e-3, 0.0, 0.0, 0.2, 0.0, 0.0]);
    let mut x = x0;
    for _ in 0..3000 {
        x = rk4_step(&model, &x, &zero, 1e-4);
    }
    // The scale: the kinetic energy of the final state (the motion is not trivial).
    let moving = SVector::<f64, 6>::from_column_slice(&[0.0, x[1], 0.0, x[3], 0.0, x[5]]);
    let scale = model.energy(&moving);
    let drift = (model.energy(&x) - model.energy(&x0)).abs();
    assert!((x - x0).norm() > 0.1 * x0.norm(), "it moved: {x}");
    assert!(drift < 1e-9 * scale, "energy drift {drift} of {scale}");
}

#[test]
fn bad_pendulums_and_twice_the_same_actuator_are_refused() {
    let twice = WhipplePendulum::standstill(
        &WhippleParams::benchmark(),
        &large_pendulum(),
        [WhippleActuator::SteerTorque, WhippleActuator::SteerTorque],
    );
    assert!(matches!(
        twice,
        Err(DynamicsError::InvalidArgument {
            what: "actuators",
            ..
        })
    ));
    let massless = LateralParams {
        pendulum_mass_kg: 0.0,
        ..large_pendulum()
    };
    let refused = WhipplePendulum::standstill(
        &WhippleParams::benchmark(),
        &massless,
        [WhippleActuator::PendulumTorque],
    );
    assert!(
        matches!(&refused, Err(DynamicsError::InvalidArgument { reason, .. }) if reason.contains("pendulum_mass_kg")),
        "{refused:?}"
    );
}
