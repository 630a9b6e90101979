//! `expm` and `c2d` against closed forms.
#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use standstill_dynamics::nalgebra::DMatrix;
use standstill_dynamics::{DynamicsError, c2d, expm};

/// Largest entry-wise difference, relative to the largest entry of `expected` (or 1).
fn rel_diff(actual: &DMatrix<f64>, expected: &DMatrix<f64>) -> f64 {
    assert_eq!(actual.shape(), expected.shape());
    let scale = expected.amax().max(1.0);
    (actual - expected).amax() / scale
}

#[test]
fn double_integrator_matches_closed_form() {
    let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
    let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
    for dt in [1e-4, 0.01, 0.37, 3.0, 250.0] {
        let (ad, bd) = c2d(&a, &b, dt).unwrap();
        let ad_exact = DMatrix::from_row_slice(2, 2, &[1.0, dt, 0.0, 1.0]);
        let bd_exact = DMatrix::from_row_slice(2, 1, &[dt * dt / 2.0, dt]);
        assert!(rel_diff(&ad, &ad_exact) < 1e-14, "dt {dt}: {ad}");
        assert!(rel_diff(&bd, &bd_exact) < 1e-14, "dt {dt}: {bd}");
    }
}

#[test]
fn diagonal_system_matches_scalar_exponentials() {
    let lambdas = [-30.0, -1.5, 0.2, 4.0, 1e-9];
    let b_entries = [1.0, -2.0, 0.5, 3.0, 1.0];
    let a = DMatrix::from_diagonal(&standstill_dynamics::nalgebra::DVector::from_row_slice(
        &lambdas,
    ));
    let b = DMatrix::from_row_slice(5, 1, &b_entries);
    for dt in [1e-3, 0.05, 0.8] {
        let (ad, bd) = c2d(&a, &b, dt).unwrap();
        for i in 0..5 {
            let l = lambdas[i];
            let e = (l * dt).exp();
            // (exp(l dt) - 1) / l, written with exp_m1 so that l ~ 0 stays accurate.
            let integral = (l * dt).exp_m1() / l;
            // Each squaring doubles the relative error of a decaying exponential
            // (exp(-24) takes 3-4 squarings), hence 1e-13 rather than 1e-15.
            let rel = ((ad[(i, i)] - e) / e).abs();
            assert!(rel < 1e-13, "ad[{i}] at dt {dt}: relative error {rel:e}");
            let bd_exact = integral * b_entries[i];
            assert!(
                ((bd[(i, 0)] - bd_exact) / bd_exact).abs() < 1e-13,
                "bd[{i}] at dt {dt}: {} vs {bd_exact}",
                bd[(i, 0)]
            );
            for j in 0..5 {
                if j != i {
                    assert_eq!(ad[(i, j)], 0.0);
                }
            }
        }
    }
}

#[test]
fn rotation_matches_cos_sin() {
    let omega = 7.0;
    let a = DMatrix::from_row_slice(2, 2, &[0.0, omega, -omega, 0.0]);
    let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
    for dt in [0.01, 0.3, 2.0, 40.0] {
        let (ad, bd) = c2d(&a, &b, dt).unwrap();
        let (s, c) = (omega * dt).sin_cos();
        let ad_exact = DMatrix::from_row_slice(2, 2, &[c, s, -s, c]);
        // int_0^dt exp(A t) dt [0; 1] = [(1 - cos) / w; sin / w].
        let bd_exact = DMatrix::from_row_slice(2, 1, &[(1.0 - c) / omega, s / omega]);
        // Squaring loses about log2(||A dt||) bits; allow for it at the longest step.
        let tol = 1e-14 * (omega * dt).max(1.0);
        assert!(rel_diff(&ad, &ad_exact) < tol, "dt {dt}: {ad}");
        assert!(rel_diff(&bd, &bd_exact) < tol, "dt {dt}: {bd}");
    }
}

/// A fixed 5-state, 1-input plant with coupling everywhere and an unstable mode.
fn test_plant() -> (DMatrix<f64>, DMatrix<f64>) {
    let a = DMatrix::from_row_slice(
        5,
        5,
        &[
            0.0, 1.0, 0.0, 0.0, 0.0, //
            22.3, 0.11, -51.7, -0.37, 2.11, //
            0.0, 0.0, 0.0, 1.0, 0.0, //
            -101.5, -0.5, -1.0, -0.06, 34.9, //
            0.0, 0.0, 0.0, -31.3, -15.1,
        ],
    );
    let b = DMatrix::from_row_slice(5, 1, &[0.0, 0.06, 0.0, 1.03, 5.7]);
    (a, b)
}

