//! Dense linear-algebra helpers shared by the synthesis code: argument checks, a capped
//! eigenvalue solver with balancing, the controllability staircase, Stein and Lyapunov
//! solvers. Everything here is bounded: every iteration has a cap.

use nalgebra::allocator::Allocator;
use nalgebra::{DMatrix, DefaultAllocator, Dim, Hessenberg, OMatrix, SVD, Schur, SymmetricEigen};

use crate::{Complex64, ControlError};

mod hqr;
pub(crate) mod small;

/// Iteration cap of the Schur (QR) iteration, per eigenvalue (LAPACK uses 30).
const SCHUR_ITERATIONS_PER_EIGENVALUE: usize = 60;
/// Iteration cap of nalgebra's SVD and symmetric eigen iterations, per dimension.
const SVD_ITERATIONS_PER_DIMENSION: usize = 100;

/// `Err(Shape)` unless `m` is a non-empty square matrix.
pub(crate) fn check_square(m: &DMatrix<f64>, name: &str) -> Result<usize, ControlError> {
    if !m.is_square() || m.nrows() == 0 {
        return Err(ControlError::Shape {
            what: format!(
                "{name} must be a non-empty square matrix, got {}x{}",
                m.nrows(),
                m.ncols()
            ),
        });
    }
    Ok(m.nrows())
}

/// `Err(Shape)` unless `m` is `rows x cols`.
pub(crate) fn check_shape(
    m: &DMatrix<f64>,
    name: &str,
    rows: usize,
    cols: usize,
) -> Result<(), ControlError> {
    if m.shape() != (rows, cols) {
        return Err(ControlError::Shape {
            what: format!(
                "{name} must be {rows}x{cols}, got {}x{}",
                m.nrows(),
                m.ncols()
            ),
        });
    }
    Ok(())
}

/// `Err(NonFinite)` if `m` holds a NaN or an infinity.
pub(crate) fn check_finite(m: &DMatrix<f64>, name: &'static str) -> Result<(), ControlError> {
    if m.iter().any(|x| !x.is_finite()) {
        return Err(ControlError::NonFinite { what: name });
    }
    Ok(())
}

/// `(m + m') / 2`.
pub(crate) fn symmetrize(m: &DMatrix<f64>) -> DMatrix<f64> {
    (m + m.transpose()) * 0.5
}

/// `Err(InvalidArgument)` unless `m` is symmetric to a relative `1e-10`.
pub(crate) fn check_symmetric(m: &DMatrix<f64>, name: &'static str) -> Result<(), ControlError> {
    let asym = (m - m.transpose()).amax();
    if asym > 1e-10 * m.amax() {
        return Err(ControlError::InvalidArgument {
            what: name,
            reason: format!("must be symmetric (largest |m - m'| entry {asym:e})"),
        });
    }
    Ok(())
}

