//! Riccati equations and LQR gains, solved with nalgebra alone and checked by their
//! residual.
//!
//! Both solvers first remove the cross term `N`: with `A~ = A - B R^-1 N'` and
//! `Q~ = Q - N R^-1 N'` the equations become the ones without `N` (the standard change
//! of input `u = v - R^-1 N' x`). `Q~` need not be positive semidefinite: an indefinite
//! weight is solved whenever the stabilizing solution exists (below), and is
//! [`ControlError::NoStabilizingSolution`] when it does not; a semidefinite one takes
//! the same path as before, with no extra work.
//!
//! - [`dare`]: the structured doubling algorithm (SDA; Chu, Fan and Lin, "A structure-
//!   preserving doubling algorithm for continuous-time algebraic Riccati equations",
//!   2005, and its discrete form), quadratically convergent to the stabilizing solution,
//!   then, when its residual is above `1e-12`, Newton (Hewer) refinement in correction
//!   form: one Stein equation per step.
//! - [`care`]: the matrix sign function of the Hamiltonian (Newton iteration with
//!   determinant scaling; Roberts 1971, Byers 1987), the solution from the stable
//!   invariant subspace by least squares, then Newton (Kleinman) refinement in
//!   correction form: one Lyapunov equation per step.
//!
//! With an indefinite `Q~` the doubling algorithm loses its guarantee (`I + G_k H_k` may
//! become singular) and the sign function keeps it (it needs only a Hamiltonian without
//! eigenvalues on the imaginary axis). So [`dare`] tries the doubling algorithm and, if it
//! breaks down or its closed loop is not stable, runs Newton (Hewer) from the stabilizing
//! gain of the same problem with the definite weight `Q~ + c I`: Newton converges to the
//! stabilizing solution from a stabilizing start whenever that solution exists and
//! `B'SB + R` stays definite. [`care`] runs the sign function as for any weight.
//!
//! The descriptor forms [`dare_descriptor`], [`care_descriptor`] (a nonsingular `E`)
//! reduce to these by `A_E = E^-1 A`, `B_E = E^-1 B` (see their docs), and
//! [`integral_augmentation`] builds the augmented plant of an LQR with integral action.
//!
//! Every iteration has a cap; the result is symmetrized, its closed loop must be stable,
//! and its relative residual must be below `1e-8`, or the call fails.

use nalgebra::allocator::Allocator;
use nalgebra::{Cholesky, DMatrix, DefaultAllocator, Dim, OMatrix, SMatrix, SVD};

use crate::analysis::{TimeDomain, check_pair, unstabilizable_mode};
use crate::linalg::small::{mul_to, mul_to_tr, mul_tr_to, solve_two_in_place};
use crate::linalg::{
    KRONECKER_MAX, check_finite, check_shape, check_symmetric, eigenvalues_unchecked, norm_1,
    solve_lyapunov, solve_stein, symmetric_eigenvalues, symmetrize,
};
use crate::{Complex64, ControlError};

/// The largest relative residual a returned solution may have.
pub(crate) const RESIDUAL_LIMIT: f64 = 1e-8;
/// Iteration cap of the structured doubling algorithm (each step doubles the horizon;
/// 64 steps cover `2^64` steps of the Riccati difference equation).
const SDA_MAX_ITERATIONS: usize = 64;
/// Iteration cap of the Newton iteration for the matrix sign function.
const SIGN_MAX_ITERATIONS: usize = 100;
/// Newton refinement steps after the doubling algorithm.
const REFINEMENT_STEPS: usize = 2;
/// Newton refinement steps after the sign function (less accurate on its own).
const CARE_REFINEMENT_STEPS: usize = 4;
/// A relative residual at which refinement stops: within a few times the rounding of
/// the residual's own evaluation (`~ n eps`), where Newton has nothing left to gain.
const REFINED_ENOUGH: f64 = 1e-14;
/// The relative residual below which the doubling algorithm's DARE solution is returned
/// unrefined. A Newton step costs a Stein equation (as much as the doubling itself at 5
/// states) to go from about `1e-13` to `1e-16`; scipy's `solve_discrete_are` leaves
/// `4e-11` on the paper's 5-state plant, so `1e-12` is already two orders better than the
/// reference, and a worse doubling result is still refined.
const DARE_ACCURATE_ENOUGH: f64 = 1e-12;

/// A stabilizing solution of a Riccati equation, with its own check.
#[derive(Debug, Clone, PartialEq)]
pub struct RiccatiSolution {
    /// The symmetric solution `S`.
    pub s: DMatrix<f64>,
    /// Relative residual `||Ric(S)||_F / (||Q||_F + ||A' S A||_F ...)` (see the docs of
    /// each solver).
    pub residual: f64,
    /// Iterations the main method used.
    pub iterations: usize,
}

/// An LQR design: gain, Riccati solution and closed-loop eigenvalues.
#[derive(Debug, Clone, PartialEq)]
pub struct LqrSolution {
    /// The gain `K` (nu x nx); the control law is `u = -K x`.
    pub k: DMatrix<f64>,
    /// The Riccati solution `S`.
    pub s: DMatrix<f64>,
    /// Eigenvalues of `A - B K`.
    pub poles: Vec<Complex64>,
    /// The relative residual of `S`.
    pub residual: f64,
}

/// The checked problem with the cross term removed.
struct Problem {
    n: usize,
    /// `A - B R^-1 N'`.
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    /// `Q - N R^-1 N'`, symmetric.
    q: DMatrix<f64>,
    /// Whether `q` is indefinite (beyond rounding): then the solvers take the paths that
    /// do not need a semidefinite weight, and say "no stabilizing solution" on failure.
    q_indefinite: bool,
    /// `R`, symmetric positive definite.
    r: DMatrix<f64>,
    /// `B R^-1 B'`.
    g: DMatrix<f64>,
}

/// Checks every argument and removes the cross term.
fn prepare(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n_cross: Option<&DMatrix<f64>>,
    domain: TimeDomain,
) -> Result<Problem, ControlError> {
    let n = check_pair(a, b)?;
    let m = b.ncols();
    check_shape(q, "Q", n, n)?;
    check_shape(r, "R", m, m)?;
    check_finite(q, "q")?;
    check_finite(r, "r")?;
    check_symmetric(q, "q")?;
    check_symmetric(r, "r")?;
    if let Some(nc) = n_cross {
        check_shape(nc, "N", n, m)?;
        check_finite(nc, "n")?;
    }
    let r = symmetrize(r);
    let chol = Cholesky::new(r.clone()).ok_or(ControlError::RNotPositiveDefinite)?;
    // R^-1 B' and, with N, R^-1 N'.
    let r_inv_bt = chol.solve(&b.transpose());
    let g = symmetrize(&(b * &r_inv_bt));
    let (a_t, q_t) = match n_cross {
        Some(nc) if nc.amax() > 0.0 => {
            let r_inv_nt = chol.solve(&nc.transpose());
            (a - b * &r_inv_nt, symmetrize(&(q - nc * &r_inv_nt)))
        }
        _ => (a.clone(), symmetrize(q)),
    };
    // Is Q~ PSD? The tolerance is relative to the terms it is made of. A successful
    // Cholesky factorization proves definiteness cheaply (the usual case, which then
    // costs nothing more); only otherwise (singular or indefinite) the symmetric
    // eigenvalues decide.
    let mut q_indefinite = false;
    if Cholesky::new(q_t.clone()).is_none() {
        let eig = symmetric_eigenvalues(&q_t, "symmetric eigenvalues of Q - N R^-1 N'")?;
        let min_eigenvalue = eig.first().copied().unwrap_or(0.0);
        let scale = q.norm() + (q - &q_t).norm();
        q_indefinite = min_eigenvalue < -(100.0 * n as f64 * f64::EPSILON) * scale;
    }
    if let Some(mode) = unstabilizable_mode(a, b, domain)? {
        return Err(ControlError::NotStabilizable {
            mode: format_complex(mode),
        });
    }
    Ok(Problem {
        n,
        a: a_t,
        b: b.clone(),
        q: q_t,
        q_indefinite,
        r,
        g,
    })
}

