//! The Whipple bicycle: the linear benchmark of Meijaard, Papadopoulos, Ruina and Schwab,
//! "Linearized dynamics equations for the balance and steer of a bicycle: a benchmark
//! and review", Proc. R. Soc. A 463 (2007).
//!
//! Four rigid bodies (rear wheel `R`, rear frame with its rider `B`, front frame with
//! the handlebar and fork `H`, front wheel `F`), knife-edge wheels rolling without
//! slip on level ground, linearized about upright straight running at forward speed
//! `v`. With `q = [roll, steer]` and `f = [roll torque, steer torque]`
//!
//! ```text
//! M q'' + v C1 q' + (g K0 + v^2 K2) q = f
//! ```
//!
//! where `M`, `C1`, `K0` and `K2` are constant matrices built from the 25 parameters
//! ([`WhippleParams`]) by the formulas of the paper's appendix A:
//!
//! ```text
//! m_T = m_R + m_B + m_H + m_F
//! x_T = (x_B m_B + x_H m_H + w m_F) / m_T,  z_T = (-r_R m_R + z_B m_B + z_H m_H - r_F m_F) / m_T
//! I_Txx = I_Rxx + I_Bxx + I_Hxx + I_Fxx + m_R r_R^2 + m_B z_B^2 + m_H z_H^2 + m_F r_F^2
//! I_Txz = I_Bxz + I_Hxz - m_B x_B z_B - m_H x_H z_H + m_F w r_F
//! I_Tzz = I_Rzz + I_Bzz + I_Hzz + I_Fzz + m_B x_B^2 + m_H x_H^2 + m_F w^2   (I_Rzz = I_Rxx, I_Fzz = I_Fxx)
//!
//! front assembly A = H + F:
//! m_A = m_H + m_F,  x_A = (x_H m_H + w m_F) / m_A,  z_A = (z_H m_H - r_F m_F) / m_A
//! I_Axx = I_Hxx + I_Fxx + m_H (z_H - z_A)^2 + m_F (r_F + z_A)^2
//! I_Axz = I_Hxz - m_H (x_H - x_A)(z_H - z_A) + m_F (w - x_A)(r_F + z_A)
//! I_Azz = I_Hzz + I_Fzz + m_H (x_H - x_A)^2 + m_F (w - x_A)^2
//! u_A = (x_A - w - c) cos(lambda) - z_A sin(lambda)
//! I_All = m_A u_A^2 + I_Axx sin^2(lambda) + 2 I_Axz sin(lambda) cos(lambda) + I_Azz cos^2(lambda)
//! I_Alx = -m_A u_A z_A + I_Axx sin(lambda) + I_Axz cos(lambda)
//! I_Alz =  m_A u_A x_A + I_Axz sin(lambda) + I_Azz cos(lambda)
//! mu = c cos(lambda) / w
//! S_R = I_Ryy / r_R,  S_F = I_Fyy / r_F,  S_T = S_R + S_F,  S_A = m_A u_A + mu m_T x_T
//!
//! M  = [[I_Txx, I_Alx + mu I_Txz], [same, I_All + 2 mu I_Alz + mu^2 I_Tzz]]
//! K0 = [[m_T z_T, -S_A], [-S_A, -S_A sin(lambda)]]
//! K2 = [[0, (S_T - m_T z_T) cos(lambda) / w], [0, (S_A + S_F sin(lambda)) cos(lambda) / w]]
//! C1 = [[0, mu S_T + S_F cos(lambda) + I_Txz cos(lambda) / w - mu m_T z_T],
//!       [-(mu S_T + S_F cos(lambda)), I_Alz cos(lambda) / w + mu (S_A + I_Tzz cos(lambda) / w)]]
//! ```
//!
//! The axes are the paper's: `x` forward, `z` down (so the centres of mass have negative
//! `z`), the origin at the rear wheel's contact point; roll is positive to the right and
//! steer positive to the right (about the steer axis, pointing down).
//!
//! The model is linear by construction: the benchmark *is* the linearization, so
//! [`WhippleBike`] is exact only for small roll and steer angles and rates.
//!
//! The tests hold the matrices, the eigenvalues at two speeds and the weave and capsize
//! speeds to the values the paper publishes.

use nalgebra::linalg::Schur;
use nalgebra::{Complex, Matrix2, Matrix4, SMatrix, SVector};

use crate::{DynamicsError, GRAVITY_M_S2, Model};

