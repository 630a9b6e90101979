//! DARE/DLQR and CARE/LQR against closed forms, their own residual computed here, the
//! cross-term transformation, random stabilizable systems, and every error case.
#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use nalgebra::{DMatrix, SymmetricEigen};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use standstill_control::ControlError;
use standstill_control::riccati::{care, dare, dlqr, lqr};

fn m(rows: usize, cols: usize, entries: &[f64]) -> DMatrix<f64> {
    DMatrix::from_row_slice(rows, cols, entries)
}

fn scalar(x: f64) -> DMatrix<f64> {
    DMatrix::from_element(1, 1, x)
}

/// The DARE residual, relative to the sum of its terms' norms (written independently of
/// the solver: explicit inverse, no cross-term removal).
fn dare_residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n: &DMatrix<f64>,
    s: &DMatrix<f64>,
) -> f64 {
    let inner = (b.transpose() * s * b + r).try_inverse().unwrap();
    let cross = a.transpose() * s * b + n;
    let term = &cross * inner * cross.transpose();
    let ats_a = a.transpose() * s * a;
    let res = &ats_a - s - &term + q;
    res.norm() / (ats_a.norm() + s.norm() + term.norm() + q.norm())
}

/// The CARE residual, relative, written the same way.
fn care_residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n: &DMatrix<f64>,
    s: &DMatrix<f64>,
) -> f64 {
    let r_inv = r.clone().try_inverse().unwrap();
    let cross = s * b + n;
    let term = &cross * r_inv * cross.transpose();
    let ats = a.transpose() * s;
    let res = &ats + ats.transpose() - &term + q;
    res.norm() / (2.0 * ats.norm() + term.norm() + q.norm())
}

fn min_symmetric_eigenvalue(s: &DMatrix<f64>) -> f64 {
    SymmetricEigen::new(s.clone()).eigenvalues.min()
}

/// Scalar DARE `s = a^2 s - a^2 b^2 s^2 / (b^2 s + r) + q`, i.e. the positive root of
/// `b^2 s^2 + (r - a^2 r - q b^2) s - q r = 0`.
fn scalar_dare(a: f64, b: f64, q: f64, r: f64) -> f64 {
    let p = r - a * a * r - q * b * b;
    (-p + (p * p + 4.0 * b * b * q * r).sqrt()) / (2.0 * b * b)
}

#[test]
fn scalar_dare_matches_the_quadratic_root() {
    for &(a, b, q, r) in &[
        (0.5, 1.0, 1.0, 1.0),
        (1.0, 1.0, 1.0, 1.0),
        (2.0, 0.3, 4.0, 0.1),
        (-1.7, 2.0, 0.01, 30.0),
        (1.05, 0.01, 1e4, 1e-2),
    ] {
        let sol = dlqr(&scalar(a), &scalar(b), &scalar(q), &scalar(r), None).unwrap();
        let s = scalar_dare(a, b, q, r);
        assert!(((sol.s[(0, 0)] - s) / s).abs() < 1e-13, "{a} {b} {q} {r}");
        let k = a * b * s / (b * b * s + r);
        assert!(((sol.k[(0, 0)] - k) / k).abs() < 1e-12);
        assert!((sol.poles[0].re - (a - b * k)).abs() < 1e-12);
        assert!(sol.poles[0].norm() < 1.0);
        assert!(sol.residual < 1e-14);
    }
}

#[test]
fn scalar_care_matches_the_quadratic_root() {
    for &(a, b, q, r) in &[
        (0.0, 1.0, 1.0, 1.0),
        (1.0, 1.0, 1.0, 1.0),
        (-3.0, 0.5, 2.0, 0.1),
        (20.0, 3.0, 1e3, 2.0),
    ] {
        let sol = lqr(&scalar(a), &scalar(b), &scalar(q), &scalar(r), None).unwrap();
        // 2 a s - s^2 b^2 / r + q = 0, positive root.
        let s = r * (a + (a * a + b * b * q / r).sqrt()) / (b * b);
        assert!(((sol.s[(0, 0)] - s) / s).abs() < 1e-13, "{a} {b} {q} {r}");
        let k = b * s / r;
        assert!(((sol.k[(0, 0)] - k) / k).abs() < 1e-13);
        assert!(sol.poles[0].re < 0.0);
    }
}