/// An eigenvalue as text, for error messages.
pub(crate) fn format_complex(z: Complex64) -> String {
    if z.im == 0.0 {
        format!("{:e}", z.re)
    } else {
        format!(
            "{:e} {} {:e}i",
            z.re,
            if z.im < 0.0 { "-" } else { "+" },
            z.im.abs()
        )
    }
}

/// The structured doubling algorithm for `S = A'SA - A'SB(B'SB + R)^-1 B'SA + Q`
/// (no cross term): `A_k -> 0`, `H_k -> S`.
/// `I + G_k H_k` is nonsingular in exact arithmetic (`G_k`, `H_k` are PSD, so the
/// eigenvalues of `G_k H_k` are real and non-negative); a failed solve means divergence.
///
/// The iteration is the hot path of `dlqr`: up to 8 states it runs on fixed-size stack
/// matrices (the same arithmetic, about three times faster at 5 states than on heap
/// matrices), beyond that on heap matrices. Its products and its solve are the plain
/// loops of [`crate::linalg::small`] rather than nalgebra's `gemm` and `LU`, whose
/// generic bookkeeping cost more than the arithmetic at these sizes.
fn sda(p: &Problem) -> Result<(DMatrix<f64>, usize), ControlError> {
    macro_rules! on_the_stack {
        ($($size:literal)*) => {
            match p.n {
                $($size => {
                    let fixed = |m: &DMatrix<f64>| SMatrix::<f64, $size, $size>::from_column_slice(m.as_slice());
                    let (h, iterations) = doubling(fixed(&p.a), fixed(&p.g), fixed(&p.q))?;
                    return Ok((DMatrix::from_column_slice($size, $size, h.as_slice()), iterations));
                })*
                _ => {}
            }
        };
    }
    on_the_stack!(1 2 3 4 5 6 7 8);
    doubling(p.a.clone(), p.g.clone(), p.q.clone())
}

/// The doubling iteration of [`sda`] from `A_0 = A`, `G_0 = G`, `H_0 = Q`, for matrices
/// of any dimension type (`Const<N>` or `Dyn`).
fn doubling<D>(
    mut ak: OMatrix<f64, D, D>,
    mut gk: OMatrix<f64, D, D>,
    mut hk: OMatrix<f64, D, D>,
) -> Result<(OMatrix<f64, D, D>, usize), ControlError>
where
    D: Dim,
    DefaultAllocator: Allocator<D, D>,
{
    let diverged = || ControlError::NotStabilizable {
        mode: "(the doubling iteration diverged)".into(),
    };
    let (rows, cols) = ak.shape_generic();
    let zeros = || OMatrix::<f64, D, D>::zeros_generic(rows, cols);
    // Work buffers, reused across iterations.
    let mut w = zeros();
    let mut w_inv_a = zeros();
    let mut w_inv_g = zeros();
    let mut tmp = zeros();
    let mut a_next = zeros();
    let mut g_next = zeros();
    let mut h_next = zeros();
    for iteration in 1..=SDA_MAX_ITERATIONS {
        // W = I + G_k H_k.
        mul_to(&gk, &hk, &mut w, false);
        for i in 0..w.nrows() {
            w[(i, i)] += 1.0;
        }
        // W^-1 A_k and W^-1 G_k.
        w_inv_a.copy_from(&ak);
        w_inv_g.copy_from(&gk);
        if !solve_two_in_place(&mut w, &mut w_inv_a, &mut w_inv_g) {
            return Err(diverged());
        }
        // A_{k+1} = A_k W^-1 A_k.
        mul_to(&ak, &w_inv_a, &mut a_next, false);
        // G_{k+1} = G_k + A_k W^-1 G_k A_k'.
        mul_to(&ak, &w_inv_g, &mut tmp, false);
        g_next.copy_from(&gk);
        mul_to_tr(&tmp, &ak, &mut g_next, true);
        // H_{k+1} = H_k + A_k' H_k W^-1 A_k.
        mul_to(&hk, &w_inv_a, &mut tmp, false);
        h_next.copy_from(&hk);
        mul_tr_to(&ak, &tmp, &mut h_next, true);
        symmetrize_in_place(&mut g_next);
        symmetrize_in_place(&mut h_next);
        if h_next.iter().chain(a_next.iter()).any(|v| !v.is_finite()) {
            return Err(diverged());
        }
        let change = norm_1_of_difference(&h_next, &hk);
        let size = norm_1(&h_next);
        std::mem::swap(&mut ak, &mut a_next);
        std::mem::swap(&mut gk, &mut g_next);
        std::mem::swap(&mut hk, &mut h_next);
        // Converged when H stops moving; A_k then is (numerically) zero as well when the
        // closed loop is stable, which the caller checks.
        // The next increment of H is A_{k+1}' H_{k+1} W^-1 A_{k+1}, of order
        // ||A_{k+1}||^2 ||H||: once that is below the tolerance, the iteration is done
        // without spending one more step to observe it.
        let next_increment_bound = norm_1(&ak).powi(2);
        if change <= 1e-14 * size
            || next_increment_bound <= 1e-15
            || size == 0.0 && ak.amax() == 0.0
        {
            return Ok((hk, iteration));
        }
    }
    Err(ControlError::NoConvergence {
        what: "structured doubling algorithm (DARE)",
        iterations: SDA_MAX_ITERATIONS,
    })
}

/// `m <- (m + m') / 2` without allocating.
fn symmetrize_in_place<D: Dim>(m: &mut OMatrix<f64, D, D>)
where
    DefaultAllocator: Allocator<D, D>,
{
    let n = m.nrows();
    for j in 0..n {
        for i in (j + 1)..n {
            let mean = 0.5 * (m[(i, j)] + m[(j, i)]);
            m[(i, j)] = mean;
            m[(j, i)] = mean;
        }
    }
}

/// `||x - y||_1` without allocating.
fn norm_1_of_difference<D: Dim>(x: &OMatrix<f64, D, D>, y: &OMatrix<f64, D, D>) -> f64
where
    DefaultAllocator: Allocator<D, D>,
{
    x.column_iter()
        .zip(y.column_iter())
        .map(|(cx, cy)| {
            cx.iter()
                .zip(cy.iter())
                .map(|(a, b)| (a - b).abs())
                .sum::<f64>()
        })
        .fold(0.0, f64::max)
}