/// The 25 parameters of the benchmark bicycle (the paper's Table 1 without the forward
/// speed, which is a separate argument everywhere).
///
/// Names follow the paper's symbols in snake case: `i_bxz` is `I_Bxz`. Lengths in m,
/// masses in kg, inertias in kg m^2 about each body's centre of mass in the `x`
/// forward, `z` down axes (the wheels' about their centres, `I_xx = I_zz` by symmetry).
/// `I_Byy` and `I_Hyy` do not enter the linear equations; they are kept (and checked)
/// so that a parameter set is the paper's full table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WhippleParams {
    /// Wheelbase `w`, m.
    pub w: f64,
    /// Trail `c`, m (positive behind the front contact).
    pub c: f64,
    /// Steer axis tilt `lambda` from the vertical, rad (`pi/2` minus the head angle).
    pub lambda: f64,
    /// Gravity `g`, m/s^2.
    pub g: f64,
    /// Rear wheel radius `r_R`, m.
    pub r_r: f64,
    /// Rear wheel mass `m_R`, kg.
    pub m_r: f64,
    /// Rear wheel inertia about a diameter `I_Rxx` (= `I_Rzz`), kg m^2.
    pub i_rxx: f64,
    /// Rear wheel inertia about its axle `I_Ryy`, kg m^2.
    pub i_ryy: f64,
    /// Rear body (frame and rider) centre of mass, forward `x_B`, m.
    pub x_b: f64,
    /// Rear body centre of mass, down `z_B`, m (negative: above the ground).
    pub z_b: f64,
    /// Rear body mass `m_B`, kg.
    pub m_b: f64,
    /// Rear body inertia `I_Bxx`, kg m^2.
    pub i_bxx: f64,
    /// Rear body inertia `I_Byy`, kg m^2.
    pub i_byy: f64,
    /// Rear body inertia `I_Bzz`, kg m^2.
    pub i_bzz: f64,
    /// Rear body product of inertia `I_Bxz`, kg m^2.
    pub i_bxz: f64,
    /// Front frame (handlebar and fork) centre of mass, forward `x_H`, m.
    pub x_h: f64,
    /// Front frame centre of mass, down `z_H`, m.
    pub z_h: f64,
    /// Front frame mass `m_H`, kg.
    pub m_h: f64,
    /// Front frame inertia `I_Hxx`, kg m^2.
    pub i_hxx: f64,
    /// Front frame inertia `I_Hyy`, kg m^2.
    pub i_hyy: f64,
    /// Front frame inertia `I_Hzz`, kg m^2.
    pub i_hzz: f64,
    /// Front frame product of inertia `I_Hxz`, kg m^2.
    pub i_hxz: f64,
    /// Front wheel radius `r_F`, m.
    pub r_f: f64,
    /// Front wheel mass `m_F`, kg.
    pub m_f: f64,
    /// Front wheel inertia about a diameter `I_Fxx` (= `I_Fzz`), kg m^2.
    pub i_fxx: f64,
    /// Front wheel inertia about its axle `I_Fyy`, kg m^2.
    pub i_fyy: f64,
}

/// The constant matrices of `M q'' + v C1 q' + (g K0 + v^2 K2) q = f`, `q = [roll, steer]`,
/// with the gravity they were built for.
///
/// Row and column 0 are roll, 1 is steer (the paper's `phi` and `delta`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WhippleMatrices {
    /// Mass matrix `M` (symmetric, positive definite), kg m^2.
    pub m: Matrix2<f64>,
    /// Velocity-dependent damping-like matrix `C1` (multiplied by `v`), kg m.
    pub c1: Matrix2<f64>,
    /// Gravity stiffness `K0` (multiplied by `g`; symmetric), kg m.
    pub k0: Matrix2<f64>,
    /// Velocity-dependent stiffness `K2` (multiplied by `v^2`), kg.
    pub k2: Matrix2<f64>,
    /// Gravity `g`, m/s^2.
    pub g: f64,
}

