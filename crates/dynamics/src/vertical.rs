//! The vertical-pendulum bicycle: the paper's two-link model, eqs. (11)-(12).
//!
//! `theta1` is the bicycle's roll about the ground line, `theta2` the pendulum's angle
//! relative to the frame; both links are inverted pendulums measured from the vertical.
//! With the bicycle's centre of mass at `L_g1` on link 1, the hinge at `L1`, and the
//! pendulum's centre of mass at `L_g2` from the hinge,
//!
//! ```text
//! M(q) q'' + C(q, q') + G(q) = [0, U]
//! M = [[a + g + 2 b cos th2,  g + b cos th2],
//!      [g + b cos th2,        g           ]]
//! C = [-b th2' (2 th1' + th2') sin th2,  b th1'^2 sin th2]
//! G = -[k1 sin th1 + k2 sin(th1 + th2),  k2 sin(th1 + th2)]
//! a = m1 L_g1^2 + I1 + m2 L1^2,  b = m2 L1 L_g2,  g = m2 L_g2^2 + I2,
//! k1 = (m1 L_g1 + m2 L1) g_o,  k2 = m2 L_g2 g_o
//! ```
//!
//! **Correction to the paper.** The paper prints the off-diagonal entry as
//! `a + b cos th2`. Deriving the kinetic energy from the geometry (the pendulum's centre
//! of mass at `L1 [sin th1, cos th1] + L_g2 [sin(th1+th2), cos(th1+th2)]`, its angular
//! velocity `th1' + th2'`) gives `M12 = g + b cos th2`: the bicycle's own inertia `a`
//! does not couple to the relative joint. With the printed entry the matrix is not even
//! positive definite for the paper's bike (`det = a g - ... < 0` once `a > g`), so it
//! cannot be a kinetic energy; the tests and `scripts/derive_models.py` pin the derived
//! entry. `C` and `G` as printed agree with the derivation, and the potential energy is
//! `PE = k1 cos th1 + k2 cos(th1 + th2)`.
//!
//! Each evaluation takes one inline `sin_cos` per angle (`trig.rs`), the sum angle by
//! the addition theorems, and solves the 2x2 system in closed form with one division.

use nalgebra::{Matrix2, SMatrix, SVector, Vector2};

use crate::trig::sin_cos;
use crate::{Model, VerticalParams, two_dof};

/// The vertical-pendulum bicycle, torque input (4 states, 1 input).
///
/// State `[roll, roll_rate, pendulum_angle, pendulum_rate]` (rad, rad/s; the pendulum
/// angle relative to the frame), input the torque on the pendulum joint, N m.
///
/// # Example
/// ```
/// # use standstill_dynamics::{builtin_preset, BikeParams, VerticalBike, Model};
/// # use standstill_dynamics::nalgebra::{Vector1, Vector4};
/// let BikeParams::Vertical(p) = builtin_preset("small-bike-vertical")?.bike else { unreachable!() };
/// let bike = VerticalBike::new(p);
/// assert_eq!(bike.f(&Vector4::zeros(), &Vector1::new(0.0)), Vector4::zeros());
/// // Mass matrix symmetric positive definite.
/// let m = bike.mass_matrix(&Vector4::new(0.1, 0.0, 0.3, 0.0));
/// assert!(m[(0, 0)] > 0.0 && m.determinant() > 0.0);
/// # Ok::<(), standstill_dynamics::DynamicsError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VerticalBike {
    /// Its parameters.
    pub params: VerticalParams,
}

/// The paper's parameter groups `a, b, g, k1, k2`.
struct Groups {
    a: f64,
    b: f64,
    /// The paper's `g` (an inertia, not gravity): `m2 L_g2^2 + I2`.
    j: f64,
    k1: f64,
    k2: f64,
}

impl Groups {
    #[inline(always)]
    fn of(p: &VerticalParams) -> Self {
        let (m1, lg1, m2, l1, lg2) = (
            p.bike_mass_kg,
            p.bike_com_height_m,
            p.pendulum_mass_kg,
            p.pendulum_hinge_height_m,
            p.pendulum_length_m,
        );
        Self {
            a: m1 * lg1 * lg1 + p.bike_inertia_com_kg_m2 + m2 * l1 * l1,
            b: m2 * l1 * lg2,
            j: m2 * lg2 * lg2 + p.pendulum_inertia_kg_m2,
            k1: (m1 * lg1 + m2 * l1) * p.gravity_m_s2,
            k2: m2 * lg2 * p.gravity_m_s2,
        }
    }
}

/// Everything one evaluation computes, shared by `f` and the Jacobians.
struct Eval {
    c1: f64,
    s2: f64,
    c2: f64,
    c12: f64,
    m11: f64,
    m12: f64,
    m22: f64,
    det: f64,
    acc1: f64,
    acc2: f64,
}