/// Eigenvalues and spectral radius of `A~ - B K` (which is `A - B K_full` of the
/// problem with cross term).
fn dare_closed_loop(p: &Problem, k: &DMatrix<f64>) -> Result<(Vec<Complex64>, f64), ControlError> {
    let poles = eigenvalues_unchecked(&(&p.a - &p.b * k))?;
    let rho = poles.iter().map(|z| z.norm()).fold(0.0, f64::max);
    Ok((poles, rho))
}

fn dare_not_psd() -> ControlError {
    ControlError::Inaccurate {
        what: "dare",
        detail: "B'SB + R is not positive definite at the computed S".into(),
    }
}

/// Newton (Hewer) refinement in correction form: with `A_c = A - B K`, the correction
/// `X` solves `X = A_c' X A_c + Ric(S)`; `S + X` is the next Newton iterate. A step is
/// kept only if it lowers the residual. Returns `S`, its gain and its relative residual.
fn refine_dare(
    p: &Problem,
    mut s: DMatrix<f64>,
) -> Result<(DMatrix<f64>, DMatrix<f64>, f64), ControlError> {
    let (mut res, mut scale, mut k) = dare_residual(p, &s).ok_or_else(dare_not_psd)?;
    for step in 0..REFINEMENT_STEPS {
        let before = relative(res.norm(), scale);
        if before <= REFINED_ENOUGH || step == 0 && before <= DARE_ACCURATE_ENOUGH {
            break;
        }
        let ac = &p.a - &p.b * &k;
        let Some(x) = solve_stein(&ac, &res) else {
            break;
        };
        let candidate = symmetrize(&(&s + x));
        let Some((res_c, scale_c, k_c)) = dare_residual(p, &candidate) else {
            break;
        };
        if relative(res_c.norm(), scale_c) >= before {
            break;
        }
        s = candidate;
        res = res_c;
        scale = scale_c;
        k = k_c;
    }
    Ok((s, k, relative(res.norm(), scale)))
}

/// Hewer's iteration `S_j = A_j' S_j A_j + Q + K_j' R K_j`, `A_j = A - B K_j`,
/// `K_{j+1} = (B'S_jB + R)^-1 B'S_jA`, from the stabilizing gain of the same problem with
/// `Q + c I` (`c = max(||Q||_F, 1)`, twice that for an indefinite `Q`, so that `Q + c I`
/// is positive definite: `||Q||_F` bounds every eigenvalue of `Q`), which is detectable,
/// so the doubling algorithm gives its stabilizing solution.
fn hewer_from_stabilizing_gain(
    p: &Problem,
) -> Result<(DMatrix<f64>, DMatrix<f64>, usize), ControlError> {
    const HEWER_MAX_ITERATIONS: usize = 100;
    let identity = DMatrix::<f64>::identity(p.n, p.n);
    let shift = p.q.norm().max(1.0) * if p.q_indefinite { 2.0 } else { 1.0 };
    let regularized = Problem {
        n: p.n,
        a: p.a.clone(),
        b: p.b.clone(),
        q: &p.q + &identity * shift,
        q_indefinite: false,
        r: p.r.clone(),
        g: p.g.clone(),
    };
    let (s_reg, mut iterations) = sda(&regularized)?;
    let (_, _, mut k) = dare_residual(&regularized, &s_reg).ok_or_else(dare_not_psd)?;
    let mut s_prev: Option<DMatrix<f64>> = None;
    for _ in 0..HEWER_MAX_ITERATIONS {
        iterations += 1;
        let ac = &p.a - &p.b * &k;
        let c = symmetrize(&(&p.q + k.transpose() * &p.r * &k));
        let s = solve_stein(&ac, &c).ok_or(ControlError::NoConvergence {
            what: "Hewer iteration (DARE): Stein equation",
            iterations,
        })?;
        let (_, _, k_next) = dare_residual(p, &s).ok_or_else(dare_not_psd)?;
        k = k_next;
        if let Some(prev) = &s_prev {
            if norm_1(&(&s - prev)) <= 1e-14 * norm_1(&s) {
                let (s, k, _) = refine_dare(p, s)?;
                return Ok((s, k, iterations));
            }
        }
        s_prev = Some(s);
    }
    Err(ControlError::NoConvergence {
        what: "Hewer iteration (DARE)",
        iterations: HEWER_MAX_ITERATIONS,
    })
}

/// The DARE residual (no cross term) and the sum of its terms' norms.
fn dare_residual(p: &Problem, s: &DMatrix<f64>) -> Option<(DMatrix<f64>, f64, DMatrix<f64>)> {
    // It runs twice per refined `dlqr`; written to allocate little (every product is
    // formed once, the square ones by the small kernels).
    let n = p.n;
    let bt_s = p.b.tr_mul(s);
    let mut btsb_r = &bt_s * &p.b + &p.r;
    symmetrize_in_place(&mut btsb_r);
    let chol = Cholesky::new(btsb_r)?;
    // K = (B'SB + R)^-1 B'SA
    let bt_s_a = &bt_s * &p.a;
    let k = chol.solve(&bt_s_a);
    let mut s_a = DMatrix::<f64>::zeros(n, n);
    mul_to(s, &p.a, &mut s_a, false);
    let mut at_s_a = DMatrix::<f64>::zeros(n, n);
    mul_tr_to(&p.a, &s_a, &mut at_s_a, false);
    let mut correction = bt_s_a.tr_mul(&k);
    symmetrize_in_place(&mut correction);
    let scale = at_s_a.norm() + s.norm() + correction.norm() + p.q.norm();
    // The residual A'SA - S - correction + Q, in the buffer of A'SA.
    let mut residual = at_s_a;
    residual -= s;
    residual -= &correction;
    residual += &p.q;
    symmetrize_in_place(&mut residual);
    Some((residual, scale, k))
}

/// The relative residual of the DARE with the original `(A, B, Q, R, N)`.
fn dare_relative_residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n_cross: Option<&DMatrix<f64>>,
    s: &DMatrix<f64>,
) -> f64 {
    let at_s_b = a.transpose() * s * b;
    let cross = match n_cross {
        Some(nc) => &at_s_b + nc,
        None => at_s_b,
    };
    let btsb_r = symmetrize(&(b.transpose() * s * b + r));
    let Some(chol) = Cholesky::new(btsb_r) else {
        return f64::INFINITY;
    };
    let correction = symmetrize(&(&cross * chol.solve(&cross.transpose())));
    let at_s_a = a.transpose() * s * a;
    let residual = &at_s_a - s - &correction + q;
    let scale = at_s_a.norm() + s.norm() + correction.norm() + q.norm();
    relative(residual.norm(), scale)
}

fn relative(residual: f64, scale: f64) -> f64 {
    if scale > 0.0 {
        residual / scale
    } else if residual == 0.0 {
        0.0
    } else {
        f64::INFINITY
    }
}

