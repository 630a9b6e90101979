//! The Riccati solvers beyond a semidefinite weight and the identity descriptor: an
//! indefinite `Q` (solved when the stabilizing solution exists, a typed error when it
//! does not), a nonsingular descriptor matrix `E`, and the integral-action plant. Each
//! result is checked against the equation's residual written here and a stable closed
//! loop.
#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use nalgebra::DMatrix;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use standstill_control::ControlError;
use standstill_control::analysis::TimeDomain;
use standstill_control::riccati::{
    care, care_descriptor, dare, dare_descriptor, dlqr, integral_augmentation, lqr,
};

fn m(rows: usize, cols: usize, entries: &[f64]) -> DMatrix<f64> {
    DMatrix::from_row_slice(rows, cols, entries)
}

fn scalar(x: f64) -> DMatrix<f64> {
    DMatrix::from_element(1, 1, x)
}

/// `A'XA - E'XE - (A'XB + N)(B'XB + R)^-1 (B'XA + N') + Q`, relative to its terms.
fn dare_residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    e: &DMatrix<f64>,
    x: &DMatrix<f64>,
) -> f64 {
    let inner = (b.transpose() * x * b + r).try_inverse().unwrap();
    let cross = a.transpose() * x * b;
    let term = &cross * inner * cross.transpose();
    let axa = a.transpose() * x * a;
    let exe = e.transpose() * x * e;
    (&axa - &exe - &term + q).norm() / (axa.norm() + exe.norm() + term.norm() + q.norm())
}

/// `A'XE + E'XA - E'XB R^-1 B'XE + Q`, relative to its terms.
fn care_residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    e: &DMatrix<f64>,
    x: &DMatrix<f64>,
) -> f64 {
    let exb = e.transpose() * x * b;
    let term = &exb * r.clone().try_inverse().unwrap() * exb.transpose();
    let axe = a.transpose() * x * e;
    (&axe + axe.transpose() - &term + q).norm() / (2.0 * axe.norm() + term.norm() + q.norm())
}

/// Spectral radius and largest real part of the eigenvalues of `m`.
fn spectrum(m: &DMatrix<f64>) -> (f64, f64) {
    let eig = m.complex_eigenvalues();
    (
        eig.iter().map(|z| z.norm()).fold(0.0, f64::max),
        eig.iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max),
    )
}

/// The weight `[[2, 1], [1, 0]]` (eigenvalues `1 +- sqrt 2`).
fn indefinite_weight() -> DMatrix<f64> {
    m(2, 2, &[2.0, 1.0, 1.0, 0.0])
}

#[test]
fn care_with_an_indefinite_weight_has_the_closed_form_solution() {
    // The double integrator: A'S + SA - SBB'S + Q = 0 entry by entry gives s12 = sqrt 2,
    // s22 = 2^(3/4) (positive for a stable loop), s11 = s12 s22 - 1.
    let a = m(2, 2, &[0.0, 1.0, 0.0, 0.0]);
    let b = m(2, 1, &[0.0, 1.0]);
    let q = indefinite_weight();
    let design = lqr(&a, &b, &q, &scalar(1.0), None).unwrap();
    let s12 = 2f64.sqrt();
    let s22 = 2f64.powf(0.75);
    let expected = m(2, 2, &[s12 * s22 - 1.0, s12, s12, s22]);
    assert!((&design.s - &expected).amax() < 1e-12, "{}", design.s);
    assert!(design.poles.iter().all(|z| z.re < 0.0));
    let s = care(&a, &b, &q, &scalar(1.0), None).unwrap();
    let identity = DMatrix::identity(2, 2);
    assert!(care_residual(&a, &b, &q, &scalar(1.0), &identity, &s.s) < 1e-14);
}

#[test]
fn dare_with_an_indefinite_weight_is_stabilizing_and_satisfies_the_equation() {
    let a = m(2, 2, &[1.0, 1.0, 0.0, 1.0]);
    let b = m(2, 1, &[0.0, 1.0]);
    let q = indefinite_weight();
    let r = scalar(1.0);
    let design = dlqr(&a, &b, &q, &r, None).unwrap();
    let identity = DMatrix::identity(2, 2);
    assert!(dare_residual(&a, &b, &q, &r, &identity, &design.s) < 1e-13);
    assert!(spectrum(&(&a - &b * &design.k)).0 < 1.0);
    assert_eq!(dare(&a, &b, &q, &r, None).unwrap().s, design.s);
}

