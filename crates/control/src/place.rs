//! Single-input pole placement through the controller-Hessenberg form.
//!
//! # Method
//!
//! 1. **Orthogonal reduction.** A Householder reflector `P` maps `b` to `beta e1`; the
//!    Householder Hessenberg reduction of `P A P` (whose reflectors act on rows and
//!    columns `2..n` and so leave `e1` fixed) gives an orthogonal `U` with
//!    `H = U' A U` upper Hessenberg and `U' b = beta e1`: the controller-Hessenberg form.
//!    Orthogonal transformations keep the problem's conditioning; no controllability
//!    matrix `[b, Ab, ..., A^(n-1) b]` (whose columns grow like powers of `A` and whose
//!    condition number grows exponentially with `n`) is ever formed.
//! 2. **Controllability** is read off the form: `(A, b)` is controllable exactly when
//!    `beta` and every subdiagonal entry `h_(i+1,i)` are nonzero. The decision is
//!    relative (`10 n eps ||A||_F`), as in [`crate::is_controllable`]'s staircase, of
//!    which this form is the single-input case.
//! 3. **The gain in Hessenberg coordinates.** For `(H, e1)` the controllability matrix is
//!    upper triangular with diagonal `1, h21, h21 h32, ...`, so the last row of its
//!    inverse is `e_n' / (h21 h32 ... h_(n,n-1))` and Ackermann's formula collapses to
//!    `g = e_n' p(H) / (h21 ... h_(n,n-1))`, where `p` is the desired characteristic
//!    polynomial. The row vector `e_n' p(H)` is built one factor at a time from the right
//!    end (`v <- v (H - lambda I)` for a real pole, `v <- v (H^2 - 2 Re(lambda) H +
//!    |lambda|^2 I)` for a conjugate pair, so everything stays real), dividing by one
//!    subdiagonal entry per degree as it goes: after `j` degrees `v` is nonzero in its
//!    last `j + 1` entries only and its leading entry is 1, so nothing overflows. This
//!    is the recursive Hessenberg method of the literature (Datta 1987); its error is
//!    governed by the subdiagonal entries (the distance to uncontrollability), not by
//!    a power of `A`.
//! 4. `K = g U' / beta`, and **the check**: the eigenvalues of `A - b K` are computed
//!    and matched to the requested poles; any that is off by more than its tolerance
//!    (relative `1e-6` for simple poles, looser for a cluster of `m` close poles, whose
//!    sensitivity grows like `eps^(1/m)`) makes the call fail with
//!    [`ControlError::Inaccurate`] rather than return a gain that does not do its job.

use nalgebra::{DMatrix, DVector};

use crate::linalg::{
    ControllerHessenberg, check_finite, check_shape, check_square, controller_hessenberg,
    eigenvalues_unchecked,
};
use crate::{Complex64, ControlError};

/// One factor of the desired characteristic polynomial.
enum Factor {
    /// `s - lambda`.
    Real(f64),
    /// `s^2 - 2 re s + (re^2 + im^2)`.
    Pair { re: f64, im: f64 },
}

/// Splits the requested poles into real poles and conjugate pairs.
fn factors(poles: &[Complex64]) -> Result<Vec<Factor>, ControlError> {
    let tol = |z: Complex64| 1e-10 * z.norm().max(f64::MIN_POSITIVE);
    let mut out = Vec::with_capacity(poles.len());
    let mut used = vec![false; poles.len()];
    for i in 0..poles.len() {
        if used[i] {
            continue;
        }
        let z = poles[i];
        used[i] = true;
        if z.im.abs() <= tol(z) {
            out.push(Factor::Real(z.re));
            continue;
        }
        // The nearest unused pole to the conjugate must be the conjugate.
        let partner = (0..poles.len())
            .filter(|&j| !used[j])
            .min_by(|&j, &k| {
                (poles[j] - z.conj())
                    .norm()
                    .total_cmp(&(poles[k] - z.conj()).norm())
            })
            .filter(|&j| (poles[j] - z.conj()).norm() <= tol(z));
        match partner {
            Some(j) => {
                used[j] = true;
                out.push(Factor::Pair {
                    re: 0.5 * (z.re + poles[j].re),
                    im: 0.5 * (z.im - poles[j].im).abs(),
                });
            }
            None => return Err(ControlError::PolesNotConjugate),
        }
    }
    Ok(out)
}

