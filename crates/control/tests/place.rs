//! Pole placement: achieved poles against the requested ones (eigenvalues of `A - B K`
//! and the characteristic polynomial), random systems, the paper's 4-state model, and
//! every error case.
#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use nalgebra::DMatrix;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use standstill_control::analysis::eigenvalues;
use standstill_control::placement::place;
use standstill_control::{Complex64, ControlError};

/// Largest relative distance from a requested pole to its matched achieved eigenvalue
/// (greedy nearest matching), relative to max(|pole|, 1).
fn worst_pole_error(achieved: &[Complex64], requested: &[Complex64]) -> f64 {
    assert_eq!(achieved.len(), requested.len());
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

fn real(x: f64) -> Complex64 {
    Complex64::new(x, 0.0)
}

/// The coefficients of prod (s - p), highest power first (real for conjugate-closed
/// poles).
fn poly_from_roots(poles: &[Complex64]) -> Vec<f64> {
    let mut c = vec![Complex64::new(1.0, 0.0)];
    for p in poles {
        let mut next = vec![Complex64::new(0.0, 0.0); c.len() + 1];
        for (i, ci) in c.iter().enumerate() {
            next[i] += ci;
            next[i + 1] -= ci * p;
        }
        c = next;
    }
    c.iter().map(|z| z.re).collect()
}

#[test]
fn companion_form_gain_is_the_coefficient_difference() {
    // Controllable canonical form: A's last row is -a, b = e_n; then A - bK has last row
    // -(a + K), so K = desired coefficients - open-loop coefficients (reversed).
    let open = [2.0, -3.0, 0.5]; // s^3 + 0.5 s^2 - 3 s + 2, coefficients a0, a1, a2
    let a = DMatrix::from_row_slice(
        3,
        3,
        &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0, -open[0], -open[1], -open[2]],
    );
    let b = DMatrix::from_row_slice(3, 1, &[0.0, 0.0, 1.0]);
    let poles = [
        real(-1.0),
        Complex64::new(-2.0, 3.0),
        Complex64::new(-2.0, -3.0),
    ];
    let desired = poly_from_roots(&poles); // [1, d2, d1, d0]
    let k = place(&a, &b, &poles).unwrap();
    for i in 0..3 {
        let expected = desired[3 - i] - open[i];
        assert!((k[(0, i)] - expected).abs() < 1e-12, "{k}");
    }
}

