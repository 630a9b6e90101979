//! dlqe/lqe (steady-state Kalman filters) against closed forms, their Riccati equation
//! and covariance recursions written here, the duality with dlqr/lqr, the optimality of
//! the gain, a Monte Carlo run of the filter on a simulated noisy plant (error
//! covariance and innovation whiteness), and every error case.
#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use nalgebra::{DMatrix, SMatrix, SVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use standstill_control::ControlError;
use standstill_control::digital::DigitalKalman;
use standstill_control::estimation::{dlqe, lqe};
use standstill_control::riccati::{dlqr, lqr};

fn m(rows: usize, cols: usize, entries: &[f64]) -> DMatrix<f64> {
    DMatrix::from_row_slice(rows, cols, entries)
}

fn scalar(x: f64) -> DMatrix<f64> {
    DMatrix::from_element(1, 1, x)
}

fn inverse(x: &DMatrix<f64>) -> DMatrix<f64> {
    x.clone().try_inverse().unwrap()
}

/// The estimator DARE `P = A P A' - (A P C' + G N)(C P C' + R)^-1 (..)' + G Q G'`,
/// relative to the sum of its terms' norms (explicit inverse, no cross-term removal,
/// no duality: written as the filter's covariance recursion).
fn estimator_dare_residual(
    a: &DMatrix<f64>,
    g: &DMatrix<f64>,
    c: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n: Option<&DMatrix<f64>>,
    p: &DMatrix<f64>,
) -> f64 {
    let mut cross = a * p * c.transpose();
    if let Some(n) = n {
        cross += g * n;
    }
    let term = &cross * inverse(&(c * p * c.transpose() + r)) * cross.transpose();
    let apa = a * p * a.transpose();
    let gqg = g * q * g.transpose();
    let res = &apa - p - &term + &gqg;
    res.norm() / (apa.norm() + p.norm() + term.norm() + gqg.norm())
}

/// The continuous estimator Riccati equation, relative.
fn estimator_care_residual(
    a: &DMatrix<f64>,
    g: &DMatrix<f64>,
    c: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n: Option<&DMatrix<f64>>,
    p: &DMatrix<f64>,
) -> f64 {
    let mut cross = p * c.transpose();
    if let Some(n) = n {
        cross += g * n;
    }
    let term = &cross * inverse(r) * cross.transpose();
    let ap = a * p;
    let gqg = g * q * g.transpose();
    let res = &ap + ap.transpose() - &term + &gqg;
    res.norm() / (2.0 * ap.norm() + term.norm() + gqg.norm())
}

/// The characteristic polynomial's coefficients from its roots (monic, highest first).
fn poly_from_roots(roots: &[standstill_control::Complex64]) -> Vec<standstill_control::Complex64> {
    let mut coefficients = vec![standstill_control::Complex64::new(1.0, 0.0)];
    for &z in roots {
        let mut next = coefficients.clone();
        next.push(standstill_control::Complex64::new(0.0, 0.0));
        for (i, c) in coefficients.iter().enumerate() {
            next[i + 1] -= c * z;
        }
        coefficients = next;
    }
    coefficients
}

/// Whether `poles` are the eigenvalues of `x`: the characteristic polynomial of `x`
/// (Faddeev-LeVerrier, written here) against the one of the poles.
fn poles_are_eigenvalues_of(poles: &[standstill_control::Complex64], x: &DMatrix<f64>) -> bool {
    let n = x.nrows();
    // Faddeev-LeVerrier: M_0 = 0, c_n = 1; M_k = X M_{k-1} + c_{n-k+1} I,
    // c_{n-k} = -tr(X M_k) / k.
    let mut coefficients = vec![1.0];
    let mut mk = DMatrix::<f64>::zeros(n, n);
    for k in 1..=n {
        mk = x * &mk + DMatrix::identity(n, n) * coefficients[k - 1];
        coefficients.push(-(x * &mk).trace() / k as f64);
    }
    let from_poles = poly_from_roots(poles);
    let scale = coefficients.iter().fold(1.0f64, |s, c| s.max(c.abs()));
    coefficients
        .iter()
        .zip(&from_poles)
        .all(|(c, p)| (p - c).norm() < 1e-10 * scale)
}

