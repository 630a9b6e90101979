//! The null-controllable strip, checked by its defining property rather than its
//! formula: from inside, the input at the limit brings the unstable mode back; from
//! outside, nothing admissible does. On the paper's bicycles that is checked on the
//! nonlinear model with the bang-bang input at the edge.

use nalgebra::{DMatrix, DVector, SVector, Vector1};
use standstill_control::ControlError;
use standstill_control::bounds::{
    NullControllableStrip, null_controllable_plane, null_controllable_strip,
    null_controllable_strip_discrete,
};
use standstill_dynamics::{
    BikeParams, LateralBike, Model, VerticalBike, WithMotor, builtin_preset, c2d, linearize,
    rk4_step, state,
};

/// The strip of a preset's motor model (voltage in, back-EMF included) at upright.
fn preset_strip(name: &str) -> (Box<dyn Model<5, 1>>, NullControllableStrip, f64) {
    let preset = builtin_preset(name).expect("preset");
    let model: Box<dyn Model<5, 1>> = match preset.bike {
        BikeParams::Lateral(p) => Box::new(WithMotor::new(LateralBike::new(p), preset.motor)),
        BikeParams::Vertical(p) => Box::new(WithMotor::new(VerticalBike::new(p), preset.motor)),
    };
    let (a, b) = linearize(model.as_ref(), &SVector::zeros(), &Vector1::zeros());
    let a = DMatrix::from_fn(5, 5, |i, j| a[(i, j)]);
    let b = DMatrix::from_fn(5, 1, |i, _| b[(i, 0)]);
    let limit = preset.motor.voltage_limit_v;
    let strip = null_controllable_strip(&a, &b, limit).expect("one real unstable mode");
    (model, strip, limit)
}

/// The nonlinear bicycle from `x0` under the strip's bang-bang input, RK4 at 1 ms for up
/// to `horizon_s`: `Some(t)` when the unstable coordinate first reaches zero (brought
/// back) before the roll reaches 45 deg, `None` when the bicycle falls or time runs out.
fn bang_bang_returns(
    model: &dyn Model<5, 1>,
    strip: &NullControllableStrip,
    x0: SVector<f64, 5>,
    horizon_s: f64,
) -> Option<f64> {
    let h = 1e-3;
    let mut x = x0;
    let sign0 = strip
        .unstable_coordinate(&DVector::from_column_slice(x.as_slice()))
        .signum();
    for k in 0..(horizon_s / h) as usize {
        let xd = DVector::from_column_slice(x.as_slice());
        if strip.unstable_coordinate(&xd).signum() != sign0 {
            return Some(k as f64 * h);
        }
        if x[state::ROLL].abs() >= 45f64.to_radians() || !x.iter().all(|v| v.is_finite()) {
            return None;
        }
        let u = Vector1::new(strip.bang_bang_input(&xd));
        x = rk4_step(model, &x, &u, h);
    }
    None
}

#[test]
fn a_scalar_plant_has_the_closed_form_strip_and_its_edge_is_sharp() {
    // x' = 2 x + 3 u, |u| <= 4: the edge is where 2 x = 3 * 4, x = 6.
    let a = DMatrix::from_element(1, 1, 2.0);
    let b = DMatrix::from_element(1, 1, -3.0);
    let strip = null_controllable_strip(&a, &b, 4.0).expect("strip");
    assert!(
        (strip.half_width - 6.0).abs() < 1e-12,
        "{}",
        strip.half_width
    );
    assert!((strip.extent_along_axis(0) - 6.0).abs() < 1e-12);
    // The bang-bang input opposes x, so x' = 2 x - 12 sign(x): towards zero just inside
    // the edge, away from it just outside, on either side.
    for (x0, back) in [(5.99, true), (6.01, false), (-5.99, true), (-6.01, false)] {
        let x = DVector::from_element(1, x0);
        let u = strip.bang_bang_input(&x);
        assert_eq!(u.abs(), 4.0);
        let x_dot = 2.0 * x0 - 3.0 * u;
        assert_eq!(x_dot * x0 < 0.0, back, "x0 {x0}: x' = {x_dot}");
        assert_eq!(strip.contains(&x), back);
    }
}