impl WhippleParams {
    /// The benchmark bicycle of the paper's Table 1 (gravity 9.81 m/s^2).
    ///
    /// # Example
    /// ```
    /// # use standstill_dynamics::WhippleParams;
    /// let p = WhippleParams::benchmark();
    /// assert_eq!((p.w, p.m_b), (1.02, 85.0));
    /// assert!(p.validate().is_ok());
    /// ```
    pub fn benchmark() -> Self {
        Self {
            w: 1.02,
            c: 0.08,
            lambda: std::f64::consts::PI / 10.0,
            g: GRAVITY_M_S2,
            r_r: 0.3,
            m_r: 2.0,
            i_rxx: 0.0603,
            i_ryy: 0.12,
            x_b: 0.3,
            z_b: -0.9,
            m_b: 85.0,
            i_bxx: 9.2,
            i_byy: 11.0,
            i_bzz: 2.8,
            i_bxz: 2.4,
            x_h: 0.9,
            z_h: -0.7,
            m_h: 4.0,
            i_hxx: 0.05892,
            i_hyy: 0.06,
            i_hzz: 0.00708,
            i_hxz: -0.00756,
            r_f: 0.35,
            m_f: 3.0,
            i_fxx: 0.1405,
            i_fyy: 0.28,
        }
    }

    /// Checks every value: all finite; wheelbase, gravity, radii, masses and the
    /// principal inertias `> 0`; the steer axis tilt within `(-pi/2, pi/2)` (at `pi/2`
    /// the steer axis is horizontal and `cos(lambda)`, which scales every steer
    /// coupling, vanishes); and each body's `xz` inertia block positive definite
    /// (`I_xx I_zz > I_xz^2`, without which no rigid body has that inertia).
    ///
    /// # Errors
    /// [`DynamicsError::Preset`] with origin `WhippleParams`, naming the field (e.g.
    /// `m_b`) and the bound.
    ///
    /// # Example
    /// ```
    /// # use standstill_dynamics::WhippleParams;
    /// let mut p = WhippleParams::benchmark();
    /// p.m_b = -1.0;
    /// let err = p.validate().unwrap_err();
    /// assert_eq!(err.to_string(), "WhippleParams: field `m_b`: must be > 0, got -1");
    /// ```
    pub fn validate(&self) -> Result<(), DynamicsError> {
        for (name, value) in [
            ("c", self.c),
            ("x_b", self.x_b),
            ("z_b", self.z_b),
            ("i_bxz", self.i_bxz),
            ("x_h", self.x_h),
            ("z_h", self.z_h),
            ("i_hxz", self.i_hxz),
        ] {
            if !value.is_finite() {
                return Err(bad(name, format!("must be finite, got {value}")));
            }
        }
        for (name, value) in [
            ("w", self.w),
            ("g", self.g),
            ("r_r", self.r_r),
            ("m_r", self.m_r),
            ("i_rxx", self.i_rxx),
            ("i_ryy", self.i_ryy),
            ("m_b", self.m_b),
            ("i_bxx", self.i_bxx),
            ("i_byy", self.i_byy),
            ("i_bzz", self.i_bzz),
            ("m_h", self.m_h),
            ("i_hxx", self.i_hxx),
            ("i_hyy", self.i_hyy),
            ("i_hzz", self.i_hzz),
            ("r_f", self.r_f),
            ("m_f", self.m_f),
            ("i_fxx", self.i_fxx),
            ("i_fyy", self.i_fyy),
        ] {
            if !value.is_finite() {
                return Err(bad(name, format!("must be finite, got {value}")));
            }
            if value <= 0.0 {
                return Err(bad(name, format!("must be > 0, got {value}")));
            }
        }
        if !self.lambda.is_finite() {
            return Err(bad(
                "lambda",
                format!("must be finite, got {}", self.lambda),
            ));
        }
        if self.lambda.abs() >= std::f64::consts::FRAC_PI_2 {
            return Err(bad(
                "lambda",
                format!("must be within (-pi/2, pi/2) rad, got {}", self.lambda),
            ));
        }
        for (name, ixx, izz, ixz) in [
            ("i_bxz", self.i_bxx, self.i_bzz, self.i_bxz),
            ("i_hxz", self.i_hxx, self.i_hzz, self.i_hxz),
        ] {
            if ixz * ixz >= ixx * izz {
                return Err(bad(
                    name,
                    format!(
                        "the xz inertia block must be positive definite (I_xz^2 < I_xx I_zz = {}), got {ixz}",
                        ixx * izz
                    ),
                ));
            }
        }
        Ok(())
    }

