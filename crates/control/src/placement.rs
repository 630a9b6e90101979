//! Pole placement: one input through the controller-Hessenberg form ([`place`]),
//! several inputs by the robust eigenvector iteration of Kautsky, Nichols and Van Dooren
//! ([`place_robust`], whose documentation describes it; [`place`] returns its gain).
//!
//! # Method (one input)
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
//!    relative (`10 n eps ||A||_F`), as in [`crate::analysis::is_controllable`]'s
//!    staircase, of which this form is the single-input case.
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

use nalgebra::{DMatrix, DVector, SVD, SymmetricEigen};

use crate::analysis::check_pair;
use crate::linalg::{
    ControllerHessenberg, check_shape, complete_orthonormal_basis, controller_hessenberg,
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

/// The gain `K` (m x n) that puts the eigenvalues of `A - B K` at `poles`.
///
/// With one input (`B` is `n x 1`) this is the single-input method of the module
/// documentation (controller-Hessenberg form, recursive evaluation of the characteristic
/// polynomial in real arithmetic, achieved-pole check); a pole may then be repeated up
/// to `n` times. With several inputs it is the gain of [`place_robust`] with the default
/// [`PlaceSettings`]: the gain whose closed-loop eigenvectors are as well conditioned as
/// the iteration finds (use [`place_robust`] to see the conditioning). Complex poles
/// must come with their conjugates; the order of the poles does not matter.
///
/// # Example
/// ```
/// use standstill_control::Complex64;
/// use standstill_control::analysis::eigenvalues;
/// use standstill_control::placement::place;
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
/// [`ControlError::Shape`] when `A` is not square, `B` has not `n` rows or no column, or
/// there are not `n` poles; [`ControlError::NonFinite`] for NaN or infinite entries or
/// poles; [`ControlError::NotControllable`], [`ControlError::PolesNotConjugate`],
/// [`ControlError::PoleMultiplicity`] (several inputs: a pole repeated more than
/// `rank(B)` times), [`ControlError::Inaccurate`] when the achieved eigenvalues miss the
/// requested ones.
pub fn place(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    poles: &[Complex64],
) -> Result<DMatrix<f64>, ControlError> {
    check_place_args(a, b, poles)?;
    if b.ncols() == 1 {
        return place_single(a, b, poles);
    }
    Ok(place_robust(a, b, poles, &PlaceSettings::default())?.gain)
}

/// Checks the shapes and entries of `(A, B)` and the number and entries of the poles.
fn check_place_args(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    poles: &[Complex64],
) -> Result<usize, ControlError> {
    let n = check_pair(a, b)?;
    if poles.len() != n {
        return Err(ControlError::Shape {
            what: format!("{n} poles are needed for {n} states, got {}", poles.len()),
        });
    }
    if poles
        .iter()
        .any(|z| !(z.re.is_finite() && z.im.is_finite()))
    {
        return Err(ControlError::NonFinite { what: "poles" });
    }
    Ok(n)
}

/// The single-input placement of the module documentation, arguments checked; `b` is
/// one column.
fn place_single(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    poles: &[Complex64],
) -> Result<DMatrix<f64>, ControlError> {
    let n = a.nrows();
    check_shape(b, "B", n, 1)?;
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

/// Settings of the eigenvector iteration of [`place_robust`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlaceSettings {
    /// Most sweeps over the eigenvectors (each sweep updates every one once).
    pub max_iterations: usize,
    /// The iteration stops when a sweep raises `|det X|` (unit columns) by less than
    /// this fraction.
    pub rtol: f64,
}

impl Default for PlaceSettings {
    /// 30 sweeps, `rtol = 1e-3` (the defaults of scipy's `place_poles`).
    fn default() -> Self {
        Self {
            max_iterations: 30,
            rtol: 1e-3,
        }
    }
}

/// A pole placement with the eigenvectors of its closed loop: what [`place_robust`]
/// returns.
#[derive(Debug, Clone)]
pub struct Placement {
    /// The gain `K` (m x n): the eigenvalues of `A - B K` are the requested poles.
    pub gain: DMatrix<f64>,
    /// The requested poles, in the order of the columns of `eigenvectors`: the real
    /// poles ascending, then the complex pairs by real and imaginary part, each with the
    /// positive imaginary part first (the order of scipy's `place_poles`).
    pub poles: Vec<Complex64>,
    /// The eigenvalues of `A - B K`, computed from the gain, each matched (nearest
    /// first) to the requested pole of the same index in `poles`.
    pub computed_poles: Vec<Complex64>,
    /// The closed-loop eigenvectors `X` (n x n, unit columns): `(A - B K) X = X diag(poles)`.
    pub eigenvectors: DMatrix<Complex64>,
    /// The 2-norm condition number of `eigenvectors`, `sigma_max / sigma_min` (1 for
    /// orthogonal eigenvectors; it bounds how far the poles move when `A - B K` is
    /// perturbed, by the Bauer-Fike theorem). Infinite for a defective closed loop (a
    /// pole repeated with one input).
    pub condition_number: f64,
    /// Sweeps of the eigenvector iteration (0 for one input, where the gain is unique).
    pub iterations: usize,
    /// Whether the iteration met `rtol` within `max_iterations` (always true for one
    /// input).
    pub converged: bool,
    /// The relative rise of `|det X|` in the last sweep (0 for one input).
    pub last_change: f64,
}

/// Pole placement with the conditioning of the closed loop: the gain `K` (m x n) that
/// puts the eigenvalues of `A - B K` at `poles`, chosen so that the closed-loop
/// eigenvectors are well conditioned, with those eigenvectors and their condition
/// number.
///
/// # Method
///
/// With several independent inputs the gain is not unique, and the freedom is used to
/// make the closed-loop eigenvector matrix `X` as well conditioned as possible, by the
/// first method of Kautsky, Nichols and Van Dooren ("Robust pole assignment in linear
/// state feedback", 1985):
///
/// 1. The SVD of `B` splits the state space into the range of `B` (`U0`, rank `r`) and
///    its orthogonal complement (`U1`). A vector `x` can be the eigenvector of `A - B K`
///    for the eigenvalue `lambda` exactly when `U1' (A - lambda I) x = 0`: its admissible
///    subspace `S(lambda)`, of dimension `r` when the pair is controllable, an
///    orthonormal basis of which is read off the SVD of `U1' (A - lambda I)`.
/// 2. Starting from generic vectors of these subspaces, each eigenvector in turn is
///    replaced by the vector of its subspace that makes `|det X|` (columns of unit
///    length) largest with the other columns fixed: `det X` is linear in one column,
///    with the coefficients of the matching row of `X^-1`, so the new column is that
///    row's projection on the subspace (for a real pole, the real vector of the
///    subspace that maximizes the same modulus, an `r x r` symmetric eigenproblem).
///    A complex pole's eigenvector carries its conjugate along, so that `K` stays real;
///    such an update is kept only if it raises `|det X|`. Sweeps repeat until one
///    raises `|det X|` by less than `rtol` or `max_iterations` is reached. A larger
///    `|det X|` with unit columns means columns closer to orthogonal.
/// 3. `A - B K = X diag(poles) X^-1` gives `B K`, and the gain is
///    `K = V diag(1/s) U0' (A - X diag(poles) X^-1)` from the SVD `B = U0 diag(s) V'`.
/// 4. The check of [`place`]: the eigenvalues of `A - B K` are matched to the poles.
///
/// A pole may be repeated at most `r` times (its eigenvectors are `r`-dimensional at
/// most). With `rank(B) = 1` the gain is unique and is the one of the single-input method
/// of the module documentation (on the range of `B`); its eigenvectors are then
/// computed from `A - B K`, and no iteration runs.
///
/// # Example
/// ```
/// use standstill_control::Complex64;
/// use standstill_control::placement::{place_robust, PlaceSettings};
/// use nalgebra::DMatrix;
/// // Two decoupled double integrators, two inputs.
/// let a = DMatrix::from_row_slice(4, 4, &[
///     0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0,
/// ]);
/// let b = DMatrix::from_row_slice(4, 2, &[0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
/// let poles = [-1.0, -2.0, -3.0, -4.0].map(|p| Complex64::new(p, 0.0));
/// let placed = place_robust(&a, &b, &poles, &PlaceSettings::default())?;
/// assert_eq!(placed.gain.shape(), (2, 4));
/// assert!(placed.condition_number >= 1.0 && placed.condition_number < 20.0);
/// # Ok::<(), standstill_control::ControlError>(())
/// ```
///
/// # Errors
/// As [`place`], and [`ControlError::InvalidArgument`] for a negative or non-finite
/// `rtol`; [`ControlError::PoleMultiplicity`] when a pole is repeated more than
/// `rank(B)` times (`rank(B) >= 2`); [`ControlError::NoConvergence`] if an SVD reaches
/// its iteration cap.
pub fn place_robust(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    poles: &[Complex64],
    settings: &PlaceSettings,
) -> Result<Placement, ControlError> {
    let n = check_place_args(a, b, poles)?;
    if !(settings.rtol.is_finite() && settings.rtol >= 0.0) {
        return Err(ControlError::InvalidArgument {
            what: "rtol",
            reason: format!("must be finite and >= 0, got {}", settings.rtol),
        });
    }
    let (ordered, partner) = ordered_poles(&factors(poles)?);
    let range = input_range(b)?;
    if range.rank == 1 {
        // The gain is unique: the single-input method (on the range of B).
        let gain = if b.ncols() == 1 {
            place_single(a, b, poles)?
        } else {
            let b_range = &range.u0 * range.s[0];
            &range.v * place_single(a, &b_range, poles)?
        };
        let closed = a - b * &gain;
        let eigenvectors = eigenvectors_of(&closed, &ordered)?;
        return Ok(Placement {
            computed_poles: matched(eigenvalues_unchecked(&closed)?, &ordered),
            condition_number: condition_number(&eigenvectors)?,
            gain,
            poles: ordered,
            eigenvectors,
            iterations: 0,
            converged: true,
            last_change: 0.0,
        });
    }
    check_multiplicity(&ordered, range.rank)?;
    if !crate::analysis::is_controllable(a, b)? {
        return Err(ControlError::NotControllable);
    }
    let bases = ordered
        .iter()
        .zip(&partner)
        .enumerate()
        .map(|(j, (&lambda, p))| match p {
            // The conjugate's subspace is the conjugate of the leading one's.
            Some(lead) if *lead < j => Ok(None),
            _ => admissible_basis(a, &range.u1, lambda, range.rank).map(Some),
        })
        .collect::<Result<Vec<_>, _>>()?;

    // Generic starting vectors: a fixed, dense combination of each basis.
    let mut x = DMatrix::<Complex64>::zeros(n, n);
    for (j, basis) in bases.iter().enumerate() {
        let Some(basis) = basis else { continue };
        let real = ordered[j].im == 0.0;
        let c = DVector::<Complex64>::from_fn(range.rank, |k, _| {
            let t = 0.9 * (j + 1) as f64 + 1.7 * (k + 1) as f64;
            Complex64::new(t.cos() + 1.1, if real { 0.0 } else { t.sin() })
        });
        set_column(&mut x, j, partner[j], basis * c);
    }
    let mut det = unit_det(&x);
    if det == 0.0 || !det.is_finite() {
        return Err(ControlError::Inaccurate {
            what: "place_robust",
            detail: "the starting eigenvectors are dependent".into(),
        });
    }

    let mut iterations = 0;
    let mut converged = false;
    let mut last_change = f64::INFINITY;
    while iterations < settings.max_iterations {
        let before = det;
        for (j, basis) in bases.iter().enumerate() {
            let Some(basis) = basis else { continue };
            let Some(inverse) = x.clone().try_inverse() else {
                break;
            };
            // det X = sum_i X[i, j] C[i, j] with C[i, j] = det X (X^-1)[j, i].
            let g = inverse.row(j) * basis;
            if g.norm() <= f64::MIN_POSITIVE {
                continue;
            }
            let candidate = if ordered[j].im == 0.0 {
                best_real_combination(&g).map(|c| basis * c.map(|v| Complex64::new(v, 0.0)))
            } else {
                // The conjugate's row of X^-1 is the conjugate row: replacing both
                // columns multiplies det X by |g c|^2 - |conj(g_row) S c|^2.
                let g_conj = inverse.row(j).map(|z| z.conj()) * basis;
                best_pair_combination(&g, &g_conj).map(|c| basis * c)
            };
            let Some(candidate) = candidate else { continue };
            let mut trial = x.clone();
            set_column(&mut trial, j, partner[j], candidate);
            let trial_det = unit_det(&trial);
            if trial_det.is_finite() && trial_det > det {
                x = trial;
                det = trial_det;
            }
        }
        iterations += 1;
        last_change = (det - before) / det;
        if last_change < settings.rtol {
            converged = true;
            break;
        }
    }

    // A - B K = X diag(poles) X^-1, B K = U0 diag(s) V' K.
    let inverse = x
        .clone()
        .try_inverse()
        .ok_or_else(|| ControlError::Inaccurate {
            what: "place_robust",
            detail: "the eigenvector matrix is singular".into(),
        })?;
    let lambda = DMatrix::from_diagonal(&DVector::from_column_slice(&ordered));
    let closed_target = (&x * lambda * inverse).map(|z| z.re);
    let s_inv = DMatrix::from_diagonal(&DVector::from_iterator(
        range.rank,
        range.s.iter().map(|s| 1.0 / s),
    ));
    let gain = &range.v * s_inv * range.u0.transpose() * (a - closed_target);
    if gain.iter().any(|v| !v.is_finite()) {
        return Err(ControlError::Inaccurate {
            what: "place_robust",
            detail: "the gain overflowed".into(),
        });
    }
    check_achieved(a, b, &gain, &ordered)?;
    let closed = a - b * &gain;
    Ok(Placement {
        computed_poles: matched(eigenvalues_unchecked(&closed)?, &ordered),
        condition_number: condition_number(&x)?,
        gain,
        poles: ordered,
        eigenvectors: x,
        iterations,
        converged,
        last_change: if last_change.is_finite() {
            last_change
        } else {
            0.0
        },
    })
}

/// The poles in the order of [`Placement::poles`], with the index of each complex pole's
/// conjugate.
fn ordered_poles(factors: &[Factor]) -> (Vec<Complex64>, Vec<Option<usize>>) {
    let mut poles = Vec::new();
    let mut partner = Vec::new();
    let key = |f: &Factor| match *f {
        Factor::Real(re) => (0, re, 0.0),
        Factor::Pair { re, im } => (1, re, im),
    };
    let mut sorted: Vec<&Factor> = factors.iter().collect();
    sorted.sort_by(|f, g| {
        let (kf, kg) = (key(f), key(g));
        kf.0.cmp(&kg.0)
            .then(kf.1.total_cmp(&kg.1))
            .then(kf.2.total_cmp(&kg.2))
    });
    for factor in sorted {
        match *factor {
            Factor::Real(re) => {
                poles.push(Complex64::new(re, 0.0));
                partner.push(None);
            }
            Factor::Pair { re, im } => {
                let j = poles.len();
                poles.push(Complex64::new(re, im));
                poles.push(Complex64::new(re, -im));
                partner.push(Some(j + 1));
                partner.push(Some(j));
            }
        }
    }
    (poles, partner)
}

/// `achieved` reordered so that entry `i` is the nearest unused one to `targets[i]`.
fn matched(achieved: Vec<Complex64>, targets: &[Complex64]) -> Vec<Complex64> {
    let mut used = vec![false; achieved.len()];
    let mut out = Vec::with_capacity(achieved.len());
    for &target in targets {
        let nearest = (0..achieved.len()).filter(|&i| !used[i]).min_by(|&i, &j| {
            (achieved[i] - target)
                .norm()
                .total_cmp(&(achieved[j] - target).norm())
        });
        if let Some(i) = nearest {
            used[i] = true;
            out.push(achieved[i]);
        }
    }
    out
}

/// `Err(PoleMultiplicity)` if a pole is repeated (to a relative `1e-10`) more than `rank`
/// times.
fn check_multiplicity(poles: &[Complex64], rank: usize) -> Result<(), ControlError> {
    for &p in poles {
        let multiplicity = poles
            .iter()
            .filter(|&&q| (q - p).norm() <= 1e-10 * p.norm())
            .count();
        if multiplicity > rank {
            return Err(ControlError::PoleMultiplicity {
                pole: p.to_string(),
                multiplicity,
                rank,
            });
        }
    }
    Ok(())
}

/// `B = U0 diag(s) V'` on its numerical rank `r`, and `U1`, an orthonormal basis of the
/// complement of `U0`.
struct InputRange {
    /// `r`, decided against `10 n eps` of the largest singular value.
    rank: usize,
    /// `n x r`.
    u0: DMatrix<f64>,
    /// `n x (n - r)`.
    u1: DMatrix<f64>,
    /// The `r` singular values, descending.
    s: Vec<f64>,
    /// `m x r`.
    v: DMatrix<f64>,
}

/// The SVD of `B` split on its rank.
fn input_range(b: &DMatrix<f64>) -> Result<InputRange, ControlError> {
    let (n, m) = b.shape();
    let cap = 100 * n.max(m);
    let no_convergence = ControlError::NoConvergence {
        what: "place (SVD of B)",
        iterations: cap,
    };
    let svd = SVD::try_new(b.clone(), true, true, f64::EPSILON, cap).ok_or(no_convergence)?;
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Err(ControlError::NoConvergence {
            what: "place (SVD of B)",
            iterations: cap,
        });
    };
    let sv = svd.singular_values;
    let mut order: Vec<usize> = (0..sv.len()).collect();
    order.sort_by(|&i, &j| sv[j].total_cmp(&sv[i]));
    let largest = order.first().map_or(0.0, |&i| sv[i]);
    let tol = 10.0 * n as f64 * f64::EPSILON * largest;
    let rank = order.iter().filter(|&&i| sv[i] > tol).count();
    if rank == 0 {
        return Err(ControlError::NotControllable);
    }
    let u0 = DMatrix::from_fn(n, rank, |row, k| u[(row, order[k])]);
    let v = DMatrix::from_fn(m, rank, |row, k| v_t[(order[k], row)]);
    let s = order[..rank].iter().map(|&i| sv[i]).collect();
    let mut seed = DMatrix::<f64>::zeros(n, rank + n);
    seed.columns_mut(0, rank).copy_from(&u0);
    for k in 0..n {
        seed[(k, rank + k)] = 1.0;
    }
    let basis = complete_orthonormal_basis(&seed, rank)?;
    let u1 = basis.columns(rank, n - rank).into_owned();
    Ok(InputRange { rank, u0, u1, s, v })
}

