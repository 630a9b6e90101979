//! The margins against closed forms: loops whose crossings can be solved by hand, the
//! disk margin's geometry, the closed loop's eigenvalues on the boundary at the gain
//! margin, and the discrete LQR's return-difference bound.

use nalgebra::DMatrix;
use standstill_control::analysis::eigenvalues;
use standstill_control::margins::{
    DiskMargin, LoopTransfer, disk_margins, stability_margins, worst_disk_margin,
};
use standstill_control::riccati::dlqr;
use standstill_control::{Complex64, ControlError};

/// `k / (s + 1)^3` as a chain of three first-order lags.
fn cubic_lag(k: f64) -> LoopTransfer {
    let a = DMatrix::from_row_slice(3, 3, &[-1.0, 1.0, 0.0, 0.0, -1.0, 1.0, 0.0, 0.0, -1.0]);
    let b = DMatrix::from_column_slice(3, 1, &[0.0, 0.0, k]);
    let c = DMatrix::from_row_slice(1, 3, &[1.0, 0.0, 0.0]);
    LoopTransfer::new(a, b, c, 0.0, None).expect("valid")
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * b.abs().max(1.0)
}

#[test]
fn a_cubic_lag_has_its_closed_form_margins() {
    let k = 2.0;
    let margins = stability_margins(&cubic_lag(k)).expect("margins");
    // -180 degrees where 3 atan(w) = pi: w = sqrt(3), |L| = k / 8.
    assert_eq!(margins.gain_crossings.len(), 1, "{margins:?}");
    let gm = margins.gain_crossings[0];
    assert!(close(gm.frequency, 3f64.sqrt(), 1e-9), "{gm:?}");
    assert!(close(gm.gain_margin, 8.0 / k, 1e-9), "{gm:?}");
    // Unit gain where (1 + w^2)^(3/2) = k.
    let wc = (k.powf(2.0 / 3.0) - 1.0).sqrt();
    let pm = 180.0 - 3.0 * wc.atan().to_degrees();
    assert_eq!(margins.phase_crossings.len(), 1, "{margins:?}");
    let p = margins.phase_crossings[0];
    assert!(close(p.frequency, wc, 1e-9), "{p:?} vs {wc}");
    assert!(close(p.phase_margin_deg, pm, 1e-9), "{p:?} vs {pm}");
    assert!(close(p.delay_margin_s, pm.to_radians() / wc, 1e-9));
    assert!(close(margins.delay_margin_s(), pm.to_radians() / wc, 1e-9));
    let summary = margins.summary();
    assert_eq!(summary.gain_margin, gm.gain_margin);
    assert_eq!(summary.phase_margin_deg, p.phase_margin_deg);
    assert_eq!(margins.upper_gain_margin(), gm.gain_margin);
    assert_eq!(margins.lower_gain_margin(), 0.0);
}

#[test]
fn at_the_gain_margin_the_closed_loop_has_a_pole_on_the_axis() {
    // An independent oracle for the crossing: with the gain scaled by gm, the loop
    // closed by -1 has an eigenvalue at j w_pc.
    let l = cubic_lag(3.0);
    let summary = stability_margins(&l).expect("margins").summary();
    let mut scaled = l.clone();
    scaled.b *= summary.gain_margin;
    let poles = eigenvalues(&scaled.closed_loop_matrix().expect("well posed")).expect("eig");
    let target = Complex64::new(0.0, summary.phase_crossover_frequency);
    let nearest = poles
        .iter()
        .map(|p| (p - target).norm())
        .fold(f64::INFINITY, f64::min);
    assert!(nearest < 1e-7, "{poles:?} vs {target}");
}