    /// `M`, `C1`, `K0` and `K2` by the formulas of the paper's appendix (see the
    /// module docs), after [`WhippleParams::validate`].
    ///
    /// # Errors
    /// Those of [`WhippleParams::validate`].
    ///
    /// # Example
    /// ```
    /// # use standstill_dynamics::WhippleParams;
    /// let mats = WhippleParams::benchmark().matrices()?;
    /// assert!((mats.m[(0, 0)] - 80.81722).abs() < 1e-12);
    /// assert!((mats.k0[(0, 0)] - -80.95).abs() < 1e-12);
    /// # Ok::<(), standstill_dynamics::DynamicsError>(())
    /// ```
    pub fn matrices(&self) -> Result<WhippleMatrices, DynamicsError> {
        self.validate()?;
        let p = self;
        let (sin_l, cos_l) = p.lambda.sin_cos();

        // The whole bicycle: total mass, centre of mass, inertia about the rear contact
        // point. The wheels' centres are at x = 0 and x = w, z = -r.
        let m_t = p.m_r + p.m_b + p.m_h + p.m_f;
        let x_t = (p.x_b * p.m_b + p.x_h * p.m_h + p.w * p.m_f) / m_t;
        let z_t = (-p.r_r * p.m_r + p.z_b * p.m_b + p.z_h * p.m_h - p.r_f * p.m_f) / m_t;
        let i_txx = p.i_rxx
            + p.i_bxx
            + p.i_hxx
            + p.i_fxx
            + p.m_r * p.r_r * p.r_r
            + p.m_b * p.z_b * p.z_b
            + p.m_h * p.z_h * p.z_h
            + p.m_f * p.r_f * p.r_f;
        let i_txz =
            p.i_bxz + p.i_hxz - p.m_b * p.x_b * p.z_b - p.m_h * p.x_h * p.z_h + p.m_f * p.w * p.r_f;
        // Wheels are axisymmetric: the inertia about the vertical equals the one about
        // the forward diameter.
        let (i_rzz, i_fzz) = (p.i_rxx, p.i_fxx);
        let i_tzz = i_rzz
            + p.i_bzz
            + p.i_hzz
            + i_fzz
            + p.m_b * p.x_b * p.x_b
            + p.m_h * p.x_h * p.x_h
            + p.m_f * p.w * p.w;

        // The front assembly (front frame and wheel), which turns about the steer axis,
        // about its own centre of mass.
        let m_a = p.m_h + p.m_f;
        let x_a = (p.x_h * p.m_h + p.w * p.m_f) / m_a;
        let z_a = (p.z_h * p.m_h - p.r_f * p.m_f) / m_a;
        let i_axx = p.i_hxx
            + p.i_fxx
            + p.m_h * (p.z_h - z_a) * (p.z_h - z_a)
            + p.m_f * (p.r_f + z_a) * (p.r_f + z_a);
        let i_axz =
            p.i_hxz - p.m_h * (p.x_h - x_a) * (p.z_h - z_a) + p.m_f * (p.w - x_a) * (p.r_f + z_a);
        let i_azz = p.i_hzz
            + i_fzz
            + p.m_h * (p.x_h - x_a) * (p.x_h - x_a)
            + p.m_f * (p.w - x_a) * (p.w - x_a);
        // Perpendicular distance of the front assembly's centre of mass in front of the
        // steer axis, and its inertias about the steer axis and the cross terms with the
        // roll (x) and yaw (z) axes through the rear contact.
        let u_a = (x_a - p.w - p.c) * cos_l - z_a * sin_l;
        let i_all = m_a * u_a * u_a
            + i_axx * sin_l * sin_l
            + 2.0 * i_axz * sin_l * cos_l
            + i_azz * cos_l * cos_l;
        let i_alx = -m_a * u_a * z_a + i_axx * sin_l + i_axz * cos_l;
        let i_alz = m_a * u_a * x_a + i_axz * sin_l + i_azz * cos_l;

        // The rear frame's yaw per unit steer through the trail (its yaw rate is
        // (v delta + c delta') cos(lambda) / w).
        let mu = p.c * cos_l / p.w;
        // The wheels' spin angular momenta per unit forward speed, and the static
        // moment of the steer (the mass times the offset that gravity acts on).
        let s_r = p.i_ryy / p.r_r;
        let s_f = p.i_fyy / p.r_f;
        let s_t = s_r + s_f;
        let s_a = m_a * u_a + mu * m_t * x_t;

        let m_pd = i_alx + mu * i_txz;
        let m = Matrix2::new(
            i_txx,
            m_pd,
            m_pd,
            i_all + 2.0 * mu * i_alz + mu * mu * i_tzz,
        );
        let k0 = Matrix2::new(m_t * z_t, -s_a, -s_a, -s_a * sin_l);
        let k2 = Matrix2::new(
            0.0,
            (s_t - m_t * z_t) * cos_l / p.w,
            0.0,
            (s_a + s_f * sin_l) * cos_l / p.w,
        );
        let c1 = Matrix2::new(
            0.0,
            mu * s_t + s_f * cos_l + i_txz * cos_l / p.w - mu * m_t * z_t,
            -(mu * s_t + s_f * cos_l),
            i_alz * cos_l / p.w + mu * (s_a + i_tzz * cos_l / p.w),
        );
        Ok(WhippleMatrices {
            m,
            c1,
            k0,
            k2,
            g: p.g,
        })
    }
}

