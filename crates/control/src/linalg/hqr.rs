//! Eigenvalues only, without Schur vectors: Hessenberg reduction by stabilized
//! elementary similarity transformations, then the Francis double-shift QR iteration with
//! exceptional shifts and an iteration cap (the classical EISPACK `elmhes` + `hqr`
//! pair, as described in Wilkinson and Reinsch's Handbook). On flat row-major storage, it
//! allocates one `n x n` buffer and is several times faster than a full Schur
//! decomposition, which matters for the checks on the synthesis path.

use nalgebra::DMatrix;

use crate::Complex64;

/// Row-major square matrix on a flat buffer.
struct Square {
    n: usize,
    data: Vec<f64>,
}

impl Square {
    #[inline]
    fn at(&self, i: usize, j: usize) -> f64 {
        self.data[i * self.n + j]
    }
    #[inline]
    fn set(&mut self, i: usize, j: usize, v: f64) {
        self.data[i * self.n + j] = v;
    }
    #[inline]
    fn sub(&mut self, i: usize, j: usize, v: f64) {
        self.data[i * self.n + j] -= v;
    }
}

/// Reduces to upper Hessenberg form by Gaussian elimination with partial pivoting
/// (similarity: each row operation is followed by the inverse column operation), and
/// clears everything below the subdiagonal.
fn hessenberg_by_elimination(a: &mut Square) {
    let n = a.n;
    for m in 1..n.saturating_sub(1) {
        let mut pivot = 0.0;
        let mut pivot_row = m;
        for j in m..n {
            if a.at(j, m - 1).abs() > f64::abs(pivot) {
                pivot = a.at(j, m - 1);
                pivot_row = j;
            }
        }
        if pivot_row != m {
            for j in (m - 1)..n {
                a.data.swap(pivot_row * n + j, m * n + j);
            }
            for j in 0..n {
                a.data.swap(j * n + pivot_row, j * n + m);
            }
        }
        if pivot != 0.0 {
            for i in (m + 1)..n {
                let mut y = a.at(i, m - 1);
                if y != 0.0 {
                    y /= pivot;
                    a.set(i, m - 1, 0.0);
                    for j in m..n {
                        let v = y * a.at(m, j);
                        a.sub(i, j, v);
                    }
                    for j in 0..n {
                        let v = y * a.at(j, i);
                        a.data[j * n + m] += v;
                    }
                }
            }
        }
    }
    for i in 2..n {
        for j in 0..(i - 1) {
            a.set(i, j, 0.0);
        }
    }
}

/// `|a|` with the sign of `b`.
#[inline]
fn with_sign(a: f64, b: f64) -> f64 {
    if b >= 0.0 { a.abs() } else { -a.abs() }
}