#[test]
fn a_first_order_lag_has_no_gain_crossing_and_no_interior_minimum() {
    // k / (s + 1): the phase never reaches -180 degrees; |1 + L| falls towards 1 as w
    // grows, with no interior minimum (python-control's convention: sm infinite).
    let k = 2.0;
    let l = LoopTransfer::new(
        DMatrix::from_element(1, 1, -1.0),
        DMatrix::from_element(1, 1, k),
        DMatrix::from_element(1, 1, 1.0),
        0.0,
        None,
    )
    .expect("valid");
    let margins = stability_margins(&l).expect("margins");
    let summary = margins.summary();
    assert!(summary.gain_margin.is_infinite() && summary.phase_crossover_frequency.is_nan());
    assert!(summary.stability_margin.is_infinite(), "{margins:?}");
    // |L| = 1 at w = sqrt(k^2 - 1), where the phase is -atan(w).
    let wc = (k * k - 1.0).sqrt();
    assert!(close(summary.gain_crossover_frequency, wc, 1e-9));
    assert!(close(
        summary.phase_margin_deg,
        180.0 - wc.atan().to_degrees(),
        1e-9
    ));
}

#[test]
fn a_discrete_two_sample_delay_crosses_at_a_quarter_turn() {
    // L(z) = k / z^2: arg L = -2 w dt, |L| = k: -180 degrees at w dt = pi/2, where
    // also |1 + L| is least, 1 - k.
    let (k, dt) = (0.5, 0.1);
    let l = LoopTransfer::new(
        DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]),
        DMatrix::from_column_slice(2, 1, &[0.0, 1.0]),
        DMatrix::from_row_slice(1, 2, &[k, 0.0]),
        0.0,
        Some(dt),
    )
    .expect("valid");
    let margins = stability_margins(&l).expect("margins");
    let summary = margins.summary();
    let w = std::f64::consts::FRAC_PI_2 / dt;
    assert!(close(summary.gain_margin, 1.0 / k, 1e-9), "{margins:?}");
    assert!(close(summary.phase_crossover_frequency, w, 1e-9));
    assert!(margins.phase_crossings.is_empty());
    assert!(close(summary.stability_margin, 1.0 - k, 1e-9));
    assert!(close(summary.stability_margin_frequency, w, 1e-6));
}

#[test]
fn a_discrete_first_order_loop_crosses_unit_gain_where_the_circle_says() {
    // L(z) = 1 / (z - a): |L| = 1 where |exp(j th) - a| = 1, cos th = (1 + a^2 - 1) / (2a).
    let (a, dt) = (0.5, 0.01);
    let l = LoopTransfer::new(
        DMatrix::from_element(1, 1, a),
        DMatrix::from_element(1, 1, 1.0),
        DMatrix::from_element(1, 1, 1.0),
        0.0,
        Some(dt),
    )
    .expect("valid");
    let margins = stability_margins(&l).expect("margins");
    let theta = (a / 2.0).acos();
    let z = Complex64::from_polar(1.0, theta);
    let pm = 180.0 - (z - a).arg().to_degrees();
    assert_eq!(margins.phase_crossings.len(), 1, "{margins:?}");
    let p = margins.phase_crossings[0];
    assert!(close(p.frequency, theta / dt, 1e-9), "{p:?}");
    assert!(close(p.phase_margin_deg, pm, 1e-9), "{p:?} vs {pm}");
    // Delay margin in seconds, as python-control's frequencies are rad/s.
    assert!(close(p.delay_margin_s, pm.to_radians() * dt / theta, 1e-9));
    // 1 / (z - 1/2) is real and positive at z = 1, negative at z = -1 (the Nyquist
    // frequency, not counted): no gain crossing.
    assert!(margins.gain_crossings.is_empty(), "{margins:?}");
}

#[test]
fn a_negative_dc_gain_is_a_crossing_at_zero_frequency() {
    // L(s) = -0.5 / (s + 1): real and negative at w = 0, gm = 2 there.
    let l = LoopTransfer::new(
        DMatrix::from_element(1, 1, -1.0),
        DMatrix::from_element(1, 1, -0.5),
        DMatrix::from_element(1, 1, 1.0),
        0.0,
        None,
    )
    .expect("valid");
    let summary = stability_margins(&l).expect("margins").summary();
    assert_eq!(summary.phase_crossover_frequency, 0.0);
    assert!(close(summary.gain_margin, 2.0, 1e-12));
}