fn bad(field: &str, reason: String) -> DynamicsError {
    DynamicsError::Preset {
        origin: "WhippleParams".to_owned(),
        field: field.to_owned(),
        reason,
    }
}

/// Largest number of Schur iterations for the 4x4 eigenvalue problem; it converges in
/// a handful, the bound only turns a pathological matrix into an error, not a hang.
const SCHUR_MAX_ITERATIONS: usize = 10_000;

/// Bisection stops when the bracket is this narrow, m/s (the eigenvalues are accurate
/// to about 1e-14 relative, so a narrower bracket would only chase rounding).
const SPEED_TOLERANCE: f64 = 1e-12;

impl WhippleMatrices {
    /// The first-order form `x' = A(v) x + B u` at forward speed `v`, state
    /// `[roll, steer, roll_rate, steer_rate]`, input the steer torque (no roll torque):
    ///
    /// ```text
    /// A(v) = [[0, I], [-M^-1 (g K0 + v^2 K2), -v M^-1 C1]],   B = [0; 0; M^-1 [0; 1]]
    /// ```
    ///
    /// # Errors
    /// [`DynamicsError::NonFinite`] if `v` or a matrix is not finite,
    /// [`DynamicsError::InvalidArgument`] if `M` is not positive definite (never for
    /// matrices from [`WhippleParams::matrices`] of a valid parameter set).
    ///
    /// # Example
    /// ```
    /// # use standstill_dynamics::WhippleParams;
    /// let (a, b) = WhippleParams::benchmark().matrices()?.state_space(5.0)?;
    /// assert_eq!((a[(0, 2)], a[(1, 3)]), (1.0, 1.0));
    /// assert!(b[3] > 0.0); // a steer torque accelerates the steer
    /// # Ok::<(), standstill_dynamics::DynamicsError>(())
    /// ```
    pub fn state_space(&self, v: f64) -> Result<(Matrix4<f64>, SMatrix<f64, 4, 1>), DynamicsError> {
        if !v.is_finite() {
            return Err(DynamicsError::NonFinite { what: "v" });
        }
        let finite = self.m.iter().all(|x| x.is_finite())
            && self.c1.iter().all(|x| x.is_finite())
            && self.k0.iter().all(|x| x.is_finite())
            && self.k2.iter().all(|x| x.is_finite())
            && self.g.is_finite();
        if !finite {
            return Err(DynamicsError::NonFinite {
                what: "WhippleMatrices",
            });
        }
        let m_inv = self.mass_inverse()?;
        let stiffness = -(m_inv * (self.k0 * self.g + self.k2 * (v * v)));
        let damping = -(m_inv * self.c1 * v);
        let mut a = Matrix4::zeros();
        a[(0, 2)] = 1.0;
        a[(1, 3)] = 1.0;
        a.fixed_view_mut::<2, 2>(2, 0).copy_from(&stiffness);
        a.fixed_view_mut::<2, 2>(2, 2).copy_from(&damping);
        let mut b = SMatrix::<f64, 4, 1>::zeros();
        b[2] = m_inv[(0, 1)];
        b[3] = m_inv[(1, 1)];
        Ok((a, b))
    }

