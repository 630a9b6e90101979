//! Multi-input pole placement (`place_robust`, and `place` with several inputs) against
//! an oracle: the eigenvalues of `A - B K` computed by nalgebra's own Schur form, the
//! eigenvector equation `(A - B K) X = X diag(poles)` checked as a residual, and the
//! condition number recomputed as `||X||_2 ||X^-1||_2`.
#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use nalgebra::{DMatrix, Schur};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use standstill_control::placement::{PlaceSettings, Placement, place, place_robust};
use standstill_control::{Complex64, ControlError};

fn real(x: f64) -> Complex64 {
    Complex64::new(x, 0.0)
}

/// Eigenvalues by nalgebra's Schur form directly (not the crate's solver).
fn oracle_eigenvalues(m: &DMatrix<f64>) -> Vec<Complex64> {
    Schur::new(m.clone())
        .complex_eigenvalues()
        .iter()
        .copied()
        .collect()
}

/// Largest distance from a requested pole to its nearest unused achieved one, relative
/// to max(|pole|, 1).
fn worst_pole_error(achieved: &[Complex64], requested: &[Complex64]) -> f64 {
    let mut used = vec![false; achieved.len()];
    let mut worst: f64 = 0.0;
    for p in requested {
        let (i, d) = achieved
            .iter()
            .enumerate()
            .filter(|(i, _)| !used[*i])
            .map(|(i, z)| (i, (z - p).norm()))
            .min_by(|x, y| x.1.total_cmp(&y.1))
            .unwrap();
        used[i] = true;
        worst = worst.max(d / p.norm().max(1.0));
    }
    worst
}

/// `||X||_2 ||X^-1||_2`, each 2-norm the largest singular value.
fn oracle_condition(x: &DMatrix<Complex64>) -> f64 {
    let norm2 = |m: &DMatrix<Complex64>| m.clone().svd(false, false).singular_values.max();
    norm2(x) * norm2(&x.clone().try_inverse().unwrap())
}

/// Checks a placement against the oracle; returns the relative pole error.
fn check(a: &DMatrix<f64>, b: &DMatrix<f64>, poles: &[Complex64], placed: &Placement) -> f64 {
    let n = a.nrows();
    assert_eq!(placed.gain.shape(), (b.ncols(), n));
    let closed = a - b * &placed.gain;
    let err = worst_pole_error(&oracle_eigenvalues(&closed), poles);
    // The eigenvectors are eigenvectors, of unit length, for the listed poles.
    let x = &placed.eigenvectors;
    let lambda = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&placed.poles));
    let residual = (closed.map(|v| Complex64::new(v, 0.0)) * x - x * lambda).norm();
    assert!(
        residual < 1e-8 * closed.norm().max(1.0),
        "eigenvector residual {residual:e}"
    );
    for j in 0..n {
        assert!((x.column(j).norm() - 1.0).abs() < 1e-12);
    }
    let kappa = oracle_condition(x);
    assert!(
        (placed.condition_number - kappa).abs() <= 1e-8 * kappa,
        "condition {} vs oracle {kappa}",
        placed.condition_number
    );
    assert!(placed.condition_number >= 1.0 - 1e-12);
    // computed_poles[i] is the achieved eigenvalue of poles[i].
    for (z, p) in placed.computed_poles.iter().zip(&placed.poles) {
        assert!((z - p).norm() < 1e-6 * p.norm().max(1.0), "{z} for {p}");
    }
    // The order: real poles ascending, then the pairs, positive imaginary part first.
    let first_complex = placed.poles.iter().position(|p| p.im != 0.0).unwrap_or(n);
    assert!(
        placed.poles[..first_complex]
            .windows(2)
            .all(|w| w[0].re <= w[1].re)
    );
    assert!(
        placed.poles[first_complex..]
            .chunks(2)
            .all(|c| c[0].im > 0.0 && c[1] == c[0].conj())
    );
    err
}

