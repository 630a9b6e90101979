//! The paper's motor-driven small bike (5 states, 10 ms, |V| <= 30 V): the certified
//! ellipsoids of the DLQR gain and of the region-maximizing gain, checked from their
//! matrices, then against the NONLINEAR closed loop (RK4 at 1 ms, the voltage
//! saturated): every sampled state inside must recover. The coverage of the simulated
//! recoverable set is printed (`cargo test -p standstill-certify -- --nocapture`).
//!
//! The certificate is for the linearized plant, so the ellipsoids are kept where the
//! linearization holds: |roll| <= 10 deg and |pendulum angle| <= 30 deg
//! ([`linear_box`]). Without these boxes the roll-rate-maximizing ellipsoid stretches
//! to about 80 deg of roll and 90 deg of pendulum along its long axes, where the
//! nonlinear bicycle falls.

mod common;

use common::{
    check_certificate, paper_plant_and_dlqr, recovers_nonlinear, roll_rate_direction,
    unit_ball_point, unit_sphere_point,
};
use nalgebra::{DVector, SVector};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use standstill_certify::{
    Auxiliary, CertifiedEllipsoid, CertifyOptions, DiscretePlant, certified_ellipsoid,
    certified_ellipsoid_with, region_maximizing_gain_with,
};
use standstill_control::constrained::invariant_ellipsoid;
use standstill_control::recovery::{
    Disturbance, RecoveryCriteria, RecoverySearch, max_recoverable,
};
use standstill_control::simulation::{FeedbackTiming, SimSettings, StateFeedback};

/// Long enough for the DLQR's slow pendulum mode to settle from the boundary.
const HORIZON_S: f64 = 15.0;

/// Simulates `count` states of the ellipsoid (half uniform inside, half on the shell
/// at 0.999 of the boundary, the hardest ones) and returns the ones that did not recover.
fn unrecovered(
    plant: &DiscretePlant,
    e: &CertifiedEllipsoid,
    count: usize,
    seed: u64,
) -> Vec<DVector<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..count)
        .map(|i| {
            let w = if i % 2 == 0 {
                unit_ball_point(&mut rng, 5)
            } else {
                unit_sphere_point(&mut rng, 5) * 0.999
            };
            e.point(&w).expect("point of E")
        })
        .filter(|x0| {
            assert!(e.contains(x0).expect("5 states"));
            !recovers_nonlinear(plant, &e.gain, x0, HORIZON_S)
        })
        .collect()
}

/// The nonlinear loop's largest recoverable disturbance along one state (others zero).
fn simulated_limit(plant: &DiscretePlant, e: &CertifiedEllipsoid, along: Disturbance) -> f64 {
    let feedback = StateFeedback::<5, 1>::from_dmatrix(
        &e.gain,
        FeedbackTiming::Discrete {
            period_s: plant.dt_s,
        },
    )
    .expect("1 x 5 gain");
    let limit = max_recoverable(
        &plant.model,
        &feedback,
        &SVector::zeros(),
        along,
        &SimSettings::motor_model(HORIZON_S, plant.u_max),
        &RecoveryCriteria::default(),
        &RecoverySearch::default(),
    )
    .expect("search runs");
    limit.recovered
}

#[test]
fn dlqr_ellipsoid_is_certified_and_every_sampled_state_recovers() {
    let (plant, k) = paper_plant_and_dlqr();
    let options = CertifyOptions::within_linearization(true);
    let e = certified_ellipsoid_with(
        &plant.a,
        &plant.b,
        &k,
        plant.u_max,
        &roll_rate_direction(),
        &options,
    )
    .expect("certified");
    for bound in &options.state_bounds {
        let reach = e.q[(bound.state_index, bound.state_index)].sqrt();
        assert!(
            reach <= bound.limit * (1.0 + 1e-9),
            "{reach} beyond {}",
            bound.limit
        );
    }
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    check_certificate(&plant.a, &plant.b, plant.u_max, &e, &mut rng, 5000);
    assert!(e.min_lmi_eigenvalue >= -CertifyOptions::default().tolerance);

    let failed = unrecovered(&plant, &e, 3000, 11);
    assert!(
        failed.is_empty(),
        "{} of 3000 did not recover, e.g. {:?}",
        failed.len(),
        failed.first()
    );

    let rate = simulated_limit(&plant, &e, Disturbance::RollRate);
    let roll = simulated_limit(&plant, &e, Disturbance::Roll);
    let (cert_rate, cert_roll) = (
        e.roll_rate_extent.expect("5 states"),
        e.roll_extent.expect("5 states"),
    );
    eprintln!(
        "DLQR: certified roll rate {:.2} deg/s of the simulated {:.2} deg/s ({:.0} %); \
         roll {:.2} deg of {:.2} deg ({:.0} %)",
        cert_rate.to_degrees(),
        rate.to_degrees(),
        100.0 * cert_rate / rate,
        cert_roll.to_degrees(),
        roll.to_degrees(),
        100.0 * cert_roll / roll
    );
    // The certificate cannot claim more than the nonlinear loop recovers.
    assert!(cert_rate <= rate && cert_roll <= roll);
}