/// The predictor error covariance of the fixed gain `l`, by iterating
/// `X <- (A - L C) X (A - L C)' + [G, -L] [[Q, N], [N', R]] [G, -L]'` from zero.
fn fixed_gain_covariance(
    a: &DMatrix<f64>,
    g: &DMatrix<f64>,
    c: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n: Option<&DMatrix<f64>>,
    l: &DMatrix<f64>,
) -> DMatrix<f64> {
    let ac = a - l * c;
    let mut driving = g * q * g.transpose() + l * r * l.transpose();
    if let Some(n) = n {
        let gnl = g * n * l.transpose();
        driving -= &gnl + gnl.transpose();
    }
    let mut x = DMatrix::<f64>::zeros(a.nrows(), a.nrows());
    for _ in 0..20_000 {
        let next = &ac * &x * ac.transpose() + &driving;
        let change = (&next - &x).amax();
        x = next;
        if change <= 1e-15 * x.amax() {
            break;
        }
    }
    x
}

/// The positive root of the scalar estimator DARE
/// `c^2 P^2 + (r (1 - a^2) - g^2 q c^2) P - g^2 q r = 0`.
fn scalar_dlqe_p(a: f64, g: f64, c: f64, q: f64, r: f64) -> f64 {
    let b = r * (1.0 - a * a) - g * g * q * c * c;
    (-b + (b * b + 4.0 * c * c * g * g * q * r).sqrt()) / (2.0 * c * c)
}

#[test]
fn scalar_dlqe_matches_the_quadratic_root() {
    for &(a, g, c, q, r) in &[
        (0.5, 1.0, 1.0, 1.0, 1.0),
        (1.0, 1.0, 1.0, 0.01, 1.0),
        (1.2, 0.5, 2.0, 3.0, 0.1),
        (-1.7, 2.0, 0.3, 0.01, 30.0),
        (0.0, 1.0, 1.0, 2.0, 5.0),
    ] {
        let kf = dlqe(
            &scalar(a),
            &scalar(g),
            &scalar(c),
            &scalar(q),
            &scalar(r),
            None,
        )
        .unwrap();
        let p = scalar_dlqe_p(a, g, c, q, r);
        let s = c * c * p + r;
        let rel = |x: f64, y: f64| (x - y).abs() / y.abs().max(1e-300);
        assert!(rel(kf.p[(0, 0)], p) < 1e-13, "{a} {g} {c} {q} {r}");
        assert!(rel(kf.innovation_covariance[(0, 0)], s) < 1e-13);
        assert!(rel(kf.m[(0, 0)], p * c / s) < 1e-12);
        if a != 0.0 {
            assert!(rel(kf.l[(0, 0)], a * p * c / s) < 1e-12);
        } else {
            assert!(kf.l[(0, 0)].abs() < 1e-15);
        }
        // The a-posteriori variance of a scalar measurement: P r / (c^2 P + r).
        assert!(rel(kf.p_updated[(0, 0)], p * r / s) < 1e-12);
        let pole = a - kf.l[(0, 0)] * c;
        assert!((kf.poles[0].re - pole).abs() < 1e-12 && kf.poles[0].im == 0.0);
        assert!(kf.poles[0].norm() < 1.0);
        assert!(kf.f[(0, 0)] == 0.0);
    }
}

#[test]
fn scalar_lqe_matches_the_quadratic_root() {
    for &(a, g, c, q, r) in &[
        (0.0, 1.0, 1.0, 1.0, 1.0),
        (0.5, 1.0, 1.0, 4.0, 1.0),
        (-3.0, 0.5, 2.0, 2.0, 0.1),
        (20.0, 3.0, 0.7, 1e3, 2.0),
    ] {
        let kb = lqe(
            &scalar(a),
            &scalar(g),
            &scalar(c),
            &scalar(q),
            &scalar(r),
            None,
        )
        .unwrap();
        // 2 a P - P^2 c^2 / r + g^2 q = 0, positive root.
        let p = r * (a + (a * a + c * c * g * g * q / r).sqrt()) / (c * c);
        assert!(
            ((kb.p[(0, 0)] - p) / p).abs() < 1e-13,
            "{a} {g} {c} {q} {r}"
        );
        assert!(((kb.l[(0, 0)] - p * c / r) / (p * c / r)).abs() < 1e-13);
        let pole = -(a * a + c * c * g * g * q / r).sqrt();
        assert!((kb.poles[0].re - pole).abs() < 1e-12 * pole.abs());
    }
}