/// Solves the discrete algebraic Riccati equation
/// `A'SA - S - (A'SB + N)(B'SB + R)^-1(B'SA + N') + Q = 0`.
///
/// Returns the stabilizing solution (all eigenvalues of `A - B K` inside the unit
/// circle), by the structured doubling algorithm on the problem without cross term and
/// up to two Newton (Hewer) refinement steps in correction form, each a Stein equation
/// solved by its Kronecker form for up to 12 states and by the doubling Smith iteration
/// above. The refinement runs only when the doubling algorithm's relative residual
/// exceeds `1e-12` (scipy leaves `4e-11` on the paper's plant), and then down to `1e-14`.
/// `Q` need not be positive semidefinite (as in scipy's `solve_discrete_are`): for an
/// indefinite `Q - N R^-1 N'` the doubling algorithm is tried and, where it fails,
/// Newton's iteration from a stabilizing gain finds the stabilizing solution if it
/// exists (and `B'SB + R` is positive definite along the way). `R` need only be
/// positive semidefinite (as for scipy, whose extended pencil allows a singular `R`): a
/// singular `R` is solved by Newton's iteration on the equation with its cross term,
/// from the stabilizing gain of the same problem with `R + c I`, and needs `B'SB + R`
/// definite at the solution.
/// `residual` is `||Ric(S)||_F / (||A'SA||_F + ||S||_F + ||(A'SB + N)(B'SB + R)^-1
/// (B'SA + N')||_F + ||Q||_F)`.
///
/// # Errors
/// [`ControlError::Shape`], [`ControlError::NonFinite`],
/// [`ControlError::InvalidArgument`] for a non-symmetric `Q` or `R`,
/// [`ControlError::RNotPositiveDefinite`] for an `R` that is not positive semidefinite
/// (a singular one is solved, see below),
/// [`ControlError::NotStabilizable`] (checked by the staircase before iterating, and
/// when the iteration diverges), [`ControlError::NoConvergence`],
/// [`ControlError::Inaccurate`] when no stabilizing solution is found (for example an
/// unobservable mode of `(Q, A)` on the unit circle) or the residual exceeds
/// `1e-8`; with an indefinite `Q - N R^-1 N'` every failure after the argument checks is
/// [`ControlError::NoStabilizingSolution`].
pub fn dare(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n: Option<&DMatrix<f64>>,
) -> Result<RiccatiSolution, ControlError> {
    dare_with_gain(a, b, q, r, n).map(|(solution, _, _)| solution)
}

/// [`dare`], also returning the closed-loop eigenvalues it checked and the gain of the
/// problem without cross term.
fn dare_with_gain(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n_cross: Option<&DMatrix<f64>>,
) -> Result<(RiccatiSolution, Vec<Complex64>, DMatrix<f64>), ControlError> {
    let p = match prepare(a, b, q, r, n_cross, TimeDomain::Discrete) {
        // Every other argument has passed its checks; a singular R may still have a
        // stabilizing solution (with B'SB + R definite).
        Err(ControlError::RNotPositiveDefinite) => {
            return dare_singular_weight(a, b, q, r, n_cross);
        }
        other => other?,
    };
    if p.q_indefinite {
        return dare_indefinite(&p, a, b, q, r, n_cross);
    }
    let (s0, mut iterations) = sda(&p)?;
    let (mut s, mut k, mut residual_without_cross) = refine_dare(&p, s0)?;
    // The doubling iteration is the Riccati difference equation started at S = 0; when
    // (Q, A) is not detectable it converges to a solution that is not stabilizing. Then
    // Newton's method is run from a stabilizing gain (Hewer: it converges to the
    // stabilizing solution from any stabilizing start).
    let (mut poles, mut rho) = dare_closed_loop(&p, &k)?;
    if rho >= 1.0 {
        let (s_newton, k_newton, newton_iterations) = hewer_from_stabilizing_gain(&p)?;
        s = s_newton;
        k = k_newton;
        residual_without_cross = f64::NAN;
        iterations += newton_iterations;
        (poles, rho) = dare_closed_loop(&p, &k)?;
    }
    if rho >= 1.0 {
        return Err(ControlError::Inaccurate {
            what: "dare",
            detail: format!(
                "no stabilizing solution: closed-loop spectral radius {rho} (is every mode of A \
                 on the unit circle observable through Q?)"
            ),
        });
    }
    // Without cross term the problem solved is the one given, and its residual is known.
    let residual = if n_cross.is_none() && !residual_without_cross.is_nan() {
        residual_without_cross
    } else {
        dare_relative_residual(a, b, q, r, n_cross, &s)
    };
    if residual.is_nan() || residual > RESIDUAL_LIMIT {
        return Err(ControlError::Inaccurate {
            what: "dare",
            detail: format!("relative residual {residual:e} exceeds {RESIDUAL_LIMIT:e}"),
        });
    }
    Ok((
        RiccatiSolution {
            s,
            residual,
            iterations,
        },
        poles,
        k,
    ))
}

/// [`dare_with_gain`] for an indefinite `Q~`: the doubling algorithm if it gets there
/// (stable closed loop, residual within the limit), else Newton (Hewer) from the
/// stabilizing gain of a definite weight. Every failure is
/// [`ControlError::NoStabilizingSolution`], saying what failed.
fn dare_indefinite(
    p: &Problem,
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n_cross: Option<&DMatrix<f64>>,
) -> Result<(RiccatiSolution, Vec<Complex64>, DMatrix<f64>), ControlError> {
    let none = |detail: String| ControlError::NoStabilizingSolution {
        what: "dare",
        detail,
    };
    // One candidate: its poles and residual if it is stabilizing and accurate.
    let accept = |s: DMatrix<f64>, k: DMatrix<f64>, iterations: usize| {
        let (poles, rho) = dare_closed_loop(p, &k)?;
        let residual = dare_relative_residual(a, b, q, r, n_cross, &s);
        Ok::<_, ControlError>((rho < 1.0 && residual <= RESIDUAL_LIMIT).then_some((
            RiccatiSolution {
                s,
                residual,
                iterations,
            },
            poles,
            k,
            rho,
        )))
    };
    let mut sda_iterations = 0;
    if let Ok((s0, iterations)) = sda(p) {
        sda_iterations = iterations;
        if let Ok((s, k, _)) = refine_dare(p, s0)
            && let Some((solution, poles, k, _)) = accept(s, k, iterations)?
        {
            return Ok((solution, poles, k));
        }
    }
    let (s, k, iterations) = hewer_from_stabilizing_gain(p).map_err(|e| {
        none(format!(
            "Newton's iteration from a stabilizing gain broke down: {e}"
        ))
    })?;
    let (poles, rho) = dare_closed_loop(p, &k)?;
    let residual = dare_relative_residual(a, b, q, r, n_cross, &s);
    match accept(s, k, sda_iterations + iterations)? {
        Some((solution, poles, k, _)) => Ok((solution, poles, k)),
        None if rho >= 1.0 => Err(none(format!(
            "Newton's iteration converged to a solution whose closed loop has spectral \
             radius {rho} (poles {})",
            poles
                .iter()
                .map(|z| format_complex(*z))
                .collect::<Vec<_>>()
                .join(", ")
        ))),
        None => Err(none(format!(
            "Newton's iteration ended with relative residual {residual:e} (limit \
             {RESIDUAL_LIMIT:e})"
        ))),
    }
}

