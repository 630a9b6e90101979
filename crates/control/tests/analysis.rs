//! Eigenvalues, stability, controllability and stabilizability on textbook examples.
#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use nalgebra::DMatrix;
use standstill_control::analysis::{
    TimeDomain, eigenvalues, is_controllable, is_stabilizable, is_stable, spectral_radius,
};
use standstill_control::{Complex64, ControlError};

/// Whether every expected eigenvalue is matched by a distinct computed one within `tol`
/// (relative to max(|lambda|, 1)).
fn same_spectrum(computed: &[Complex64], expected: &[Complex64], tol: f64) -> bool {
    if computed.len() != expected.len() {
        return false;
    }
    let mut used = vec![false; computed.len()];
    for e in expected {
        let best = computed
            .iter()
            .enumerate()
            .filter(|(i, _)| !used[*i])
            .min_by(|(_, a), (_, b)| (*a - e).norm().total_cmp(&(*b - e).norm()));
        match best {
            Some((i, c)) if (c - e).norm() <= tol * e.norm().max(1.0) => used[i] = true,
            _ => return false,
        }
    }
    true
}

#[test]
fn eigenvalues_of_a_similarity_transformed_known_spectrum() {
    // T diag-block(l1, l2, [[a, w], [-w, a]]) T^-1 has eigenvalues l1, l2, a +- i w.
    let d = DMatrix::from_row_slice(
        4,
        4,
        &[
            -3.0, 0.0, 0.0, 0.0, //
            0.0, 0.5, 0.0, 0.0, //
            0.0, 0.0, -0.2, 4.0, //
            0.0, 0.0, -4.0, -0.2,
        ],
    );
    let t = DMatrix::from_row_slice(
        4,
        4,
        &[
            1.0, 2.0, 0.0, 1.0, //
            0.0, 1.0, 3.0, 0.0, //
            1.0, 0.0, 1.0, 2.0, //
            0.5, 1.0, 0.0, 1.0,
        ],
    );
    let a = &t * d * t.clone().try_inverse().unwrap();
    let eig = eigenvalues(&a).unwrap();
    let expected = [
        Complex64::new(-3.0, 0.0),
        Complex64::new(0.5, 0.0),
        Complex64::new(-0.2, 4.0),
        Complex64::new(-0.2, -4.0),
    ];
    assert!(same_spectrum(&eig, &expected, 1e-12), "{eig:?}");
    assert!((spectral_radius(&a).unwrap() - (0.04f64 + 16.0).sqrt()).abs() < 1e-12);
    assert!(!is_stable(&a, TimeDomain::Continuous).unwrap());
    assert!(!is_stable(&a, TimeDomain::Discrete).unwrap());
}

#[test]
fn stability_in_each_domain() {
    // Upper triangular: the eigenvalues are the diagonal.
    let tri = |d: [f64; 3]| {
        DMatrix::from_row_slice(3, 3, &[d[0], 5.0, -2.0, 0.0, d[1], 7.0, 0.0, 0.0, d[2]])
    };
    assert!(is_stable(&tri([-1.0, -0.1, -20.0]), TimeDomain::Continuous).unwrap());
    assert!(!is_stable(&tri([-1.0, 0.0, -20.0]), TimeDomain::Continuous).unwrap());
    assert!(is_stable(&tri([0.9, -0.99, 0.0]), TimeDomain::Discrete).unwrap());
    assert!(!is_stable(&tri([0.9, -1.0, 0.0]), TimeDomain::Discrete).unwrap());
    assert!(!is_stable(&tri([0.9, 1.01, 0.0]), TimeDomain::Discrete).unwrap());
    assert_eq!(spectral_radius(&tri([0.9, -1.5, 0.3])).unwrap(), 1.5);
}

#[test]
fn eigenvalues_of_matrices_that_stall_an_uncapped_schur_iteration() {
    // The companion matrix of x^11 - c (nalgebra issue 611): a cyclic shift whose
    // eigenvalues all have modulus c^(1/11). Its eigenvalues are c^(1/11) e^(2 pi i k/11).
    let c = 1.774_809_211_101_797_7;
    let mut cyclic = DMatrix::<f64>::zeros(11, 11);
    cyclic[(0, 10)] = c;
    for i in 1..11 {
        cyclic[(i, i - 1)] = 1.0;
    }
    let radius: f64 = c.powf(1.0 / 11.0);
    let expected: Vec<Complex64> = (0..11)
        .map(|k| Complex64::from_polar(radius, 2.0 * std::f64::consts::PI * k as f64 / 11.0))
        .collect();
    // The retry on an orthogonally similar matrix gets past the stall.
    let eig = eigenvalues(&cyclic).unwrap();
    assert!(same_spectrum(&eig, &expected, 1e-10), "{eig:?}");
    // The Golub-Welsch matrix of the 4-point Gauss-Legendre rule (nalgebra issue 1528):
    // symmetric tridiagonal, zero diagonal; the eigenvalues are the Gauss nodes.
    let beta = |k: f64| k / (4.0 * k * k - 1.0).sqrt();
    let mut jacobi = DMatrix::<f64>::zeros(4, 4);
    for k in 1..4 {
        jacobi[(k, k - 1)] = beta(k as f64);
        jacobi[(k - 1, k)] = beta(k as f64);
    }
    let inner = (3.0 / 7.0 - 2.0 / 7.0 * (6.0f64 / 5.0).sqrt()).sqrt();
    let outer = (3.0 / 7.0 + 2.0 / 7.0 * (6.0f64 / 5.0).sqrt()).sqrt();
    let nodes: Vec<Complex64> = [-outer, -inner, inner, outer]
        .iter()
        .map(|&x| Complex64::new(x, 0.0))
        .collect();
    let eig = eigenvalues(&jacobi).unwrap();
    assert!(same_spectrum(&eig, &nodes, 1e-12), "{eig:?}");
}