#[test]
fn the_strip_is_sharp_on_a_two_state_linear_plant() {
    // An inverted pendulum with a stable actuator lag: one real unstable mode, and the
    // edge checked by simulating the linear plant under the bang-bang input.
    let a = DMatrix::from_row_slice(3, 3, &[0.0, 1.0, 0.0, 9.0, 0.0, 1.0, 0.0, 0.0, -20.0]);
    let b = DMatrix::from_row_slice(3, 1, &[0.0, 0.0, 20.0]);
    let strip = null_controllable_strip(&a, &b, 1.0).expect("strip");
    assert!((strip.unstable_eigenvalue - 3.0).abs() < 1e-9);
    let run = |scale: f64| {
        let mut x = DVector::from_column_slice(&[0.0, scale * strip.extent_along_axis(1), 0.0]);
        let z0 = strip.unstable_coordinate(&x).signum();
        let h = 1e-4;
        for _ in 0..200_000 {
            if strip.unstable_coordinate(&x).signum() != z0 {
                return true;
            }
            let u = strip.bang_bang_input(&x);
            // RK4 on the linear plant with u held.
            let f = |x: &DVector<f64>| &a * x + &b * u;
            let k1 = f(&x);
            let k2 = f(&(&x + &k1 * (h / 2.0)));
            let k3 = f(&(&x + &k2 * (h / 2.0)));
            let k4 = f(&(&x + &k3 * h));
            x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
        }
        false
    };
    assert!(
        run(0.99),
        "inside the strip the full input brings the mode back"
    );
    assert!(!run(1.01), "outside it does not");
}

#[test]
fn the_sampled_strip_is_the_continuous_one_and_its_edge_is_sharp() {
    let (_, continuous, limit) = preset_strip("small-bike-lateral");
    let preset = builtin_preset("small-bike-lateral").expect("preset");
    let model = WithMotor::new(
        match preset.bike {
            BikeParams::Lateral(p) => LateralBike::new(p),
            BikeParams::Vertical(_) => unreachable!("a lateral preset"),
        },
        preset.motor,
    );
    let (a, b) = linearize(&model, &SVector::zeros(), &Vector1::zeros());
    let a = DMatrix::from_fn(5, 5, |i, j| a[(i, j)]);
    let b = DMatrix::from_fn(5, 1, |i, _| b[(i, 0)]);
    for dt in [0.02, 0.01, 0.001, 1e-4] {
        let (ad, bd) = c2d(&a, &b, dt).expect("c2d");
        let sampled = null_controllable_strip_discrete(&ad, &bd, limit).expect("sampled");
        // w' b_d = (e^(lambda dt) - 1) / lambda w' b, so the held input loses nothing:
        // the sampled strip is the continuous one at every period (the full input is
        // constant on the strip's edge anyway). c2d's Pade exponential is independent
        // of that algebra.
        let along = sampled.extent_along_axis(state::ROLL_RATE);
        let exact = continuous.extent_along_axis(state::ROLL_RATE);
        assert!(
            (along / exact - 1.0).abs() < 1e-9,
            "dt {dt}: {along} vs {exact}"
        );
        let mu = (continuous.unstable_eigenvalue * dt).exp();
        assert!((sampled.unstable_eigenvalue / mu - 1.0).abs() < 1e-12);
        // The sampled recursion's edge is sharp too: z+ = mu z - |w'b_d| u_max from the
        // edge times (1 -+ 1e-3), for 3 s (from 0.999 of the edge the mode returns
        // after ln(1000) / lambda = 1.2 s).
        for (scale, back) in [(0.999, true), (1.001, false)] {
            let mut z = scale * sampled.half_width;
            let returned = (0..(3.0 / dt) as usize).any(|_| {
                z = sampled.unstable_eigenvalue * z - sampled.input_gain * limit;
                z <= 0.0
            });
            assert_eq!(returned, back, "dt {dt}, scale {scale}");
        }
    }
}