#[test]
fn a_zero_b_identity_cases() {
    // DARE: with A = 0 the future does not depend on x, so S = Q and K = 0.
    let q = m(2, 2, &[2.0, 0.5, 0.5, 1.0]);
    let r = m(2, 2, &[1.0, 0.2, 0.2, 3.0]);
    let sol = dlqr(
        &DMatrix::zeros(2, 2),
        &DMatrix::identity(2, 2),
        &q,
        &r,
        None,
    )
    .unwrap();
    assert!((&sol.s - &q).amax() < 1e-15);
    assert!(sol.k.amax() < 1e-15);
    // CARE: S R^-1 S = Q; for scalar q, r: s = sqrt(q r), k = sqrt(q / r).
    let sol = lqr(&scalar(0.0), &scalar(1.0), &scalar(9.0), &scalar(4.0), None).unwrap();
    assert!((sol.s[(0, 0)] - 6.0).abs() < 1e-13);
    assert!((sol.k[(0, 0)] - 1.5).abs() < 1e-13);
    // CARE with A = 0, B = I, R = I, Q = diag: S = sqrt(Q).
    let q = DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&[4.0, 0.25, 100.0]));
    let sol = care(
        &DMatrix::zeros(3, 3),
        &DMatrix::identity(3, 3),
        &q,
        &DMatrix::identity(3, 3),
        None,
    )
    .unwrap();
    let sqrt_q = q.map(f64::sqrt);
    assert!((&sol.s - sqrt_q).amax() < 1e-12);
}

#[test]
fn double_integrator_lqr_closed_form() {
    // Q = diag(q1, q2), R = 1: S = [[sqrt(q1) c, sqrt(q1)], [sqrt(q1), c]] with
    // c = sqrt(q2 + 2 sqrt(q1)); K = [sqrt(q1), c].
    let a = m(2, 2, &[0.0, 1.0, 0.0, 0.0]);
    let b = m(2, 1, &[0.0, 1.0]);
    for &(q1, q2) in &[(1.0, 1.0), (100.0, 0.0), (0.01, 5.0)] {
        let q = m(2, 2, &[q1, 0.0, 0.0, q2]);
        let sol = lqr(&a, &b, &q, &scalar(1.0), None).unwrap();
        let c = (q2 + 2.0 * f64::sqrt(q1)).sqrt();
        let k = m(1, 2, &[q1.sqrt(), c]);
        assert!((&sol.k - k).amax() < 1e-11, "{}", sol.k);
        assert!(sol.residual < 1e-13);
    }
}

/// A well-conditioned 4-state, 2-input discrete plant, unstable.
fn plant4() -> (DMatrix<f64>, DMatrix<f64>) {
    let a = m(
        4,
        4,
        &[
            1.02, 0.1, 0.0, 0.03, //
            0.2, 0.97, -0.1, 0.0, //
            0.0, 0.05, 1.1, 0.1, //
            -0.03, 0.0, 0.2, 0.9,
        ],
    );
    let b = m(4, 2, &[0.0, 0.1, 0.1, 0.0, 0.0, 0.05, 0.2, 0.3]);
    (a, b)
}

#[test]
fn well_conditioned_residuals_are_below_1e_12() {
    let (a, b) = plant4();
    let q = DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&[1.0, 2.0, 0.5, 3.0]));
    let r = m(2, 2, &[1.0, 0.1, 0.1, 2.0]);
    let zero = DMatrix::zeros(4, 2);
    let d = dlqr(&a, &b, &q, &r, None).unwrap();
    assert!(dare_residual(&a, &b, &q, &r, &zero, &d.s) < 1e-12);
    assert!(d.residual < 1e-12);
    assert!(d.poles.iter().all(|p| p.norm() < 1.0));
    let c = lqr(&a, &b, &q, &r, None).unwrap();
    assert!(care_residual(&a, &b, &q, &r, &zero, &c.s) < 1e-12);
    assert!(c.residual < 1e-12);
    assert!(c.poles.iter().all(|p| p.re < 0.0));
    // python-control's K: (B'SB + R)^-1 B'SA and R^-1 B'S.
    let kd = (b.transpose() * &d.s * &b + &r).try_inverse().unwrap() * b.transpose() * &d.s * &a;
    assert!((&d.k - kd).amax() < 1e-12 * d.k.amax());
    let kc = r.clone().try_inverse().unwrap() * b.transpose() * &c.s;
    assert!((&c.k - kc).amax() < 1e-12 * c.k.amax());
}