/// [`dare_with_gain`] for a singular (positive semidefinite) `R`, where the cross term
/// cannot be removed and the doubling algorithm, which needs `B R^-1 B'`, does not apply.
///
/// Newton's (Hewer's) iteration on the equation as given, cross term included:
/// `S_j = A_j' S_j A_j + Q - N K_j - K_j' N' + K_j' R K_j` with `A_j = A - B K_j` and
/// `K_{j+1} = (B'S_jB + R)^-1 (B'S_jA + N')`. It converges to the stabilizing solution
/// from any stabilizing gain whenever that solution exists and `B'S_jB + R` stays
/// definite; the first gain is the stabilizing one of the same problem with the definite
/// weight `R + c I` (`c = max(||R||_F, ||B'B||_F, 1)`). The result passes the same checks
/// as any other: a stable closed loop and a relative residual below the limit; otherwise
/// [`ControlError::NoStabilizingSolution`].
fn dare_singular_weight(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n_cross: Option<&DMatrix<f64>>,
) -> Result<(RiccatiSolution, Vec<Complex64>, DMatrix<f64>), ControlError> {
    const HEWER_MAX_ITERATIONS: usize = 100;
    let n = a.nrows();
    let m = b.ncols();
    let r = symmetrize(r);
    let eigenvalues = symmetric_eigenvalues(&r, "symmetric eigenvalues of R")?;
    let smallest = eigenvalues.first().copied().unwrap_or(0.0);
    if smallest < -(100.0 * m as f64 * f64::EPSILON) * r.norm().max(f64::MIN_POSITIVE) {
        return Err(ControlError::RNotPositiveDefinite);
    }
    if let Some(mode) = unstabilizable_mode(a, b, TimeDomain::Discrete)? {
        return Err(ControlError::NotStabilizable {
            mode: format_complex(mode),
        });
    }
    let none = |detail: String| ControlError::NoStabilizingSolution {
        what: "dare",
        detail,
    };
    let zero_cross = DMatrix::<f64>::zeros(n, m);
    let cross = n_cross.unwrap_or(&zero_cross);
    let shift = r.norm().max((b.transpose() * b).norm()).max(1.0);
    let definite = &r + DMatrix::<f64>::identity(m, m) * shift;
    let (_, _, mut k) = dare_with_gain(a, b, q, &definite, n_cross).map_err(|e| {
        none(format!(
            "no stabilizing gain to start Newton's iteration from (with R + {shift:e} I): {e}"
        ))
    })?;
    if let Some(nc) = n_cross {
        // `dare_with_gain` returns the gain of the problem without cross term; the whole
        // gain (the one that stabilizes A - B K) adds R_c^-1 N'.
        let chol = Cholesky::new(definite.clone()).ok_or(ControlError::RNotPositiveDefinite)?;
        k += chol.solve(&nc.transpose());
    }
    let mut s_prev: Option<DMatrix<f64>> = None;
    for iteration in 1..=HEWER_MAX_ITERATIONS {
        let ac = a - b * &k;
        let nk = cross * &k;
        let c = symmetrize(&(q - &nk - nk.transpose() + k.transpose() * &r * &k));
        let s = solve_stein(&ac, &c).ok_or_else(|| {
            none(format!(
                "Newton's iteration broke down: a Stein equation had no solution at step \
                 {iteration}"
            ))
        })?;
        let bt_s = b.transpose() * &s;
        let chol = Cholesky::new(symmetrize(&(&bt_s * b + &r))).ok_or_else(|| {
            none(format!(
                "B'SB + R is not positive definite at step {iteration} of Newton's iteration"
            ))
        })?;
        k = chol.solve(&(&bt_s * a + cross.transpose()));
        let converged = s_prev
            .as_ref()
            .is_some_and(|prev| norm_1(&(&s - prev)) <= 1e-14 * norm_1(&s));
        if converged {
            let poles = eigenvalues_unchecked(&(a - b * &k))?;
            let rho = poles.iter().map(|z| z.norm()).fold(0.0, f64::max);
            let residual = dare_relative_residual(a, b, q, &r, n_cross, &s);
            if rho >= 1.0 {
                return Err(none(format!(
                    "Newton's iteration converged to a solution whose closed loop has \
                     spectral radius {rho}"
                )));
            }
            if residual.is_nan() || residual > RESIDUAL_LIMIT {
                return Err(none(format!(
                    "Newton's iteration ended with relative residual {residual:e} (limit \
                     {RESIDUAL_LIMIT:e})"
                )));
            }
            return Ok((
                RiccatiSolution {
                    s,
                    residual,
                    iterations: iteration,
                },
                poles,
                k,
            ));
        }
        s_prev = Some(s);
    }
    Err(ControlError::NoConvergence {
        what: "Hewer iteration (DARE, singular R)",
        iterations: HEWER_MAX_ITERATIONS,
    })
}

/// Discrete LQR: `K = (B'SB + R)^-1 (B'SA + N')`.
///
/// `S` from [`dare`]; the poles are the eigenvalues of `A - B K`, which minimizes
/// `sum x'Qx + u'Ru + 2x'Nu` for `x[k+1] = A x[k] + B u[k]` (python-control's and
/// MATLAB's convention).
///
/// # Example
/// ```
/// use standstill_control::riccati::dlqr;
/// use nalgebra::DMatrix;
/// // A discretized double integrator, dt = 0.1 s.
/// let a = DMatrix::from_row_slice(2, 2, &[1.0, 0.1, 0.0, 1.0]);
/// let b = DMatrix::from_row_slice(2, 1, &[0.005, 0.1]);
/// let design = dlqr(&a, &b, &DMatrix::identity(2, 2), &DMatrix::identity(1, 1), None)?;
/// assert!(design.residual < 1e-12);
/// assert!(design.poles.iter().all(|p| p.norm() < 1.0));
/// # Ok::<(), standstill_control::ControlError>(())
/// ```
///
/// # Errors
/// See [`dare`].
pub fn dlqr(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n: Option<&DMatrix<f64>>,
) -> Result<LqrSolution, ControlError> {
    // The closed loop A - B K equals A~ - B K~ of the problem without cross term, whose
    // eigenvalues the solver has computed for its stability check.
    let (solution, poles, k_without_cross) = dare_with_gain(a, b, q, r, n)?;
    let k = match n {
        // Without cross term the solver's gain is the answer.
        None => k_without_cross,
        Some(nc) => {
            let s = &solution.s;
            let bt_s = b.transpose() * s;
            let btsb_r = symmetrize(&(&bt_s * b + r));
            let chol = Cholesky::new(btsb_r).ok_or(ControlError::Inaccurate {
                what: "dlqr",
                detail: "B'SB + R is not positive definite at the computed S".into(),
            })?;
            chol.solve(&(bt_s * a + nc.transpose()))
        }
    };
    Ok(LqrSolution {
        k,
        s: solution.s,
        poles,
        residual: solution.residual,
    })
}

