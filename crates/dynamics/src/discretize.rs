//! Zero-order-hold discretization by the matrix exponential.
//!
//! [`expm`] is the scaling-and-squaring method with Pade approximants of degree 3, 5, 7, 9
//! or 13, the degree and the number of squarings chosen from the 1-norm as in Higham,
//! "The scaling and squaring method for the matrix exponential revisited" (SIAM J.
//! Matrix Anal. Appl. 26(4), 2005): the smallest degree whose backward-error bound
//! `theta_m` covers `||A||_1`, else degree 13 after scaling `A` by `2^-s` so that
//! `||A / 2^s||_1 <= theta_13`. The bounds guarantee a backward error below the unit
//! roundoff of double precision.
//!
//! [`c2d`] exponentiates the augmented matrix `[[A, B], [0, 0]] dt`, whose exponential is
//! `[[Ad, Bd], [0, I]]` with `Ad = exp(A dt)` and `Bd = int_0^dt exp(A s) ds B`: the
//! exact zero-order-hold map, also when `A` is singular.

use nalgebra::allocator::Allocator;
use nalgebra::{DMatrix, DefaultAllocator, Dim, DimMin, OMatrix, SMatrix, SVector};

use crate::{DynamicsError, Model};

/// `theta_m` of Higham (2005), table 2.3: the largest `||A||_1` for which the degree-`m`
/// Pade approximant has a backward error below `2^-53`.
const THETA_3: f64 = 1.495_585_217_958_292e-2;
const THETA_5: f64 = 2.539_398_330_063_23e-1;
const THETA_7: f64 = 9.504_178_996_162_932e-1;
const THETA_9: f64 = 2.097_847_961_257_068;
const THETA_13: f64 = 5.371_920_351_148_152;

/// Coefficients of the numerator of the diagonal Pade approximants, lowest power first
/// (the denominator has the same coefficients with alternating signs).
const PADE_3: [f64; 4] = [120.0, 60.0, 12.0, 1.0];
const PADE_5: [f64; 6] = [30240.0, 15120.0, 3360.0, 420.0, 30.0, 1.0];
const PADE_7: [f64; 8] = [
    17_297_280.0,
    8_648_640.0,
    1_995_840.0,
    277_200.0,
    25_200.0,
    1_512.0,
    56.0,
    1.0,
];
const PADE_9: [f64; 10] = [
    17_643_225_600.0,
    8_821_612_800.0,
    2_075_673_600.0,
    302_702_400.0,
    30_270_240.0,
    2_162_160.0,
    110_880.0,
    3_960.0,
    90.0,
    1.0,
];
const PADE_13: [f64; 14] = [
    64_764_752_532_480_000.0,
    32_382_376_266_240_000.0,
    7_771_770_303_897_600.0,
    1_187_353_796_428_800.0,
    129_060_195_264_000.0,
    10_559_470_521_600.0,
    670_442_572_800.0,
    33_522_128_640.0,
    1_323_241_920.0,
    40_840_800.0,
    960_960.0,
    16_380.0,
    182.0,
    1.0,
];

/// The matrix exponential `exp(A)` (Pade approximant with scaling and squaring).
///
/// # Example
/// ```
/// use standstill_dynamics::{expm, nalgebra::DMatrix};
/// // A nilpotent matrix: exp(N) = I + N.
/// let n = DMatrix::from_row_slice(2, 2, &[0.0, 3.0, 0.0, 0.0]);
/// let e = expm(&n)?;
/// assert!((e[(0, 1)] - 3.0).abs() < 1e-14 && (e[(0, 0)] - 1.0).abs() < 1e-14);
/// # Ok::<(), standstill_dynamics::DynamicsError>(())
/// ```
///
/// # Errors
/// [`DynamicsError::Shape`] for a non-square or empty `A`, [`DynamicsError::NonFinite`]
/// for a NaN or infinite entry, [`DynamicsError::InvalidArgument`] when the exponential
/// overflows the range of `f64`.
pub fn expm(a: &DMatrix<f64>) -> Result<DMatrix<f64>, DynamicsError> {
    if !a.is_square() || a.nrows() == 0 {
        return Err(DynamicsError::Shape {
            what: format!(
                "expm needs a non-empty square matrix, got {}x{}",
                a.nrows(),
                a.ncols()
            ),
        });
    }
    if a.iter().any(|x| !x.is_finite()) {
        return Err(DynamicsError::NonFinite { what: "a" });
    }
    let result = expm_unchecked(a);
    if result.iter().any(|x| !x.is_finite()) {
        return Err(DynamicsError::InvalidArgument {
            what: "a",
            reason: format!("exp(A) overflows f64 (||A||_1 = {:e})", norm_1_of(a)),
        });
    }
    Ok(result)
}