/// A random estimation problem: `A` of spectral radius near 1.2 (some modes unstable),
/// generic `G` and `C` (hence detectable), definite covariances, and an `NN` small
/// enough that the joint covariance stays definite.
#[allow(clippy::type_complexity)]
fn random_problem(
    rng: &mut ChaCha8Rng,
    nx: usize,
    nw: usize,
    ny: usize,
) -> (
    DMatrix<f64>,
    DMatrix<f64>,
    DMatrix<f64>,
    DMatrix<f64>,
    DMatrix<f64>,
    DMatrix<f64>,
) {
    let mut normal = |rows, cols| DMatrix::from_fn(rows, cols, |_, _| rng.sample(StandardNormal));
    let a = normal(nx, nx);
    let radius = a
        .complex_eigenvalues()
        .iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max);
    let a = a * (1.2 / radius);
    let g = normal(nx, nw);
    let c = normal(ny, nx);
    let h = normal(nw, nw);
    let q = &h * h.transpose() / nw as f64 + DMatrix::identity(nw, nw) * 0.1;
    let h = normal(ny, ny);
    let r = &h * h.transpose() / ny as f64 + DMatrix::identity(ny, ny) * 0.5;
    let n = normal(nw, ny) * 0.05;
    (a, g, c, q, r, n)
}

#[test]
fn random_problems_satisfy_their_riccati_equation_and_identities() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for &(nx, nw, ny) in &[
        (2, 1, 1),
        (3, 2, 1),
        (3, 3, 2),
        (4, 2, 2),
        (5, 1, 3),
        (6, 2, 3),
        (6, 6, 2),
        (8, 3, 2),
    ] {
        let (a, g, c, q, r, n) = random_problem(&mut rng, nx, nw, ny);
        for nn in [None, Some(&n)] {
            let kf = dlqe(&a, &g, &c, &q, &r, nn).unwrap();
            let what = format!("{nx} {nw} {ny} NN={}", nn.is_some());
            assert_eq!(kf.l.shape(), (nx, ny));
            assert_eq!(kf.m.shape(), (nx, ny));
            assert_eq!(kf.p.shape(), (nx, nx));
            assert_eq!(kf.poles.len(), nx);
            let res = estimator_dare_residual(&a, &g, &c, &q, &r, nn, &kf.p);
            assert!(res < 1e-12, "{what}: residual {res:e}");
            assert!(kf.residual < 1e-10, "{what}");
            // P is a covariance: symmetric, positive semidefinite.
            assert!((&kf.p - kf.p.transpose()).amax() <= 1e-14 * kf.p.amax());
            assert!(kf.p.symmetric_eigenvalues().min() > -1e-12 * kf.p.amax());
            // The gains as the filter equations define them, with explicit inverses.
            let s = &c * &kf.p * c.transpose() + &r;
            let s_inv = inverse(&s);
            assert!((&kf.innovation_covariance - &s).amax() < 1e-13 * s.amax());
            let mut l = &a * &kf.p * c.transpose();
            if let Some(n) = nn {
                l += &g * n;
            }
            let l = l * &s_inv;
            assert!((&kf.l - &l).amax() < 1e-10 * l.amax(), "{what}");
            let gain_m = &kf.p * c.transpose() * &s_inv;
            assert!((&kf.m - &gain_m).amax() < 1e-10 * gain_m.amax(), "{what}");
            // The two forms are one filter: L = A M + F, F = G NN S^-1.
            let f = match nn {
                Some(n) => &g * n * &s_inv,
                None => DMatrix::zeros(nx, ny),
            };
            assert!((&kf.f - &f).amax() <= 1e-10 * f.amax().max(1e-300));
            assert!((&kf.l - (&a * &kf.m + &kf.f)).amax() < 1e-10 * kf.l.amax());
            // Measurement update: Z = (I - M C) P.
            let z = (DMatrix::identity(nx, nx) - &kf.m * &c) * &kf.p;
            assert!((&kf.p_updated - &z).amax() < 1e-10 * kf.p.amax(), "{what}");
            if nn.is_none() {
                // Time update: P = A Z A' + G Q G'.
                let p_next = &a * &kf.p_updated * a.transpose() + &g * &q * g.transpose();
                assert!((&kf.p - p_next).amax() < 1e-10 * kf.p.amax(), "{what}");
            }
            // E: the eigenvalues of A - L C, inside the unit circle.
            assert!(kf.poles.iter().all(|z| z.norm() < 1.0), "{what}");
            assert!(
                poles_are_eigenvalues_of(&kf.poles, &(&a - &kf.l * &c)),
                "{what}"
            );

            let kb = lqe(&a, &g, &c, &q, &r, nn).unwrap();
            let res = estimator_care_residual(&a, &g, &c, &q, &r, nn, &kb.p);
            assert!(res < 1e-12, "{what}: continuous residual {res:e}");
            let mut l = &kb.p * c.transpose();
            if let Some(n) = nn {
                l += &g * n;
            }
            let l = l * inverse(&r);
            assert!((&kb.l - &l).amax() < 1e-10 * l.amax(), "{what}");
            assert!(kb.poles.iter().all(|z| z.re < 0.0), "{what}");
            assert!(
                poles_are_eigenvalues_of(&kb.poles, &(&a - &kb.l * &c)),
                "{what}"
            );
        }
    }
}