/// The eigenvalues of the square `m`, or `None` when the QR iteration needs more than
/// `30 n` sweeps in total (or produces a non-finite value): the caller falls back to
/// another method.
pub(super) fn eigenvalues(m: &DMatrix<f64>) -> Option<Vec<Complex64>> {
    let n = m.nrows();
    let mut a = Square {
        n,
        data: m.transpose().as_slice().to_vec(),
    };
    hessenberg_by_elimination(&mut a);
    let mut wr = vec![0.0; n];
    let mut wi = vec![0.0; n];
    let mut anorm = 0.0;
    for i in 0..n {
        for j in i.saturating_sub(1)..n {
            anorm += a.at(i, j).abs();
        }
    }
    let max_total_iterations = 30 * n.max(1);
    let mut total_iterations = 0;
    // Active window rows/columns l..=nn (0-based), t the accumulated exceptional shift.
    let mut nn = n as isize - 1;
    let mut t = 0.0;
    while nn >= 0 {
        let mut its = 0;
        loop {
            let nu = nn as usize;
            // Find a negligible subdiagonal element.
            let mut l = nu;
            while l >= 1 {
                let mut s = a.at(l - 1, l - 1).abs() + a.at(l, l).abs();
                if s == 0.0 {
                    s = anorm;
                }
                if a.at(l, l - 1).abs() + s == s {
                    a.set(l, l - 1, 0.0);
                    break;
                }
                l -= 1;
            }
            let mut x = a.at(nu, nu);
            if l == nu {
                // One root.
                wr[nu] = x + t;
                wi[nu] = 0.0;
                nn -= 1;
            } else {
                let mut y = a.at(nu - 1, nu - 1);
                let mut w = a.at(nu, nu - 1) * a.at(nu - 1, nu);
                if l + 1 == nu {
                    // Two roots, from the trailing 2x2 block.
                    let p = 0.5 * (y - x);
                    let q = p * p + w;
                    let z = q.abs().sqrt();
                    x += t;
                    if q >= 0.0 {
                        let z = p + with_sign(z, p);
                        wr[nu - 1] = x + z;
                        wr[nu] = if z != 0.0 { x - w / z } else { x + z };
                        wi[nu - 1] = 0.0;
                        wi[nu] = 0.0;
                    } else {
                        wr[nu - 1] = x + p;
                        wr[nu] = x + p;
                        wi[nu - 1] = -z;
                        wi[nu] = z;
                    }
                    nn -= 2;
                } else {
                    // No root yet: a double-shift QR sweep on rows l..=nu.
                    if total_iterations >= max_total_iterations {
                        return None;
                    }
                    if its == 10 || its == 20 {
                        // Exceptional shift, to break cycles such as a cyclic shift.
                        t += x;
                        for i in 0..=nu {
                            a.sub(i, i, x);
                        }
                        let s = a.at(nu, nu - 1).abs() + a.at(nu - 1, nu - 2).abs();
                        x = 0.75 * s;
                        y = x;
                        w = -0.4375 * s * s;
                    }
                    its += 1;
                    total_iterations += 1;
                    // Look for two consecutive small subdiagonal elements.
                    let mut mm = nu - 2;
                    let (mut p, mut q, mut r);
                    loop {
                        let z = a.at(mm, mm);
                        let rr = x - z;
                        let ss = y - z;
                        p = (rr * ss - w) / a.at(mm + 1, mm) + a.at(mm, mm + 1);
                        q = a.at(mm + 1, mm + 1) - z - rr - ss;
                        r = a.at(mm + 2, mm + 1);
                        let s = p.abs() + q.abs() + r.abs();
                        p /= s;
                        q /= s;
                        r /= s;
                        if mm == l {
                            break;
                        }
                        let u = a.at(mm, mm - 1).abs() * (q.abs() + r.abs());
                        let v = p.abs()
                            * (a.at(mm - 1, mm - 1).abs() + z.abs() + a.at(mm + 1, mm + 1).abs());
                        if u + v == v {
                            break;
                        }
                        mm -= 1;
                    }
                    for i in (mm + 2)..=nu {
                        a.set(i, i - 2, 0.0);
                        if i != mm + 2 {
                            a.set(i, i - 3, 0.0);
                        }
                    }
                    // The sweep: chase the bulge with 3x3 Householder reflectors.
                    let mut k = mm;
                    while k < nu {
                        let mut scale = 0.0;
                        if k != mm {
                            p = a.at(k, k - 1);
                            q = a.at(k + 1, k - 1);
                            r = if k + 1 != nu { a.at(k + 2, k - 1) } else { 0.0 };
                            scale = p.abs() + q.abs() + r.abs();
                            if scale != 0.0 {
                                p /= scale;
                                q /= scale;
                                r /= scale;
                            }
                        }
                        let s = with_sign((p * p + q * q + r * r).sqrt(), p);
                        if s != 0.0 {
                            if k == mm {
                                if l != mm {
                                    let v = a.at(k, k - 1);
                                    a.set(k, k - 1, -v);
                                }
                            } else {
                                a.set(k, k - 1, -s * scale);
                            }
                            p += s;
                            let xk = p / s;
                            let yk = q / s;
                            let zk = r / s;
                            q /= p;
                            r /= p;
                            // Row transformation.
                            for j in k..=nu {
                                let mut pp = a.at(k, j) + q * a.at(k + 1, j);
                                if k + 1 != nu {
                                    pp += r * a.at(k + 2, j);
                                    a.sub(k + 2, j, pp * zk);
                                }
                                a.sub(k + 1, j, pp * yk);
                                a.sub(k, j, pp * xk);
                            }
                            // Column transformation.
                            let i_max = nu.min(k + 3);
                            for i in l..=i_max {
                                let mut pp = xk * a.at(i, k) + yk * a.at(i, k + 1);
                                if k + 1 != nu {
                                    pp += zk * a.at(i, k + 2);
                                    a.sub(i, k + 2, pp * r);
                                }
                                a.sub(i, k + 1, pp * q);
                                a.sub(i, k, pp);
                            }
                        }
                        k += 1;
                    }
                }
            }
            // Continue on this window while it still holds more than two rows.
            if nn < 0 || (l as isize) >= nn - 1 {
                break;
            }
        }
    }
    let values: Vec<Complex64> = wr
        .iter()
        .zip(&wi)
        .map(|(&re, &im)| Complex64::new(re, im))
        .collect();
    values
        .iter()
        .all(|z| z.re.is_finite() && z.im.is_finite())
        .then_some(values)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use nalgebra::Schur;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Sorted by (re, im) after rounding the imaginary sign, for comparison.
    fn sorted(mut v: Vec<Complex64>) -> Vec<Complex64> {
        v.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
        v
    }

    #[test]
    fn agrees_with_nalgebras_schur_on_random_matrices() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for trial in 0..500 {
            let n = 1 + trial % 12;
            let m = DMatrix::from_fn(n, n, |_, _| rng.random_range(-1.0..1.0));
            let ours = sorted(eigenvalues(&m).unwrap());
            let reference = Schur::try_new(m.clone(), f64::EPSILON, 10_000).unwrap();
            let theirs = sorted(reference.complex_eigenvalues().iter().copied().collect());
            // Match each of ours to the nearest of theirs (sorting can interleave
            // near-equal real parts).
            for z in &ours {
                let d = theirs
                    .iter()
                    .map(|w| (w - z).norm())
                    .fold(f64::INFINITY, f64::min);
                assert!(d < 1e-9 * m.norm().max(1.0), "trial {trial}: {z} not found");
            }
        }
    }

    #[test]
    fn gets_past_a_cyclic_shift() {
        let n = 9;
        let mut m = DMatrix::<f64>::zeros(n, n);
        m[(0, n - 1)] = 1.0;
        for i in 1..n {
            m[(i, i - 1)] = 1.0;
        }
        let values = eigenvalues(&m).unwrap();
        // The n-th roots of unity.
        for z in &values {
            assert!((z.norm() - 1.0).abs() < 1e-12);
            assert!((z.powu(n as u32) - Complex64::new(1.0, 0.0)).norm() < 1e-11);
        }
    }
}