/// An orthonormal basis (`n x r`) of `S(lambda) = {x : U1' (A - lambda I) x = 0}`, the
/// vectors that can be the eigenvector of `A - B K` for `lambda`: the right singular
/// vectors of `U1' (A - lambda I)` (padded to square) of its `r` smallest singular
/// values. Real for a real `lambda`. `Err(NotControllable)` when the row space has not
/// full rank `n - r`.
fn admissible_basis(
    a: &DMatrix<f64>,
    u1: &DMatrix<f64>,
    lambda: Complex64,
    rank: usize,
) -> Result<DMatrix<Complex64>, ControlError> {
    let n = a.nrows();
    let rows = n - rank;
    if rows == 0 {
        return Ok(DMatrix::identity(n, n));
    }
    let scale = (a.norm() + lambda.norm()).max(f64::MIN_POSITIVE);
    let tol = 10.0 * n as f64 * f64::EPSILON * scale;
    let cap = 100 * n;
    let no_convergence = || ControlError::NoConvergence {
        what: "place (SVD of the admissible subspace)",
        iterations: cap,
    };
    // The right singular vectors, as columns, and the singular values.
    let (v, sv): (DMatrix<Complex64>, Vec<f64>) = if lambda.im == 0.0 {
        let mut padded = DMatrix::<f64>::zeros(n, n);
        let shifted = a - DMatrix::<f64>::identity(n, n) * lambda.re;
        padded
            .rows_mut(0, rows)
            .copy_from(&(u1.transpose() * shifted));
        let svd =
            SVD::try_new(padded, false, true, f64::EPSILON, cap).ok_or_else(no_convergence)?;
        let v_t = svd.v_t.ok_or_else(no_convergence)?;
        (
            v_t.transpose().map(|x| Complex64::new(x, 0.0)),
            svd.singular_values.iter().copied().collect(),
        )
    } else {
        let mut padded = DMatrix::<Complex64>::zeros(n, n);
        let shifted =
            a.map(|x| Complex64::new(x, 0.0)) - DMatrix::<Complex64>::identity(n, n) * lambda;
        padded
            .rows_mut(0, rows)
            .copy_from(&(u1.transpose().map(|x| Complex64::new(x, 0.0)) * shifted));
        let svd =
            SVD::try_new(padded, false, true, f64::EPSILON, cap).ok_or_else(no_convergence)?;
        let v_t = svd.v_t.ok_or_else(no_convergence)?;
        (v_t.adjoint(), svd.singular_values.iter().copied().collect())
    };
    let mut order: Vec<usize> = (0..sv.len()).collect();
    order.sort_by(|&i, &j| sv[j].total_cmp(&sv[i]));
    if sv[order[rows - 1]] <= tol {
        return Err(ControlError::NotControllable);
    }
    Ok(DMatrix::from_fn(n, rank, |row, k| {
        v[(row, order[rows + k])]
    }))
}