#[test]
fn the_estimator_is_the_dual_regulator() {
    // dlqe(A, G, C, Q, R) is dlqr(A', C', G Q G', R) transposed: L = K', P = S, and the
    // same eigenvalues (of A - L C = (A' - C' K)').
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for &(nx, nw, ny) in &[(3, 1, 1), (4, 2, 2), (6, 3, 2)] {
        let (a, g, c, q, r, n) = random_problem(&mut rng, nx, nw, ny);
        let gqg = &g * &q * g.transpose();
        let gqg = (&gqg + gqg.transpose()) * 0.5;
        let gn = &g * &n;
        for nn in [None, Some(&n)] {
            let cross = nn.map(|_| gn.clone());
            let kf = dlqe(&a, &g, &c, &q, &r, nn).unwrap();
            let reg = dlqr(&a.transpose(), &c.transpose(), &gqg, &r, cross.as_ref()).unwrap();
            assert!((&kf.l - reg.k.transpose()).amax() < 1e-12 * kf.l.amax());
            assert!((&kf.p - &reg.s).amax() < 1e-12 * kf.p.amax());
            assert!(poles_are_eigenvalues_of(&reg.poles, &(&a - &kf.l * &c)));
            let kb = lqe(&a, &g, &c, &q, &r, nn).unwrap();
            let reg = lqr(&a.transpose(), &c.transpose(), &gqg, &r, cross.as_ref()).unwrap();
            assert!((&kb.l - reg.k.transpose()).amax() < 1e-12 * kb.l.amax());
            assert!((&kb.p - &reg.s).amax() < 1e-12 * kb.p.amax());
        }
    }
}

#[test]
fn the_gain_is_optimal_and_p_is_its_error_covariance() {
    // The fixed-gain covariance recursion, written here, gives back P at L; every other
    // stabilizing gain has a larger covariance (in the matrix order, hence in trace).
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let (a, g, c, q, r, n) = random_problem(&mut rng, 4, 2, 2);
    for nn in [None, Some(&n)] {
        let kf = dlqe(&a, &g, &c, &q, &r, nn).unwrap();
        let at_l = fixed_gain_covariance(&a, &g, &c, &q, &r, nn, &kf.l);
        assert!((&at_l - &kf.p).amax() < 1e-9 * kf.p.amax());
        for _ in 0..20 {
            let delta = DMatrix::from_fn(4, 2, |_, _| rng.sample::<f64, _>(StandardNormal))
                * (0.02 * kf.l.amax());
            let other = &kf.l + delta;
            let rho = (&a - &other * &c)
                .complex_eigenvalues()
                .iter()
                .map(|z| z.norm())
                .fold(0.0, f64::max);
            if rho >= 0.999 {
                continue;
            }
            let x = fixed_gain_covariance(&a, &g, &c, &q, &r, nn, &other);
            let excess = &x - &kf.p;
            assert!(excess.trace() > 0.0);
            assert!(excess.symmetric_eigenvalues().min() > -1e-9 * kf.p.amax());
        }
    }
}