/// The gain `K` (1 x n) that puts the eigenvalues of `A - B K` at `poles`, for a
/// single-input `(A, B)`.
///
/// See the module documentation for the method (controller-Hessenberg form, recursive
/// evaluation of the characteristic polynomial in real arithmetic, achieved-pole check).
/// Complex poles must come with their conjugates; the order of the poles does not
/// matter.
///
/// # Example
/// ```
/// use standstill_control::{place, eigenvalues, Complex64};
/// use nalgebra::DMatrix;
/// // An inverted pendulum x'' = x + u: poles at -2 +- 1i.
/// let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 1.0, 0.0]);
/// let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
/// let poles = [Complex64::new(-2.0, 1.0), Complex64::new(-2.0, -1.0)];
/// let k = place(&a, &b, &poles)?;
/// // s^2 + k2 s + (k1 - 1) = s^2 + 4 s + 5.
/// assert!((k[(0, 0)] - 6.0).abs() < 1e-12 && (k[(0, 1)] - 4.0).abs() < 1e-12);
/// # Ok::<(), standstill_control::ControlError>(())
/// ```
///
/// # Errors
/// [`ControlError::Shape`] when `A` is not square, `B` is not `n x 1`, or there are not
/// `n` poles; [`ControlError::NonFinite`] for NaN or infinite entries or poles;
/// [`ControlError::NotControllable`], [`ControlError::PolesNotConjugate`],
/// [`ControlError::Inaccurate`] when the achieved eigenvalues miss the requested ones.
pub fn place(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    poles: &[Complex64],
) -> Result<DMatrix<f64>, ControlError> {
    let n = check_square(a, "A")?;
    check_shape(b, "B (place is single-input)", n, 1)?;
    if poles.len() != n {
        return Err(ControlError::Shape {
            what: format!("{n} poles are needed for {n} states, got {}", poles.len()),
        });
    }
    check_finite(a, "a")?;
    check_finite(b, "b")?;
    if poles
        .iter()
        .any(|z| !(z.re.is_finite() && z.im.is_finite()))
    {
        return Err(ControlError::NonFinite { what: "poles" });
    }
    let factors = factors(poles)?;

    // 1. U' b = beta e1, H = U' A U upper Hessenberg.
    if b.norm() == 0.0 {
        return Err(ControlError::NotControllable);
    }
    let ControllerHessenberg { h, u, beta } = controller_hessenberg(a, b);

    // 2. Controllability from the subdiagonal.
    let tol = 10.0 * n as f64 * f64::EPSILON * a.norm();
    let subdiagonal: Vec<f64> = (0..n.saturating_sub(1)).map(|i| h[(i + 1, i)]).collect();
    if subdiagonal.iter().any(|s| s.abs() <= tol) {
        return Err(ControlError::NotControllable);
    }

    // 3. g = e_n' p(H) / prod(subdiagonal), one factor at a time.
    let mut row = DVector::<f64>::zeros(n);
    row[n - 1] = 1.0;
    // `degree` counts the factors applied; the next division is by h_(n-degree-1, ...).
    let mut degree = 0usize;
    let times_h = |r: &DVector<f64>| -> DVector<f64> { h.tr_mul(r) };
    for factor in &factors {
        match *factor {
            Factor::Real(lambda) => {
                let mut next = times_h(&row) - &row * lambda;
                if degree + 1 < n {
                    next /= subdiagonal[n - 2 - degree];
                }
                row = next;
                degree += 1;
            }
            Factor::Pair { re, im } => {
                let rh = times_h(&row);
                let rhh = times_h(&rh);
                let mut next = rhh - rh * (2.0 * re) + &row * (re * re + im * im);
                for step in 0..2 {
                    if degree + step + 1 < n {
                        next /= subdiagonal[n - 2 - degree - step];
                    }
                }
                row = next;
                degree += 2;
            }
        }
    }
    // 4. Back to the original coordinates: K = g U' / beta.
    let k_col = u * row / beta;
    let k = DMatrix::from_row_slice(1, n, k_col.as_slice());
    if k.iter().any(|x| !x.is_finite()) {
        return Err(ControlError::Inaccurate {
            what: "place",
            detail: "the gain overflowed (the pair is nearly uncontrollable)".into(),
        });
    }
    check_achieved(a, b, &k, poles)?;
    Ok(k)
}

/// Matches the eigenvalues of `A - B K` to the requested poles (nearest first) and fails
/// if any is off by more than its tolerance.
fn check_achieved(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    k: &DMatrix<f64>,
    poles: &[Complex64],
) -> Result<(), ControlError> {
    let closed = a - b * k;
    let achieved = eigenvalues_unchecked(&closed)?;
    let scale_floor = 1e-3 * closed.norm();
    let mut used = vec![false; achieved.len()];
    for &target in poles {
        let scale = target.norm().max(scale_floor).max(f64::MIN_POSITIVE);
        // A cluster of m poles within 1e-3 of each other (relative) is sensitive like
        // eps^(1/m): allow (1e-12)^(1/m), but never less than 1e-6.
        let cluster = poles
            .iter()
            .filter(|&&p| (p - target).norm() <= 1e-3 * scale)
            .count()
            .max(1);
        let allowed = 1e-6f64.max(1e-12f64.powf(1.0 / cluster as f64));
        let nearest = (0..achieved.len()).filter(|&i| !used[i]).min_by(|&i, &j| {
            (achieved[i] - target)
                .norm()
                .total_cmp(&(achieved[j] - target).norm())
        });
        let Some(i) = nearest else {
            return Err(ControlError::Inaccurate {
                what: "place",
                detail: "fewer closed-loop eigenvalues than poles".into(),
            });
        };
        used[i] = true;
        let error = (achieved[i] - target).norm() / scale;
        if error > allowed {
            return Err(ControlError::Inaccurate {
                what: "place",
                detail: format!(
                    "pole {target} achieved as {} (relative error {error:e} > {allowed:e})",
                    achieved[i]
                ),
            });
        }
    }
    Ok(())
}