/// Puts the unit vector along `column` into column `j` of `x`, and its conjugate into
/// the partner's column.
fn set_column(
    x: &mut DMatrix<Complex64>,
    j: usize,
    partner: Option<usize>,
    column: DVector<Complex64>,
) {
    let norm = column.norm();
    let unit = if norm > 0.0 {
        column.unscale(norm)
    } else {
        column
    };
    if let Some(p) = partner {
        x.set_column(p, &unit.map(|z| z.conj()));
    }
    x.set_column(j, &unit);
}

/// `|det X|` (the columns of `X` have unit length).
fn unit_det(x: &DMatrix<Complex64>) -> f64 {
    x.clone().lu().determinant().norm()
}

/// The real unit `c` that maximizes `|g c|` for a complex row `g`: the top eigenvector of
/// `Re(g)' Re(g) + Im(g)' Im(g)`.
fn best_real_combination(g: &nalgebra::RowDVector<Complex64>) -> Option<DVector<f64>> {
    let re = g.map(|z| z.re);
    let im = g.map(|z| z.im);
    let gram = re.transpose() * &re + im.transpose() * &im;
    let r = gram.nrows();
    let eig = SymmetricEigen::try_new(gram, f64::EPSILON, 100 * r.max(1))?;
    let top = (0..r).max_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j]))?;
    Some(eig.eigenvectors.column(top).into_owned())
}