#[test]
fn undetectable_unstable_modes_are_reported_and_stable_ones_accepted() {
    // Mode 1.5 is invisible to C = [0, 1]: no estimator can track it.
    let c = m(1, 2, &[0.0, 1.0]);
    let g = DMatrix::identity(2, 2);
    let q = DMatrix::identity(2, 2);
    let a = m(2, 2, &[1.5, 0.0, 0.0, 0.5]);
    let err = dlqe(&a, &g, &c, &q, &scalar(1.0), None).unwrap_err();
    assert!(matches!(err, ControlError::NotDetectable { ref mode } if mode.starts_with("1.5")));
    assert!(err.to_string().contains("not detectable"), "{err}");
    // On the unit circle it is not detectable either (its error would not decay).
    let a = m(2, 2, &[1.0, 0.0, 0.0, 0.5]);
    assert!(matches!(
        dlqe(&a, &g, &c, &q, &scalar(1.0), None),
        Err(ControlError::NotDetectable { .. })
    ));
    // A stable unobserved mode is fine: the filter leaves it to decay on its own.
    let a = m(2, 2, &[0.9, 0.0, 0.0, 1.5]);
    let kf = dlqe(&a, &g, &c, &q, &scalar(1.0), None).unwrap();
    assert!(kf.l[(0, 0)].abs() < 1e-12);
    // Its error variance is that of the open-loop mode: q / (1 - 0.81).
    assert!((kf.p[(0, 0)] - 1.0 / (1.0 - 0.81)).abs() < 1e-10);
    // Continuous time: eigenvalue 1 unobserved.
    let a = m(2, 2, &[1.0, 0.0, 0.0, -1.0]);
    assert!(matches!(
        lqe(&a, &g, &c, &q, &scalar(1.0), None),
        Err(ControlError::NotDetectable { .. })
    ));
    let a = m(2, 2, &[-1.0, 0.0, 0.0, 1.0]);
    assert!(lqe(&a, &g, &c, &q, &scalar(1.0), None).is_ok());
}

#[test]
fn a_mode_on_the_boundary_that_no_noise_excites_has_no_stabilizing_filter() {
    // x1 is a constant (A = 1, no process noise): its estimate converges only like 1/n,
    // and the steady-state gain is zero, so A - L C keeps the eigenvalue 1.
    let a = m(2, 2, &[1.0, 0.0, 0.0, 0.5]);
    let g = m(2, 1, &[0.0, 1.0]);
    let c = m(1, 2, &[1.0, 1.0]);
    let err = dlqe(&a, &g, &c, &scalar(1.0), &scalar(1.0), None).unwrap_err();
    assert!(
        matches!(err, ControlError::Inaccurate { what: "dlqe", .. }),
        "{err:?}"
    );
    assert!(
        err.to_string().contains("excited by the process noise"),
        "{err}"
    );
    // Continuous time: x1' = 0, unexcited.
    let a = m(2, 2, &[0.0, 0.0, 0.0, -1.0]);
    let err = lqe(&a, &g, &c, &scalar(1.0), &scalar(1.0), None).unwrap_err();
    assert!(
        matches!(err, ControlError::Inaccurate { what: "lqe", .. }),
        "{err:?}"
    );
    // A small but real excitation is fine, however slow the filter's pole: for a random
    // walk the pole is 1 - sqrt(q / r) to first order.
    let a = m(2, 2, &[1.0, 0.0, 0.0, 0.5]);
    let g = DMatrix::identity(2, 2);
    let q = m(2, 2, &[1e-12, 0.0, 0.0, 1.0]);
    let kf = dlqe(&a, &g, &c, &q, &scalar(1.0), None).unwrap();
    let rho = kf.poles.iter().map(|z| z.norm()).fold(0.0, f64::max);
    assert!(rho < 1.0 && rho > 1.0 - 1e-5, "{rho}");
}