/// The matrix sign function of the Hamiltonian of the problem without cross term, and
/// from it the stabilizing CARE solution.
fn care_sign(p: &Problem) -> Result<(DMatrix<f64>, usize), ControlError> {
    let n = p.n;
    let nn = 2 * n;
    // H = [[A, -G], [-Q, -A']].
    let mut z = DMatrix::<f64>::zeros(nn, nn);
    z.view_mut((0, 0), (n, n)).copy_from(&p.a);
    z.view_mut((0, n), (n, n)).copy_from(&(-&p.g));
    z.view_mut((n, 0), (n, n)).copy_from(&(-&p.q));
    z.view_mut((n, n), (n, n)).copy_from(&(-p.a.transpose()));
    let singular = || ControlError::NotStabilizable {
        mode: "(the Hamiltonian has an eigenvalue on the imaginary axis)".into(),
    };
    let mut iterations = 0;
    let mut converged = false;
    let mut scaling = true;
    while iterations < SIGN_MAX_ITERATIONS {
        iterations += 1;
        let lu = z.clone().lu();
        // ln|det Z| from the diagonal of U, which neither overflows nor underflows.
        let ln_abs_det: f64 = lu.u().diagonal().iter().map(|u| u.abs().ln()).sum();
        let z_inv = lu.try_inverse().ok_or_else(singular)?;
        if z_inv.iter().any(|v| !v.is_finite()) || !ln_abs_det.is_finite() {
            return Err(singular());
        }
        // Determinant scaling c = |det Z|^(-1/2n) speeds up the first steps; near the
        // limit it is switched off, as it would spoil the quadratic convergence.
        let c = if scaling {
            (-ln_abs_det / nn as f64).exp()
        } else {
            1.0
        };
        let next = (&z * c + &z_inv * (1.0 / c)) * 0.5;
        let change = norm_1(&(&next - &z));
        let size = norm_1(&next);
        z = next;
        if change <= 1e-2 * size {
            scaling = false;
        }
        if change <= 1e-12 * size {
            converged = true;
            break;
        }
    }
    if !converged {
        return Err(ControlError::NoConvergence {
            what: "matrix sign function (CARE)",
            iterations: SIGN_MAX_ITERATIONS,
        });
    }
    // Two unscaled Newton steps to settle the last digits.
    for _ in 0..2 {
        let z_inv = z.clone().lu().try_inverse().ok_or_else(singular)?;
        z = (&z + z_inv) * 0.5;
    }
    // (W + I) [I; S] = 0: [W12; W22 + I] S = -[W11 + I; W21], by least squares (QR).
    let identity = DMatrix::<f64>::identity(n, n);
    let mut lhs = DMatrix::<f64>::zeros(nn, n);
    lhs.view_mut((0, 0), (n, n))
        .copy_from(&z.view((0, n), (n, n)));
    lhs.view_mut((n, 0), (n, n))
        .copy_from(&(z.view((n, n), (n, n)) + &identity));
    let mut rhs = DMatrix::<f64>::zeros(nn, n);
    rhs.view_mut((0, 0), (n, n))
        .copy_from(&(-(z.view((0, 0), (n, n)) + &identity)));
    rhs.view_mut((n, 0), (n, n))
        .copy_from(&(-z.view((n, 0), (n, n))));
    let qr = lhs.qr();
    let qt_rhs = qr.q().transpose() * rhs;
    let s = qr
        .r()
        .solve_upper_triangular(&qt_rhs)
        .ok_or_else(singular)?;
    if s.iter().any(|v| !v.is_finite()) {
        return Err(singular());
    }
    Ok((symmetrize(&s), iterations))
}

/// The CARE residual without cross term, its scale, and `K = R^-1 B'S`.
fn care_residual(p: &Problem, s: &DMatrix<f64>) -> (DMatrix<f64>, f64) {
    let at_s = p.a.transpose() * s;
    let sgs = symmetrize(&(s * &p.g * s));
    let residual = symmetrize(&(&at_s + at_s.transpose() - &sgs + &p.q));
    let scale = 2.0 * at_s.norm() + sgs.norm() + p.q.norm();
    (residual, scale)
}

/// The relative residual of the CARE with the original `(A, B, Q, R, N)`.
fn care_relative_residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n_cross: Option<&DMatrix<f64>>,
    s: &DMatrix<f64>,
) -> f64 {
    let Some(chol) = Cholesky::new(symmetrize(r)) else {
        return f64::INFINITY;
    };
    let sb = s * b;
    let cross = match n_cross {
        Some(nc) => &sb + nc,
        None => sb,
    };
    let correction = symmetrize(&(&cross * chol.solve(&cross.transpose())));
    let at_s = a.transpose() * s;
    let residual = &at_s + at_s.transpose() - &correction + q;
    let scale = 2.0 * at_s.norm() + correction.norm() + q.norm();
    relative(residual.norm(), scale)
}

/// Solves the continuous algebraic Riccati equation
/// `A'S + SA - (SB + N) R^-1 (B'S + N') + Q = 0`.
///
/// Returns the stabilizing solution (all eigenvalues of `A - B K` in the open left
/// half-plane), from the matrix sign function of the Hamiltonian `[[A~, -G], [-Q~,
/// -A~']]` (`G = B R^-1 B'`; Newton iteration with determinant scaling; `Q~` may be
/// indefinite, as in scipy's `solve_continuous_are`), then up to
/// four Newton (Kleinman) refinement steps in correction form, each a Lyapunov equation
/// solved by its Kronecker form (for up to 12 states; above, the sign function's result
/// is returned unrefined if its residual passes). `residual` is
/// `||Ric(S)||_F / (2 ||A'S||_F + ||(SB + N) R^-1 (B'S + N')||_F + ||Q||_F)`.
///
/// # Errors
/// As [`dare`], with "the imaginary axis" in place of "the unit circle" (with an
/// indefinite weight, also when the Hamiltonian has an eigenvalue on the imaginary
/// axis).
pub fn care(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n: Option<&DMatrix<f64>>,
) -> Result<RiccatiSolution, ControlError> {
    let p = prepare(a, b, q, r, n, TimeDomain::Continuous)?;
    // The sign function does not need a semidefinite weight; with an indefinite one a
    // failure means that the stabilizing solution does not exist, and says so.
    let restate = |error: ControlError| {
        if p.q_indefinite {
            ControlError::NoStabilizingSolution {
                what: "care",
                detail: error.to_string(),
            }
        } else {
            error
        }
    };
    let (mut s, iterations) = care_sign(&p).map_err(restate)?;
    let (mut res, mut scale) = care_residual(&p, &s);
    for _ in 0..CARE_REFINEMENT_STEPS {
        let before = relative(res.norm(), scale);
        if before <= REFINED_ENOUGH || p.n > KRONECKER_MAX {
            break;
        }
        // Kleinman step in correction form: A_c = A - G S, A_c' X + X A_c + Ric(S) = 0.
        let ac = &p.a - &p.g * &s;
        let Some(x) = solve_lyapunov(&ac, &res) else {
            break;
        };
        let candidate = symmetrize(&(&s + x));
        let (res_c, scale_c) = care_residual(&p, &candidate);
        if relative(res_c.norm(), scale_c) >= before {
            break;
        }
        s = candidate;
        res = res_c;
        scale = scale_c;
    }
    let ac = &p.a - &p.g * &s;
    let max_re = eigenvalues_unchecked(&ac)?
        .iter()
        .map(|z| z.re)
        .fold(f64::NEG_INFINITY, f64::max);
    if max_re >= 0.0 {
        return Err(restate(ControlError::Inaccurate {
            what: "care",
            detail: format!(
                "no stabilizing solution: closed-loop eigenvalue with real part {max_re} (is \
                 every mode of A on the imaginary axis observable through Q?)"
            ),
        }));
    }
    let residual = care_relative_residual(a, b, q, r, n, &s);
    if residual.is_nan() || residual > RESIDUAL_LIMIT {
        return Err(restate(ControlError::Inaccurate {
            what: "care",
            detail: format!("relative residual {residual:e} exceeds {RESIDUAL_LIMIT:e}"),
        }));
    }
    Ok(RiccatiSolution {
        s,
        residual,
        iterations,
    })
}