    /// `M^-1` in closed form, after checking that `M` is positive definite.
    fn mass_inverse(&self) -> Result<Matrix2<f64>, DynamicsError> {
        let m = &self.m;
        let det = m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)];
        if !(m[(0, 0)] > 0.0 && det > 0.0) {
            return Err(DynamicsError::InvalidArgument {
                what: "WhippleMatrices::m",
                reason: format!("the mass matrix must be positive definite, got {m}"),
            });
        }
        Ok(Matrix2::new(m[(1, 1)], -m[(0, 1)], -m[(1, 0)], m[(0, 0)]) / det)
    }

    /// The four eigenvalues of `A(v)`, sorted by decreasing real part (a complex pair
    /// with the positive imaginary part first). Real eigenvalues have an imaginary part
    /// of exactly zero.
    ///
    /// # Errors
    /// Those of [`WhippleMatrices::state_space`], and
    /// [`DynamicsError::InvalidArgument`] if the eigenvalue iteration does not converge.
    ///
    /// # Example
    /// ```
    /// # use standstill_dynamics::WhippleParams;
    /// let mats = WhippleParams::benchmark().matrices()?;
    /// // Self-stable at 5 m/s: every eigenvalue in the left half plane.
    /// assert!(mats.eigenvalues(5.0)?.iter().all(|l| l.re < 0.0));
    /// // Unstable at rest.
    /// assert!(mats.eigenvalues(0.0)?[0].re > 0.0);
    /// # Ok::<(), standstill_dynamics::DynamicsError>(())
    /// ```
    pub fn eigenvalues(&self, v: f64) -> Result<[Complex<f64>; 4], DynamicsError> {
        let (a, _) = self.state_space(v)?;
        let schur = Schur::try_new(a, f64::EPSILON, SCHUR_MAX_ITERATIONS).ok_or_else(|| {
            DynamicsError::InvalidArgument {
                what: "v",
                reason: format!("the eigenvalues of A(v) did not converge at v = {v}"),
            }
        })?;
        let ev = schur.complex_eigenvalues();
        let mut out = [ev[0], ev[1], ev[2], ev[3]];
        out.sort_by(|x, y| y.re.total_cmp(&x.re).then(y.im.total_cmp(&x.im)));
        Ok(out)
    }

    /// [`WhippleMatrices::eigenvalues`] at each of `speeds` (the root locus versus
    /// speed of the paper's Fig. 3).
    ///
    /// # Errors
    /// The first error of [`WhippleMatrices::eigenvalues`].
    pub fn eigenvalues_vs_speed(
        &self,
        speeds: &[f64],
    ) -> Result<Vec<[Complex<f64>; 4]>, DynamicsError> {
        speeds.iter().map(|&v| self.eigenvalues(v)).collect()
    }

    /// Real part of the weave mode at `v`: of the complex eigenvalue pair with the
    /// largest real part, `None` where all four eigenvalues are real (below the speed
    /// at which the weave's two real eigenvalues merge, about 0.68 m/s for the
    /// benchmark).
    ///
    /// # Errors
    /// Those of [`WhippleMatrices::eigenvalues`].
    pub fn weave_real_part(&self, v: f64) -> Result<Option<f64>, DynamicsError> {
        Ok(self
            .eigenvalues(v)?
            .iter()
            .find(|l| l.im != 0.0)
            .map(|l| l.re))
    }

    /// The capsize eigenvalue at `v`: the largest real eigenvalue, `None` if none is
    /// real. (Above the weave's merging speed the real eigenvalues are the capsize mode
    /// near zero and the castering mode far in the left half plane, so the largest is
    /// the capsize one.)
    ///
    /// # Errors
    /// Those of [`WhippleMatrices::eigenvalues`].
    pub fn capsize_eigenvalue(&self, v: f64) -> Result<Option<f64>, DynamicsError> {
        Ok(self
            .eigenvalues(v)?
            .iter()
            .find(|l| l.im == 0.0)
            .map(|l| l.re))
    }

    /// The weave speed in `[lo, hi]`: where the real part of the weave's eigenvalue
    /// pair ([`WhippleMatrices::weave_real_part`]) crosses zero, by bisection to
    /// 1e-12 m/s. Below it the weave oscillation grows; for the benchmark it is
    /// 4.292 m/s (bracket e.g. `[3.0, 5.0]`).
    ///
    /// # Errors
    /// [`DynamicsError::InvalidArgument`] if the bracket is not finite and increasing,
    /// if there is no complex pair at one of the speeds evaluated, or if the real part
    /// does not change sign over the bracket; those of [`WhippleMatrices::eigenvalues`].
    ///
    /// # Example
    /// ```
    /// # use standstill_dynamics::WhippleParams;
    /// let mats = WhippleParams::benchmark().matrices()?;
    /// let v_w = mats.weave_speed(3.0, 5.0)?;
    /// assert!((v_w - 4.29238253634111).abs() < 1e-6);
    /// # Ok::<(), standstill_dynamics::DynamicsError>(())
    /// ```
    pub fn weave_speed(&self, lo: f64, hi: f64) -> Result<f64, DynamicsError> {
        bisect(lo, hi, "weave real part", |v| {
            self.weave_real_part(v)?
                .ok_or_else(|| DynamicsError::InvalidArgument {
                    what: "bracket",
                    reason: format!("no oscillatory (weave) eigenvalue pair at v = {v} m/s"),
                })
        })
    }

    /// The capsize speed in `[lo, hi]`: where the capsize eigenvalue
    /// ([`WhippleMatrices::capsize_eigenvalue`]) crosses zero, by bisection to
    /// 1e-12 m/s. Above it the capsize mode slowly diverges; for the benchmark it is
    /// 6.024 m/s (bracket e.g. `[5.0, 8.0]`).
    ///
    /// # Errors
    /// As [`WhippleMatrices::weave_speed`], with a real eigenvalue in place of the
    /// complex pair.
    ///
    /// # Example
    /// ```
    /// # use standstill_dynamics::WhippleParams;
    /// let mats = WhippleParams::benchmark().matrices()?;
    /// let v_c = mats.capsize_speed(5.0, 8.0)?;
    /// assert!((v_c - 6.02426201538837).abs() < 1e-6);
    /// # Ok::<(), standstill_dynamics::DynamicsError>(())
    /// ```
    pub fn capsize_speed(&self, lo: f64, hi: f64) -> Result<f64, DynamicsError> {
        bisect(lo, hi, "capsize eigenvalue", |v| {
            self.capsize_eigenvalue(v)?
                .ok_or_else(|| DynamicsError::InvalidArgument {
                    what: "bracket",
                    reason: format!("no real eigenvalue at v = {v} m/s"),
                })
        })
    }
}