/// `count` poles in the left half-plane, at least 0.3 apart, some in conjugate pairs.
fn random_poles(rng: &mut ChaCha8Rng, count: usize, complex: bool) -> Vec<Complex64> {
    let mut poles: Vec<Complex64> = Vec::new();
    while poles.len() < count {
        let candidate = if complex && poles.len() + 2 <= count && rng.random_bool(0.5) {
            Complex64::new(-rng.random_range(0.5..3.0), rng.random_range(0.3..2.0))
        } else {
            real(-rng.random_range(0.5..4.0))
        };
        if poles.iter().any(|p| (p - candidate).norm() < 0.3) {
            continue;
        }
        poles.push(candidate);
        if candidate.im != 0.0 {
            poles.push(candidate.conj());
        }
    }
    poles
}

#[test]
fn random_multi_input_systems_meet_the_oracle() {
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let mut worst: f64 = 0.0;
    for trial in 0..200 {
        let n = 2 + trial % 7;
        let m = 2 + (trial / 7) % 2.min(n - 1).max(1);
        let m = m.min(n);
        let a = DMatrix::from_fn(n, n, |_, _| rng.random_range(-1.0..1.0));
        let b = DMatrix::from_fn(n, m, |_, _| rng.random_range(-1.0..1.0));
        let poles = random_poles(&mut rng, n, trial % 2 == 0);
        let placed = place_robust(&a, &b, &poles, &PlaceSettings::default())
            .unwrap_or_else(|e| panic!("trial {trial}: {e}\nA = {a}B = {b}poles {poles:?}"));
        let err = check(&a, &b, &poles, &placed);
        assert!(err < 1e-8, "trial {trial}: relative pole error {err:e}");
        worst = worst.max(err);
        // `place` returns the same gain.
        let k = place(&a, &b, &poles).unwrap();
        assert!((&k - &placed.gain).norm() <= 1e-12 * k.norm());
    }
    eprintln!("worst relative pole error over 200 multi-input systems: {worst:e}");
}

#[test]
fn the_iteration_improves_the_conditioning() {
    // The same problems without sweeps (the generic starting vectors) and with them.
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let (mut before, mut after) = (0.0, 0.0);
    for _ in 0..20 {
        let (n, m) = (6, 2);
        let a = DMatrix::from_fn(n, n, |_, _| rng.random_range(-1.0..1.0));
        let b = DMatrix::from_fn(n, m, |_, _| rng.random_range(-1.0..1.0));
        let poles = random_poles(&mut rng, n, false);
        let start = PlaceSettings {
            max_iterations: 0,
            rtol: 1e-3,
        };
        let long = PlaceSettings {
            max_iterations: 200,
            rtol: 1e-8,
        };
        let p0 = place_robust(&a, &b, &poles, &start).unwrap();
        let p1 = place_robust(&a, &b, &poles, &long).unwrap();
        check(&a, &b, &poles, &p1);
        assert_eq!(p0.iterations, 0);
        assert!(p1.iterations >= 1 && p1.converged);
        assert!(p1.last_change < 1e-8);
        before += p0.condition_number.ln();
        after += p1.condition_number.ln();
    }
    assert!(
        after < before,
        "mean log condition {after} not below {before}"
    );
}

#[test]
fn a_square_invertible_b_gets_orthogonal_eigenvectors() {
    // With B invertible every vector is admissible: the best X is unitary.
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let n = 4;
    let a = DMatrix::from_fn(n, n, |_, _| rng.random_range(-1.0..1.0));
    let b = DMatrix::from_fn(n, n, |_, _| rng.random_range(-1.0..1.0));
    for poles in [
        vec![real(-1.0), real(-2.0), real(-3.0), real(-4.0)],
        vec![
            real(-1.0),
            real(-2.0),
            Complex64::new(-1.0, 2.0),
            Complex64::new(-1.0, -2.0),
        ],
    ] {
        let placed = place_robust(&a, &b, &poles, &PlaceSettings::default()).unwrap();
        assert!(check(&a, &b, &poles, &placed) < 1e-10);
        assert!(
            placed.condition_number < 1.0 + 1e-6,
            "condition {}",
            placed.condition_number
        );
    }
}

