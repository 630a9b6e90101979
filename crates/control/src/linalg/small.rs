//! Products and a linear solve for the small square matrices of the doubling iterations,
//! written as plain loops over the column-major storage.
//!
//! nalgebra's `gemm` and `LU` are generic over every storage and go column by column
//! through `axpy` and triangular-solve calls; on a 5 x 5 matrix that bookkeeping costs
//! more than the arithmetic. Here the loops run over slices whose length the compiler
//! knows for fixed-size matrices (`Const<N>`), so it unrolls and vectorizes them; on
//! heap matrices (`Dyn`) the same loops are simply loops. The results are those of the
//! textbook algorithms (the sums are taken in the same order for every size).

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OMatrix};

/// A square matrix of dimension type `D`.
pub(crate) type Square<D> = OMatrix<f64, D, D>;

/// `out = a b` (or `out += a b` with `accumulate`).
pub(crate) fn mul_to<D: Dim>(a: &Square<D>, b: &Square<D>, out: &mut Square<D>, accumulate: bool)
where
    DefaultAllocator: Allocator<D, D>,
{
    let n = a.nrows();
    let (a, b) = (a.as_slice(), b.as_slice());
    for (j, out_j) in out.as_mut_slice().chunks_exact_mut(n).enumerate() {
        if !accumulate {
            out_j.fill(0.0);
        }
        let b_j = &b[j * n..(j + 1) * n];
        for (a_k, &b_kj) in a.chunks_exact(n).zip(b_j) {
            for (o, &a_ik) in out_j.iter_mut().zip(a_k) {
                *o += a_ik * b_kj;
            }
        }
    }
}

/// `out = a' b` (or `out += a' b` with `accumulate`).
pub(crate) fn mul_tr_to<D: Dim>(a: &Square<D>, b: &Square<D>, out: &mut Square<D>, accumulate: bool)
where
    DefaultAllocator: Allocator<D, D>,
{
    let n = a.nrows();
    let (a, b) = (a.as_slice(), b.as_slice());
    for (j, out_j) in out.as_mut_slice().chunks_exact_mut(n).enumerate() {
        let b_j = &b[j * n..(j + 1) * n];
        for (o, a_i) in out_j.iter_mut().zip(a.chunks_exact(n)) {
            // (a' b)_ij = column i of a . column j of b.
            let dot: f64 = a_i.iter().zip(b_j).map(|(x, y)| x * y).sum();
            *o = if accumulate { *o + dot } else { dot };
        }
    }
}

/// `out = a b'` (or `out += a b'` with `accumulate`).
pub(crate) fn mul_to_tr<D: Dim>(a: &Square<D>, b: &Square<D>, out: &mut Square<D>, accumulate: bool)
where
    DefaultAllocator: Allocator<D, D>,
{
    let n = a.nrows();
    let (a, b) = (a.as_slice(), b.as_slice());
    for (j, out_j) in out.as_mut_slice().chunks_exact_mut(n).enumerate() {
        if !accumulate {
            out_j.fill(0.0);
        }
        // Column j of a b' is sum_k a[:, k] b[j, k].
        for (k, a_k) in a.chunks_exact(n).enumerate() {
            let b_jk = b[k * n + j];
            for (o, &a_ik) in out_j.iter_mut().zip(a_k) {
                *o += a_ik * b_jk;
            }
        }
    }
}

/// Overwrites `x1` with `w^-1 x1` and `x2` with `w^-1 x2`, by Gaussian elimination with
/// partial pivoting (`w` is overwritten by its factors, with the inverse pivots on the
/// diagonal). `false` when `w` is singular to working precision (a zero pivot) or a
/// result is not finite.
///
/// Up to 8 x 8 the work is done on arrays of a size fixed at compile time
/// ([`solve_two_fixed`]), whose loops the compiler unrolls: at 5 x 5 that is about
/// half the time of the same loops over slices of a length known only at run time,
/// which is what a heap matrix gets.
pub(crate) fn solve_two_in_place<D: Dim>(
    w: &mut Square<D>,
    x1: &mut Square<D>,
    x2: &mut Square<D>,
) -> bool
where
    DefaultAllocator: Allocator<D, D>,
{
    let n = w.nrows();
    macro_rules! fixed {
        ($($size:literal)*) => {
            match n {
                $($size => {
                    if let (Some(mut wa), Some(mut x1a), Some(mut x2a)) = (
                        load::<$size>(w.as_slice()),
                        load::<$size>(x1.as_slice()),
                        load::<$size>(x2.as_slice()),
                    ) {
                        let solved = solve_two_fixed(&mut wa, &mut x1a, &mut x2a);
                        store(&wa, w.as_mut_slice());
                        store(&x1a, x1.as_mut_slice());
                        store(&x2a, x2.as_mut_slice());
                        return solved;
                    }
                })*
                _ => {}
            }
        };
    }
    fixed!(1 2 3 4 5 6 7 8);
    solve_in_place(
        n,
        w.as_mut_slice(),
        &mut [x1.as_mut_slice(), x2.as_mut_slice()],
    )
}