#[test]
fn two_steps_of_dt_equal_one_step_of_two_dt() {
    let (a, b) = test_plant();
    for dt in [1e-3, 0.01, 0.1] {
        let (ad, bd) = c2d(&a, &b, dt).unwrap();
        let (ad2, bd2) = c2d(&a, &b, 2.0 * dt).unwrap();
        assert!(rel_diff(&ad2, &(&ad * &ad)) < 1e-13, "Ad at dt {dt}");
        assert!(rel_diff(&bd2, &(&ad * &bd + &bd)) < 1e-13, "Bd at dt {dt}");
    }
}

#[test]
fn multi_input_blocks_are_the_single_input_results() {
    let (a, b1) = test_plant();
    let b2 = DMatrix::from_row_slice(5, 1, &[1.0, 0.0, -2.0, 0.0, 0.5]);
    let mut b = DMatrix::zeros(5, 2);
    b.set_column(0, &b1.column(0));
    b.set_column(1, &b2.column(0));
    let (ad, bd) = c2d(&a, &b, 0.01).unwrap();
    let (ad1, bd1) = c2d(&a, &b1, 0.01).unwrap();
    let (_, bd2) = c2d(&a, &b2, 0.01).unwrap();
    assert!(rel_diff(&ad, &ad1) < 1e-15);
    assert!(rel_diff(&bd.columns(0, 1).into_owned(), &bd1) < 1e-15);
    assert!(rel_diff(&bd.columns(1, 1).into_owned(), &bd2) < 1e-15);
}

#[test]
fn expm_of_nilpotent_is_its_finite_series() {
    // Strictly upper triangular 4x4: N^4 = 0, exp(N) = I + N + N^2/2 + N^3/6.
    let n = DMatrix::from_row_slice(
        4,
        4,
        &[
            0.0, 2.0, -1.0, 3.0, //
            0.0, 0.0, 4.0, 0.5, //
            0.0, 0.0, 0.0, -6.0, //
            0.0, 0.0, 0.0, 0.0,
        ],
    );
    let n2 = &n * &n;
    let n3 = &n2 * &n;
    let exact = DMatrix::identity(4, 4) + &n + &n2 / 2.0 + &n3 / 6.0;
    let e = expm(&n).unwrap();
    assert!(rel_diff(&e, &exact) < 1e-14, "{e}");
    // Scaled up so that scaling and squaring is needed: the same series holds.
    let big = &n * 40.0;
    let big2 = &big * &big;
    let big3 = &big2 * &big;
    let exact = DMatrix::identity(4, 4) + &big + &big2 / 2.0 + &big3 / 6.0;
    let e = expm(&big).unwrap();
    assert!(rel_diff(&e, &exact) < 1e-12, "{e}");
}

#[test]
fn expm_of_large_norm_matrix_matches_eigendecomposition() {
    // A = V diag(l) V^-1 with a known V: exp(A) = V diag(exp(l)) V^-1.
    let v = DMatrix::from_row_slice(3, 3, &[1.0, 1.0, 0.0, 0.0, 1.0, 1.0, 1.0, 0.0, 1.0]);
    let v_inv = v.clone().try_inverse().unwrap();
    let lambdas: [f64; 3] = [-120.0, -3.0, 1.5];
    let d = DMatrix::from_diagonal(&standstill_dynamics::nalgebra::DVector::from_row_slice(
        &lambdas,
    ));
    let a = &v * d * &v_inv;
    let exp_d = DMatrix::from_diagonal(&standstill_dynamics::nalgebra::DVector::from_iterator(
        3,
        lambdas.iter().map(|l| l.exp()),
    ));
    let exact = &v * exp_d * &v_inv;
    let e = expm(&a).unwrap();
    assert!(rel_diff(&e, &exact) < 1e-12, "{e} vs {exact}");
    // exp(A) exp(-A) = I.
    let e_neg = expm(&(-&a)).unwrap();
    let product = &e * &e_neg;
    // exp(-A) has entries ~e^120, so the product carries that much rounding.
    assert!((product - DMatrix::identity(3, 3)).amax() < 1e-12 * e_neg.amax());
}

#[test]
fn expm_of_zero_and_scalar() {
    assert_eq!(
        expm(&DMatrix::zeros(3, 3)).unwrap(),
        DMatrix::identity(3, 3)
    );
    for x in [-50.0, -1.0, 1e-20, 0.5, 9.0, 300.0] {
        let e = expm(&DMatrix::from_element(1, 1, x)).unwrap()[(0, 0)];
        assert!(
            ((e - x.exp()) / x.exp()).abs() < 1e-14 * x.abs().max(1.0),
            "{x}"
        );
    }
}