#[test]
fn repeated_poles_up_to_the_rank_of_b() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let (n, m) = (5, 2);
    let a = DMatrix::from_fn(n, n, |_, _| rng.random_range(-1.0..1.0));
    let b = DMatrix::from_fn(n, m, |_, _| rng.random_range(-1.0..1.0));
    // Twice -2 and twice the pair -1 +- 1i: allowed with two inputs, and the closed loop
    // is diagonalizable (two independent eigenvectors per repeated pole).
    let pair = Complex64::new(-1.0, 1.0);
    let poles = [real(-2.0), real(-2.0), pair, pair.conj(), real(-3.0)];
    let placed = place_robust(&a, &b, &poles, &PlaceSettings::default()).unwrap();
    assert!(check(&a, &b, &poles, &placed) < 1e-8);
    assert!(placed.condition_number.is_finite());
    let poles = [
        real(-2.0),
        real(-2.0),
        real(-3.0),
        Complex64::new(-1.0, 1.0),
        Complex64::new(-1.0, -1.0),
    ];
    let twice_pair = [pair, pair.conj(), pair, pair.conj(), real(-3.0)];
    let placed = place_robust(&a, &b, &twice_pair, &PlaceSettings::default()).unwrap();
    assert!(check(&a, &b, &twice_pair, &placed) < 1e-8);
    assert!(place_robust(&a, &b, &poles, &PlaceSettings::default()).is_ok());
    // Three times: more than rank(B) = 2.
    let thrice = [real(-2.0), real(-2.0), real(-2.0), real(-3.0), real(-4.0)];
    match place(&a, &b, &thrice) {
        Err(ControlError::PoleMultiplicity {
            multiplicity: 3,
            rank: 2,
            ..
        }) => {}
        other => panic!("expected PoleMultiplicity, got {other:?}"),
    }
}

#[test]
fn a_rank_one_b_is_the_single_input_gain() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let n = 4;
    let a = DMatrix::from_fn(n, n, |_, _| rng.random_range(-1.0..1.0));
    let b1 = DMatrix::from_fn(n, 1, |_, _| rng.random_range(-1.0..1.0));
    // Two inputs along the same direction: B = b1 [2, -1].
    let b = &b1 * DMatrix::from_row_slice(1, 2, &[2.0, -1.0]);
    let poles = [
        real(-1.0),
        real(-2.0),
        Complex64::new(-1.5, 1.0),
        Complex64::new(-1.5, -1.0),
    ];
    let placed = place_robust(&a, &b, &poles, &PlaceSettings::default()).unwrap();
    assert!(check(&a, &b, &poles, &placed) < 1e-8);
    assert_eq!(placed.iterations, 0);
    // The closed loop is the single-input one.
    let k1 = place(&a, &b1, &poles).unwrap();
    let diff = (&b * &placed.gain - &b1 * &k1).norm();
    assert!(diff < 1e-10 * (&b1 * &k1).norm(), "{diff:e}");
    // One input: place_robust reports the conditioning of place's unique gain.
    let single = place_robust(&a, &b1, &poles, &PlaceSettings::default()).unwrap();
    assert_eq!(single.gain, k1);
    check(&a, &b1, &poles, &single);
}

#[test]
fn multi_input_errors() {
    let a = DMatrix::from_row_slice(3, 3, &[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 2.0]);
    let poles = [real(-1.0), real(-2.0), real(-3.0)];
    // Three modes, two of them equal (1, 1), and both inputs reach them along one
    // direction only: not controllable.
    let b = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 1.0, 0.0, 0.0, 1.0]);
    assert!(matches!(
        place(&a, &b, &poles),
        Err(ControlError::NotControllable)
    ));
    assert!(matches!(
        place_robust(&a, &b, &poles, &PlaceSettings::default()),
        Err(ControlError::NotControllable)
    ));
    let b = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 0.0, 1.0, 1.0, 1.0]);
    assert!(place(&a, &b, &poles).is_ok());
    assert!(matches!(
        place(&a, &b, &[real(-1.0), Complex64::new(-1.0, 1.0), real(-3.0)]),
        Err(ControlError::PolesNotConjugate)
    ));
    assert!(matches!(
        place(&a, &DMatrix::zeros(3, 2), &poles),
        Err(ControlError::NotControllable)
    ));
    assert!(matches!(
        place(&a, &DMatrix::zeros(2, 2), &poles),
        Err(ControlError::Shape { .. })
    ));
    let bad = PlaceSettings {
        max_iterations: 5,
        rtol: f64::NAN,
    };
    assert!(matches!(
        place_robust(&a, &b, &poles, &bad),
        Err(ControlError::InvalidArgument { what: "rtol", .. })
    ));
}