#[test]
fn random_controllable_systems_up_to_8_states() {
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let mut worst: f64 = 0.0;
    let mut well_conditioned = 0;
    for trial in 0..300 {
        let n = 1 + trial % 8;
        let a = DMatrix::from_fn(n, n, |_, _| rng.random_range(-1.0..1.0));
        let b = DMatrix::from_fn(n, 1, |_, _| rng.random_range(-1.0..1.0));
        // Poles in the left half-plane, some as conjugate pairs, at least 0.3 apart:
        // single-input closed loops are ill-conditioned for clustered poles (the
        // eigenvector matrix is Vandermonde-like), which no method can undo.
        let mut poles: Vec<Complex64> = Vec::new();
        while poles.len() < n {
            let candidate = if poles.len() + 2 <= n && rng.random_bool(0.5) {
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
        let k = place(&a, &b, &poles)
            .unwrap_or_else(|e| panic!("trial {trial}: {e}\nA = {a}b = {b}poles {poles:?}"));
        let closed = &a - &b * &k;
        let achieved = eigenvalues(&closed).unwrap();
        let err = worst_pole_error(&achieved, &poles);
        // How far the eigenvalues of this closed loop move under a perturbation of size
        // eps ||A - BK|| (five seeded draws): the accuracy with which they can be known
        // at all in double precision.
        let mut spread: f64 = 0.0;
        for _ in 0..5 {
            let d = DMatrix::from_fn(n, n, |_, _| rng.random_range(-1.0..1.0));
            let d = &d * (f64::EPSILON * closed.norm() / d.norm());
            spread = spread.max(worst_pole_error(
                &eigenvalues(&(&closed + d)).unwrap(),
                &achieved,
            ));
        }
        if spread < 1e-9 {
            well_conditioned += 1;
            worst = worst.max(err);
            assert!(err < 1e-8, "trial {trial}: relative pole error {err:e}");
        } else {
            // Clustered-sensitivity closed loops (large gains on 7-8 states): the poles
            // must be met as well as they can be measured.
            assert!(
                err < 10.0 * spread,
                "trial {trial}: error {err:e}, spread {spread:e}"
            );
        }
    }
    // 232 of the 300 with this seed; the bound keeps the strict branch from going empty.
    assert!(
        well_conditioned >= 200,
        "only {well_conditioned} of 300 well conditioned"
    );
    eprintln!(
        "worst relative pole error over the {well_conditioned} of 300 systems whose \
         closed-loop eigenvalues are determined to 1e-9: {worst:e}"
    );
}

/// The lateral-pendulum bicycle linearized upright, state [roll, roll rate, pendulum
/// angle, pendulum rate], input the pendulum torque: a literal 4x4 pair of the same
/// structure (the unstable roll mode, the pendulum coupling) as the model's Jacobians.
fn lateral_bike_linearized() -> (DMatrix<f64>, DMatrix<f64>) {
    let a = DMatrix::from_row_slice(
        4,
        4,
        &[
            0.0, 1.0, 0.0, 0.0, //
            26.7, 0.0, -9.1, 0.0, //
            0.0, 0.0, 0.0, 1.0, //
            -63.0, 0.0, 58.6, 0.0,
        ],
    );
    let b = DMatrix::from_row_slice(4, 1, &[0.0, -1.9, 0.0, 21.4]);
    (a, b)
}

#[test]
fn the_papers_poles_on_the_4_state_bike() {
    let (a, b) = lateral_bike_linearized();
    // The paper's GA poles of the small and the large bike.
    for poles in [
        [-19.7726, -15.4665, -21.7665, -11.1548],
        [-22.5121, -17.5332, -15.6349, -12.1521],
    ] {
        let poles: Vec<Complex64> = poles.iter().map(|&p| real(p)).collect();
        let k = place(&a, &b, &poles).unwrap();
        let closed = &a - &b * &k;
        let err = worst_pole_error(&eigenvalues(&closed).unwrap(), &poles);
        assert!(err < 1e-8, "relative pole error {err:e}");
        // The characteristic polynomial of A - BK, from its eigenvalue-free trace
        // identities: c1 = -trace, and det = prod(-p) for the constant term.
        let desired = poly_from_roots(&poles);
        assert!((-closed.trace() - desired[1]).abs() < 1e-10 * desired[1].abs());
        let det = closed.clone().determinant();
        assert!(
            (det - desired[4]).abs() < 1e-9 * desired[4].abs(),
            "{det} vs {}",
            desired[4]
        );
    }
}

#[test]
fn repeated_and_zero_poles() {
    let (a, b) = lateral_bike_linearized();
    // A quadruple pole: the closed loop is one Jordan block, its computed eigenvalues
    // scatter like eps^(1/4); the characteristic polynomial is the sharp check.
    let poles = vec![real(-5.0); 4];
    let k = place(&a, &b, &poles).unwrap();
    let closed = &a - &b * &k;
    let desired = poly_from_roots(&poles);
    assert!((-closed.trace() - desired[1]).abs() < 1e-10 * desired[1]);
    assert!((closed.clone().determinant() - desired[4]).abs() < 1e-8 * desired[4]);
    // Deadbeat-like: poles at zero and a pair on the imaginary axis.
    let poles = [
        real(0.0),
        real(-1.0),
        Complex64::new(0.0, 2.0),
        Complex64::new(0.0, -2.0),
    ];
    let k = place(&a, &b, &poles).unwrap();
    let achieved = eigenvalues(&(&a - &b * &k)).unwrap();
    assert!(worst_pole_error(&achieved, &poles) < 1e-8);
}

#[test]
fn every_error_case_returns_its_error() {
    let (a, b) = lateral_bike_linearized();
    let poles: Vec<Complex64> = [-1.0, -2.0, -3.0, -4.0].iter().map(|&p| real(p)).collect();
    assert!(matches!(
        place(&DMatrix::zeros(4, 3), &b, &poles),
        Err(ControlError::Shape { .. })
    ));
    assert!(matches!(
        place(&a, &DMatrix::zeros(4, 0), &poles),
        Err(ControlError::Shape { .. })
    ));
    assert!(matches!(
        place(&a, &DMatrix::zeros(4, 2), &poles),
        Err(ControlError::NotControllable)
    ));
    assert!(matches!(
        place(&a, &DMatrix::zeros(3, 1), &poles),
        Err(ControlError::Shape { .. })
    ));
    assert!(matches!(
        place(&a, &b, &poles[..3]),
        Err(ControlError::Shape { .. })
    ));
    let mut bad = a.clone();
    bad[(1, 0)] = f64::NAN;
    assert!(matches!(
        place(&bad, &b, &poles),
        Err(ControlError::NonFinite { what: "a" })
    ));
    let mut bad_poles = poles.clone();
    bad_poles[2] = Complex64::new(f64::INFINITY, 0.0);
    assert!(matches!(
        place(&a, &b, &bad_poles),
        Err(ControlError::NonFinite { what: "poles" })
    ));
    // A complex pole without its conjugate, and a "pair" that is not conjugate.
    let lone = [
        real(-1.0),
        real(-2.0),
        real(-3.0),
        Complex64::new(-1.0, 1.0),
    ];
    assert!(matches!(
        place(&a, &b, &lone),
        Err(ControlError::PolesNotConjugate)
    ));
    let mismatched = [
        real(-1.0),
        real(-2.0),
        Complex64::new(-1.0, 1.0),
        Complex64::new(-1.5, -1.0),
    ];
    assert!(matches!(
        place(&a, &b, &mismatched),
        Err(ControlError::PolesNotConjugate)
    ));
    // Uncontrollable: two decoupled identical modes, and a zero input vector.
    let twins = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 1.0]);
    assert!(matches!(
        place(
            &twins,
            &DMatrix::from_row_slice(2, 1, &[1.0, 1.0]),
            &[real(-1.0), real(-2.0)]
        ),
        Err(ControlError::NotControllable)
    ));
    assert!(matches!(
        place(&a, &DMatrix::zeros(4, 1), &poles),
        Err(ControlError::NotControllable)
    ));
    // A hidden uncontrollable mode after a rotation of coordinates.
    let (s, c) = 0.4f64.sin_cos();
    let rot = DMatrix::from_row_slice(3, 3, &[c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0]);
    let a3 = DMatrix::from_row_slice(3, 3, &[2.0, 1.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 3.0]);
    let b3 = DMatrix::from_row_slice(3, 1, &[0.0, 1.0, 0.0]);
    assert!(matches!(
        place(
            &(rot.transpose() * a3 * &rot),
            &(rot.transpose() * b3),
            &[real(-1.0), real(-2.0), real(-3.0)]
        ),
        Err(ControlError::NotControllable)
    ));
}

#[test]
fn the_papers_poles_on_the_linearized_lateral_bike_model() {
    use standstill_dynamics::nalgebra::SVector;
    use standstill_dynamics::{BikeParams, LateralBike, builtin_preset, linearize};
    for name in ["small-bike-lateral", "large-bike-lateral"] {
        let preset = builtin_preset(name).unwrap();
        let BikeParams::Lateral(params) = preset.bike else {
            panic!("{name} is not a lateral-pendulum bike");
        };
        let bike = LateralBike::new(params);
        let (a, b) = linearize(&bike, &SVector::zeros(), &SVector::zeros());
        let a = DMatrix::from_column_slice(4, 4, a.as_slice());
        let b = DMatrix::from_column_slice(4, 1, b.as_slice());
        let poles: Vec<Complex64> = preset.design.poles.iter().map(|&p| real(p)).collect();
        let k = place(&a, &b, &poles).unwrap();
        let achieved = eigenvalues(&(&a - &b * &k)).unwrap();
        let err = worst_pole_error(&achieved, &poles);
        assert!(err < 1e-8, "{name}: relative pole error {err:e}");
    }
}
