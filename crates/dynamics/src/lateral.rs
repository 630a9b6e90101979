//! The lateral-pendulum bicycle, the paper's eqs. (4)-(11).
//!
//! Generalized coordinates `q = [x_r, n]`: roll about the rear-wheel ground line and the
//! pendulum angle about its own hinge at height `h_n`. From the kinetic energy (4) and
//! the corrected potential energy (`docs/paper.md`)
//!
//! ```text
//! KE = 1/2 q'^T M(n) q'
//! M11 = Ixx'' sin^2 n + Iyy cos^2 n + Ir'',  M12 = -m_n L h_n cos n,  M22 = Izz''
//! PE = g (M H + m_n h_n) cos x_r + m_n g L sin n sin x_r
//! ```
//!
//! with `Ir'' = I_r + m_n h_n^2`, `Ixx'' = Ixx + m_n L^2`, `Izz'' = Izz + m_n L^2`, the
//! Euler-Lagrange equations are `M(n) q'' = rhs(q, q', U)` with
//!
//! ```text
//! rhs1 = -(Ixx'' - Iyy) sin 2n x_r' n' - m_n L h_n sin n n'^2
//!        + g (M H + m_n h_n) sin x_r - m_n g L sin n cos x_r
//! rhs2 = U + 1/2 (Ixx'' - Iyy) sin 2n x_r'^2 - m_n g L cos n sin x_r
//! ```
//!
//! which are the paper's (9) and (10), misprints corrected (`docs/paper.md`). The 2x2
//! system is solved in closed form at every evaluation (it is positive definite for all
//! positive parameters: `det M >= Ir'' Izz'' - (m_n L h_n)^2 > 0`), with one division,
//! and each angle's sine and cosine come from one inline `sin_cos` (`trig.rs`).

use nalgebra::{Matrix2, SMatrix, SVector, Vector2};

use crate::trig::sin_cos;
use crate::{LateralParams, Model, two_dof};

/// The lateral-pendulum bicycle, torque input (4 states, 1 input).
///
/// State `[roll, roll_rate, pendulum_angle, pendulum_rate]` (rad, rad/s), input the motor
/// torque on the pendulum hinge, N m.
///
/// # Example
/// ```
/// # use standstill_dynamics::{builtin_preset, BikeParams, LateralBike, Model};
/// # use standstill_dynamics::nalgebra::{Vector1, Vector4};
/// let BikeParams::Lateral(p) = builtin_preset("small-bike-lateral")?.bike else { unreachable!() };
/// let bike = LateralBike::new(p);
/// // Upright and at rest, no torque: an equilibrium.
/// let xdot = bike.f(&Vector4::zeros(), &Vector1::new(0.0));
/// assert_eq!(xdot, Vector4::zeros());
/// // Leaning to the right, it falls to the right.
/// let xdot = bike.f(&Vector4::new(0.05, 0.0, 0.0, 0.0), &Vector1::new(0.0));
/// assert!(xdot[1] > 0.0);
/// # Ok::<(), standstill_dynamics::DynamicsError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LateralBike {
    /// Its parameters.
    pub params: LateralParams,
}

/// Parameter groups that appear in the equations, computed once per evaluation (a few
/// multiplications; cheaper than caching them in the struct and keeping `params` public).
struct Groups {
    /// `Ir'' = I_r + m_n h_n^2`.
    ir2: f64,
    /// `Ixx'' = Ixx + m_n L^2`.
    ixx2: f64,
    /// `Iyy`.
    iyy: f64,
    /// `Izz'' = Izz + m_n L^2`.
    izz2: f64,
    /// `m_n L h_n`.
    mlh: f64,
    /// `g (M H + m_n h_n)`.
    mhg: f64,
    /// `m_n g L`.
    mgl: f64,
}

impl Groups {
    #[inline(always)]
    fn of(p: &LateralParams) -> Self {
        let ml = p.pendulum_mass_kg * p.pendulum_length_m;
        let ml2 = ml * p.pendulum_length_m;
        Self {
            ir2: p.bike_roll_inertia_kg_m2
                + p.pendulum_mass_kg * p.pendulum_hinge_height_m * p.pendulum_hinge_height_m,
            ixx2: p.pendulum_inertia_xx_kg_m2 + ml2,
            iyy: p.pendulum_inertia_yy_kg_m2,
            izz2: p.pendulum_inertia_zz_kg_m2 + ml2,
            mlh: ml * p.pendulum_hinge_height_m,
            mhg: p.gravity_m_s2
                * (p.bike_mass_kg * p.bike_com_height_m
                    + p.pendulum_mass_kg * p.pendulum_hinge_height_m),
            mgl: ml * p.gravity_m_s2,
        }
    }
}

/// Everything one evaluation computes, shared by `f` and the Jacobians.
struct Eval {
    sin_roll: f64,
    cos_roll: f64,
    sin_n: f64,
    cos_n: f64,
    m11: f64,
    m12: f64,
    m22: f64,
    det: f64,
    roll_acc: f64,
    pendulum_acc: f64,
}

impl LateralBike {
    /// A model with these parameters.
    pub fn new(params: LateralParams) -> Self {
        Self { params }
    }