#[test]
fn the_lqr_gain_is_optimal_against_perturbations() {
    // The DLQR cost from x0 is x0' S x0; any other stabilizing gain costs more. Check
    // by summing the cost of the closed loop directly.
    let (a, b) = plant4();
    let q = DMatrix::<f64>::identity(4, 4);
    let r = DMatrix::<f64>::identity(2, 2);
    let d = dlqr(&a, &b, &q, &r, None).unwrap();
    let x0 = nalgebra::DVector::from_row_slice(&[1.0, -0.5, 0.3, 0.8]);
    let cost = |k: &DMatrix<f64>| {
        let mut x = x0.clone();
        let mut total = 0.0;
        for _ in 0..5000 {
            let u = -(k * &x);
            total += x.dot(&(&q * &x)) + u.dot(&(&r * &u));
            x = &a * &x + &b * u;
        }
        total
    };
    let optimal = cost(&d.k);
    assert!((optimal - x0.dot(&(&d.s * &x0))).abs() < 1e-9 * optimal);
    for (i, j) in [(0, 0), (1, 2), (0, 3)] {
        let mut k = d.k.clone();
        k[(i, j)] += 1e-2;
        assert!(cost(&k) > optimal);
    }
}

#[test]
fn cross_term_equals_the_transformed_problem() {
    let (a, b) = plant4();
    let q = DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&[2.0, 2.0, 1.0, 3.0]));
    let r = m(2, 2, &[1.0, 0.1, 0.1, 2.0]);
    let n = m(4, 2, &[0.1, 0.0, 0.0, 0.2, -0.1, 0.1, 0.05, 0.0]);
    let r_inv = r.clone().try_inverse().unwrap();
    let a_t = &a - &b * &r_inv * n.transpose();
    let q_t = &q - &n * &r_inv * n.transpose();
    // Discrete.
    let with_n = dlqr(&a, &b, &q, &r, Some(&n)).unwrap();
    let plain = dlqr(&a_t, &b, &q_t, &r, None).unwrap();
    assert!((&with_n.s - &plain.s).amax() < 1e-12 * plain.s.amax());
    // u = -K~ x - R^-1 N' x.
    let k_expected = &plain.k + &r_inv * n.transpose();
    assert!((&with_n.k - &k_expected).amax() < 1e-12 * with_n.k.amax());
    assert!(dare_residual(&a, &b, &q, &r, &n, &with_n.s) < 1e-12);
    // Continuous.
    let with_n = lqr(&a, &b, &q, &r, Some(&n)).unwrap();
    let plain = lqr(&a_t, &b, &q_t, &r, None).unwrap();
    // Both residuals are ~1e-13; this CARE (A near I, slow closed loop) amplifies them
    // about a hundredfold in S, hence 1e-10 here against 1e-12 for the DARE.
    assert!((&with_n.s - &plain.s).amax() < 1e-10 * plain.s.amax());
    let k_expected = &plain.k + &r_inv * n.transpose();
    assert!((&with_n.k - &k_expected).amax() < 1e-10 * with_n.k.amax());
    assert!(care_residual(&a, &b, &q, &r, &n, &with_n.s) < 1e-12);
}

#[test]
fn undetectable_unstable_mode_still_gives_the_stabilizing_solution() {
    // Q = 0 with an unstable scalar mode: S = a^2 - 1 (b = r = 1), the minimum-energy
    // stabilizer, which the doubling iteration from S = 0 alone would miss.
    let sol = dlqr(&scalar(2.0), &scalar(1.0), &scalar(0.0), &scalar(1.0), None).unwrap();
    assert!((sol.s[(0, 0)] - 3.0).abs() < 1e-12, "{}", sol.s);
    assert!((sol.poles[0].re - 0.5).abs() < 1e-12);
    // CARE: s = 2 a r / b^2, closed loop -a.
    let sol = lqr(&scalar(2.0), &scalar(1.0), &scalar(0.0), &scalar(1.0), None).unwrap();
    assert!((sol.s[(0, 0)] - 4.0).abs() < 1e-12);
    assert!((sol.poles[0].re + 2.0).abs() < 1e-12);
}