#[test]
fn the_balanced_disk_margin_is_its_closed_form() {
    // Skew 0: alpha = 2 |1 + L| / |1 - L|, the disk's gain range [(1 - a)/(1 + a),
    // (1 + a)/(1 - a)] with a = alpha/2, its phase margin 2 atan(a).
    for l in [
        Complex64::new(-0.3, -0.8),
        Complex64::new(2.0, -1.0),
        Complex64::new(-0.9, 0.1),
    ] {
        let m = DiskMargin::of_value(l, 0.0);
        let alpha = 2.0 * (l + 1.0).norm() / (Complex64::new(1.0, 0.0) - l).norm();
        assert!(close(m.alpha, alpha, 1e-12), "{m:?}");
        let a = alpha / 2.0;
        if a < 1.0 {
            let gm = 20.0 * ((1.0 + a) / (1.0 - a)).log10();
            assert!(close(m.gain_margin_db, gm, 1e-12), "{m:?} vs {gm}");
            let pm = 2.0 * a.atan().to_degrees();
            assert!(close(m.phase_margin_deg, pm, 1e-12), "{m:?} vs {pm}");
        } else {
            assert!(m.gain_margin_db.is_infinite());
        }
        // Skew 1: the disk of the sensitivity, alpha = |1 + L|.
        assert!(close(
            DiskMargin::of_value(l, 1.0).alpha,
            (l + 1.0).norm(),
            1e-12
        ));
    }
}

#[test]
fn the_discrete_lqr_keeps_its_return_difference() {
    // For u = -K x with the DLQR gain, |1 + L| >= sqrt(R / (R + B'SB)) at every
    // frequency (the return-difference identity); the worst disk margin of the
    // sensitivity (skew 1) is that least distance, and the balanced disk margin's gain
    // range holds the margins' crossings.
    let dt = 0.05;
    let a = DMatrix::from_row_slice(2, 2, &[1.0, dt, 0.3 * dt, 1.0]);
    let b = DMatrix::from_column_slice(2, 1, &[0.5 * dt * dt, dt]);
    let r = 0.1;
    let design = dlqr(
        &a,
        &b,
        &DMatrix::identity(2, 2),
        &DMatrix::from_element(1, 1, r),
        None,
    )
    .expect("dlqr");
    let bsb = (b.transpose() * &design.s * &b)[(0, 0)];
    let bound = (r / (r + bsb)).sqrt();
    let l = LoopTransfer::new(a.clone(), b.clone(), design.k.clone(), 0.0, Some(dt)).expect("L");
    // The closed loop of L's realization is A - B K.
    let closed = l.closed_loop_matrix().expect("well posed");
    assert!((&closed - (&a - &b * &design.k)).norm() < 1e-15);
    let margins = stability_margins(&l).expect("margins");
    let summary = margins.summary();
    assert!(
        summary.stability_margin >= bound * (1.0 - 1e-9),
        "{summary:?} < {bound}"
    );
    let (sensitivity, _) = worst_disk_margin(&l, 1.0).expect("disk");
    assert!(close(sensitivity.alpha, summary.stability_margin, 1e-6));
    let (balanced, _) = worst_disk_margin(&l, 0.0).expect("disk");
    let half = balanced.alpha / 2.0;
    assert!(margins.upper_gain_margin() >= (1.0 + half) / (1.0 - half) * (1.0 - 1e-9));
    assert!(margins.lower_gain_margin() <= (1.0 - half) / (1.0 + half) * (1.0 + 1e-9));
    // The geometry of |1 + L| >= sm at the unit circle: pm >= 2 asin(sm / 2).
    let pm_bound = 2.0 * (summary.stability_margin / 2.0).asin().to_degrees();
    for p in &margins.phase_crossings {
        assert!(p.phase_margin_deg.abs() >= pm_bound * (1.0 - 1e-9), "{p:?}");
    }
    // The per-frequency disk margins are never below the worst one.
    let omega: Vec<f64> = (0..200).map(|i| i as f64 * 0.3).collect();
    let all = disk_margins(&l, &omega, 0.0).expect("disk");
    let worst = DiskMargin::worst(&all);
    assert!(worst.alpha >= balanced.alpha * (1.0 - 1e-9));
}