#[test]
fn the_auxiliary_gain_enlarges_the_linear_region_ellipsoid_of_the_closed_form() {
    let (plant, k) = paper_plant_and_dlqr();
    let d = roll_rate_direction();
    let tied = CertifyOptions {
        auxiliary: Auxiliary::Gain,
        ..CertifyOptions::default()
    };
    let linear = certified_ellipsoid_with(&plant.a, &plant.b, &k, plant.u_max, &d, &tied)
        .expect("certified");
    let free = certified_ellipsoid(&plant.a, &plant.b, &k, plant.u_max, &d).expect("certified");
    assert!(
        free.alpha >= linear.alpha,
        "free {} < tied {}",
        free.alpha,
        linear.alpha
    );

    // Oracle: the closed form of the control crate for the SDP's own Lyapunov matrix
    // (Q_p = P - A_cl' P A_cl gives back P) is the same ellipsoid.
    let acl = &plant.a - &plant.b * &k;
    let qp = &linear.p - acl.transpose() * &linear.p * &acl;
    let closed =
        invariant_ellipsoid(&plant.a, &plant.b, &k, &qp, &[plant.u_max], &[]).expect("closed form");
    let closed_alpha = (closed.level / d.dot(&(&closed.p * &d))).sqrt();
    assert!(
        (closed_alpha - linear.alpha).abs() <= 1e-4 * linear.alpha,
        "closed form {closed_alpha} vs SDP {}",
        linear.alpha
    );
    // And the SDP's is at least as large as the closed form's for other weights.
    for scale in [1e-2, 1.0, 1e2] {
        let qp = nalgebra::DMatrix::<f64>::identity(5, 5) * scale;
        let other = invariant_ellipsoid(&plant.a, &plant.b, &k, &qp, &[plant.u_max], &[])
            .expect("closed form");
        let other_alpha = (other.level / d.dot(&(&other.p * &d))).sqrt();
        assert!(
            other_alpha <= linear.alpha * (1.0 + 1e-6),
            "{other_alpha} > {}",
            linear.alpha
        );
    }
    // The linear region itself bounds it: |K x| <= u_max along d.
    assert!(linear.alpha <= plant.u_max / (&k * &d)[(0, 0)].abs() * (1.0 + 1e-9));
}

#[test]
fn region_maximizing_gain_certifies_more_and_its_states_recover() {
    let (plant, k) = paper_plant_and_dlqr();
    let d = roll_rate_direction();
    let options = CertifyOptions::within_linearization(true);
    let dlqr = certified_ellipsoid_with(&plant.a, &plant.b, &k, plant.u_max, &d, &options)
        .expect("certified");
    let best = region_maximizing_gain_with(&plant.a, &plant.b, plant.u_max, &d, &options)
        .expect("certified");
    assert!(
        best.alpha >= dlqr.alpha,
        "maximizing {} < DLQR {}",
        best.alpha,
        dlqr.alpha
    );
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    check_certificate(&plant.a, &plant.b, plant.u_max, &best, &mut rng, 5000);
    // Its gain, certified as a fixed gain, gets (nearly) the same region.
    let again = certified_ellipsoid_with(&plant.a, &plant.b, &best.gain, plant.u_max, &d, &options)
        .expect("certified");
    assert!(
        again.alpha >= best.alpha * 0.99,
        "{} vs {}",
        again.alpha,
        best.alpha
    );

    let failed = unrecovered(&plant, &best, 2000, 17);
    assert!(
        failed.is_empty(),
        "{} of 2000 did not recover, e.g. {:?}",
        failed.len(),
        failed.first()
    );
    let rate = simulated_limit(&plant, &best, Disturbance::RollRate);
    eprintln!(
        "region-maximizing gain: certified roll rate {:.2} deg/s (DLQR {:.2}) of its simulated {:.2} deg/s ({:.0} %)",
        best.alpha.to_degrees(),
        dlqr.alpha.to_degrees(),
        rate.to_degrees(),
        100.0 * best.alpha / rate
    );
    assert!(best.alpha <= rate);
}