/// The column-major `N x N` array (`m[column][row]`) of a slice of `N * N` entries
/// (`None` for another length). A copy: 25 entries at 5 x 5 cost a few nanoseconds.
fn load<const N: usize>(m: &[f64]) -> Option<[[f64; N]; N]> {
    if m.len() != N * N {
        return None;
    }
    let mut array = [[0.0; N]; N];
    for (column, values) in array.iter_mut().zip(m.chunks_exact(N)) {
        column.copy_from_slice(values);
    }
    Some(array)
}

/// Writes the array back into the slice it was [`load`]ed from.
fn store<const N: usize>(array: &[[f64; N]; N], m: &mut [f64]) {
    for (values, column) in m.chunks_exact_mut(N).zip(array) {
        values.copy_from_slice(column);
    }
}

/// The pivot of elimination step `col`: the row of the largest entry of `column` on or
/// below the diagonal, `None` when that entry is zero or not finite (singular to working
/// precision).
#[inline]
fn pivot(column: &[f64], col: usize) -> Option<usize> {
    let mut pivot_row = col;
    let mut pivot_abs = column[col].abs();
    for (row, v) in column.iter().enumerate().skip(col + 1) {
        if v.abs() > pivot_abs {
            pivot_row = row;
            pivot_abs = v.abs();
        }
    }
    (pivot_abs != 0.0 && pivot_abs.is_finite()).then_some(pivot_row)
}

/// [`solve_two_in_place`] on `N x N` column-major arrays (`m[column][row]`).
fn solve_two_fixed<const N: usize>(
    w: &mut [[f64; N]; N],
    x1: &mut [[f64; N]; N],
    x2: &mut [[f64; N]; N],
) -> bool {
    for col in 0..N {
        let Some(pivot_row) = pivot(&w[col], col) else {
            return false;
        };
        if pivot_row != col {
            for c in 0..N {
                w[c].swap(col, pivot_row);
                x1[c].swap(col, pivot_row);
                x2[c].swap(col, pivot_row);
            }
        }
        // The multipliers, kept below the diagonal; the diagonal keeps the pivot's
        // inverse, so that the back substitution multiplies instead of dividing.
        let inverse_pivot = 1.0 / w[col][col];
        w[col][col] = inverse_pivot;
        for l in w[col][col + 1..].iter_mut() {
            *l *= inverse_pivot;
        }
        let multipliers = w[col];
        for column in w[col + 1..].iter_mut() {
            let top = column[col];
            for row in col + 1..N {
                column[row] -= multipliers[row] * top;
            }
        }
        // The right-hand sides are eliminated with the same multipliers as they go.
        for c in 0..N {
            let (top1, top2) = (x1[c][col], x2[c][col]);
            for row in col + 1..N {
                x1[c][row] -= multipliers[row] * top1;
                x2[c][row] -= multipliers[row] * top2;
            }
        }
    }
    // Back substitution with the upper triangle, each update down a column of U.
    for c in 0..N {
        for k in (0..N).rev() {
            let (v1, v2) = (x1[c][k] * w[k][k], x2[c][k] * w[k][k]);
            x1[c][k] = v1;
            x2[c][k] = v2;
            for row in 0..k {
                x1[c][row] -= w[k][row] * v1;
                x2[c][row] -= w[k][row] * v2;
            }
        }
    }
    x1.iter().chain(x2.iter()).flatten().all(|v| v.is_finite())
}