/// A zero of `h` in `[lo, hi]` by bisection, `h(lo)` and `h(hi)` of opposite signs (or
/// one of them zero). Bisection rather than a faster method: `h` is an eigenvalue's real
/// part, continuous but with kinks where eigenvalues collide, and 40 iterations of a
/// 4x4 eigenvalue problem cost nothing.
fn bisect(
    mut lo: f64,
    mut hi: f64,
    what: &str,
    h: impl Fn(f64) -> Result<f64, DynamicsError>,
) -> Result<f64, DynamicsError> {
    if !(lo.is_finite() && hi.is_finite() && lo < hi) {
        return Err(DynamicsError::InvalidArgument {
            what: "bracket",
            reason: format!("must be finite with lo < hi, got [{lo}, {hi}]"),
        });
    }
    let mut h_lo = h(lo)?;
    let h_hi = h(hi)?;
    if h_lo == 0.0 {
        return Ok(lo);
    }
    if h_hi == 0.0 {
        return Ok(hi);
    }
    if h_lo.signum() == h_hi.signum() {
        return Err(DynamicsError::InvalidArgument {
            what: "bracket",
            reason: format!(
                "the {what} has the same sign at both ends: {h_lo} at {lo} m/s, {h_hi} at {hi} m/s"
            ),
        });
    }
    // The loop ends on the bracket's width, or when the midpoint no longer splits it;
    // the bound on iterations is only a guard.
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if hi - lo <= SPEED_TOLERANCE || mid <= lo || mid >= hi {
            break;
        }
        let h_mid = h(mid)?;
        if h_mid == 0.0 {
            return Ok(mid);
        }
        if h_mid.signum() == h_lo.signum() {
            lo = mid;
            h_lo = h_mid;
        } else {
            hi = mid;
        }
    }
    Ok(0.5 * (lo + hi))
}

