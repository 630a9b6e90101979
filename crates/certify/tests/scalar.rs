//! The scalar plant `x+ = a x + b u`, `|u| <= u_max`, `a > 1`: no input can hold a state
//! with `|x| >= u_max |b| / (a - 1)` (the null-controllable interval), and a gain with
//! `|a - b k| < 1` recovers every state inside it (outside the linear region the input
//! is `-u_max sign(x)`, and `|a x - u_max |b|| < |x|` there). So the region of attraction
//! is that interval in closed form, and the certified `alpha` must approach it from
//! below. The linear-region ellipsoid (`H = K`) is `|x| <= u_max / |k|`, also closed form.
//!
//! With the strictness margin `m` the certificate asks `(a - b h)^2 <= 1 - m` of the
//! auxiliary gain `h = u_max / alpha` (sign of `b`), so its largest `alpha` is exactly
//! `u_max |b| / (a - sqrt(1 - m))`, just below the interval.

use nalgebra::{DMatrix, DVector};
use standstill_certify::{
    Auxiliary, CertifyOptions, certified_ellipsoid, certified_ellipsoid_with,
    region_maximizing_gain,
};

fn scalar(v: f64) -> DMatrix<f64> {
    DMatrix::from_element(1, 1, v)
}

/// The cases: (a, b, u_max), with a gain placing the closed loop at 0.3.
const CASES: [(f64, f64, f64); 5] = [
    (1.1, 1.0, 1.0),
    (1.05, 0.5, 2.0),
    (1.5, 2.0, 1.0),
    (1.2, -1.0, 3.0),
    (2.0, 1.0, 0.5),
];

#[test]
fn alpha_approaches_the_null_controllable_interval_from_below() {
    let d = DVector::from_element(1, 1.0);
    for (a, b, u_max) in CASES {
        let roa = u_max * b.abs() / (a - 1.0);
        let k = (a - 0.3) / b;
        let e =
            certified_ellipsoid(&scalar(a), &scalar(b), &scalar(k), u_max, &d).expect("certified");
        assert!(e.alpha < roa, "a {a}: alpha {} not below {roa}", e.alpha);
        let margin = CertifyOptions::default().margin;
        let with_margin = u_max * b.abs() / (a - (1.0 - margin).sqrt());
        assert!(
            (e.alpha - with_margin).abs() <= 1e-4 * with_margin,
            "a {a}: alpha {} vs the margin's closed form {with_margin}",
            e.alpha
        );
        assert!(
            e.alpha > roa * (1.0 - 2e-3),
            "a {a}: alpha {} far below {roa}",
            e.alpha
        );
        assert!((e.alpha - e.solver_alpha).abs() <= 1e-5 * roa);
        assert!(e.decrease_factor < 1.0);

        // The saturated loop itself, iterated: from just inside alpha it converges,
        // from just outside the interval it does not.
        let run = |x0: f64| {
            let mut x = x0;
            for _ in 0..20_000 {
                x = a * x + b * (-k * x).clamp(-u_max, u_max);
            }
            x.abs()
        };
        assert!(run(0.999 * e.alpha) < 1e-6);
        assert!(run(-0.999 * e.alpha) < 1e-6);
        assert!(run(1.001 * roa) > roa);
    }
}

#[test]
fn linear_region_is_the_closed_form_and_the_free_auxiliary_gain_is_larger() {
    let d = DVector::from_element(1, 1.0);
    let tied = CertifyOptions {
        auxiliary: Auxiliary::Gain,
        ..CertifyOptions::default()
    };
    for (a, b, u_max) in CASES {
        let k = (a - 0.3) / b;
        let linear = certified_ellipsoid_with(&scalar(a), &scalar(b), &scalar(k), u_max, &d, &tied)
            .expect("certified");
        let closed_form = u_max / k.abs();
        assert!(
            (linear.alpha - closed_form).abs() <= 1e-5 * closed_form,
            "a {a}: linear-region alpha {} vs u_max / |k| = {closed_form}",
            linear.alpha
        );
        assert!((linear.auxiliary_gain[(0, 0)] - k).abs() <= 1e-6 * k.abs());
        let free =
            certified_ellipsoid(&scalar(a), &scalar(b), &scalar(k), u_max, &d).expect("certified");
        assert!(
            free.alpha >= linear.alpha,
            "free {} < tied {}",
            free.alpha,
            linear.alpha
        );
    }
}

#[test]
fn region_maximizing_gain_reaches_the_interval_too() {
    let d = DVector::from_element(1, 1.0);
    for (a, b, u_max) in CASES {
        let roa = u_max * b.abs() / (a - 1.0);
        let e = region_maximizing_gain(&scalar(a), &scalar(b), u_max, &d).expect("certified");
        assert!(
            e.alpha < roa && e.alpha > roa * (1.0 - 1e-3),
            "alpha {} vs {roa}",
            e.alpha
        );
        // Its gain, certified on its own, gives the same region.
        let again = certified_ellipsoid(&scalar(a), &scalar(b), &e.gain, u_max, &d)
            .expect("its gain certifies");
        assert!(again.alpha >= e.alpha * (1.0 - 1e-4));
    }
}