#[test]
fn errors_are_reported_not_panics() {
    let (a, b) = test_plant();
    assert!(matches!(
        expm(&DMatrix::zeros(2, 3)),
        Err(DynamicsError::Shape { .. })
    ));
    assert!(matches!(
        expm(&DMatrix::zeros(0, 0)),
        Err(DynamicsError::Shape { .. })
    ));
    let mut nan = a.clone();
    nan[(2, 3)] = f64::NAN;
    assert!(matches!(expm(&nan), Err(DynamicsError::NonFinite { .. })));
    assert!(matches!(
        c2d(&nan, &b, 0.01),
        Err(DynamicsError::NonFinite { what: "a" })
    ));
    let mut inf_b = b.clone();
    inf_b[(1, 0)] = f64::INFINITY;
    assert!(matches!(
        c2d(&a, &inf_b, 0.01),
        Err(DynamicsError::NonFinite { what: "b" })
    ));
    assert!(matches!(
        c2d(&DMatrix::zeros(5, 4), &b, 0.01),
        Err(DynamicsError::Shape { .. })
    ));
    assert!(matches!(
        c2d(&a, &DMatrix::zeros(4, 1), 0.01),
        Err(DynamicsError::Shape { .. })
    ));
    for dt in [0.0, -0.01, f64::NAN, f64::INFINITY] {
        assert!(
            matches!(
                c2d(&a, &b, dt),
                Err(DynamicsError::InvalidArgument { what: "dt", .. })
            ),
            "dt {dt}"
        );
    }
    // exp(800) overflows f64.
    assert!(matches!(
        expm(&DMatrix::from_element(1, 1, 800.0)),
        Err(DynamicsError::InvalidArgument { .. })
    ));
    assert!(matches!(
        c2d(
            &DMatrix::from_element(1, 1, 1.0),
            &DMatrix::from_element(1, 1, 1.0),
            1e3
        ),
        Err(DynamicsError::InvalidArgument { .. })
    ));
}

/// The one path from a model to its discrete plant gives the same matrices as the two
/// steps by hand, and `Ad x0 + Bd u` is one held-input step of the linearization,
/// integrated by a fine RK4 (an oracle independent of the matrix exponential).
#[test]
fn discrete_linearization_is_one_held_input_step_of_the_linear_model() {
    use standstill_dynamics::nalgebra::{SVector, Vector1, Vector5};
    use standstill_dynamics::{
        BikeParams, LateralBike, WithMotor, builtin_preset, c2d_fixed, discrete_linearization,
        linearize,
    };
    let preset = builtin_preset("small-bike-lateral").unwrap();
    let BikeParams::Lateral(p) = preset.bike else {
        panic!("lateral preset")
    };
    let model = WithMotor::new(LateralBike::new(p), preset.motor);
    let dt = 0.01;
    let (ad, bd) =
        discrete_linearization(&model, &Vector5::zeros(), &Vector1::zeros(), dt).unwrap();
    let (a, b) = linearize(&model, &Vector5::zeros(), &Vector1::zeros());
    assert_eq!(c2d_fixed(&a, &b, dt).unwrap(), (ad, bd));

    let x0 = Vector5::new(0.01, -0.2, 0.3, 1.0, 0.5);
    let u = Vector1::new(2.0);
    let f = |x: &SVector<f64, 5>| a * x + b * u;
    let mut x = x0;
    let n = 10_000;
    let h = dt / n as f64;
    for _ in 0..n {
        let k1 = f(&x);
        let k2 = f(&(x + k1 * (h / 2.0)));
        let k3 = f(&(x + k2 * (h / 2.0)));
        let k4 = f(&(x + k3 * h));
        x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
    }
    let discrete = ad * x0 + bd * u;
    let err = (discrete - x).norm() / x.norm();
    assert!(err < 1e-10, "relative error {err}");
    assert!(discrete_linearization(&model, &Vector5::zeros(), &Vector1::zeros(), 0.0).is_err());
}

/// Sizes up to 8 are computed on fixed-size matrices, larger ones on heap matrices: a
/// block-diagonal matrix of two copies of a 5 x 5 block (10 x 10, the heap path) must
/// have the exponential of the block (the stack path) in both diagonal blocks, for norms
/// that select every Pade degree and the squaring.
#[test]
fn fixed_size_and_heap_paths_agree() {
    let block = DMatrix::from_fn(5, 5, |i, j| {
        ((i * 7 + j * 3) % 11) as f64 / 11.0 - 0.4 + if i == j { -0.3 } else { 0.0 }
    });
    for scale in [1e-3, 0.05, 0.5, 1.5, 4.0, 40.0] {
        let small = &block * scale / block.norm();
        let mut big = DMatrix::<f64>::zeros(10, 10);
        big.view_mut((0, 0), (5, 5)).copy_from(&small);
        big.view_mut((5, 5), (5, 5)).copy_from(&small);
        let e_small = expm(&small).unwrap();
        let e_big = expm(&big).unwrap();
        for corner in [0, 5] {
            let diff = rel_diff(&e_big.view((corner, corner), (5, 5)).into_owned(), &e_small);
            assert!(diff < 1e-13, "scale {scale}: blocks differ by {diff:e}");
        }
        assert!(e_big.view((0, 5), (5, 5)).amax() < 1e-15 * e_small.amax());
    }
}