/// The nonlinear edge of the bang-bang input along `axis`, as a multiple of the strip's
/// linear edge: bisection between a scale brought back and one not, to 1e-3.
fn nonlinear_edge_scale(
    model: &dyn Model<5, 1>,
    strip: &NullControllableStrip,
    axis: usize,
) -> f64 {
    let extent = strip.extent_along_axis(axis);
    let back = |scale: f64| {
        let mut x0 = SVector::<f64, 5>::zeros();
        x0[axis] = scale * extent;
        bang_bang_returns(model, strip, x0, 20.0).is_some()
    };
    let (mut lo, mut hi) = (0.95, 2.0);
    assert!(
        back(lo),
        "axis {axis}: 0.95 of the linear edge is not brought back"
    );
    assert!(
        !back(hi),
        "axis {axis}: twice the linear edge is brought back"
    );
    while hi - lo > 1e-3 {
        let mid = 0.5 * (lo + hi);
        if back(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

#[test]
fn on_the_paper_bicycles_the_nonlinear_bang_bang_edge_is_near_the_strip() {
    // The strip is the linearization's; on the nonlinear model the same bang-bang input
    // brings the bicycle back from 0.95 of it and not from twice it along both axes, and
    // the edge between is printed (the figures of BENCHMARKS.md).
    for name in ["small-bike-lateral", "large-bike-lateral"] {
        let (model, strip, limit) = preset_strip(name);
        let rate = strip.extent_along_axis(state::ROLL_RATE);
        let roll = strip.extent_along_axis(state::ROLL);
        let rate_scale = nonlinear_edge_scale(model.as_ref(), &strip, state::ROLL_RATE);
        let roll_scale = nonlinear_edge_scale(model.as_ref(), &strip, state::ROLL);
        eprintln!(
            "{name}: lambda {:.4} 1/s, limit {limit} V; linear edge {:.2} deg/s, {:.2} deg; nonlinear bang-bang edge {:.2} deg/s ({rate_scale:.3}x), {:.2} deg ({roll_scale:.3}x)",
            strip.unstable_eigenvalue,
            rate.to_degrees(),
            roll.to_degrees(),
            (rate_scale * rate).to_degrees(),
            (roll_scale * roll).to_degrees(),
        );
    }
}

#[test]
fn plants_outside_the_strip_s_case_are_refused_with_the_reason() {
    let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
    // Two unstable modes.
    let two = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 2.0]);
    let err = null_controllable_strip(&two, &b, 1.0).expect_err("two modes");
    assert!(
        matches!(err, ControlError::InvalidArgument { what: "a", .. }),
        "{err}"
    );
    assert!(err.to_string().contains("found 2"), "{err}");
    // A stable plant: nothing to bound.
    let stable = DMatrix::from_row_slice(2, 2, &[-1.0, 0.0, 0.0, -2.0]);
    assert!(null_controllable_strip(&stable, &b, 1.0).is_err());
    // An input that misses the unstable mode.
    let missed = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -2.0]);
    let err = null_controllable_strip(&missed, &b, 1.0).expect_err("unreachable");
    assert!(
        matches!(err, ControlError::InvalidArgument { what: "b", .. }),
        "{err}"
    );
    // Bad limits and shapes.
    let one = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -2.0]);
    let b_ok = DMatrix::from_row_slice(2, 1, &[1.0, 1.0]);
    for limit in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let err = null_controllable_strip(&one, &b_ok, limit).expect_err("bad limit");
        assert!(
            matches!(err, ControlError::InvalidArgument { what: "u_max", .. }),
            "{err}"
        );
    }
    let wide = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 1.0]);
    assert!(matches!(
        null_controllable_strip(&one, &wide, 1.0),
        Err(ControlError::Shape { .. })
    ));
}

#[test]
fn two_decoupled_unstable_modes_have_the_closed_form_extent() {
    // x' = diag(3, 1) x + [1, 1] u, |u| <= 1. On the x_1 axis the edge point has
    // z_2 = 0: 1 - 2 e^(-tau) = 0, tau = ln 2, so x_1 = (1 - 2 e^(-3 ln 2)) / 3 =
    // (1 - 1/4) / 3 = 1/4 (by symmetry of the region, either sign).
    let a = DMatrix::from_row_slice(2, 2, &[3.0, 0.0, 0.0, 1.0]);
    let b = DMatrix::from_row_slice(2, 1, &[1.0, 1.0]);
    let plane = null_controllable_plane(&a, &b, 1.0).expect("plane");
    assert_eq!(plane.unstable_eigenvalues, [3.0, 1.0]);
    let along = plane.extent_along_axis(0);
    assert!((along - 0.25).abs() < 1e-9, "{along}");
    // On the x_2 axis: z_1 = 0 at e^(-3 tau) = 1/2, x_2 = 1 - 2^(1 - 1/3).
    let along = plane.extent_along_axis(1);
    let expected = (1.0 - 2f64.powf(1.0 - 1.0 / 3.0)).abs();
    assert!((along - expected).abs() < 1e-9, "{along} vs {expected}");
}