#[test]
fn random_indefinite_weights_are_solved_or_refused_with_the_typed_error() {
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let (mut solved_d, mut solved_c) = (0, 0);
    for trial in 0..40 {
        let n = 2 + trial % 5;
        let nu = 1 + trial % 2;
        let a = DMatrix::from_fn(n, n, |_, _| rng.random_range(-1.0..1.0));
        let b = DMatrix::from_fn(n, nu, |_, _| rng.random_range(-1.0..1.0));
        let g = DMatrix::from_fn(n, n, |_, _| rng.random_range(-1.0..1.0));
        // A definite part and one negative direction: indefinite, sometimes solvable.
        let v = DMatrix::from_fn(n, 1, |_, _| rng.random_range(-1.0..1.0));
        let q = &g * g.transpose() * 0.2 - &v * v.transpose() * rng.random_range(0.1..2.0);
        let q = (&q + q.transpose()) * 0.5;
        let r = DMatrix::identity(nu, nu);
        let identity = DMatrix::identity(n, n);
        match dlqr(&a, &b, &q, &r, None) {
            Ok(design) => {
                solved_d += 1;
                assert!(dare_residual(&a, &b, &q, &r, &identity, &design.s) < 1e-9);
                assert!(spectrum(&(&a - &b * &design.k)).0 < 1.0);
            }
            Err(ControlError::NoStabilizingSolution { what: "dare", .. }) => {}
            Err(ControlError::NotStabilizable { .. }) => {}
            Err(other) => panic!("trial {trial}: unexpected {other:?}"),
        }
        match lqr(&a, &b, &q, &r, None) {
            Ok(design) => {
                solved_c += 1;
                assert!(care_residual(&a, &b, &q, &r, &identity, &design.s) < 1e-9);
                assert!(spectrum(&(&a - &b * &design.k)).1 < 0.0);
            }
            Err(ControlError::NoStabilizingSolution { what: "care", .. }) => {}
            Err(ControlError::NotStabilizable { .. }) => {}
            Err(other) => panic!("trial {trial}: unexpected {other:?}"),
        }
    }
    assert!(solved_d >= 10 && solved_c >= 10, "{solved_d} {solved_c}");
}

#[test]
fn an_indefinite_weight_without_a_stabilizing_solution_says_so() {
    // Scalar a = 1 (discrete) or 0 (continuous), b = r = 1, q = -1: the DARE becomes
    // s^2 + s + 1 = 0 and the CARE s^2 + 1 = 0, neither with a real root.
    let err = dare(
        &scalar(1.0),
        &scalar(1.0),
        &scalar(-1.0),
        &scalar(1.0),
        None,
    )
    .unwrap_err();
    assert!(
        matches!(
            err,
            ControlError::NoStabilizingSolution { what: "dare", .. }
        ),
        "{err:?}"
    );
    assert!(err.to_string().contains("no stabilizing solution"), "{err}");
    let err = care(
        &scalar(0.0),
        &scalar(1.0),
        &scalar(-1.0),
        &scalar(1.0),
        None,
    )
    .unwrap_err();
    assert!(
        matches!(
            err,
            ControlError::NoStabilizingSolution { what: "care", .. }
        ),
        "{err:?}"
    );
}

/// A random well-conditioned nonsingular `E`: the identity plus a small random part.
fn random_e(rng: &mut ChaCha8Rng, n: usize) -> DMatrix<f64> {
    DMatrix::identity(n, n) + DMatrix::from_fn(n, n, |_, _| rng.random_range(-0.4..0.4))
}