/// Solves `w x = b` in place for the right-hand sides `b` in `sides` (each `n x k`
/// column-major, any `k`, overwritten by `x`) by Gaussian elimination with partial
/// pivoting, for any `n`: `w` (`n x n`, column-major) is overwritten by its factors.
/// `false` when `w` is singular to working precision or a result is not finite.
pub(crate) fn solve_in_place(n: usize, w: &mut [f64], sides: &mut [&mut [f64]]) -> bool {
    for col in 0..n {
        let Some(pivot_row) = pivot(&w[col * n..(col + 1) * n], col) else {
            return false;
        };
        if pivot_row != col {
            for column in w.chunks_exact_mut(n) {
                column.swap(col, pivot_row);
            }
            for column in sides.iter_mut().flat_map(|m| m.chunks_exact_mut(n)) {
                column.swap(col, pivot_row);
            }
        }
        // As in the fixed-size version: multipliers below, the pivot's inverse on the
        // diagonal.
        let (left, right) = w.split_at_mut((col + 1) * n);
        let inverse_pivot = 1.0 / left[col * n + col];
        left[col * n + col] = inverse_pivot;
        let multipliers = &mut left[col * n + col + 1..(col + 1) * n];
        for l in multipliers.iter_mut() {
            *l *= inverse_pivot;
        }
        let eliminate = |column: &mut [f64]| {
            let top = column[col];
            if top != 0.0 {
                for (v, &l) in column[col + 1..].iter_mut().zip(&*multipliers) {
                    *v -= l * top;
                }
            }
        };
        right.chunks_exact_mut(n).for_each(eliminate);
        sides
            .iter_mut()
            .flat_map(|m| m.chunks_exact_mut(n))
            .for_each(eliminate);
    }
    let u = &*w;
    for column in sides.iter_mut().flat_map(|m| m.chunks_exact_mut(n)) {
        for k in (0..n).rev() {
            let u_k = &u[k * n..k * n + k + 1];
            let v = column[k] * u_k[k];
            column[k] = v;
            for (c, &u_ik) in column[..k].iter_mut().zip(&u_k[..k]) {
                *c -= u_ik * v;
            }
        }
    }
    sides.iter().all(|m| m.iter().all(|v| v.is_finite()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, SMatrix};

    fn sample(n: usize, seed: u64) -> DMatrix<f64> {
        // A small deterministic generator: the entries need only be generic.
        let mut state = seed;
        DMatrix::from_fn(n, n, |_, _| {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        })
    }

    #[test]
    fn the_products_match_nalgebras() {
        for n in [1, 2, 5, 9] {
            let (a, b, c) = (sample(n, 1), sample(n, 2), sample(n, 3));
            let mut out = c.clone();
            mul_to(&a, &b, &mut out, false);
            assert!((&out - &a * &b).amax() < 1e-14);
            out.copy_from(&c);
            mul_to(&a, &b, &mut out, true);
            assert!((&out - (&c + &a * &b)).amax() < 1e-14);
            mul_tr_to(&a, &b, &mut out, false);
            assert!((&out - a.transpose() * &b).amax() < 1e-14);
            out.copy_from(&c);
            mul_tr_to(&a, &b, &mut out, true);
            assert!((&out - (&c + a.transpose() * &b)).amax() < 1e-14);
            mul_to_tr(&a, &b, &mut out, false);
            assert!((&out - &a * b.transpose()).amax() < 1e-14);
            out.copy_from(&c);
            mul_to_tr(&a, &b, &mut out, true);
            assert!((&out - (&c + &a * b.transpose())).amax() < 1e-14);
        }
    }

    #[test]
    fn the_solve_has_a_small_residual_on_fixed_and_heap_matrices() {
        for n in [1, 3, 5, 10] {
            let w = sample(n, 4) + DMatrix::identity(n, n) * 0.1;
            let (r1, r2) = (sample(n, 5), sample(n, 6));
            let (mut x1, mut x2, mut factors) = (r1.clone(), r2.clone(), w.clone());
            assert!(solve_two_in_place(&mut factors, &mut x1, &mut x2));
            assert!((&w * &x1 - &r1).amax() < 1e-12, "n = {n}");
            assert!((&w * &x2 - &r2).amax() < 1e-12, "n = {n}");
        }
        let w = SMatrix::<f64, 5, 5>::from_column_slice(sample(5, 7).as_slice());
        let r = SMatrix::<f64, 5, 5>::identity();
        let (mut x1, mut x2, mut factors) = (r, r, w);
        assert!(solve_two_in_place(&mut factors, &mut x1, &mut x2));
        assert!((w * x1 - r).amax() < 1e-12);
        // The inverse agrees with nalgebra's.
        let Some(inverse) = w.try_inverse() else {
            panic!("the sample is singular");
        };
        assert!((x2 - inverse).amax() < 1e-10 * inverse.amax());
    }

    #[test]
    fn a_singular_matrix_is_refused() {
        let mut w = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 4.0]);
        let (mut x1, mut x2) = (DMatrix::identity(2, 2), DMatrix::identity(2, 2));
        assert!(!solve_two_in_place(&mut w, &mut x1, &mut x2));
    }
}