/// The edge point collinear with `v` in the modes' plane, found on the edge curve and
/// its mirror image by a scan and bisection in `tau`: the independent check of
/// [`NullControllablePlane::extent_along`]'s support-function minimum.
fn edge_extent(plane: &standstill_control::bounds::NullControllablePlane, v: [f64; 2]) -> f64 {
    let cross = |tau: f64, sign: f64| {
        let z = plane.edge_point(0, tau).expect("one input");
        sign * (v[0] * z[1] - v[1] * z[0])
    };
    let along = |tau: f64, sign: f64| {
        let z = plane.edge_point(0, tau).expect("one input");
        sign * (v[0] * z[0] + v[1] * z[1]) / (v[0] * v[0] + v[1] * v[1])
    };
    let mut best = f64::INFINITY;
    for sign in [1.0, -1.0] {
        let taus: Vec<f64> = (0..4000).map(|k| 1e-4 * 1.005f64.powi(k)).collect();
        for pair in taus.windows(2) {
            let (mut lo, mut hi) = (pair[0], pair[1]);
            if cross(lo, sign).signum() == cross(hi, sign).signum() {
                continue;
            }
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if cross(mid, sign).signum() == cross(lo, sign).signum() {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            let s = along(0.5 * (lo + hi), sign);
            if s > 0.0 {
                best = best.min(s);
            }
        }
    }
    best
}

#[test]
fn the_vertical_pendulum_bicycle_has_a_bounded_region_its_edge_confirms() {
    let preset = builtin_preset("small-bike-vertical").expect("preset");
    let BikeParams::Vertical(p) = preset.bike else {
        panic!("a vertical preset")
    };
    let model = WithMotor::new(VerticalBike::new(p), preset.motor);
    let (a, b) = linearize(&model, &SVector::zeros(), &Vector1::zeros());
    let a = DMatrix::from_fn(5, 5, |i, j| a[(i, j)]);
    let b = DMatrix::from_fn(5, 1, |i, _| b[(i, 0)]);
    let limit = preset.motor.voltage_limit_v;
    // The strip refuses it (two unstable modes), the plane takes it.
    assert!(null_controllable_strip(&a, &b, limit).is_err());
    let plane = null_controllable_plane(&a, &b, limit).expect("plane");
    for axis in [state::ROLL_RATE, state::ROLL] {
        let mut e = DVector::zeros(5);
        e[axis] = 1.0;
        let extent = plane.extent_along_axis(axis);
        let v = plane.coordinates(&e);
        let on_edge = edge_extent(&plane, v);
        assert!(
            (extent / on_edge - 1.0).abs() < 1e-6,
            "axis {axis}: support function {extent}, edge {on_edge}"
        );
    }
    let (_, lateral, _) = preset_strip("small-bike-lateral");
    eprintln!(
        "small-bike-vertical: lambda {:?} 1/s, limit {limit} V; region along roll rate {:.2} deg/s, along roll {:.2} deg (small-bike-lateral: {:.2} deg/s, {:.2} deg)",
        plane.unstable_eigenvalues,
        plane.extent_along_axis(state::ROLL_RATE).to_degrees(),
        plane.extent_along_axis(state::ROLL).to_degrees(),
        lateral.extent_along_axis(state::ROLL_RATE).to_degrees(),
        lateral.extent_along_axis(state::ROLL).to_degrees(),
    );
    // A plant with one unstable mode has no plane.
    let one = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -2.0]);
    let b2 = DMatrix::from_row_slice(2, 1, &[1.0, 1.0]);
    assert!(null_controllable_plane(&one, &b2, 1.0).is_err());
    let equal = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 1.0]);
    assert!(null_controllable_plane(&equal, &b2, 1.0).is_err());
}

#[test]
fn several_inputs_add_their_regions() {
    // x' = diag(3, 1) x, |u_j| <= 1. With one input per mode the region is the box
    // |x_1| < 1/3, |x_2| < 1 (each mode its own strip): along x_1, 1/3; along (1, 1),
    // where the box's corner is not reached, 1/3 as well; along (1/3, 1), the corner,
    // exactly 1.
    let a = DMatrix::from_row_slice(2, 2, &[3.0, 0.0, 0.0, 1.0]);
    let decoupled = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 1.0]);
    let plane = null_controllable_plane(&a, &decoupled, 1.0).expect("plane");
    assert_eq!(plane.input_gains.len(), 2);
    assert!((plane.extent_along_axis(0) - 1.0 / 3.0).abs() < 1e-9);
    assert!((plane.extent_along_axis(1) - 1.0).abs() < 1e-9);
    let diagonal = DVector::from_vec(vec![1.0, 1.0]);
    assert!((plane.extent_along(&diagonal) - 1.0 / 3.0).abs() < 1e-9);
    let corner = DVector::from_vec(vec![1.0 / 3.0, 1.0]);
    assert!((plane.extent_along(&corner) - 1.0).abs() < 1e-6);
    // The same input twice is one input of twice the limit: twice every extent
    // (the support function is positively homogeneous in the limit).
    let once = DMatrix::from_row_slice(2, 1, &[1.0, 1.0]);
    let twice = DMatrix::from_row_slice(2, 2, &[1.0, 1.0, 1.0, 1.0]);
    let one = null_controllable_plane(&a, &once, 1.0).expect("plane");
    let two = null_controllable_plane(&a, &twice, 1.0).expect("plane");
    for axis in [0, 1] {
        let ratio = two.extent_along_axis(axis) / one.extent_along_axis(axis);
        assert!((ratio - 2.0).abs() < 1e-9, "axis {axis}: {ratio}");
    }
    assert!(two.edge_point(1, 1.0).is_some() && two.edge_point(2, 1.0).is_none());
    // A column of the wrong height is refused, naming b.
    let short = DMatrix::from_row_slice(1, 2, &[1.0, 1.0]);
    assert!(matches!(
        null_controllable_plane(&a, &short, 1.0),
        Err(ControlError::Shape { what }) if what.contains("b is 1x2")
    ));
}