/// A random stabilizable pair: random A, B; when the staircase says "not stabilizable"
/// (rare for random data) another draw is taken.
fn random_problem(
    rng: &mut ChaCha8Rng,
) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
    let n = rng.random_range(2..=8);
    let nu = rng.random_range(1..=3.min(n));
    let spread: f64 = rng.random_range(0.3..1.5);
    let a = DMatrix::from_fn(n, n, |_, _| rng.random_range(-1.0..1.0) * spread);
    let b = DMatrix::from_fn(n, nu, |_, _| rng.random_range(-1.0..1.0));
    // Q = L L' + 0.01 I (PSD, sometimes low rank plus a floor), R = M M' + 0.1 I.
    let rank = rng.random_range(1..=n);
    let l = DMatrix::from_fn(n, rank, |_, _| rng.random_range(-1.0..1.0));
    let q = &l * l.transpose() + DMatrix::identity(n, n) * 0.01;
    let mm = DMatrix::from_fn(nu, nu, |_, _| rng.random_range(-1.0..1.0));
    let r = &mm * mm.transpose() + DMatrix::identity(nu, nu) * 0.1;
    (a, b, q, r)
}

/// Above 8 states the doubling iteration runs on heap matrices, through the same loops
/// with run-time lengths and the general elimination: its solutions must satisfy the
/// equation as those of the fixed sizes do.
#[test]
fn dare_on_heap_matrices_beyond_eight_states() {
    let mut rng = ChaCha8Rng::seed_from_u64(20_261_224);
    for n in 9..=14 {
        let nu = 1 + n % 3;
        let a = DMatrix::from_fn(n, n, |_, _| rng.random_range(-1.0..1.0) * 0.5);
        let b = DMatrix::from_fn(n, nu, |_, _| rng.random_range(-1.0..1.0));
        let l = DMatrix::from_fn(n, n, |_, _| rng.random_range(-1.0..1.0));
        let q = &l * l.transpose() + DMatrix::identity(n, n) * 0.01;
        let r = DMatrix::identity(nu, nu);
        let d = dlqr(&a, &b, &q, &r, None)
            .unwrap_or_else(|e| panic!("dlqr failed at {n} states: {e}\nA = {a}B = {b}"));
        let res = dare_residual(&a, &b, &q, &r, &DMatrix::zeros(n, nu), &d.s);
        assert!(res < 1e-12, "DARE residual {res:e} at {n} states");
        assert!(
            d.poles.iter().all(|p| p.norm() < 1.0),
            "unstable at {n} states"
        );
        // The gain is the one of the returned S: K = (B'SB + R)^-1 B'SA.
        let Some(k) = (b.transpose() * &d.s * &b + &r)
            .lu()
            .solve(&(b.transpose() * &d.s * &a))
        else {
            panic!("B'SB + R is singular at {n} states");
        };
        assert!(
            (&k - &d.k).amax() < 1e-9 * k.amax().max(1.0),
            "gain at {n} states"
        );
    }
}

#[test]
fn random_stabilizable_systems_dare_and_care() {
    let mut rng = ChaCha8Rng::seed_from_u64(20_261_215);
    let mut solved = 0;
    let mut worst_d: f64 = 0.0;
    let mut worst_c: f64 = 0.0;
    while solved < 200 {
        let (a, b, q, r) = random_problem(&mut rng);
        let n = a.nrows();
        let zero = DMatrix::zeros(n, b.ncols());
        let d = match dlqr(&a, &b, &q, &r, None) {
            Ok(d) => d,
            // Random pairs are almost surely controllable; a rejected one must say why.
            Err(ControlError::NotStabilizable { .. }) => continue,
            Err(e) => panic!("dlqr failed on a random system: {e}\nA = {a}B = {b}"),
        };
        let res = dare_residual(&a, &b, &q, &r, &zero, &d.s);
        worst_d = worst_d.max(res);
        assert!(res < 1e-10, "DARE residual {res:e} for A = {a}B = {b}");
        assert!(d.poles.iter().all(|p| p.norm() < 1.0));
        assert!((&d.s - d.s.transpose()).amax() == 0.0);
        assert!(min_symmetric_eigenvalue(&d.s) > -1e-12 * d.s.amax());

        let c = lqr(&a, &b, &q, &r, None)
            .unwrap_or_else(|e| panic!("lqr failed on a random system: {e}\nA = {a}B = {b}"));
        let res = care_residual(&a, &b, &q, &r, &zero, &c.s);
        worst_c = worst_c.max(res);
        assert!(res < 1e-10, "CARE residual {res:e} for A = {a}B = {b}");
        assert!(c.poles.iter().all(|p| p.re < 0.0));
        assert!((&c.s - c.s.transpose()).amax() == 0.0);
        assert!(min_symmetric_eigenvalue(&c.s) > -1e-12 * c.s.amax());
        solved += 1;
    }
    eprintln!("worst relative residuals: DARE {worst_d:e}, CARE {worst_c:e}");
}