/// `exp(A)` for a square, finite `A`; may return non-finite entries on overflow.
///
/// Sizes up to 8 (so [`c2d`] of up to 8 states and inputs together) run on stack matrices of that size (the same
/// arithmetic, unrolled and without allocation: several times faster at the sizes the
/// models have, 4 to 6); larger ones on heap matrices.
fn expm_unchecked(a: &DMatrix<f64>) -> DMatrix<f64> {
    macro_rules! on_the_stack {
        ($($size:literal)*) => {
            match a.nrows() {
                $($size => {
                    let fixed = SMatrix::<f64, $size, $size>::from_column_slice(a.as_slice());
                    let e = pade_exponential(&fixed);
                    return DMatrix::from_column_slice($size, $size, e.as_slice());
                })*
                _ => {}
            }
        };
    }
    on_the_stack!(1 2 3 4 5 6 7 8);
    pade_exponential(a)
}

/// The 1-norm (largest absolute column sum), of any dimension type.
fn norm_1_of<D: Dim>(a: &OMatrix<f64, D, D>) -> f64
where
    DefaultAllocator: Allocator<D, D>,
{
    a.column_iter()
        .map(|c| c.iter().map(|x| x.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// Scaling and squaring with the Pade degree chosen from the 1-norm, for a matrix of any
/// dimension type (`Const<N>` or `Dyn`).
fn pade_exponential<D>(a: &OMatrix<f64, D, D>) -> OMatrix<f64, D, D>
where
    D: DimMin<D, Output = D>,
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    let (rows, cols) = a.shape_generic();
    let identity = OMatrix::<f64, D, D>::identity_generic(rows, cols);
    let norm = norm_1_of(a);
    if norm == 0.0 {
        return identity;
    }
    let a2 = a * a;
    // Low degrees: U = A * sum_k b_{2k+1} A^{2k}, V = sum_k b_{2k} A^{2k}.
    let low_degree = |coeffs: &[f64], powers: &[&OMatrix<f64, D, D>]| {
        let mut u_inner = &identity * coeffs[1];
        let mut v = &identity * coeffs[0];
        for (k, p) in powers.iter().enumerate() {
            u_inner += *p * coeffs[2 * k + 3];
            v += *p * coeffs[2 * k + 2];
        }
        (a * u_inner, v)
    };
    let (u, v, squarings) = if norm <= THETA_3 {
        let (u, v) = low_degree(&PADE_3, &[&a2]);
        (u, v, 0)
    } else if norm <= THETA_5 {
        let a4 = &a2 * &a2;
        let (u, v) = low_degree(&PADE_5, &[&a2, &a4]);
        (u, v, 0)
    } else if norm <= THETA_7 {
        let a4 = &a2 * &a2;
        let a6 = &a4 * &a2;
        let (u, v) = low_degree(&PADE_7, &[&a2, &a4, &a6]);
        (u, v, 0)
    } else if norm <= THETA_9 {
        let a4 = &a2 * &a2;
        let a6 = &a4 * &a2;
        let a8 = &a6 * &a2;
        let (u, v) = low_degree(&PADE_9, &[&a2, &a4, &a6, &a8]);
        (u, v, 0)
    } else {
        // Scale so that ||A / 2^s||_1 <= theta_13; s is bounded (~1030) because the norm
        // of a finite matrix is at most ~1.8e308 * n.
        let s = (norm / THETA_13).log2().ceil().max(0.0) as i32;
        let scale = 2f64.powi(-s);
        let a1 = a * scale;
        let a2 = &a2 * (scale * scale);
        let a4 = &a2 * &a2;
        let a6 = &a4 * &a2;
        let b = &PADE_13;
        let u_high = &a6 * (&a6 * b[13] + &a4 * b[11] + &a2 * b[9]);
        let u = &a1 * (u_high + &a6 * b[7] + &a4 * b[5] + &a2 * b[3] + &identity * b[1]);
        let v_high = &a6 * (&a6 * b[12] + &a4 * b[10] + &a2 * b[8]);
        let v = v_high + &a6 * b[6] + &a4 * b[4] + &a2 * b[2] + &identity * b[0];
        (u, v, s)
    };
    // r = (V - U)^-1 (V + U). V - U is the Pade denominator, well conditioned for
    // ||A||_1 <= theta_13 (Higham 2005, sec. 2).
    let denominator = &v - &u;
    let numerator = v + u;
    let mut r = match denominator.lu().solve(&numerator) {
        Some(r) => r,
        None => return OMatrix::<f64, D, D>::from_element_generic(rows, cols, f64::NAN),
    };
    for _ in 0..squarings {
        r = &r * &r;
        if r.iter().any(|x| !x.is_finite()) {
            break;
        }
    }
    r
}

/// Zero-order-hold discretization `(Ad, Bd)` of `x' = A x + B u` with period `dt`, from
/// the exponential of the augmented matrix `[[A, B], [0, 0]] dt`.
///
/// # Example
/// ```
/// use standstill_dynamics::{c2d, nalgebra::DMatrix};
/// // The double integrator: Ad = [[1, dt], [0, 1]], Bd = [dt^2 / 2, dt].
/// let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
/// let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
/// let (ad, bd) = c2d(&a, &b, 0.1)?;
/// assert!((ad[(0, 1)] - 0.1).abs() < 1e-15);
/// assert!((bd[(0, 0)] - 0.005).abs() < 1e-15);
/// # Ok::<(), standstill_dynamics::DynamicsError>(())
/// ```
///
/// # Errors
/// [`DynamicsError::Shape`] for a non-square or empty `A` or a `B` whose row count is not
/// that of `A`; [`DynamicsError::NonFinite`] for NaN or infinite entries;
/// [`DynamicsError::InvalidArgument`] for a `dt` that is not positive and finite, or when
/// `exp(A dt)` overflows.
pub fn c2d(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    dt: f64,
) -> Result<(DMatrix<f64>, DMatrix<f64>), DynamicsError> {
    let n = a.nrows();
    if !a.is_square() || n == 0 {
        return Err(DynamicsError::Shape {
            what: format!(
                "c2d needs a non-empty square A, got {}x{}",
                a.nrows(),
                a.ncols()
            ),
        });
    }
    if b.nrows() != n {
        return Err(DynamicsError::Shape {
            what: format!(
                "B must have as many rows as A ({n}), got {}x{}",
                b.nrows(),
                b.ncols()
            ),
        });
    }
    if !(dt.is_finite() && dt > 0.0) {
        return Err(DynamicsError::InvalidArgument {
            what: "dt",
            reason: format!("the sample period must be positive and finite, got {dt}"),
        });
    }
    if a.iter().any(|x| !x.is_finite()) {
        return Err(DynamicsError::NonFinite { what: "a" });
    }
    if b.iter().any(|x| !x.is_finite()) {
        return Err(DynamicsError::NonFinite { what: "b" });
    }
    let m = b.ncols();
    let mut augmented = DMatrix::<f64>::zeros(n + m, n + m);
    augmented.view_mut((0, 0), (n, n)).copy_from(&(a * dt));
    augmented.view_mut((0, n), (n, m)).copy_from(&(b * dt));
    if augmented.iter().any(|x| !x.is_finite()) {
        return Err(DynamicsError::InvalidArgument {
            what: "dt",
            reason: format!("A dt or B dt overflows f64 (dt = {dt:e})"),
        });
    }
    let e = expm(&augmented).map_err(|err| match err {
        DynamicsError::InvalidArgument { reason, .. } => DynamicsError::InvalidArgument {
            what: "a",
            reason: format!("exp(A dt) overflows: {reason}"),
        },
        other => other,
    })?;
    let ad = e.view((0, 0), (n, n)).into_owned();
    let bd = e.view((0, n), (n, m)).into_owned();
    Ok((ad, bd))
}

/// [`c2d`] for fixed-size matrices: the sizes are checked by the compiler, the result
/// has the same types as the model's Jacobians.
///
/// # Errors
/// As [`c2d`], except that shapes cannot be wrong.
pub fn c2d_fixed<const NX: usize, const NU: usize>(
    a: &SMatrix<f64, NX, NX>,
    b: &SMatrix<f64, NX, NU>,
    dt: f64,
) -> Result<(SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>), DynamicsError> {
    let (ad, bd) = c2d(
        &DMatrix::from_column_slice(NX, NX, a.as_slice()),
        &DMatrix::from_column_slice(NX, NU, b.as_slice()),
        dt,
    )?;
    Ok((
        SMatrix::<f64, NX, NX>::from_column_slice(ad.as_slice()),
        SMatrix::<f64, NX, NU>::from_column_slice(bd.as_slice()),
    ))
}

/// The discrete plant a digital controller is designed on: `model` linearized at
/// `(x0, u0)` ([`linearize`](crate::linearize)) and discretized by zero-order hold at
/// period `dt` ([`c2d`]). This is the one path from a model to `(Ad, Bd)`; every gain
/// synthesis of the workspace goes through it.
///
/// # Example
/// ```
/// # use standstill_dynamics::{builtin_preset, discrete_linearization, BikeParams, LateralBike, WithMotor};
/// # use standstill_dynamics::nalgebra::{Vector1, Vector5};
/// let preset = builtin_preset("small-bike-lateral")?;
/// let BikeParams::Lateral(p) = preset.bike else { unreachable!() };
/// let model = WithMotor::new(LateralBike::new(p), preset.motor);
/// let (ad, bd) = discrete_linearization(&model, &Vector5::zeros(), &Vector1::zeros(), 0.01)?;
/// // Upright is unstable: an eigenvalue outside the unit circle.
/// assert!(ad.complex_eigenvalues().iter().any(|z| z.norm() > 1.0));
/// assert!(bd[4] > 0.0); // the voltage drives the torque
/// # Ok::<(), standstill_dynamics::DynamicsError>(())
/// ```
///
/// # Errors
/// As [`c2d`].
pub fn discrete_linearization<M, const NX: usize, const NU: usize>(
    model: &M,
    x0: &SVector<f64, NX>,
    u0: &SVector<f64, NU>,
    dt: f64,
) -> Result<(SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>), DynamicsError>
where
    M: Model<NX, NU> + ?Sized,
{
    let (a, b) = crate::linearize(model, x0, u0);
    c2d_fixed(&a, &b, dt)
}
