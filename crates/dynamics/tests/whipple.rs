//! The Whipple benchmark bicycle against the values Meijaard, Papadopoulos, Ruina and
//! Schwab (2007) publish: the matrices of their eq. (A.1) for the benchmark (their
//! section 5), the eigenvalues of their Table 2 at 0 and 5 m/s, and the weave and
//! capsize speeds. Where a published figure could be mistyped, an independent
//! derivation backs it up: the characteristic polynomial of the second-order system
//! (its roots at rest, its Hurwitz determinant for the weave speed, its constant term
//! for the capsize speed), central finite differences of `f`, and the matrix
//! exponential for the simulation.
#![allow(clippy::unwrap_used)]

use nalgebra::{Complex, DMatrix, Matrix2, SMatrix, SVector, Vector1, Vector2, Vector4};
use standstill_dynamics::{
    DynamicsError, Model, WhippleBike, WhippleMatrices, WhippleParams, expm, linearize, rk4_step,
};

/// Published weave speed, m/s.
const WEAVE_SPEED: f64 = 4.29238253634111;
/// Published capsize speed, m/s.
const CAPSIZE_SPEED: f64 = 6.02426201538837;

fn benchmark() -> WhippleMatrices {
    WhippleParams::benchmark().matrices().unwrap()
}

/// Largest relative error of `got` against `want`, entry by entry (an entry published
/// as zero is compared absolutely).
fn relative_error(got: &Matrix2<f64>, want: &Matrix2<f64>) -> f64 {
    got.iter()
        .zip(want.iter())
        .map(|(g, w)| {
            if *w == 0.0 {
                g.abs()
            } else {
                ((g - w) / w).abs()
            }
        })
        .fold(0.0, f64::max)
}

#[test]
fn matrices_match_the_published_benchmark() {
    let mats = benchmark();
    let published = [
        (
            "M",
            mats.m,
            Matrix2::new(
                80.81722,
                2.31941332208709,
                2.31941332208709,
                0.29784188199686,
            ),
        ),
        (
            "C1",
            mats.c1,
            Matrix2::new(0.0, 33.86641391492494, -0.85035641456978, 1.68540397397560),
        ),
        (
            "K0",
            mats.k0,
            Matrix2::new(
                -80.95,
                -2.59951685249872,
                -2.59951685249872,
                -0.80329488458618,
            ),
        ),
        (
            "K2",
            mats.k2,
            Matrix2::new(0.0, 76.59734589573222, 0.0, 2.65431523794604),
        ),
    ];
    let mut worst = 0.0f64;
    for (name, got, want) in published {
        let err = relative_error(&got, &want);
        eprintln!("{name}: largest relative error {err:.3e}\n{got}");
        // The published figures have 14 decimals, i.e. about 15 significant digits
        // on the smallest entries: 1e-12 relative is what they can support.
        assert!(err < 1e-12, "{name}: relative error {err:e}");
        worst = worst.max(err);
    }
    eprintln!("largest relative matrix error: {worst:.3e}");
    // The structural zeros are exact, and M and K0 symmetric.
    assert_eq!(
        (mats.c1[(0, 0)], mats.k2[(0, 0)], mats.k2[(1, 0)]),
        (0.0, 0.0, 0.0)
    );
    assert_eq!(mats.m[(0, 1)], mats.m[(1, 0)]);
    assert_eq!(mats.k0[(0, 1)], mats.k0[(1, 0)]);
    assert_eq!(mats.g, 9.81);
}

/// Coefficients `[a0, a1, a2, a3, a4]` of `det(M s^2 + v C1 s + g K0 + v^2 K2)`,
/// expanded by hand from the 2x2 matrices (not through `A(v)`).
fn characteristic_polynomial(mats: &WhippleMatrices, v: f64) -> [f64; 5] {
    let m = mats.m;
    let b = mats.c1 * v;
    let k = mats.k0 * mats.g + mats.k2 * (v * v);
    // det of [[m11 s^2 + b11 s + k11, m12 s^2 + b12 s + k12], [m21 ..., m22 ...]].
    let cross = |p: &Matrix2<f64>, q: &Matrix2<f64>| {
        p[(0, 0)] * q[(1, 1)] + q[(0, 0)] * p[(1, 1)]
            - p[(0, 1)] * q[(1, 0)]
            - q[(0, 1)] * p[(1, 0)]
    };
    let det = |p: &Matrix2<f64>| p[(0, 0)] * p[(1, 1)] - p[(0, 1)] * p[(1, 0)];
    [
        det(&k),
        cross(&b, &k),
        cross(&m, &k) + det(&b),
        cross(&m, &b),
        det(&m),
    ]
}