/// Continuous LQR: `K = R^-1 (B'S + N')`.
///
/// `S` from [`care`]; the poles are the eigenvalues of `A - B K`, which minimizes
/// `int x'Qx + u'Ru + 2x'Nu dt` for `x' = A x + B u`.
///
/// # Example
/// ```
/// use standstill_control::riccati::lqr;
/// use nalgebra::DMatrix;
/// // The double integrator with Q = I, R = 1: K = [1, sqrt(3)].
/// let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
/// let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
/// let design = lqr(&a, &b, &DMatrix::identity(2, 2), &DMatrix::identity(1, 1), None)?;
/// assert!((design.k[(0, 0)] - 1.0).abs() < 1e-12);
/// assert!((design.k[(0, 1)] - 3f64.sqrt()).abs() < 1e-12);
/// # Ok::<(), standstill_control::ControlError>(())
/// ```
///
/// # Errors
/// See [`care`].
pub fn lqr(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n: Option<&DMatrix<f64>>,
) -> Result<LqrSolution, ControlError> {
    let solution = care(a, b, q, r, n)?;
    let chol = Cholesky::new(symmetrize(r)).ok_or(ControlError::RNotPositiveDefinite)?;
    let mut rhs = b.transpose() * &solution.s;
    if let Some(nc) = n {
        rhs += nc.transpose();
    }
    let k = chol.solve(&rhs);
    let poles = eigenvalues_unchecked(&(a - b * &k))?;
    Ok(LqrSolution {
        k,
        s: solution.s,
        poles,
        residual: solution.residual,
    })
}

/// A descriptor problem with a nonsingular `E`, reduced to the standard one:
/// `E^-1 A`, `E^-1 B`, and `E^-1` to map the solution back.
struct Descriptor {
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    e_inv: DMatrix<f64>,
}

/// Checks `E` against `(A, B)` and reduces the problem; `None` when `E` is exactly the
/// identity (nothing to reduce).
fn reduce_descriptor(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    e: &DMatrix<f64>,
) -> Result<Option<Descriptor>, ControlError> {
    let n = check_pair(a, b)?;
    check_shape(e, "E", n, n)?;
    check_finite(e, "e")?;
    if *e == DMatrix::<f64>::identity(n, n) {
        return Ok(None);
    }
    let cap = 100 * n;
    let svd = SVD::try_new(e.clone(), false, false, f64::EPSILON, cap).ok_or(
        ControlError::NoConvergence {
            what: "singular values of E",
            iterations: cap,
        },
    )?;
    let largest = svd.singular_values.max();
    let smallest = svd.singular_values.min();
    let reciprocal_condition = if largest > 0.0 {
        smallest / largest
    } else {
        0.0
    };
    let singular = || ControlError::InvalidArgument {
        what: "E",
        reason: format!(
            "must be nonsingular (smallest / largest singular value \
             {reciprocal_condition:e}); singular descriptor systems are not supported"
        ),
    };
    if reciprocal_condition <= 10.0 * n as f64 * f64::EPSILON {
        return Err(singular());
    }
    let lu = e.clone().lu();
    let (Some(a_e), Some(b_e), Some(e_inv)) = (lu.solve(a), lu.solve(b), lu.try_inverse()) else {
        return Err(singular());
    };
    Ok(Some(Descriptor {
        a: a_e,
        b: b_e,
        e_inv,
    }))
}

/// The relative residual of the descriptor DARE
/// `A'XA - E'XE - (A'XB + N)(B'XB + R)^-1 (B'XA + N') + Q`.
fn dare_descriptor_residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n_cross: Option<&DMatrix<f64>>,
    e: &DMatrix<f64>,
    x: &DMatrix<f64>,
) -> f64 {
    let at_x_b = a.transpose() * x * b;
    let cross = match n_cross {
        Some(nc) => &at_x_b + nc,
        None => at_x_b,
    };
    let Some(chol) = Cholesky::new(symmetrize(&(b.transpose() * x * b + r))) else {
        return f64::INFINITY;
    };
    let correction = symmetrize(&(&cross * chol.solve(&cross.transpose())));
    let at_x_a = a.transpose() * x * a;
    let et_x_e = e.transpose() * x * e;
    let residual = &at_x_a - &et_x_e - &correction + q;
    let scale = at_x_a.norm() + et_x_e.norm() + correction.norm() + q.norm();
    relative(residual.norm(), scale)
}

/// The relative residual of the descriptor CARE
/// `A'XE + E'XA - (E'XB + N) R^-1 (B'XE + N') + Q`.
fn care_descriptor_residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n_cross: Option<&DMatrix<f64>>,
    e: &DMatrix<f64>,
    x: &DMatrix<f64>,
) -> f64 {
    let Some(chol) = Cholesky::new(symmetrize(r)) else {
        return f64::INFINITY;
    };
    let et_x_b = e.transpose() * x * b;
    let cross = match n_cross {
        Some(nc) => &et_x_b + nc,
        None => et_x_b,
    };
    let correction = symmetrize(&(&cross * chol.solve(&cross.transpose())));
    let at_x_e = a.transpose() * x * e;
    let residual = &at_x_e + at_x_e.transpose() - &correction + q;
    let scale = 2.0 * at_x_e.norm() + correction.norm() + q.norm();
    relative(residual.norm(), scale)
}

/// `Err(Inaccurate)` unless the descriptor residual is within the limit.
fn check_descriptor_residual(what: &'static str, residual: f64) -> Result<(), ControlError> {
    if residual.is_nan() || residual > RESIDUAL_LIMIT {
        return Err(ControlError::Inaccurate {
            what,
            detail: format!(
                "relative residual of the descriptor equation {residual:e} exceeds \
                 {RESIDUAL_LIMIT:e} (is E ill-conditioned?)"
            ),
        });
    }
    Ok(())
}