#[test]
fn descriptor_equations_are_solved_through_e_inverse() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for trial in 0..20 {
        let n = 2 + trial % 5;
        let nu = 1 + trial % 3;
        let a = DMatrix::from_fn(n, n, |_, _| rng.random_range(-1.0..1.0));
        let b = DMatrix::from_fn(n, nu, |_, _| rng.random_range(-1.0..1.0));
        let g = DMatrix::from_fn(n, n, |_, _| rng.random_range(-1.0..1.0));
        let q = &g * g.transpose() + DMatrix::identity(n, n) * 0.1;
        let r = DMatrix::identity(nu, nu) * 2.0;
        let e = random_e(&mut rng, n);
        let e_inv = e.clone().try_inverse().unwrap();
        let d = dare_descriptor(&a, &b, &q, &r, None, &e).unwrap();
        assert!(
            dare_residual(&a, &b, &q, &r, &e, &d.s) < 1e-12,
            "trial {trial}"
        );
        assert!(d.residual < 1e-12);
        // The gain is python-control's G = (B'XB + R)^-1 B'XA, and the generalized
        // eigenvalues of (A - B G, E) are inside the unit circle.
        let gain =
            (b.transpose() * &d.s * &b + &r).try_inverse().unwrap() * b.transpose() * &d.s * &a;
        assert!((&gain - &d.k).amax() < 1e-9 * gain.amax().max(1.0));
        assert!(spectrum(&(&e_inv * (&a - &b * &d.k))).0 < 1.0);
        let c = care_descriptor(&a, &b, &q, &r, None, &e).unwrap();
        assert!(
            care_residual(&a, &b, &q, &r, &e, &c.s) < 1e-12,
            "trial {trial}"
        );
        let gain = r.clone().try_inverse().unwrap() * b.transpose() * &c.s * &e;
        assert!((&gain - &c.k).amax() < 1e-9 * gain.amax().max(1.0));
        assert!(spectrum(&(&e_inv * (&a - &b * &c.k))).1 < 0.0);
    }
}

#[test]
fn descriptor_with_the_identity_and_a_singular_e() {
    let a = m(2, 2, &[1.0, 1.0, 0.0, 1.0]);
    let b = m(2, 1, &[0.0, 1.0]);
    let q = DMatrix::identity(2, 2);
    let r = scalar(1.0);
    let identity = DMatrix::identity(2, 2);
    assert_eq!(
        dare_descriptor(&a, &b, &q, &r, None, &identity).unwrap(),
        dlqr(&a, &b, &q, &r, None).unwrap()
    );
    assert_eq!(
        care_descriptor(&a, &b, &q, &r, None, &identity).unwrap(),
        lqr(&a, &b, &q, &r, None).unwrap()
    );
    let singular = m(2, 2, &[1.0, 2.0, 2.0, 4.0]);
    for result in [
        dare_descriptor(&a, &b, &q, &r, None, &singular),
        care_descriptor(&a, &b, &q, &r, None, &singular),
    ] {
        match result {
            Err(ControlError::InvalidArgument { what: "E", reason }) => {
                assert!(reason.contains("nonsingular"), "{reason}")
            }
            other => panic!("expected InvalidArgument E, got {other:?}"),
        }
    }
    assert!(matches!(
        dare_descriptor(&a, &b, &q, &r, None, &DMatrix::identity(3, 3)),
        Err(ControlError::Shape { .. })
    ));
    // An indefinite weight goes through the descriptor form too.
    let e = m(2, 2, &[2.0, 0.5, 0.0, 1.0]);
    let w = indefinite_weight();
    let d = dare_descriptor(&a, &b, &w, &r, None, &e).unwrap();
    assert!(dare_residual(&a, &b, &w, &r, &e, &d.s) < 1e-12);
}

#[test]
fn integral_augmentation_builds_both_plants() {
    let a = m(2, 2, &[0.0, 1.0, -2.0, -0.5]);
    let b = m(2, 1, &[0.0, 1.0]);
    let c = m(1, 2, &[1.0, 0.0]);
    let (ac, bc) = integral_augmentation(&a, &b, &c, TimeDomain::Continuous).unwrap();
    assert_eq!(
        ac,
        m(3, 3, &[0.0, 1.0, 0.0, -2.0, -0.5, 0.0, 1.0, 0.0, 0.0])
    );
    assert_eq!(bc, m(3, 1, &[0.0, 1.0, 0.0]));
    let (ad, _) = integral_augmentation(&a, &b, &c, TimeDomain::Discrete).unwrap();
    assert_eq!(ad[(2, 2)], 1.0);
    // The augmented design is stabilizing, integrator included.
    let design = lqr(&ac, &bc, &DMatrix::identity(3, 3), &scalar(1.0), None).unwrap();
    assert_eq!(design.k.shape(), (1, 3));
    assert!(design.poles.iter().all(|z| z.re < 0.0));
    assert!(matches!(
        integral_augmentation(&a, &b, &m(1, 3, &[1.0, 0.0, 0.0]), TimeDomain::Continuous),
        Err(ControlError::Shape { .. })
    ));
}