#[test]
fn ten_states_three_inputs() {
    let mut rng = ChaCha8Rng::seed_from_u64(10);
    let n = 10;
    let a = DMatrix::from_fn(n, n, |_, _| rng.random_range(-0.5..0.5)) + DMatrix::identity(n, n);
    let b = DMatrix::from_fn(n, 3, |_, _| rng.random_range(-1.0..1.0));
    let q = DMatrix::identity(n, n);
    let r = DMatrix::identity(3, 3);
    let zero = DMatrix::zeros(n, 3);
    let d = dlqr(&a, &b, &q, &r, None).unwrap();
    assert!(dare_residual(&a, &b, &q, &r, &zero, &d.s) < 1e-12);
    let c = lqr(&a, &b, &q, &r, None).unwrap();
    assert!(care_residual(&a, &b, &q, &r, &zero, &c.s) < 1e-12);
}

#[test]
fn every_error_case_returns_its_error() {
    let (a, b) = plant4();
    let q = DMatrix::<f64>::identity(4, 4);
    let r = DMatrix::<f64>::identity(2, 2);
    type Solver = fn(
        &DMatrix<f64>,
        &DMatrix<f64>,
        &DMatrix<f64>,
        &DMatrix<f64>,
        Option<&DMatrix<f64>>,
    ) -> Result<standstill_control::riccati::RiccatiSolution, ControlError>;
    for (solve, continuous) in [(dare as Solver, false), (care as Solver, true)] {
        // Shapes.
        assert!(matches!(
            solve(&DMatrix::zeros(4, 3), &b, &q, &r, None),
            Err(ControlError::Shape { .. })
        ));
        assert!(matches!(
            solve(&a, &DMatrix::zeros(3, 2), &q, &r, None),
            Err(ControlError::Shape { .. })
        ));
        assert!(matches!(
            solve(&a, &b, &DMatrix::identity(3, 3), &r, None),
            Err(ControlError::Shape { .. })
        ));
        assert!(matches!(
            solve(&a, &b, &q, &DMatrix::identity(1, 1), None),
            Err(ControlError::Shape { .. })
        ));
        assert!(matches!(
            solve(&a, &b, &q, &r, Some(&DMatrix::zeros(4, 1))),
            Err(ControlError::Shape { .. })
        ));
        // Non-finite.
        let mut bad = a.clone();
        bad[(0, 0)] = f64::NAN;
        assert!(matches!(
            solve(&bad, &b, &q, &r, None),
            Err(ControlError::NonFinite { what: "a" })
        ));
        let mut bad_q = q.clone();
        bad_q[(1, 1)] = f64::INFINITY;
        assert!(matches!(
            solve(&a, &b, &bad_q, &r, None),
            Err(ControlError::NonFinite { what: "q" })
        ));
        let mut bad_n = DMatrix::zeros(4, 2);
        bad_n[(3, 1)] = f64::NAN;
        assert!(matches!(
            solve(&a, &b, &q, &r, Some(&bad_n)),
            Err(ControlError::NonFinite { what: "n" })
        ));
        // R not positive definite: indefinite, and singular.
        assert!(matches!(
            solve(&a, &b, &q, &m(2, 2, &[1.0, 2.0, 2.0, 1.0]), None),
            Err(ControlError::RNotPositiveDefinite)
        ));
        // A singular R: the continuous equation needs R^-1; the discrete one is solved
        // (tests/riccati_singular.rs).
        let singular = solve(&a, &b, &q, &m(2, 2, &[1.0, 0.0, 0.0, 0.0]), None);
        if continuous {
            assert!(matches!(singular, Err(ControlError::RNotPositiveDefinite)));
        } else {
            assert!(singular.is_ok(), "{singular:?}");
        }
        // Non-symmetric weights.
        let mut skew_q = q.clone();
        skew_q[(0, 1)] = 0.5;
        assert!(matches!(
            solve(&a, &b, &skew_q, &r, None),
            Err(ControlError::InvalidArgument { what: "q", .. })
        ));
        // Q not PSD; and Q PSD but Q - N R^-1 N' not: not refused, solved when the
        // stabilizing solution exists (checked in riccati_indefinite.rs), else the
        // error says that there is none.
        let indefinite =
            DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&[1.0, 1.0, -0.1, 1.0]));
        let big_n = m(4, 2, &[2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        for (weight, cross) in [(&indefinite, None), (&q, Some(&big_n))] {
            match solve(&a, &b, weight, &r, cross) {
                Ok(solution) => assert!(solution.residual < 1e-8),
                Err(ControlError::NoStabilizingSolution { .. }) => {}
                other => panic!("expected a solution or NoStabilizingSolution, got {other:?}"),
            }
        }
    }
    // Not stabilizable: an unstable mode the input does not reach.
    let a_unreached = m(2, 2, &[0.5, 0.0, 0.0, 1.5]);
    let b_first = m(2, 1, &[1.0, 0.0]);
    let q2 = DMatrix::<f64>::identity(2, 2);
    match dare(&a_unreached, &b_first, &q2, &scalar(1.0), None) {
        Err(ControlError::NotStabilizable { mode }) => assert!(mode.contains("1.5")),
        other => panic!("expected NotStabilizable, got {other:?}"),
    }
    // Continuous: the unreached mode at +0.5 (at -0.5 it would be fine).
    let a_unreached = m(2, 2, &[-1.0, 0.0, 0.0, 0.5]);
    assert!(matches!(
        care(&a_unreached, &b_first, &q2, &scalar(1.0), None),
        Err(ControlError::NotStabilizable { .. })
    ));
    let a_fine = m(2, 2, &[1.0, 0.0, 0.0, -0.5]);
    assert!(care(&a_fine, &b_first, &q2, &scalar(1.0), None).is_ok());
    // No stabilizing solution: a mode on the unit circle (imaginary axis) that Q does not
    // see. The solvers must stop with an error, not loop or return a non-stabilizing S.
    let on_circle = dare(&scalar(1.0), &scalar(1.0), &scalar(0.0), &scalar(1.0), None);
    assert!(
        matches!(
            on_circle,
            Err(ControlError::Inaccurate { .. } | ControlError::NoConvergence { .. })
        ),
        "{on_circle:?}"
    );
    let on_axis = care(&scalar(0.0), &scalar(1.0), &scalar(0.0), &scalar(1.0), None);
    assert!(on_axis.is_err(), "{on_axis:?}");
}

