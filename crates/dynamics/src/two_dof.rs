//! The Jacobians shared by the two bicycles: both are two-degree-of-freedom Lagrangian
//! systems `M(q2) q'' = rhs(q, q') + [0, U]` whose symmetric mass matrix depends only on
//! the second coordinate, with the state ordered `[q1, q1', q2, q2']`.

use nalgebra::SMatrix;

/// `(A, B)` of `x' = [q1', q1'', q2', q2'']` at one point, from what the model already
/// knows there.
///
/// `mass = [M11, M12, M22]` and `det = det M`; `acc = [q1'', q2'']`; `d_rhs1` and `d_rhs2`
/// are the partial derivatives of the two right-hand sides with respect to
/// `[q1, q1', q2, q2']`; `d_mass = [dM11/dq2, dM12/dq2]` (`M22` is constant in both
/// models). Only `q2` enters `M`, so `d(q'')/dq2 = M^-1 (d rhs/dq2 - dM/dq2 q'')`; the
/// torque enters the second equation alone, so `B` is the second column of `M^-1`.
#[inline]
pub(crate) fn jacobians(
    [m11, m12, m22]: [f64; 3],
    det: f64,
    [acc1, acc2]: [f64; 2],
    d_rhs1: [f64; 4],
    d_rhs2: [f64; 4],
    [dm11, dm12]: [f64; 2],
) -> (SMatrix<f64, 4, 4>, SMatrix<f64, 4, 1>) {
    let v1 = d_rhs1[2] - (dm11 * acc1 + dm12 * acc2);
    let v2 = d_rhs2[2] - dm12 * acc1;
    let inv_det = 1.0 / det;
    let solve = |r1: f64, r2: f64| {
        (
            (m22 * r1 - m12 * r2) * inv_det,
            (m11 * r2 - m12 * r1) * inv_det,
        )
    };
    let mut a = SMatrix::<f64, 4, 4>::zeros();
    a[(0, 1)] = 1.0;
    a[(2, 3)] = 1.0;
    for k in [0usize, 1, 3] {
        let (q1_acc, q2_acc) = solve(d_rhs1[k], d_rhs2[k]);
        a[(1, k)] = q1_acc;
        a[(3, k)] = q2_acc;
    }
    let (q1_acc, q2_acc) = solve(v1, v2);
    a[(1, 2)] = q1_acc;
    a[(3, 2)] = q2_acc;
    let (q1_acc, q2_acc) = solve(0.0, 1.0);
    (a, SMatrix::<f64, 4, 1>::new(0.0, q1_acc, 0.0, q2_acc))
}