#[test]
fn every_error_case_names_its_argument() {
    let a = m(2, 2, &[1.1, 0.1, 0.0, 0.9]);
    let g = DMatrix::identity(2, 2);
    let c = m(1, 2, &[1.0, 0.0]);
    let q = DMatrix::identity(2, 2);
    let r = scalar(0.5);
    let nn = m(2, 1, &[0.1, 0.0]);
    let shape = |e: ControlError, name: &str| match e {
        ControlError::Shape { what } => assert!(what.starts_with(name), "{what}"),
        other => panic!("{other:?}"),
    };
    let invalid = |e: ControlError, name: &str| match e {
        ControlError::InvalidArgument { what, .. } => assert_eq!(what, name),
        other => panic!("{other:?}"),
    };
    for solver in [
        |a: &_, g: &_, c: &_, q: &_, r: &_, n: Option<&_>| dlqe(a, g, c, q, r, n).map(|_| ()),
        |a: &_, g: &_, c: &_, q: &_, r: &_, n: Option<&_>| lqe(a, g, c, q, r, n).map(|_| ()),
    ] {
        assert!(solver(&a, &g, &c, &q, &r, Some(&nn)).is_ok());
        shape(
            solver(&m(2, 3, &[0.0; 6]), &g, &c, &q, &r, None).unwrap_err(),
            "A",
        );
        shape(
            solver(&a, &DMatrix::zeros(3, 2), &c, &q, &r, None).unwrap_err(),
            "G",
        );
        shape(
            solver(&a, &DMatrix::zeros(2, 0), &c, &q, &r, None).unwrap_err(),
            "G",
        );
        shape(
            solver(&a, &g, &m(1, 3, &[1.0; 3]), &q, &r, None).unwrap_err(),
            "C",
        );
        shape(
            solver(&a, &g, &DMatrix::zeros(0, 2), &q, &r, None).unwrap_err(),
            "C",
        );
        shape(
            solver(&a, &g, &c, &scalar(1.0), &r, None).unwrap_err(),
            "QN",
        );
        shape(
            solver(&a, &g, &c, &q, &DMatrix::identity(2, 2), None).unwrap_err(),
            "RN",
        );
        shape(
            solver(&a, &g, &c, &q, &r, Some(&m(1, 2, &[0.0; 2]))).unwrap_err(),
            "NN",
        );
        let mut bad = a.clone();
        bad[(0, 1)] = f64::NAN;
        assert!(matches!(
            solver(&bad, &g, &c, &q, &r, None),
            Err(ControlError::NonFinite { what: "A" })
        ));
        assert!(matches!(
            solver(&a, &g, &c, &q, &scalar(f64::INFINITY), None),
            Err(ControlError::NonFinite { what: "RN" })
        ));
        invalid(
            solver(&a, &g, &c, &m(2, 2, &[1.0, 0.5, 0.0, 1.0]), &r, None).unwrap_err(),
            "QN",
        );
        invalid(
            solver(&a, &g, &c, &m(2, 2, &[1.0, 0.0, 0.0, -0.1]), &r, None).unwrap_err(),
            "QN",
        );
        invalid(
            solver(&a, &g, &c, &q, &scalar(0.0), None).unwrap_err(),
            "RN",
        );
        invalid(
            solver(&a, &g, &c, &q, &scalar(-1.0), None).unwrap_err(),
            "RN",
        );
        // |NN| beyond sqrt(QN RN) makes the joint covariance indefinite.
        invalid(
            solver(&a, &g, &c, &q, &r, Some(&m(2, 1, &[0.8, 0.0]))).unwrap_err(),
            "NN",
        );
        // The QN of a single noise input may be singular (a PSD covariance).
        assert!(solver(&a, &g, &c, &m(2, 2, &[1.0, 1.0, 1.0, 1.0]), &r, None).is_ok());
    }
}

#[test]
fn the_fixed_size_filter_is_dlqe() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let (a, g, c, q, r, n) = random_problem(&mut rng, 6, 2, 3);
    let kf = dlqe(&a, &g, &c, &q, &r, Some(&n)).unwrap();
    let fixed = DigitalKalman::<6, 3>::on_plant(
        &SMatrix::<f64, 6, 6>::from_column_slice(a.as_slice()),
        &SMatrix::<f64, 6, 2>::from_column_slice(g.as_slice()),
        &SMatrix::<f64, 3, 6>::from_column_slice(c.as_slice()),
        &SMatrix::<f64, 2, 2>::from_column_slice(q.as_slice()),
        &SMatrix::<f64, 3, 3>::from_column_slice(r.as_slice()),
        Some(&SMatrix::<f64, 2, 3>::from_column_slice(n.as_slice())),
    )
    .unwrap();
    let same = |x: &[f64], y: &[f64]| x == y;
    assert!(same(fixed.l.as_slice(), kf.l.as_slice()));
    assert!(same(fixed.m.as_slice(), kf.m.as_slice()));
    assert!(same(fixed.f.as_slice(), kf.f.as_slice()));
    assert!(same(fixed.p.as_slice(), kf.p.as_slice()));
    assert!(same(fixed.p_updated.as_slice(), kf.p_updated.as_slice()));
    assert!(same(
        fixed.innovation_covariance.as_slice(),
        kf.innovation_covariance.as_slice()
    ));
    assert_eq!(fixed.poles, kf.poles);
}

// ---------------------------------------------------------------------------------------
// Monte Carlo: the filter on a simulated noisy plant.

const NX: usize = 3;
const NW: usize = 2;
const NY: usize = 2;