impl VerticalBike {
    /// A model with these parameters.
    pub fn new(params: VerticalParams) -> Self {
        Self { params }
    }

    /// The mass matrix `M(q)` (with the derived `M12 = g + b cos th2`).
    pub fn mass_matrix(&self, x: &SVector<f64, 4>) -> Matrix2<f64> {
        let g = Groups::of(&self.params);
        let (_, c2) = sin_cos(x[2]);
        let m12 = g.j + g.b * c2;
        Matrix2::new(g.a + g.j + 2.0 * g.b * c2, m12, m12, g.j)
    }

    /// The generalized accelerations `[theta1'', theta2''] = M^-1 (U - C - G)`.
    pub fn accelerations(&self, x: &SVector<f64, 4>, torque_nm: f64) -> Vector2<f64> {
        let e = Self::eval(&Groups::of(&self.params), x, torque_nm);
        Vector2::new(e.acc1, e.acc2)
    }

    #[inline(always)]
    fn eval(g: &Groups, x: &SVector<f64, 4>, torque_nm: f64) -> Eval {
        let (s1, c1) = sin_cos(x[0]);
        let (s2, c2) = sin_cos(x[2]);
        // sin and cos of th1 + th2 by the addition theorems: no third sin_cos.
        let s12 = s1 * c2 + c1 * s2;
        let c12 = c1 * c2 - s1 * s2;
        let (w1, w2) = (x[1], x[3]);
        let m12 = g.j + g.b * c2;
        let m11 = g.a + g.j + 2.0 * g.b * c2;
        let m22 = g.j;
        // rhs = [0, U] - C - G
        let rhs1 = g.b * w2 * (2.0 * w1 + w2) * s2 + g.k1 * s1 + g.k2 * s12;
        let rhs2 = torque_nm - g.b * w1 * w1 * s2 + g.k2 * s12;
        let det = m11 * m22 - m12 * m12;
        let inv_det = 1.0 / det;
        Eval {
            c1,
            s2,
            c2,
            c12,
            m11,
            m12,
            m22,
            det,
            acc1: (m22 * rhs1 - m12 * rhs2) * inv_det,
            acc2: (m11 * rhs2 - m12 * rhs1) * inv_det,
        }
    }
}

impl Model<4, 1> for VerticalBike {
    // Always inlined: a call would spill every vector register the integrators hold
    // live (dopri5 and rk4_step evaluate f six and four times per step).
    #[inline(always)]
    fn f(&self, x: &SVector<f64, 4>, u: &SVector<f64, 1>) -> SVector<f64, 4> {
        let e = Self::eval(&Groups::of(&self.params), x, u[0]);
        SVector::<f64, 4>::new(x[1], e.acc1, x[3], e.acc2)
    }

    fn jacobians(
        &self,
        x: &SVector<f64, 4>,
        u: &SVector<f64, 1>,
    ) -> (SMatrix<f64, 4, 4>, SMatrix<f64, 4, 1>) {
        let g = Groups::of(&self.params);
        let e = Self::eval(&g, x, u[0]);
        let (w1, w2) = (x[1], x[3]);
        let dr1 = [
            g.k1 * e.c1 + g.k2 * e.c12,
            2.0 * g.b * w2 * e.s2,
            g.b * w2 * (2.0 * w1 + w2) * e.c2 + g.k2 * e.c12,
            2.0 * g.b * (w1 + w2) * e.s2,
        ];
        let dr2 = [
            g.k2 * e.c12,
            -2.0 * g.b * w1 * e.s2,
            -g.b * w1 * w1 * e.c2 + g.k2 * e.c12,
            0.0,
        ];
        // Only th2 enters M: dM11/dth2 = -2 b sin th2, dM12/dth2 = -b sin th2.
        two_dof::jacobians(
            [e.m11, e.m12, e.m22],
            e.det,
            [e.acc1, e.acc2],
            dr1,
            dr2,
            [-2.0 * g.b * e.s2, -g.b * e.s2],
        )
    }

    fn energy(&self, x: &SVector<f64, 4>) -> f64 {
        let g = Groups::of(&self.params);
        let (s1, c1) = sin_cos(x[0]);
        let (s2, c2) = sin_cos(x[2]);
        let c12 = c1 * c2 - s1 * s2;
        let (w1, w2) = (x[1], x[3]);
        let m11 = g.a + g.j + 2.0 * g.b * c2;
        let m12 = g.j + g.b * c2;
        let kinetic = 0.5 * (m11 * w1 * w1 + 2.0 * m12 * w1 * w2 + g.j * w2 * w2);
        kinetic + g.k1 * c1 + g.k2 * c12
    }

    fn state_names(&self) -> [&'static str; 4] {
        ["roll", "roll_rate", "pendulum_angle", "pendulum_rate"]
    }

    fn input_names(&self) -> [&'static str; 1] {
        ["motor_torque"]
    }
}