/// The paper's DLQR study as the preset holds it: the printed discrete (A, B) of the
/// motor model (dt = 0.01 s), and the weights Q, R.
fn papers_dlqr_study() -> (
    standstill_dynamics::DlqrParams,
    DMatrix<f64>,
    DMatrix<f64>,
    DMatrix<f64>,
    DMatrix<f64>,
) {
    let study = standstill_dynamics::builtin_preset("small-bike-lateral")
        .unwrap()
        .dlqr
        .unwrap();
    let plant = study.printed_plant.clone().unwrap();
    let a = DMatrix::from_fn(5, 5, |i, j| plant.a[i][j]);
    let b = m(5, 1, &plant.b);
    let q = DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&study.q_diag));
    let r = scalar(study.r);
    (study, a, b, q, r)
}

#[test]
fn the_papers_printed_plant_with_the_papers_weights() {
    // Q spans eight decades, a hard but stabilizable case.
    let (_, a, b, q, r) = papers_dlqr_study();
    let d = dlqr(&a, &b, &q, &r, None).unwrap();
    let res = dare_residual(&a, &b, &q, &r, &DMatrix::zeros(5, 1), &d.s);
    eprintln!(
        "printed plant: K = {}residual {res:e}, poles {:?}",
        d.k, d.poles
    );
    assert!(res < 1e-12, "{res:e}");
    assert!(d.poles.iter().all(|p| p.norm() < 1.0));
}