/// An unstable 3-state plant with 2 noise inputs and 2 measurements, and its noise
/// covariances (with a cross covariance between the first noise and the first sensor).
#[allow(clippy::type_complexity)]
fn mc_plant() -> (
    SMatrix<f64, NX, NX>,
    SMatrix<f64, NX, NW>,
    SMatrix<f64, NY, NX>,
    SMatrix<f64, NW, NW>,
    SMatrix<f64, NY, NY>,
    SMatrix<f64, NW, NY>,
) {
    let a = SMatrix::<f64, NX, NX>::new(1.05, 0.1, 0.0, -0.2, 0.9, 0.1, 0.0, 0.3, 0.7);
    let g = SMatrix::<f64, NX, NW>::new(1.0, 0.0, 0.5, 0.2, 0.0, 1.0);
    let c = SMatrix::<f64, NY, NX>::new(1.0, 0.0, 0.0, 0.0, 0.5, 1.0);
    let q = SMatrix::<f64, NW, NW>::new(0.04, 0.01, 0.01, 0.09);
    let r = SMatrix::<f64, NY, NY>::new(0.25, 0.05, 0.05, 0.16);
    let n = SMatrix::<f64, NW, NY>::new(0.05, 0.0, 0.0, -0.03);
    (a, g, c, q, r, n)
}

/// Draws `[w; v]` with the joint covariance `[[Q, N], [N', R]]` from its Cholesky
/// factor.
fn draw_noise(
    rng: &mut ChaCha8Rng,
    factor: &SMatrix<f64, 4, 4>,
) -> (SVector<f64, NW>, SVector<f64, NY>) {
    let z = SVector::<f64, 4>::from_fn(|_, _| rng.sample(StandardNormal));
    let wv = factor * z;
    (
        wv.fixed_rows::<NW>(0).into(),
        wv.fixed_rows::<NY>(NW).into(),
    )
}

fn joint_factor(
    q: &SMatrix<f64, NW, NW>,
    r: &SMatrix<f64, NY, NY>,
    n: &SMatrix<f64, NW, NY>,
) -> SMatrix<f64, 4, 4> {
    let mut joint = SMatrix::<f64, 4, 4>::zeros();
    joint.fixed_view_mut::<NW, NW>(0, 0).copy_from(q);
    joint.fixed_view_mut::<NW, NY>(0, NW).copy_from(n);
    joint
        .fixed_view_mut::<NY, NW>(NW, 0)
        .copy_from(&n.transpose());
    joint.fixed_view_mut::<NY, NY>(NW, NW).copy_from(r);
    joint.cholesky().unwrap().l()
}

/// Every entry of the sample covariance `s` of `samples` independent zero-mean Gaussian
/// vectors within 5 standard errors of `sigma`: the standard error of entry (i, j) is
/// `sqrt((sigma_ij^2 + sigma_ii sigma_jj) / samples)`.
fn assert_covariance_within_sampling_error<const D: usize>(
    s: &SMatrix<f64, D, D>,
    sigma: &SMatrix<f64, D, D>,
    samples: usize,
    what: &str,
) {
    for i in 0..D {
        for j in 0..D {
            let se =
                ((sigma[(i, j)].powi(2) + sigma[(i, i)] * sigma[(j, j)]) / samples as f64).sqrt();
            let z = (s[(i, j)] - sigma[(i, j)]) / se;
            assert!(
                z.abs() < 5.0,
                "{what}: entry ({i}, {j}) sample {} against {} ({z:.1} standard errors)",
                s[(i, j)],
                sigma[(i, j)]
            );
        }
    }
}

#[test]
fn monte_carlo_error_covariance_matches_p() {
    // Independent runs from x = x^ = 0; after enough steps for the fixed-gain error
    // covariance to reach its steady state (spectral radius of A - L C to the power 2n
    // below 1e-8), the last errors of the runs are independent samples of the
    // steady-state errors: a-priori (covariance P) and a-posteriori (P_updated). Both
    // with and without the cross covariance, which also checks its convention
    // (w[n] correlated with v[n] of the same step).
    let (a, g, c, q, r, n) = mc_plant();
    for with_cross in [false, true] {
        let n_used = if with_cross {
            n
        } else {
            SMatrix::<f64, NW, NY>::zeros()
        };
        let kf: DigitalKalman<NX, NY> =
            DigitalKalman::on_plant(&a, &g, &c, &q, &r, with_cross.then_some(&n)).unwrap();
        let rho = kf.poles.iter().map(|z| z.norm()).fold(0.0, f64::max);
        let steps = (1e-8f64.ln() / (2.0 * rho.ln())).ceil() as usize + 1;
        let factor = joint_factor(&q, &r, &n_used);
        let mut rng = ChaCha8Rng::seed_from_u64(if with_cross { 2 } else { 1 });
        let runs = 20_000;
        let mut prior = SMatrix::<f64, NX, NX>::zeros();
        let mut posterior = SMatrix::<f64, NX, NX>::zeros();
        for _ in 0..runs {
            let mut x = SVector::<f64, NX>::zeros();
            let mut x_hat = SVector::<f64, NX>::zeros();
            for step in 0..steps {
                let (w, v) = draw_noise(&mut rng, &factor);
                let y = c * x + v;
                let e = y - c * x_hat;
                if step + 1 == steps {
                    let prior_error = x - x_hat;
                    let posterior_error = x - (x_hat + kf.m * e);
                    prior += prior_error * prior_error.transpose();
                    posterior += posterior_error * posterior_error.transpose();
                }
                // The predictor form; the current-estimator form is checked against it.
                let next = a * x_hat + kf.l * e;
                let via_update = a * (x_hat + kf.m * e) + kf.f * e;
                assert!((next - via_update).amax() < 1e-12 * (1.0 + next.amax()));
                x_hat = next;
                x = a * x + g * w;
            }
        }
        let what = if with_cross { "with NN" } else { "without NN" };
        assert_covariance_within_sampling_error(&(prior / runs as f64), &kf.p, runs, what);
        assert_covariance_within_sampling_error(
            &(posterior / runs as f64),
            &kf.p_updated,
            runs,
            what,
        );
    }
}

