//! The DARE with a singular input weight `R`: closed forms where the equation has one
//! (`R = 0` with an invertible `B` gives `S = Q` and the dead-beat gain), the residual
//! computed here independently of the solver, and continuity in `R`.
#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use nalgebra::{DMatrix, DVector};
use standstill_control::ControlError;
use standstill_control::riccati::{care, dare, dlqr};

fn m(rows: usize, cols: usize, entries: &[f64]) -> DMatrix<f64> {
    DMatrix::from_row_slice(rows, cols, entries)
}

/// The DARE residual with cross term, relative to the sum of its terms' norms, written
/// without the solver's transformation (explicit inverse of `B'SB + R`).
fn residual(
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
    (&ats_a - s - &term + q).norm() / (ats_a.norm() + s.norm() + term.norm() + q.norm())
}

#[test]
fn zero_weight_with_an_invertible_input_is_dead_beat() {
    // With R = 0 and B invertible, S = Q solves the DARE (A'QA - A'QB (B'QB)^-1 B'QA = 0)
    // and K = B^-1 A puts every pole at zero.
    let a = m(2, 2, &[1.2, 0.3, -0.1, 0.9]);
    let b = m(2, 2, &[1.0, 0.2, 0.0, 0.5]);
    let q = m(2, 2, &[2.0, 0.3, 0.3, 1.0]);
    let r = DMatrix::zeros(2, 2);
    let design = dlqr(&a, &b, &q, &r, None).unwrap();
    assert!((&design.s - &q).amax() < 1e-12, "{}", design.s);
    let dead_beat = b.clone().try_inverse().unwrap() * &a;
    assert!((&design.k - &dead_beat).amax() < 1e-12, "{}", design.k);
    assert!(
        design.poles.iter().all(|p| p.norm() < 1e-6),
        "{:?}",
        design.poles
    );
}

#[test]
fn scalar_zero_weight_gives_s_equal_q() {
    // s = a^2 s - a^2 b^2 s^2 / (b^2 s) + q = q.
    for (a, b, q) in [(1.5, 0.5, 2.0), (0.5, 2.0, 0.1), (-3.0, 1.0, 7.0)] {
        let sol = dare(
            &DMatrix::from_element(1, 1, a),
            &DMatrix::from_element(1, 1, b),
            &DMatrix::from_element(1, 1, q),
            &DMatrix::zeros(1, 1),
            None,
        )
        .unwrap();
        assert!((sol.s[(0, 0)] - q).abs() < 1e-12 * q, "a {a}: {}", sol.s);
    }
}

/// A 4-state, 2-input unstable plant whose second input carries no cost.
fn plant() -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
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
    let q = DMatrix::from_diagonal(&DVector::from_row_slice(&[1.0, 2.0, 0.5, 3.0]));
    let r = m(2, 2, &[1.0, 0.0, 0.0, 0.0]);
    (a, b, q, r)
}

#[test]
fn a_singular_weight_satisfies_the_equation_and_stabilizes() {
    let (a, b, q, r) = plant();
    let n_cross = m(4, 2, &[0.1, 0.0, 0.0, 0.05, 0.02, 0.0, 0.0, 0.1]);
    for n in [None, Some(&n_cross)] {
        let design = dlqr(&a, &b, &q, &r, n).unwrap();
        let zero = DMatrix::zeros(4, 2);
        let res = residual(&a, &b, &q, &r, n.unwrap_or(&zero), &design.s);
        assert!(res < 1e-12, "residual {res:e}");
        assert!(design.residual < 1e-12);
        assert!(design.poles.iter().all(|p| p.norm() < 1.0));
        // The gain is the one the solution defines.
        let bt_s = b.transpose() * &design.s;
        let k = (&bt_s * &b + &r).try_inverse().unwrap()
            * (&bt_s * &a + n.unwrap_or(&zero).transpose());
        assert!((&k - &design.k).amax() < 1e-9 * k.amax());
    }
}

#[test]
fn the_solution_is_continuous_in_the_weight() {
    // S(R + delta) - S(R) = O(delta): a definite weight close to the singular one, solved
    // by the ordinary path, gives nearly the same solution.
    let (a, b, q, r) = plant();
    let singular = dare(&a, &b, &q, &r, None).unwrap();
    for delta in [1e-6, 1e-8] {
        let near = &r + DMatrix::identity(2, 2) * delta;
        let definite = dare(&a, &b, &q, &near, None).unwrap();
        let diff = (&definite.s - &singular.s).amax() / singular.s.amax();
        assert!(diff < 1e3 * delta, "delta {delta:e}: {diff:e}");
        assert!(diff > 0.0);
    }
}

#[test]
fn an_indefinite_weight_is_still_refused() {
    let (a, b, q, _) = plant();
    let indefinite = m(2, 2, &[1.0, 0.0, 0.0, -1e-3]);
    assert!(matches!(
        dare(&a, &b, &q, &indefinite, None),
        Err(ControlError::RNotPositiveDefinite)
    ));
    // The continuous equation needs R^-1: a singular R stays an error there.
    assert!(matches!(
        care(&a, &b, &q, &m(2, 2, &[1.0, 0.0, 0.0, 0.0]), None),
        Err(ControlError::RNotPositiveDefinite)
    ));
}

#[test]
fn an_input_that_costs_nothing_and_acts_on_nothing_is_no_solution() {
    // The second input reaches no state: B'SB + R has a zero row at any S, so no gain
    // is defined (scipy's pencil is singular too).
    let (a, _, q, r) = plant();
    let b = m(4, 2, &[0.0, 0.0, 0.1, 0.0, 0.0, 0.0, 0.2, 0.0]);
    let err = dare(&a, &b, &q, &r, None).unwrap_err();
    assert!(
        matches!(err, ControlError::NoStabilizingSolution { .. }),
        "{err:?}"
    );
}