/// The complex unit `c` that maximizes `| |g c|^2 - |h c|^2 |` for complex rows `g`, `h`:
/// the eigenvector of the Hermitian `g^H g - h^H h` of the eigenvalue largest in modulus.
fn best_pair_combination(
    g: &nalgebra::RowDVector<Complex64>,
    h: &nalgebra::RowDVector<Complex64>,
) -> Option<DVector<Complex64>> {
    let form = g.adjoint() * g - h.adjoint() * h;
    let r = form.nrows();
    let eig = SymmetricEigen::try_new(form, f64::EPSILON, 100 * r.max(1))?;
    let top = (0..r).max_by(|&i, &j| {
        eig.eigenvalues[i]
            .abs()
            .total_cmp(&eig.eigenvalues[j].abs())
    })?;
    Some(eig.eigenvectors.column(top).into_owned())
}

/// Unit eigenvectors of `closed` for the eigenvalues `poles` (each the right singular
/// vector of `closed - lambda I` of its smallest singular value).
fn eigenvectors_of(
    closed: &DMatrix<f64>,
    poles: &[Complex64],
) -> Result<DMatrix<Complex64>, ControlError> {
    let n = closed.nrows();
    let cap = 100 * n;
    let complex = closed.map(|x| Complex64::new(x, 0.0));
    let mut x = DMatrix::<Complex64>::zeros(n, n);
    for (j, &lambda) in poles.iter().enumerate() {
        let shifted = &complex - DMatrix::<Complex64>::identity(n, n) * lambda;
        let svd = SVD::try_new(shifted, false, true, f64::EPSILON, cap).ok_or(
            ControlError::NoConvergence {
                what: "place (closed-loop eigenvectors)",
                iterations: cap,
            },
        )?;
        let (Some(v_t), sv) = (svd.v_t, svd.singular_values) else {
            return Err(ControlError::NoConvergence {
                what: "place (closed-loop eigenvectors)",
                iterations: cap,
            });
        };
        let smallest = (0..sv.len())
            .min_by(|&i, &k| sv[i].total_cmp(&sv[k]))
            .unwrap_or(0);
        x.set_column(j, &v_t.row(smallest).adjoint());
    }
    Ok(x)
}

/// `sigma_max / sigma_min` of `x` (infinite when singular).
fn condition_number(x: &DMatrix<Complex64>) -> Result<f64, ControlError> {
    let n = x.nrows();
    let cap = 100 * n.max(1);
    let sv = SVD::try_new(x.clone(), false, false, f64::EPSILON, cap)
        .ok_or(ControlError::NoConvergence {
            what: "place (condition number)",
            iterations: cap,
        })?
        .singular_values;
    let max = sv.iter().copied().fold(0.0, f64::max);
    let min = sv.iter().copied().fold(f64::INFINITY, f64::min);
    Ok(if min > 0.0 { max / min } else { f64::INFINITY })
}