/// Sample cross-correlation of innovation channels `i` and `j` at `lag`, normalized by
/// the lag-0 standard deviations.
fn correlation(e: &[SVector<f64, NY>], i: usize, j: usize, lag: usize) -> f64 {
    let n = e.len() - lag;
    let cov: f64 = (0..n).map(|k| e[k + lag][i] * e[k][j]).sum::<f64>() / n as f64;
    let var = |ch: usize| e.iter().map(|x| x[ch] * x[ch]).sum::<f64>() / e.len() as f64;
    cov / (var(i) * var(j)).sqrt()
}

/// The largest |correlation| of the innovations over lags 1..=5 and all channel pairs.
fn largest_lagged_correlation(e: &[SVector<f64, NY>]) -> f64 {
    let mut largest = 0.0f64;
    for lag in 1..=5 {
        for i in 0..NY {
            for j in 0..NY {
                largest = largest.max(correlation(e, i, j, lag).abs());
            }
        }
    }
    largest
}

/// The innovations of the predictor with `gain` on the plant of [`mc_plant`], after a
/// burn-in. The plant is unstable and its state would overflow in a long run, so the
/// run is written on the error `x - x^` (the plant's and the filter's equations, one
/// subtracted from the other: `x~[n+1] = (A - L C) x~[n] + G w[n] - L v[n]`,
/// `e[n] = C x~[n] + v[n]`).
fn innovations(gain: &SMatrix<f64, NX, NY>, samples: usize, seed: u64) -> Vec<SVector<f64, NY>> {
    let (a, g, c, q, r, n) = mc_plant();
    let factor = joint_factor(&q, &r, &n);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut error = SVector::<f64, NX>::zeros();
    let mut out = Vec::with_capacity(samples);
    for step in 0..samples + 500 {
        let (w, v) = draw_noise(&mut rng, &factor);
        let e = c * error + v;
        if step >= 500 {
            out.push(e);
        }
        error = a * error + g * w - gain * e;
    }
    out
}

#[test]
fn monte_carlo_innovations_are_white_with_the_predicted_covariance() {
    // The optimal filter's innovations are white with covariance C P C' + RN; for N
    // samples a lagged correlation of white noise has standard deviation 1/sqrt(N).
    let (a, g, c, q, r, n) = mc_plant();
    let kf = DigitalKalman::on_plant(&a, &g, &c, &q, &r, Some(&n)).unwrap();
    let samples = 200_000;
    let e = innovations(&kf.l, samples, 9);
    let bound = 5.0 / (samples as f64).sqrt();
    let largest = largest_lagged_correlation(&e);
    assert!(
        largest < bound,
        "lagged correlation {largest} (bound {bound})"
    );
    // Lag 0: the covariance, within sampling error (the samples are independent).
    let s = e
        .iter()
        .map(|x| x * x.transpose())
        .sum::<SMatrix<f64, NY, NY>>()
        / samples as f64;
    assert_covariance_within_sampling_error(&s, &kf.innovation_covariance, samples, "innovation");
    // The test can tell: a filter with half the gain has visibly coloured innovations.
    let detuned = innovations(&(kf.l * 0.5), samples, 9);
    let largest = largest_lagged_correlation(&detuned);
    assert!(largest > 4.0 * bound, "detuned: {largest} (bound {bound})");
}