#[test]
fn dlqr_on_the_discretized_motor_model_with_the_papers_weights() {
    use standstill_dynamics::nalgebra::SVector;
    use standstill_dynamics::{BikeParams, LateralBike, WithMotor, builtin_preset, c2d, linearize};
    let preset = builtin_preset("small-bike-lateral").unwrap();
    let BikeParams::Lateral(params) = preset.bike else {
        panic!("small-bike-lateral is not a lateral-pendulum bike");
    };
    let model = WithMotor::new(LateralBike::new(params), preset.motor);
    let (a, b) = linearize(&model, &SVector::zeros(), &SVector::zeros());
    let a = DMatrix::from_column_slice(5, 5, a.as_slice());
    let b = DMatrix::from_column_slice(5, 1, b.as_slice());
    let (study, _, _, q, r) = papers_dlqr_study();
    let (ad, bd) = c2d(&a, &b, study.dt_s).unwrap();
    assert!(standstill_control::analysis::is_controllable(&ad, &bd).unwrap());
    let d = dlqr(&ad, &bd, &q, &r, None).unwrap();
    let res = dare_residual(&ad, &bd, &q, &r, &DMatrix::zeros(5, 1), &d.s);
    assert!(res < 1e-12, "{res:e}");
    assert!(d.poles.iter().all(|p| p.norm() < 1.0));
}

#[test]
fn a_plant_that_stalls_an_uncapped_schur_iteration_still_terminates() {
    // A cyclic shift (all eigenvalues of modulus 1.2, nalgebra issue 611's structure):
    // the stabilizability check and the closed-loop check both need its eigenvalues.
    let n = 11;
    let mut a = DMatrix::<f64>::zeros(n, n);
    a[(0, n - 1)] = 1.2f64.powi(n as i32);
    for i in 1..n {
        a[(i, i - 1)] = 1.0;
    }
    let mut b = DMatrix::<f64>::zeros(n, 1);
    b[(0, 0)] = 1.0;
    let q = DMatrix::identity(n, n);
    let r = scalar(1.0);
    let d = dlqr(&a, &b, &q, &r, None).unwrap();
    let res = dare_residual(&a, &b, &q, &r, &DMatrix::zeros(n, 1), &d.s);
    assert!(res < 1e-10, "{res:e}");
    assert!(d.poles.iter().all(|p| p.norm() < 1.0));
}

/// The doubling iteration runs on fixed-size matrices up to 8 states and on heap
/// matrices beyond: two copies of the 5-state motor plant side by side (10 states, two
/// inputs, block-diagonal weights) decouple, so the heap path's solution must hold the
/// fixed-size path's solution in both diagonal blocks and zeros elsewhere.
#[test]
fn fixed_size_and_heap_doubling_agree() {
    use standstill_dynamics::nalgebra::SVector;
    use standstill_dynamics::{BikeParams, LateralBike, WithMotor, builtin_preset, c2d, linearize};
    let preset = builtin_preset("small-bike-lateral").unwrap();
    let BikeParams::Lateral(params) = preset.bike else {
        panic!("small-bike-lateral is not a lateral-pendulum bike");
    };
    let model = WithMotor::new(LateralBike::new(params), preset.motor);
    let (a, b) = linearize(&model, &SVector::zeros(), &SVector::zeros());
    let a = DMatrix::from_column_slice(5, 5, a.as_slice());
    let b = DMatrix::from_column_slice(5, 1, b.as_slice());
    let (study, _, _, q, r) = papers_dlqr_study();
    let (ad, bd) = c2d(&a, &b, study.dt_s).unwrap();
    let single = dare(&ad, &bd, &q, &r, None).unwrap();
    let double = |m: &DMatrix<f64>| {
        let (rows, cols) = m.shape();
        let mut out = DMatrix::zeros(2 * rows, 2 * cols);
        out.view_mut((0, 0), (rows, cols)).copy_from(m);
        out.view_mut((rows, cols), (rows, cols)).copy_from(m);
        out
    };
    let both = dare(&double(&ad), &double(&bd), &double(&q), &double(&r), None).unwrap();
    let scale = single.s.amax();
    for corner in [0, 5] {
        let block = both.s.view((corner, corner), (5, 5)).into_owned();
        let diff = (&block - &single.s).amax() / scale;
        assert!(diff < 1e-10, "block at {corner} differs by {diff:e}");
    }
    assert!(both.s.view((0, 5), (5, 5)).amax() <= 1e-10 * scale);
}