/// The Whipple bicycle at a constant forward speed as a [`Model`]: 4 states, 1 input.
///
/// State `[roll, steer, roll_rate, steer_rate]` (rad, rad/s; note the order differs
/// from the pendulum bicycles' [`crate::state`] layout: angles first, then rates, as in
/// the paper), input the steer torque, N m; the roll torque is zero. The model is
/// **linear**: `f(x, u) = A(v) x + B u` exactly, the benchmark being itself the
/// linearization about upright straight running, so it is valid only for small angles
/// and rates. The forward speed `v` is fixed at construction (the linear equations hold
/// it constant).
///
/// # Example
/// ```
/// # use standstill_dynamics::{rk4_step, Model, WhippleBike, WhippleParams};
/// # use standstill_dynamics::nalgebra::{Vector1, Vector4};
/// let bike = WhippleBike::new(WhippleParams::benchmark(), 5.0)?;
/// // Self-stable at 5 m/s: a lean disturbance dies out without any steer torque.
/// let mut x = Vector4::new(0.0, 0.0, 0.5, 0.0);
/// for _ in 0..10_000 {
///     x = rk4_step(&bike, &x, &Vector1::new(0.0), 1e-3);
/// }
/// assert!(x.norm() < 1e-2);
/// # Ok::<(), standstill_dynamics::DynamicsError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WhippleBike {
    params: WhippleParams,
    speed: f64,
    matrices: WhippleMatrices,
    // A(v) and B cached: they are constant, and f is then one 4x4 product.
    a: Matrix4<f64>,
    b: SMatrix<f64, 4, 1>,
}

impl WhippleBike {
    /// Index of the roll angle in the state, rad.
    pub const ROLL: usize = 0;
    /// Index of the steer angle in the state, rad.
    pub const STEER: usize = 1;
    /// Index of the roll rate in the state, rad/s.
    pub const ROLL_RATE: usize = 2;
    /// Index of the steer rate in the state, rad/s.
    pub const STEER_RATE: usize = 3;

    /// The bicycle with these parameters at forward speed `v`, m/s.
    ///
    /// # Errors
    /// Those of [`WhippleParams::validate`]; [`DynamicsError::NonFinite`] if `v` is not
    /// finite.
    pub fn new(params: WhippleParams, v: f64) -> Result<Self, DynamicsError> {
        let matrices = params.matrices()?;
        let (a, b) = matrices.state_space(v)?;
        Ok(Self {
            params,
            speed: v,
            matrices,
            a,
            b,
        })
    }

    /// The benchmark bicycle ([`WhippleParams::benchmark`]) at forward speed `v`, m/s.
    ///
    /// # Errors
    /// [`DynamicsError::NonFinite`] if `v` is not finite.
    pub fn benchmark(v: f64) -> Result<Self, DynamicsError> {
        Self::new(WhippleParams::benchmark(), v)
    }

    /// Its parameters.
    pub fn params(&self) -> &WhippleParams {
        &self.params
    }

    /// Its forward speed, m/s.
    pub fn speed(&self) -> f64 {
        self.speed
    }

    /// Its `M`, `C1`, `K0`, `K2`.
    pub fn matrices(&self) -> &WhippleMatrices {
        &self.matrices
    }

    /// `A(v)` of `x' = A x + B u`.
    pub fn state_matrix(&self) -> &Matrix4<f64> {
        &self.a
    }

    /// `B` of `x' = A x + B u` (the steer torque's column).
    pub fn input_matrix(&self) -> &SMatrix<f64, 4, 1> {
        &self.b
    }
}

impl Model<4, 1> for WhippleBike {
    #[inline]
    fn f(&self, x: &SVector<f64, 4>, u: &SVector<f64, 1>) -> SVector<f64, 4> {
        self.a * x + self.b * u
    }

    fn jacobians(
        &self,
        _x: &SVector<f64, 4>,
        _u: &SVector<f64, 1>,
    ) -> (SMatrix<f64, 4, 4>, SMatrix<f64, 4, 1>) {
        (self.a, self.b)
    }

    /// `1/2 q'^T M q' + 1/2 g q^T K0 q`: the energy of the lean and steer motion to
    /// second order, relative to upright (gravity's part is negative for a lean: the
    /// bicycle falls). The linear equations conserve it only at `v = 0`: at speed the
    /// `C1` and `K2` terms, which stand for the rolling constraints turning the forward
    /// motion, exchange energy with the forward motion that the linear model holds
    /// constant.
    fn energy(&self, x: &SVector<f64, 4>) -> f64 {
        let q = x.fixed_rows::<2>(0).into_owned();
        let qd = x.fixed_rows::<2>(2).into_owned();
        let m = &self.matrices;
        0.5 * qd.dot(&(m.m * qd)) + 0.5 * m.g * q.dot(&(m.k0 * q))
    }

    fn state_names(&self) -> [&'static str; 4] {
        ["roll", "steer", "roll_rate", "steer_rate"]
    }

    fn input_names(&self) -> [&'static str; 1] {
        ["steer_torque"]
    }
}