#[test]
fn bad_arguments_are_named() {
    let err = LoopTransfer::new(
        DMatrix::zeros(2, 2),
        DMatrix::zeros(2, 2),
        DMatrix::zeros(1, 2),
        0.0,
        None,
    )
    .expect_err("B is not a column");
    assert!(matches!(err, ControlError::Shape { .. }) && err.to_string().contains('B'));
    let err = LoopTransfer::new(
        DMatrix::zeros(2, 2),
        DMatrix::zeros(2, 1),
        DMatrix::zeros(1, 3),
        0.0,
        None,
    )
    .expect_err("C has the wrong length");
    assert!(err.to_string().contains('C'), "{err}");
    let err = LoopTransfer::new(
        DMatrix::zeros(1, 1),
        DMatrix::zeros(1, 1),
        DMatrix::zeros(1, 1),
        0.0,
        Some(-1.0),
    )
    .expect_err("negative period");
    assert!(err.to_string().contains("dt"), "{err}");
    let l = cubic_lag(1.0);
    let err = disk_margins(&l, &[1.0, -2.0], 0.0).expect_err("negative frequency");
    assert!(err.to_string().contains("omega"), "{err}");
}

#[test]
fn a_large_low_frequency_gain_makes_no_crossings_of_its_rounding() {
    // (s + 1)^2 / ((s + 0.01)^3 (s + 100)) sampled at 0.1 s: |L| near 1e4 at low
    // frequency, where |1 + L| is flat to the last digits: two -180 degree crossings
    // (conditionally stable), one unit-gain crossing, and a single minimum of |1 + L|
    // (the one of the continuous loop's shape, |1 + L| < 1), not one per rounding
    // wiggle.
    let dt = 0.1;
    // State space of the continuous loop in companion form, then zero-order hold.
    let den = [1.0, 100.03, 3.0003, 0.030001, 0.0001];
    let num = [0.0, 1.0, 2.0, 1.0];
    let n = 4;
    let mut a = DMatrix::zeros(n, n);
    for i in 0..n - 1 {
        a[(i, i + 1)] = 1.0;
    }
    for j in 0..n {
        a[(n - 1, j)] = -den[n - j];
    }
    let mut b = DMatrix::zeros(n, 1);
    b[n - 1] = 1.0;
    let c = DMatrix::from_fn(1, n, |_, j| num[n - 1 - j]);
    let continuous = LoopTransfer::new(a.clone(), b.clone(), c.clone(), 0.0, None).expect("L");
    // The continuous loop's DC gain: 1 / 0.01^3 / 100 = 1e4.
    assert!(close(continuous.response(0.0).re, 1e4, 1e-9));
    let (ad, bd) = standstill_dynamics::c2d(&a, &b, dt).expect("c2d");
    let l = LoopTransfer::new(ad, bd, c, 0.0, Some(dt)).expect("L");
    let margins = stability_margins(&l).expect("margins");
    assert_eq!(margins.gain_crossings.len(), 2, "{margins:?}");
    assert_eq!(margins.phase_crossings.len(), 1, "{margins:?}");
    assert_eq!(
        margins.stability_minima.len(),
        1,
        "{:?}",
        margins.stability_minima
    );
    assert!(margins.stability_minima[0].distance < 1.0);
}

#[test]
fn a_discrete_minimum_at_frequency_zero_is_found() {
    // L(z) = -1 / (2z): |1 + L| = |1 - exp(-j w dt) / 2|, least (1/2) at w = 0, where
    // L = -1/2 is also a crossing of -180 degrees with gm = 2; flat there to the last
    // digits over the grid's first points.
    let l = LoopTransfer::new(
        DMatrix::zeros(1, 1),
        DMatrix::from_element(1, 1, 1.0),
        DMatrix::from_element(1, 1, -0.5),
        0.0,
        Some(0.1),
    )
    .expect("valid");
    let summary = stability_margins(&l).expect("margins").summary();
    assert!(close(summary.stability_margin, 0.5, 1e-12), "{summary:?}");
    assert_eq!(summary.stability_margin_frequency, 0.0);
    assert!(close(summary.gain_margin, 2.0, 1e-12));
    assert_eq!(summary.phase_crossover_frequency, 0.0);
}