fn eval_polynomial(c: &[f64; 5], s: Complex<f64>) -> Complex<f64> {
    c.iter()
        .rev()
        .fold(Complex::new(0.0, 0.0), |acc, &ci| acc * s + ci)
}

/// Plain bisection of a continuous `h` on `[lo, hi]` (the test's own, to 1e-13).
fn bisect(mut lo: f64, mut hi: f64, h: impl Fn(f64) -> f64) -> f64 {
    let h_lo = h(lo);
    assert!(h_lo * h(hi) < 0.0, "no sign change on [{lo}, {hi}]");
    while hi - lo > 1e-13 {
        let mid = 0.5 * (lo + hi);
        if h(mid) * h_lo > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

#[test]
fn weave_and_capsize_speeds_match_the_published_ones() {
    let mats = benchmark();
    let weave = mats.weave_speed(3.0, 5.0).unwrap();
    let capsize = mats.capsize_speed(5.0, 8.0).unwrap();
    eprintln!(
        "weave speed {weave:.14} m/s (published {WEAVE_SPEED}), capsize speed {capsize:.14} m/s (published {CAPSIZE_SPEED})"
    );
    assert!((weave - WEAVE_SPEED).abs() < 1e-6, "weave {weave}");
    assert!((capsize - CAPSIZE_SPEED).abs() < 1e-6, "capsize {capsize}");
    // Closer than the tolerance asked for: the published figures carry 14 decimals.
    assert!((weave - WEAVE_SPEED).abs() < 1e-10, "weave {weave}");
    assert!((capsize - CAPSIZE_SPEED).abs() < 1e-10, "capsize {capsize}");

    // Independently, from the characteristic polynomial. A pair of roots crosses the
    // imaginary axis where the Hurwitz determinant a3 a2 a1 - a4 a1^2 - a0 a3^2 of the
    // quartic vanishes ...
    let hurwitz = |v: f64| {
        let [a0, a1, a2, a3, a4] = characteristic_polynomial(&mats, v);
        a3 * a2 * a1 - a4 * a1 * a1 - a0 * a3 * a3
    };
    let weave_hurwitz = bisect(3.0, 5.0, hurwitz);
    assert!(
        (weave - weave_hurwitz).abs() < 1e-9,
        "{weave} vs {weave_hurwitz}"
    );
    // ... and a real root crosses zero where a0 = det(g K0 + v^2 K2) vanishes, which is
    // linear in v^2 because K2's first column is zero.
    let (k0, k2, g) = (mats.k0, mats.k2, mats.g);
    let v2 = g * (k0[(0, 1)] * k0[(1, 0)] - k0[(0, 0)] * k0[(1, 1)])
        / (k0[(0, 0)] * k2[(1, 1)] - k2[(0, 1)] * k0[(1, 0)]);
    let capsize_closed_form = v2.sqrt();
    assert!(
        (capsize - capsize_closed_form).abs() < 1e-9,
        "{capsize} vs {capsize_closed_form}"
    );

    // Self-stable strictly between the two, unstable just outside.
    for v in [4.4, 5.0, 5.9] {
        assert!(
            mats.eigenvalues(v).unwrap().iter().all(|l| l.re < 0.0),
            "v = {v}"
        );
    }
    for v in [4.1, 6.2] {
        assert!(mats.eigenvalues(v).unwrap()[0].re > 0.0, "v = {v}");
    }
}

#[test]
fn eigenvalues_at_rest_match_the_published_and_the_characteristic_roots() {
    let mats = benchmark();
    let ev = mats.eigenvalues(0.0).unwrap();
    // Table 2 at v = 0: two real pairs (the inverted pendulum's).
    let published = [
        5.53094371765393,
        3.13164324790656,
        -3.13164324790656,
        -5.53094371765393,
    ];
    for (l, p) in ev.iter().zip(published) {
        assert_eq!(l.im, 0.0);
        assert!((l.re - p).abs() < 1e-10, "{l} vs {p}");
    }
    // At rest, det(g K0 + s^2 M) = 0 is a quadratic in s^2.
    let (m, k) = (mats.m, mats.k0 * mats.g);
    let a = m.determinant();
    let b = m[(0, 0)] * k[(1, 1)] + k[(0, 0)] * m[(1, 1)] - 2.0 * m[(0, 1)] * k[(0, 1)];
    let c = k.determinant();
    let disc = (b * b - 4.0 * a * c).sqrt();
    let roots_s2 = [(-b + disc) / (2.0 * a), (-b - disc) / (2.0 * a)];
    let mut expected = [
        roots_s2[0].sqrt(),
        roots_s2[1].sqrt(),
        -roots_s2[1].sqrt(),
        -roots_s2[0].sqrt(),
    ];
    expected.sort_by(|x, y| y.total_cmp(x));
    for (l, e) in ev.iter().zip(expected) {
        assert!((l.re - e).abs() < 1e-11, "{l} vs {e}");
    }
}

#[test]
fn eigenvalues_at_5_m_s_match_the_published_ones() {
    let mats = benchmark();
    let ev = mats.eigenvalues(5.0).unwrap();
    eprintln!("eigenvalues at 5 m/s: {ev:?}");
    // Table 2 at v = 5: the weave pair, the capsize and the castering eigenvalues,
    // sorted by decreasing real part.
    let published = [
        Complex::new(-0.32286642900409, 0.0),
        Complex::new(-0.77534188219585, 4.46486771378823),
        Complex::new(-0.77534188219585, -4.46486771378823),
        Complex::new(-14.07838969279822, 0.0),
    ];
    for (l, p) in ev.iter().zip(published) {
        assert!((l - p).norm() < 1e-10, "{l} vs {p}");
    }
    // Each is a root of the hand-expanded characteristic polynomial (relative to the
    // size of its terms).
    let poly = characteristic_polynomial(&mats, 5.0);
    for p in published {
        let scale: f64 = poly
            .iter()
            .enumerate()
            .map(|(i, c)| c.abs() * p.norm().powi(i as i32))
            .sum();
        assert!(eval_polynomial(&poly, p).norm() / scale < 1e-12, "{p}");
    }
    let sweep = mats.eigenvalues_vs_speed(&[0.0, 5.0]).unwrap();
    assert_eq!(sweep[1], ev);
    assert_eq!(sweep[0], mats.eigenvalues(0.0).unwrap());
}

#[test]
fn linearize_gives_the_state_space_form() {
    let mats = benchmark();
    for v in [0.0, 2.0, WEAVE_SPEED, 5.0, 8.0] {
        let bike = WhippleBike::benchmark(v).unwrap();
        let (a, b) = linearize(&bike, &Vector4::zeros(), &Vector1::new(0.0));
        let (a_ss, b_ss) = mats.state_space(v).unwrap();
        assert_eq!((a, b), (a_ss, b_ss));

        // A and B rebuilt here with nalgebra's general inverse.
        let m_inv = mats.m.try_inverse().unwrap();
        let k = mats.k0 * mats.g + mats.k2 * (v * v);
        let mut a_ref = SMatrix::<f64, 4, 4>::zeros();
        a_ref[(0, 2)] = 1.0;
        a_ref[(1, 3)] = 1.0;
        a_ref.fixed_view_mut::<2, 2>(2, 0).copy_from(&(-m_inv * k));
        a_ref
            .fixed_view_mut::<2, 2>(2, 2)
            .copy_from(&(-m_inv * mats.c1 * v));
        let b_ref = m_inv * Vector2::new(0.0, 1.0);
        assert!((a - a_ref).abs().max() < 1e-12 * a_ref.abs().max());
        assert!((b.fixed_rows::<2>(2) - b_ref).abs().max() < 1e-12 * b_ref.abs().max());
        assert_eq!((b[0], b[1]), (0.0, 0.0));

        // f satisfies the second-order equations: M q'' + v C1 q' + (g K0 + v^2 K2) q
        // = [0, steer torque], at an arbitrary point.
        let x = Vector4::new(0.03, -0.02, 0.4, -0.7);
        let torque = 1.3;
        let xdot = bike.f(&x, &Vector1::new(torque));
        assert_eq!((xdot[0], xdot[1]), (x[2], x[3]));
        let q = Vector2::new(x[0], x[1]);
        let qd = Vector2::new(x[2], x[3]);
        let qdd = Vector2::new(xdot[2], xdot[3]);
        let residual = mats.m * qdd + mats.c1 * qd * v + k * q - Vector2::new(0.0, torque);
        assert!(residual.abs().max() < 1e-12, "v = {v}: {residual}");

        // And the Jacobians are those of f (central differences, exact for a linear f
        // up to rounding).
        let h = 1e-6;
        for j in 0..4 {
            let mut e = SVector::<f64, 4>::zeros();
            e[j] = h;
            let u = Vector1::new(0.0);
            let column = (bike.f(&(x + e), &u) - bike.f(&(x - e), &u)) / (2.0 * h);
            assert!((column - a.column(j)).abs().max() < 1e-7 * (1.0 + a.abs().max()));
        }
    }
}

#[test]
fn rk4_matches_the_matrix_exponential() {
    for v in [0.0, 3.0, 5.0, 7.0] {
        let bike = WhippleBike::benchmark(v).unwrap();
        let (a, b) = (bike.state_matrix(), bike.input_matrix());
        let x0 = Vector4::new(0.01, -0.02, 0.1, 0.05);
        let torque = 0.4;
        let (dt, steps) = (1e-3, 1000);
        let mut x = x0;
        for _ in 0..steps {
            x = rk4_step(&bike, &x, &Vector1::new(torque), dt);
        }
        // x(t) = e^(A t) x0 + int_0^t e^(A s) ds B u: the top-right block of the
        // exponential of [[A, B u], [0, 0]] t.
        let t = dt * steps as f64;
        let mut aug = DMatrix::<f64>::zeros(5, 5);
        for i in 0..4 {
            for j in 0..4 {
                aug[(i, j)] = a[(i, j)] * t;
            }
            aug[(i, 4)] = b[i] * torque * t;
        }
        let e = expm(&aug).unwrap();
        let exact =
            Vector4::from_fn(|i, _| (0..4).map(|j| e[(i, j)] * x0[j]).sum::<f64>() + e[(i, 4)]);
        let err = (x - exact).abs().max() / exact.abs().max();
        eprintln!("v = {v}: rk4 vs expm over {t} s, relative error {err:.2e}");
        assert!(err < 1e-9, "v = {v}: {err:e}\n{x}\n{exact}");
    }
}

#[test]
fn energy_is_conserved_at_rest_only() {
    let at_rest = WhippleBike::benchmark(0.0).unwrap();
    let x0 = Vector4::new(0.001, 0.002, 0.01, -0.03);
    let kinetic_scale = 0.5 * {
        let qd = Vector2::new(x0[2], x0[3]);
        qd.dot(&(at_rest.matrices().m * qd))
    };
    let e0 = at_rest.energy(&x0);
    let mut x = x0;
    for _ in 0..500 {
        x = rk4_step(&at_rest, &x, &Vector1::new(0.0), 1e-3);
    }
    let drift = (at_rest.energy(&x) - e0).abs() / kinetic_scale;
    assert!(drift < 1e-9, "drift {drift:e}");

    // At speed the C1 and K2 terms change it (a self-stable bicycle loses its lean
    // energy to the forward motion the linear model holds constant).
    let riding = WhippleBike::benchmark(5.0).unwrap();
    let mut x = x0;
    for _ in 0..500 {
        x = rk4_step(&riding, &x, &Vector1::new(0.0), 1e-3);
    }
    assert!((riding.energy(&x) - riding.energy(&x0)).abs() / kinetic_scale > 1e-3);
    assert_eq!(
        riding.state_names(),
        ["roll", "steer", "roll_rate", "steer_rate"]
    );
    assert_eq!(riding.input_names(), ["steer_torque"]);
    assert_eq!(
        (
            WhippleBike::ROLL,
            WhippleBike::STEER,
            WhippleBike::ROLL_RATE,
            WhippleBike::STEER_RATE
        ),
        (0, 1, 2, 3)
    );
    assert_eq!(riding.speed(), 5.0);
    assert_eq!(*riding.params(), WhippleParams::benchmark());
}

fn field_of(err: DynamicsError) -> String {
    match err {
        DynamicsError::Preset { origin, field, .. } => {
            assert_eq!(origin, "WhippleParams");
            field
        }
        other => panic!("expected a parameter error, got {other}"),
    }
}

#[test]
fn bad_parameters_name_the_field() {
    type Setter = fn(&mut WhippleParams, f64);
    let fields: [(&str, Setter); 26] = [
        ("w", |p, x| p.w = x),
        ("c", |p, x| p.c = x),
        ("lambda", |p, x| p.lambda = x),
        ("g", |p, x| p.g = x),
        ("r_r", |p, x| p.r_r = x),
        ("m_r", |p, x| p.m_r = x),
        ("i_rxx", |p, x| p.i_rxx = x),
        ("i_ryy", |p, x| p.i_ryy = x),
        ("x_b", |p, x| p.x_b = x),
        ("z_b", |p, x| p.z_b = x),
        ("m_b", |p, x| p.m_b = x),
        ("i_bxx", |p, x| p.i_bxx = x),
        ("i_byy", |p, x| p.i_byy = x),
        ("i_bzz", |p, x| p.i_bzz = x),
        ("i_bxz", |p, x| p.i_bxz = x),
        ("x_h", |p, x| p.x_h = x),
        ("z_h", |p, x| p.z_h = x),
        ("m_h", |p, x| p.m_h = x),
        ("i_hxx", |p, x| p.i_hxx = x),
        ("i_hyy", |p, x| p.i_hyy = x),
        ("i_hzz", |p, x| p.i_hzz = x),
        ("i_hxz", |p, x| p.i_hxz = x),
        ("r_f", |p, x| p.r_f = x),
        ("m_f", |p, x| p.m_f = x),
        ("i_fxx", |p, x| p.i_fxx = x),
        ("i_fyy", |p, x| p.i_fyy = x),
    ];
    for (name, set) in fields {
        for bad in [f64::NAN, f64::INFINITY] {
            let mut p = WhippleParams::benchmark();
            set(&mut p, bad);
            assert_eq!(field_of(p.matrices().unwrap_err()), name);
            assert_eq!(field_of(WhippleBike::new(p, 5.0).unwrap_err()), name);
        }
    }
    // Non-positive lengths, masses, inertias and gravity.
    for (name, set) in fields
        .iter()
        .filter(|(n, _)| !["c", "lambda", "x_b", "z_b", "x_h", "z_h", "i_bxz", "i_hxz"].contains(n))
    {
        for bad in [0.0, -1.0] {
            let mut p = WhippleParams::benchmark();
            set(&mut p, bad);
            let err = p.validate().unwrap_err();
            assert!(err.to_string().contains("must be > 0"), "{err}");
            assert_eq!(field_of(err), *name);
        }
    }
    let mut p = WhippleParams::benchmark();
    p.m_b = -1.0;
    assert_eq!(
        p.validate().unwrap_err().to_string(),
        "WhippleParams: field `m_b`: must be > 0, got -1"
    );
    // A horizontal steer axis, and inertias no rigid body has.
    let mut p = WhippleParams::benchmark();
    p.lambda = std::f64::consts::FRAC_PI_2;
    assert_eq!(field_of(p.validate().unwrap_err()), "lambda");
    let mut p = WhippleParams::benchmark();
    p.i_bxz = 6.0; // 6^2 > 9.2 * 2.8
    assert_eq!(field_of(p.validate().unwrap_err()), "i_bxz");
    let mut p = WhippleParams::benchmark();
    p.i_hxz = -0.03;
    assert_eq!(field_of(p.validate().unwrap_err()), "i_hxz");
    // Values that may be zero or negative are accepted: negative trail, backward tilt.
    let mut p = WhippleParams::benchmark();
    p.c = -0.02;
    p.lambda = -0.1;
    assert!(p.matrices().is_ok());

    // A non-finite speed.
    assert!(matches!(
        WhippleBike::benchmark(f64::NAN),
        Err(DynamicsError::NonFinite { what: "v" })
    ));
    assert!(matches!(
        benchmark().eigenvalues(f64::INFINITY),
        Err(DynamicsError::NonFinite { what: "v" })
    ));
    // A mass matrix that is not positive definite.
    let mut mats = benchmark();
    mats.m[(1, 1)] = -1.0;
    assert!(matches!(
        mats.state_space(1.0),
        Err(DynamicsError::InvalidArgument { .. })
    ));
}

#[test]
fn bad_brackets_are_errors() {
    let mats = benchmark();
    let invalid = |r: Result<f64, DynamicsError>| {
        matches!(
            r,
            Err(DynamicsError::InvalidArgument {
                what: "bracket",
                ..
            })
        )
    };
    // Reversed, empty, non-finite.
    assert!(invalid(mats.weave_speed(5.0, 3.0)));
    assert!(invalid(mats.weave_speed(4.0, 4.0)));
    assert!(invalid(mats.capsize_speed(f64::NAN, 8.0)));
    // No sign change.
    assert!(invalid(mats.weave_speed(4.5, 5.5)));
    assert!(invalid(mats.capsize_speed(6.5, 9.0)));
    // No weave pair at rest (all four eigenvalues real).
    assert!(invalid(mats.weave_speed(0.0, 5.0)));
    assert_eq!(mats.weave_real_part(0.0).unwrap(), None);
    // The weave's two real eigenvalues merge into the oscillatory pair between 0.6 and
    // 0.8 m/s (the paper's v_d, about 0.68 m/s).
    assert_eq!(mats.weave_real_part(0.6).unwrap(), None);
    assert!(mats.weave_real_part(0.8).unwrap().is_some());
}