    /// The mass matrix `M(q)` of `KE = 1/2 q'^T M q'`, `q = [roll, pendulum_angle]`.
    pub fn mass_matrix(&self, x: &SVector<f64, 4>) -> Matrix2<f64> {
        let g = Groups::of(&self.params);
        let (s, c) = sin_cos(x[2]);
        let m11 = g.ixx2 * s * s + g.iyy * c * c + g.ir2;
        let m12 = -g.mlh * c;
        Matrix2::new(m11, m12, m12, g.izz2)
    }

    /// The generalized accelerations `[roll'', pendulum''] = M^-1 rhs`.
    pub fn accelerations(&self, x: &SVector<f64, 4>, torque_nm: f64) -> Vector2<f64> {
        let e = self.eval(&Groups::of(&self.params), x, torque_nm);
        Vector2::new(e.roll_acc, e.pendulum_acc)
    }

    #[inline(always)]
    fn eval(&self, g: &Groups, x: &SVector<f64, 4>, torque_nm: f64) -> Eval {
        let (sin_roll, cos_roll) = sin_cos(x[0]);
        let (sin_n, cos_n) = sin_cos(x[2]);
        let (roll_rate, n_rate) = (x[1], x[3]);
        let d = g.ixx2 - g.iyy;
        let sin_2n = 2.0 * sin_n * cos_n;
        let m11 = g.ixx2 * sin_n * sin_n + g.iyy * cos_n * cos_n + g.ir2;
        let m12 = -g.mlh * cos_n;
        let m22 = g.izz2;
        let rhs1 = -d * sin_2n * roll_rate * n_rate - g.mlh * sin_n * n_rate * n_rate
            + g.mhg * sin_roll
            - g.mgl * sin_n * cos_roll;
        let rhs2 = torque_nm + 0.5 * d * sin_2n * roll_rate * roll_rate - g.mgl * cos_n * sin_roll;
        let det = m11 * m22 - m12 * m12;
        let inv_det = 1.0 / det;
        Eval {
            sin_roll,
            cos_roll,
            sin_n,
            cos_n,
            m11,
            m12,
            m22,
            det,
            roll_acc: (m22 * rhs1 - m12 * rhs2) * inv_det,
            pendulum_acc: (m11 * rhs2 - m12 * rhs1) * inv_det,
        }
    }
}

impl Model<4, 1> for LateralBike {
    // Always inlined: a call would spill every vector register the integrators hold
    // live (dopri5 and rk4_step evaluate f six and four times per step).
    #[inline(always)]
    fn f(&self, x: &SVector<f64, 4>, u: &SVector<f64, 1>) -> SVector<f64, 4> {
        let e = self.eval(&Groups::of(&self.params), x, u[0]);
        SVector::<f64, 4>::new(x[1], e.roll_acc, x[3], e.pendulum_acc)
    }

    fn jacobians(
        &self,
        x: &SVector<f64, 4>,
        u: &SVector<f64, 1>,
    ) -> (SMatrix<f64, 4, 4>, SMatrix<f64, 4, 1>) {
        let g = Groups::of(&self.params);
        let e = self.eval(&g, x, u[0]);
        let (roll_rate, n_rate) = (x[1], x[3]);
        let (s, c) = (e.sin_n, e.cos_n);
        let d = g.ixx2 - g.iyy;
        let sin_2n = 2.0 * s * c;
        let cos_2n = c * c - s * s;
        // d rhs / d z for z = roll, roll_rate, n, n_rate.
        let dr1 = [
            g.mhg * e.cos_roll + g.mgl * s * e.sin_roll,
            -d * sin_2n * n_rate,
            -2.0 * d * cos_2n * roll_rate * n_rate
                - g.mlh * c * n_rate * n_rate
                - g.mgl * c * e.cos_roll,
            -d * sin_2n * roll_rate - 2.0 * g.mlh * s * n_rate,
        ];
        let dr2 = [
            -g.mgl * c * e.cos_roll,
            d * sin_2n * roll_rate,
            d * cos_2n * roll_rate * roll_rate + g.mgl * s * e.sin_roll,
            0.0,
        ];
        // Only n enters M: dM11/dn = (Ixx'' - Iyy) sin 2n, dM12/dn = m_n L h_n sin n.
        two_dof::jacobians(
            [e.m11, e.m12, e.m22],
            e.det,
            [e.roll_acc, e.pendulum_acc],
            dr1,
            dr2,
            [d * sin_2n, g.mlh * s],
        )
    }

    fn energy(&self, x: &SVector<f64, 4>) -> f64 {
        let g = Groups::of(&self.params);
        let (sin_roll, cos_roll) = sin_cos(x[0]);
        let (s, c) = sin_cos(x[2]);
        let m11 = g.ixx2 * s * s + g.iyy * c * c + g.ir2;
        let m12 = -g.mlh * c;
        let (roll_rate, n_rate) = (x[1], x[3]);
        let kinetic = 0.5
            * (m11 * roll_rate * roll_rate
                + 2.0 * m12 * roll_rate * n_rate
                + g.izz2 * n_rate * n_rate);
        let potential = g.mhg * cos_roll + g.mgl * s * sin_roll;
        kinetic + potential
    }

    fn state_names(&self) -> [&'static str; 4] {
        ["roll", "roll_rate", "pendulum_angle", "pendulum_rate"]
    }

    fn input_names(&self) -> [&'static str; 1] {
        ["motor_torque"]
    }
}