#[test]
fn eigenvalues_with_a_huge_dynamic_range() {
    let a = DMatrix::from_row_slice(3, 3, &[1e-8, 1e6, 0.0, 0.0, 1.0, 1e7, 0.0, 1e-9, 1e8]);
    let eig = eigenvalues(&a).unwrap();
    // Trace and determinant are the sum and product of the eigenvalues.
    let trace: Complex64 = eig.iter().sum();
    assert!((trace.re - a.trace()).abs() < 1e-6 * a.trace().abs());
    assert!(trace.im.abs() < 1e-6);
}

#[test]
fn controllability_of_textbook_pairs() {
    // A chain of integrators driven at its end: controllable.
    let chain = DMatrix::from_row_slice(3, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
    let end = DMatrix::from_row_slice(3, 1, &[0.0, 0.0, 1.0]);
    let start = DMatrix::from_row_slice(3, 1, &[1.0, 0.0, 0.0]);
    assert!(is_controllable(&chain, &end).unwrap());
    assert!(!is_controllable(&chain, &start).unwrap());
    // Scaling B by a tiny factor does not change the (relative) decision.
    assert!(is_controllable(&chain, &(&end * 1e-9)).unwrap());
    // Two identical decoupled modes with one input: never controllable (PBH at 2).
    let twins = DMatrix::from_row_slice(2, 2, &[2.0, 0.0, 0.0, 2.0]);
    let both = DMatrix::from_row_slice(2, 1, &[1.0, 1.0]);
    assert!(!is_controllable(&twins, &both).unwrap());
    // ... with two inputs they are.
    assert!(is_controllable(&twins, &DMatrix::identity(2, 2)).unwrap());
    // Distinct modes, both reached: controllable. Rotated into a dense pair by an
    // orthogonal similarity, the answer stays.
    let distinct = DMatrix::from_row_slice(2, 2, &[2.0, 0.0, 0.0, -1.0]);
    assert!(is_controllable(&distinct, &both).unwrap());
    let (s, c) = 0.7f64.sin_cos();
    let rot = DMatrix::from_row_slice(2, 2, &[c, -s, s, c]);
    let dense_a = rot.transpose() * &twins * &rot;
    let dense_b = rot.transpose() * &both;
    assert!(!is_controllable(&dense_a, &dense_b).unwrap());
    // Controllable in exact arithmetic but only through a 1e-20 coupling, far below the
    // relative rank tolerance: numerically uncontrollable.
    let weak = DMatrix::from_row_slice(2, 2, &[0.0, 1e-20, 0.0, 1.0]);
    assert!(!is_controllable(&weak, &DMatrix::from_row_slice(2, 1, &[0.0, 1.0])).unwrap());
}

#[test]
fn stabilizability_checks_the_uncontrollable_modes_only() {
    let b = DMatrix::from_row_slice(3, 1, &[1.0, 1.0, 0.0]);
    // Mode 3 (on its own, unreached) decides; modes 1 and 2 are reached.
    let a = |third: f64| {
        DMatrix::from_row_slice(3, 3, &[3.0, 0.0, 0.0, 0.0, -2.0, 0.0, 0.0, 0.0, third])
    };
    assert!(is_stabilizable(&a(-0.5), &b, TimeDomain::Continuous).unwrap());
    assert!(!is_stabilizable(&a(0.5), &b, TimeDomain::Continuous).unwrap());
    assert!(!is_stabilizable(&a(0.0), &b, TimeDomain::Continuous).unwrap());
    assert!(is_stabilizable(&a(0.5), &b, TimeDomain::Discrete).unwrap());
    assert!(!is_stabilizable(&a(-1.0), &b, TimeDomain::Discrete).unwrap());
    assert!(!is_stabilizable(&a(1.2), &b, TimeDomain::Discrete).unwrap());
    // A controllable pair is stabilizable whatever its modes.
    assert!(is_stabilizable(&a(0.5), &DMatrix::identity(3, 3), TimeDomain::Discrete).unwrap());
}

#[test]
fn errors_for_bad_arguments() {
    assert!(matches!(
        eigenvalues(&DMatrix::zeros(2, 3)),
        Err(ControlError::Shape { .. })
    ));
    assert!(matches!(
        eigenvalues(&DMatrix::zeros(0, 0)),
        Err(ControlError::Shape { .. })
    ));
    let mut nan = DMatrix::<f64>::identity(3, 3);
    nan[(1, 2)] = f64::NAN;
    assert!(matches!(
        eigenvalues(&nan),
        Err(ControlError::NonFinite { .. })
    ));
    assert!(matches!(
        is_stable(&nan, TimeDomain::Continuous),
        Err(ControlError::NonFinite { .. })
    ));
    let b = DMatrix::from_element(3, 1, 1.0);
    assert!(matches!(
        is_controllable(&nan, &b),
        Err(ControlError::NonFinite { .. })
    ));
    assert!(matches!(
        is_controllable(&DMatrix::identity(3, 3), &DMatrix::from_element(2, 1, 1.0)),
        Err(ControlError::Shape { .. })
    ));
    assert!(matches!(
        is_stabilizable(
            &DMatrix::identity(3, 3),
            &DMatrix::zeros(3, 0),
            TimeDomain::Discrete
        ),
        Err(ControlError::Shape { .. })
    ));
    let mut inf_b = b.clone();
    inf_b[(0, 0)] = f64::NEG_INFINITY;
    assert!(matches!(
        is_stabilizable(&DMatrix::identity(3, 3), &inf_b, TimeDomain::Discrete),
        Err(ControlError::NonFinite { what: "b" })
    ));
}