/// Solves the descriptor (generalized) discrete algebraic Riccati equation
/// `A'XA - E'XE - (A'XB + N)(B'XB + R)^-1 (B'XA + N') + Q = 0` for a nonsingular `E`,
/// as python-control's `dare(A, B, Q, R, S, E)`: returns `X`, the gain
/// `G = (B'XB + R)^-1 (B'XA + N')` and the closed-loop poles, the generalized
/// eigenvalues of `(A - B G, E)`.
///
/// The reduction: with `A_E = E^-1 A`, `B_E = E^-1 B` and `Y = E'XE` (so
/// `X = E^-T Y E^-1`), `A'XA = A_E' Y A_E`, `A'XB = A_E' Y B_E`, `B'XB = B_E' Y B_E`, and
/// the equation is the standard DARE `A_E' Y A_E - Y - (A_E' Y B_E + N)(B_E' Y B_E +
/// R)^-1 (B_E' Y A_E + N') + Q = 0`, solved by [`dlqr`]. Its gain is `G` itself, and the
/// generalized eigenvalues of `(A - B G, E)` are the eigenvalues of `A_E - B_E G`. `X`
/// is stabilizing in that sense. `E` equal to the identity is [`dlqr`] itself.
/// `residual` is the relative residual of the descriptor equation (its terms' norms as
/// in [`dare`], with `||E'XE||_F` for `||S||_F`), checked against `1e-8`.
///
/// # Errors
/// As [`dare`], and [`ControlError::InvalidArgument`] (`what: "E"`) for a singular `E`
/// (reciprocal condition below `10 n eps`), [`ControlError::Shape`] and
/// [`ControlError::NonFinite`] for `E`.
pub fn dare_descriptor(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n: Option<&DMatrix<f64>>,
    e: &DMatrix<f64>,
) -> Result<LqrSolution, ControlError> {
    solve_descriptor(TimeDomain::Discrete, a, b, q, r, n, e)
}

/// Solves the descriptor (generalized) continuous algebraic Riccati equation
/// `A'XE + E'XA - (E'XB + N) R^-1 (B'XE + N') + Q = 0` for a nonsingular `E`, as
/// python-control's `care(A, B, Q, R, S, E)`: returns `X`, the gain
/// `G = R^-1 (B'XE + N')` and the closed-loop poles, the generalized eigenvalues of
/// `(A - B G, E)`.
///
/// The reduction: with `A_E = E^-1 A`, `B_E = E^-1 B` and `Y = E'XE` (so
/// `X = E^-T Y E^-1`), `A'XE = A_E' Y` and `E'XB = Y B_E`, and the equation is the
/// standard CARE `A_E' Y + Y A_E - (Y B_E + N) R^-1 (B_E' Y + N') + Q = 0`, solved by
/// [`lqr`]; its gain `R^-1 (B_E' Y + N')` is `G`, and the eigenvalues of `A_E - B_E G`
/// are the generalized eigenvalues of `(A - B G, E)`. `E` equal to the identity is
/// [`lqr`] itself. `residual` is the relative residual of the descriptor equation,
/// checked against `1e-8`.
///
/// # Errors
/// As [`dare_descriptor`], with [`care`] in place of [`dare`].
pub fn care_descriptor(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n: Option<&DMatrix<f64>>,
    e: &DMatrix<f64>,
) -> Result<LqrSolution, ControlError> {
    solve_descriptor(TimeDomain::Continuous, a, b, q, r, n, e)
}

/// [`dare_descriptor`] or [`care_descriptor`]: the standard equation of
/// `(E^-1 A, E^-1 B)` solved by [`dlqr`] or [`lqr`], `X = E^-T Y E^-1`, checked by the
/// descriptor equation's own residual (`E` the identity: the standard solver alone).
fn solve_descriptor(
    domain: TimeDomain,
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n: Option<&DMatrix<f64>>,
    e: &DMatrix<f64>,
) -> Result<LqrSolution, ControlError> {
    type Solver = fn(
        &DMatrix<f64>,
        &DMatrix<f64>,
        &DMatrix<f64>,
        &DMatrix<f64>,
        Option<&DMatrix<f64>>,
    ) -> Result<LqrSolution, ControlError>;
    type Residual = fn(
        &DMatrix<f64>,
        &DMatrix<f64>,
        &DMatrix<f64>,
        &DMatrix<f64>,
        Option<&DMatrix<f64>>,
        &DMatrix<f64>,
        &DMatrix<f64>,
    ) -> f64;
    let (solve, descriptor_residual, what): (Solver, Residual, &str) = match domain {
        TimeDomain::Discrete => (dlqr, dare_descriptor_residual, "dare"),
        TimeDomain::Continuous => (lqr, care_descriptor_residual, "care"),
    };
    let Some(reduced) = reduce_descriptor(a, b, e)? else {
        return solve(a, b, q, r, n);
    };
    let solution = solve(&reduced.a, &reduced.b, q, r, n)?;
    let x = symmetrize(&(reduced.e_inv.transpose() * &solution.s * &reduced.e_inv));
    let residual = descriptor_residual(a, b, q, r, n, e, &x);
    check_descriptor_residual(what, residual)?;
    Ok(LqrSolution {
        k: solution.k,
        s: x,
        poles: solution.poles,
        residual,
    })
}

/// The plant of an LQR with integral action, as python-control's `lqr`/`dlqr`
/// `integral_action=C`: the state `[x; z]` with `z' = C x` (continuous) or
/// `z[k+1] = z[k] + C x[k]` (discrete, the running sum), so
/// `A_aug = [[A, 0], [C, 0]]` (continuous) or `[[A, 0], [C, I]]` (discrete) and
/// `B_aug = [B; 0]`. The weight `Q` of the design is then of the augmented size
/// `n + p`, and the gain `[K_x, K_z]` acts on `[x; z]`.
///
/// # Errors
/// [`ControlError::Shape`] unless `C` is `p x n` with `p >= 1` (and for `A`, `B` as
/// [`dare`]), [`ControlError::NonFinite`].
pub fn integral_augmentation(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
    domain: TimeDomain,
) -> Result<(DMatrix<f64>, DMatrix<f64>), ControlError> {
    let n = check_pair(a, b)?;
    let (p, m) = (c.nrows(), b.ncols());
    if p == 0 || c.ncols() != n {
        return Err(ControlError::Shape {
            what: format!(
                "integral_action must be p x {n} with p >= 1 (one row per integrated \
                 output), got {}x{}",
                c.nrows(),
                c.ncols()
            ),
        });
    }
    check_finite(c, "integral_action")?;
    let mut a_aug = DMatrix::<f64>::zeros(n + p, n + p);
    a_aug.view_mut((0, 0), (n, n)).copy_from(a);
    a_aug.view_mut((n, 0), (p, n)).copy_from(c);
    if domain == TimeDomain::Discrete {
        for i in n..n + p {
            a_aug[(i, i)] = 1.0;
        }
    }
    let mut b_aug = DMatrix::<f64>::zeros(n + p, m);
    b_aug.view_mut((0, 0), (n, m)).copy_from(b);
    Ok((a_aug, b_aug))
}