/// The 1-norm (largest absolute column sum).
pub(crate) fn norm_1<R: Dim, C: Dim>(a: &OMatrix<f64, R, C>) -> f64
where
    DefaultAllocator: Allocator<R, C>,
{
    a.column_iter()
        .map(|c| c.iter().map(|x| x.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// Eigenvalues of the symmetric matrix `m` (symmetrized first), ascending.
pub(crate) fn symmetric_eigenvalues(
    m: &DMatrix<f64>,
    what: &'static str,
) -> Result<Vec<f64>, ControlError> {
    let n = m.nrows();
    let cap = SVD_ITERATIONS_PER_DIMENSION * n.max(1);
    let eig = SymmetricEigen::try_new(symmetrize(m), f64::EPSILON, cap).ok_or(
        ControlError::NoConvergence {
            what,
            iterations: cap,
        },
    )?;
    let mut values: Vec<f64> = eig.eigenvalues.iter().copied().collect();
    values.sort_by(f64::total_cmp);
    Ok(values)
}

/// Balances `a` in place by a diagonal similarity of powers of two (Parlett and Reinsch,
/// as LAPACK's `gebal` without permutation): row and column norms are brought close,
/// which makes the eigenvalues better conditioned for the QR iteration and is exact in
/// floating point (only exponents change).
fn balance(a: &mut DMatrix<f64>) {
    let n = a.nrows();
    const RADIX: f64 = 2.0;
    // Bounded: each sweep changes some exponent by at least one, and exponents are
    // bounded; 100 sweeps is far more than balancing ever needs in practice.
    for _ in 0..100 {
        let mut converged = true;
        for i in 0..n {
            let mut col = 0.0;
            let mut row = 0.0;
            for j in 0..n {
                if j != i {
                    col += a[(j, i)].abs();
                    row += a[(i, j)].abs();
                }
            }
            if col == 0.0 || row == 0.0 {
                continue;
            }
            let sum = col + row;
            let mut f = 1.0;
            let mut c = col;
            let mut r = row;
            while c < r / RADIX && f < 1e150 {
                c *= RADIX;
                r /= RADIX;
                f *= RADIX;
            }
            while c >= r * RADIX && f > 1e-150 {
                c /= RADIX;
                r *= RADIX;
                f /= RADIX;
            }
            if (c + r) < 0.95 * sum && f != 1.0 {
                converged = false;
                for j in 0..n {
                    a[(i, j)] /= f;
                    a[(j, i)] *= f;
                }
            }
        }
        if converged {
            break;
        }
    }
}

/// Eigenvalues of the square, finite `a`: balancing, then nalgebra's Schur iteration with
/// an iteration cap (its uncapped form can loop forever). Complex eigenvalues come in
/// conjugate pairs.
pub(crate) fn eigenvalues_unchecked(a: &DMatrix<f64>) -> Result<Vec<Complex64>, ControlError> {
    let n = a.nrows();
    if n == 0 {
        return Ok(Vec::new());
    }
    if n == 1 {
        return Ok(vec![Complex64::new(a[(0, 0)], 0.0)]);
    }
    let mut balanced = a.clone();
    balance(&mut balanced);
    // First the eigenvalue-only Francis iteration with exceptional shifts (fast, capped).
    if let Some(values) = hqr::eigenvalues(&balanced) {
        return Ok(values);
    }
    let cap = SCHUR_ITERATIONS_PER_EIGENVALUE * n;
    // Then nalgebra's Schur iteration, capped. Francis' shifts can stall for good on some
    // matrices (a cyclic companion matrix whose eigenvalues all have the same modulus; a
    // symmetric tridiagonal one with a zero diagonal): nalgebra's uncapped Schur then
    // loops forever. A stalled run is retried on an orthogonally similar matrix with
    // another first Hessenberg vector, which changes the shifts (not the eigenvalues,
    // beyond rounding of order eps ||A||).
    let attempts = [
        balanced.clone(),
        reflect(&balanced, 1.0),
        reflect(&balanced, 2.5),
    ];
    for m in attempts {
        if let Some(schur) = Schur::try_new(m, f64::EPSILON, cap) {
            let values: Vec<Complex64> = schur.complex_eigenvalues().iter().copied().collect();
            if values.iter().all(|z| z.re.is_finite() && z.im.is_finite()) {
                return Ok(values);
            }
        }
    }
    Err(ControlError::NoConvergence {
        what: "Schur iteration (eigenvalues)",
        iterations: cap,
    })
}

/// `P M P` for the Householder reflector `P = I - 2 v v' / v'v` with the fixed,
/// dense `v_i = cos(seed (i + 1)) + 1.5` (a deterministic stand-in for a random
/// orthogonal similarity).
fn reflect(m: &DMatrix<f64>, seed: f64) -> DMatrix<f64> {
    let n = m.nrows();
    let v =
        nalgebra::DVector::from_iterator(n, (0..n).map(|i| (seed * (i + 1) as f64).cos() + 1.5));
    let p = DMatrix::<f64>::identity(n, n) - &v * v.transpose() * (2.0 / v.norm_squared());
    &p * m * &p
}

/// The controller-Hessenberg form of a single-input pair: `H = U' A U` upper
/// Hessenberg and `U' b = beta e1`, `U` orthogonal.
pub(crate) struct ControllerHessenberg {
    /// `U' A U`.
    pub h: DMatrix<f64>,
    /// `U`.
    pub u: DMatrix<f64>,
    /// `beta`, with `|beta| = ||b||`.
    pub beta: f64,
}

/// Reduces `(A, b)` (`b` one nonzero column) to the controller-Hessenberg form: a
/// Householder reflector `P` maps `b` to `beta e1`; nalgebra's Householder Hessenberg
/// reduction of `P A P` acts on rows and columns `2..n` only, so its `Q` keeps `e1` and
/// `U = P Q` does both jobs.
pub(crate) fn controller_hessenberg(a: &DMatrix<f64>, b: &DMatrix<f64>) -> ControllerHessenberg {
    let (h, u, beta) = controller_hessenberg_parts(a, b, true);
    ControllerHessenberg {
        h,
        u: u.unwrap_or_else(|| DMatrix::identity(a.nrows(), a.nrows())),
        beta,
    }
}

/// [`controller_hessenberg`], with `U` only when `with_u` (the staircase needs `H` only).
fn controller_hessenberg_parts(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    with_u: bool,
) -> (DMatrix<f64>, Option<DMatrix<f64>>, f64) {
    let b_norm = b.norm();
    let mut v = b.column(0).into_owned();
    let beta = if v[0] >= 0.0 { -b_norm } else { b_norm };
    v[0] -= beta;
    let v_norm2 = v.norm_squared();
    // P A P as two rank-one updates, without forming P.
    let mut reflected = a.clone();
    if v_norm2 > 0.0 {
        let tau = 2.0 / v_norm2;
        // P A = A - tau v (v' A)
        let vt_a = a.tr_mul(&v).transpose();
        reflected -= &v * (&vt_a * tau);
        // (P A) P = (P A) - tau ((P A) v) v'
        let pa_v = &reflected * &v;
        reflected -= &pa_v * (v.transpose() * tau);
    }
    let hessenberg = Hessenberg::new(reflected);
    if !with_u {
        return (hessenberg.unpack_h(), None, beta);
    }
    let (q, h) = hessenberg.unpack();
    let u = if v_norm2 > 0.0 {
        // U = P Q = Q - tau v (v' Q)
        let tau = 2.0 / v_norm2;
        let vt_q = q.tr_mul(&v).transpose();
        &q - &v * (vt_q * tau)
    } else {
        q
    };
    (h, Some(u), beta)
}

/// The result of the controllability staircase.
pub(crate) struct Staircase {
    /// Dimension of the controllable subspace.
    pub controllable_dim: usize,
    /// `Q' A Q` in staircase form: the trailing `(n - controllable_dim)` square block is
    /// the uncontrollable part.
    pub a_transformed: DMatrix<f64>,
}

/// Reduces `(A, B)` to the controllability staircase form by orthogonal similarity
/// (Van Dooren / Varga): at each step an SVD of the current input block splits off the
/// directions it reaches; the rank decision is relative (`10 n eps` of `||B||` for the
/// first block, of `||A||` for the later ones), so scaling `B` does not change the
/// answer.
pub(crate) fn staircase(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Result<Staircase, ControlError> {
    let n = a.nrows();
    let mut at = a.clone();
    let norm_a = a.norm().max(f64::MIN_POSITIVE);
    let norm_b = b.norm();
    if norm_b == 0.0 || b.ncols() == 0 {
        return Ok(Staircase {
            controllable_dim: 0,
            a_transformed: at,
        });
    }
    let tol_factor = 10.0 * n as f64 * f64::EPSILON;
    if b.ncols() == 1 {
        // Single input: the staircase is the controller-Hessenberg form, each block one
        // subdiagonal entry; the same relative rank decisions, without SVDs.
        let (h, _, _) = controller_hessenberg_parts(a, b, false);
        let tol = tol_factor * norm_a;
        let controllable_dim = (0..n - 1)
            .find(|&i| h[(i + 1, i)].abs() <= tol)
            .map_or(n, |i| i + 1);
        return Ok(Staircase {
            controllable_dim,
            a_transformed: h,
        });
    }
    // The block whose column space is split off next, living on rows `done..n`.
    let mut block = b / norm_b;
    let block_tol = tol_factor;
    let mut done = 0;
    while done < n {
        let rows = n - done;
        let cap = SVD_ITERATIONS_PER_DIMENSION * rows.max(block.ncols());
        let svd = SVD::try_new(block.clone(), true, false, f64::EPSILON, cap).ok_or(
            ControlError::NoConvergence {
                what: "controllability staircase (SVD)",
                iterations: cap,
            },
        )?;
        let Some(u_thin) = svd.u else {
            return Err(ControlError::NoConvergence {
                what: "controllability staircase (SVD)",
                iterations: cap,
            });
        };
        // Order the singular directions by decreasing value.
        let mut order: Vec<usize> = (0..svd.singular_values.len()).collect();
        order.sort_by(|&i, &j| svd.singular_values[j].total_cmp(&svd.singular_values[i]));
        let rank = order
            .iter()
            .filter(|&&i| svd.singular_values[i] > block_tol)
            .count();
        if rank == 0 {
            break;
        }
        // A full orthogonal basis of R^rows whose first `rank` columns span the block:
        // complete the leading singular vectors by a QR of [U_r, I].
        let mut basis_seed = DMatrix::<f64>::zeros(rows, rank + rows);
        for (k, &i) in order.iter().take(rank).enumerate() {
            basis_seed.set_column(k, &u_thin.column(i));
        }
        for k in 0..rows {
            basis_seed[(k, rank + k)] = 1.0;
        }
        let basis = complete_orthonormal_basis(&basis_seed, rank)?;
        // A <- T' A T with T = diag(I_done, basis).
        let lower_rows = at.rows(done, rows).into_owned();
        at.rows_mut(done, rows)
            .copy_from(&(basis.transpose() * lower_rows));
        let right_cols = at.columns(done, rows).into_owned();
        at.columns_mut(done, rows).copy_from(&(right_cols * &basis));
        done += rank;
        if done == n {
            break;
        }
        block = at.view((done, done - rank), (n - done, rank)).into_owned() / norm_a;
    }
    Ok(Staircase {
        controllable_dim: done,
        a_transformed: at,
    })
}

/// An orthogonal `rows x rows` matrix whose first `rank` columns span the first `rank`
/// (orthonormal) columns of `seed`, by modified Gram-Schmidt with reorthogonalization
/// over the columns of `seed`, skipping dependent ones.
pub(crate) fn complete_orthonormal_basis(
    seed: &DMatrix<f64>,
    rank: usize,
) -> Result<DMatrix<f64>, ControlError> {
    let rows = seed.nrows();
    let mut basis = DMatrix::<f64>::zeros(rows, rows);
    let mut count = 0;
    for k in 0..seed.ncols() {
        if count == rows {
            break;
        }
        let mut v = seed.column(k).into_owned();
        for _ in 0..2 {
            for j in 0..count {
                let proj = basis.column(j).dot(&v);
                v -= basis.column(j) * proj;
            }
        }
        let norm = v.norm();
        // The first `rank` columns are orthonormal singular vectors: always kept.
        if k < rank || norm > 0.5 {
            basis.set_column(count, &(v / norm));
            count += 1;
        }
    }
    if count != rows {
        return Err(ControlError::Inaccurate {
            what: "controllability staircase",
            detail: format!("orthogonal completion found {count} of {rows} directions"),
        });
    }
    Ok(basis)
}

/// Solves the Stein equation `X = F' X F + C` for symmetric `C`.
///
/// For `n <= KRONECKER_MAX` by the Kronecker form restricted to symmetric matrices (see
/// [`solve_symmetric_linear`]; backward stable in that system); above, by the doubling
/// Smith iteration `X <- X + F_k' X F_k`, `F_k <- F_k^2`, which needs `rho(F) < 1`.
pub(crate) fn solve_stein(f: &DMatrix<f64>, c: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let n = f.nrows();
    if n <= KRONECKER_MAX {
        // X - F' E_pq F, entry (i, j), for the basis matrix E_pq.
        solve_symmetric_linear(n, c, 1.0, |p, q, i, j| {
            let image = if p == q {
                f[(p, i)] * f[(p, j)]
            } else {
                f[(p, i)] * f[(q, j)] + f[(q, i)] * f[(p, j)]
            };
            let identity = if (p, q) == (i, j) { 1.0 } else { 0.0 };
            identity - image
        })
    } else {
        let mut x = c.clone();
        let mut fk = f.clone();
        for _ in 0..64 {
            let increment = fk.transpose() * &x * &fk;
            x += &increment;
            if increment.norm() <= f64::EPSILON * x.norm() {
                return Some(symmetrize(&x));
            }
            fk = &fk * &fk;
            if fk.iter().any(|v| !v.is_finite()) {
                return None;
            }
        }
        None
    }
}

/// Solves the Lyapunov equation `F' X + X F + C = 0` for symmetric `C` by its Kronecker
/// form restricted to symmetric matrices (for `n <= KRONECKER_MAX`; `None` above).
pub(crate) fn solve_lyapunov(f: &DMatrix<f64>, c: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let n = f.nrows();
    if n > KRONECKER_MAX {
        return None;
    }
    // (F' E_pq + E_pq F), entry (i, j): E_pq has ones at (p, q) and (q, p).
    solve_symmetric_linear(n, c, -1.0, |p, q, i, j| {
        let mut v = 0.0;
        // (F' E)_ij = sum_k F_ki E_kj: E_kj = 1 for (k, j) = (p, q) or (q, p).
        if j == q {
            v += f[(p, i)];
        }
        if j == p && p != q {
            v += f[(q, i)];
        }
        // (E F)_ij = sum_k E_ik F_kj: E_ik = 1 for (i, k) = (p, q) or (q, p).
        if i == p {
            v += f[(q, j)];
        }
        if i == q && p != q {
            v += f[(p, j)];
        }
        v
    })
}

/// Position of `(i, j)`, `i <= j`, in the upper triangle stored column by column.
fn packed_index(i: usize, j: usize) -> usize {
    j * (j + 1) / 2 + i
}

/// Solves `L(X) = sign * C` for a symmetric `X`, where `L` is a linear map of symmetric
/// matrices given by its entries on the basis (`coefficient(p, q, i, j)` is entry `(i, j)`,
/// `i <= j`, of `L(E_pq)`, with `E_pq` symmetric with ones at `(p, q)` and `(q, p)`).
///
/// The Kronecker form of a Stein or Lyapunov equation has `n^2` unknowns, but a
/// symmetric solution has only `n (n + 1) / 2` (15 instead of 25 at 5 states): the LU of
/// the packed system costs about a fifth, and the solution is exactly symmetric.
fn solve_symmetric_linear(
    n: usize,
    c: &DMatrix<f64>,
    sign: f64,
    coefficient: impl Fn(usize, usize, usize, usize) -> f64,
) -> Option<DMatrix<f64>> {
    let np = n * (n + 1) / 2;
    let mut m = DMatrix::<f64>::zeros(np, np);
    let mut rhs = DMatrix::<f64>::zeros(np, 1);
    for q in 0..n {
        for p in 0..=q {
            let column = packed_index(p, q);
            for j in 0..n {
                for i in 0..=j {
                    m[(packed_index(i, j), column)] = coefficient(p, q, i, j);
                }
            }
            rhs[column] = sign * 0.5 * (c[(p, q)] + c[(q, p)]);
        }
    }
    if !small::solve_in_place(np, m.as_mut_slice(), &mut [rhs.as_mut_slice()]) {
        return None;
    }
    let x = rhs;
    Some(DMatrix::from_fn(n, n, |i, j| {
        x[packed_index(i.min(j), i.max(j))]
    }))
}

/// Largest state dimension solved by the Kronecker forms (an `n^2` system).
pub(crate) const KRONECKER_MAX: usize = 12;
