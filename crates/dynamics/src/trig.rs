//! One `sin_cos` of an angle, inline: the sine and cosine the models need at every
//! evaluation of `f`, from one argument reduction and two short polynomials.
//!
//! `f64::sin_cos` is a call into the C library (glibc's `sincos`). A call on x86-64
//! clobbers every vector register, so each one spills and reloads what `f` holds live,
//! and the two angles of a bicycle are reduced one after the other. Inline, both angles
//! are computed side by side with the rest of `f`: in a chain of evaluations such as an
//! RK4 step this is about a fifth faster per pair of angles. The accuracy is that of the
//! C library's: the polynomials are the minimax kernels of fdlibm (Sun's freely
//! distributable libm, also musl's `__sin`/`__cos`), within 1 ulp on `[-pi/4, pi/4]`.
// The constants are written with the digits fdlibm publishes, so that they can be
// checked against it; each still rounds to the double it names.
#![allow(clippy::excessive_precision)]

/// Above this `|x|` (`2^19 pi/2`) the three-part reduction below is no longer exact
/// enough; such angles (a bicycle that has spun 130 000 times) go to the C library.
const REDUCTION_LIMIT: f64 = 823_549.0;
/// `1.5 * 2^52`: adding and subtracting it rounds to the nearest integer (any below
/// `2^51` in size), without the SSE4.1 `roundsd` that baseline x86-64 lacks
/// (`f64::round` would be a call).
const ROUND_SHIFT: f64 = 6_755_399_441_055_744.0;
/// `pi/2` in three parts (fdlibm's `pio2_1`, `pio2_2`, `pio2_2t`); the first two have
/// 33 significant bits, so their products with a quadrant number below `2^19` are exact.
const PIO2_1: f64 = 1.570_796_326_734_125_614_17e0;
const PIO2_2: f64 = 6.077_100_506_303_965_976_6e-11;
const PIO2_2T: f64 = 2.022_266_248_795_950_631_54e-21;
// sin r = r + r^3 (S1 + r^2 (S2 + ... + r^8 S6)) on |r| <= pi/4.
const S1: f64 = -1.666_666_666_666_663_243_48e-1;
const S2: f64 = 8.333_333_333_322_489_461_24e-3;
const S3: f64 = -1.984_126_982_985_794_931_34e-4;
const S4: f64 = 2.755_731_370_707_006_767_89e-6;
const S5: f64 = -2.505_076_025_340_686_341_95e-8;
const S6: f64 = 1.589_690_995_211_550_102_21e-10;
// cos r = 1 - r^2/2 + r^4 (C1 + r^2 C2 + ... + r^10 C6) on |r| <= pi/4.
const C1: f64 = 4.166_666_666_666_660_190_37e-2;
const C2: f64 = -1.388_888_888_887_410_957_49e-3;
const C3: f64 = 2.480_158_728_947_672_941_78e-5;
const C4: f64 = -2.755_731_435_139_066_330_35e-7;
const C5: f64 = 2.087_572_321_298_174_827_90e-9;
const C6: f64 = -1.135_964_755_778_819_482_65e-11;

/// `(sin x, cos x)`, within an ulp or so of `f64::sin_cos`.
#[inline(always)]
pub(crate) fn sin_cos(x: f64) -> (f64, f64) {
    if x.abs() >= REDUCTION_LIMIT || x.is_nan() {
        return library_sin_cos(x);
    }
    // x = q pi/2 + r with |r| <= pi/4 (a hair more at the rounding boundary).
    let shifted = x * std::f64::consts::FRAC_2_PI + ROUND_SHIFT;
    let q = shifted - ROUND_SHIFT;
    let r = ((x - q * PIO2_1) - q * PIO2_2) - q * PIO2_2T;
    let z = r * r;
    let w = z * z;
    // Split into two halves evaluated side by side (shorter dependency chains).
    let sin_tail = S2 + z * (S3 + z * S4) + z * w * (S5 + z * S6);
    let sin_r = r + z * r * (S1 + z * sin_tail);
    let cos_tail = z * (C1 + z * (C2 + z * C3)) + w * w * (C4 + z * (C5 + z * C6));
    // 1 - z/2 with its rounding error carried, as fdlibm does.
    let half_z = 0.5 * z;
    let one_minus = 1.0 - half_z;
    let cos_r = one_minus + (((1.0 - one_minus) - half_z) + z * cos_tail);
    // `shifted` is 1.5 * 2^52 + q exactly (its ulp is 1), so the low bits of its
    // mantissa are those of q, also for negative q: the quadrant q mod 4 without a
    // float-to-integer conversion.
    match shifted.to_bits() & 3 {
        0 => (sin_r, cos_r),
        1 => (cos_r, -sin_r),
        2 => (-sin_r, -cos_r),
        _ => (-cos_r, sin_r),
    }
}

/// Huge or non-finite angles: the C library's reduction (Payne-Hanek).
#[cold]
#[inline(never)]
fn library_sin_cos(x: f64) -> (f64, f64) {
    x.sin_cos()
}

#[cfg(test)]
mod tests {
    use super::sin_cos;

    /// Distance in units in the last place, measured on the larger of the two.
    fn ulps(a: f64, b: f64) -> f64 {
        let scale = a.abs().max(b.abs()).max(f64::MIN_POSITIVE);
        (a - b).abs() / (scale * f64::EPSILON)
    }

    #[test]
    fn agrees_with_the_c_library_to_an_ulp_or_so() {
        // Dense over the angles a bicycle sees, then sparse out to the reduction limit.
        let mut worst = 0.0f64;
        let mut check = |x: f64| {
            let (s, c) = sin_cos(x);
            let (s0, c0) = x.sin_cos();
            // Absolute error near a zero of sin or cos, relative elsewhere.
            let e = ulps(s, s0).min((s - s0).abs() / f64::EPSILON);
            let e = e.max(ulps(c, c0).min((c - c0).abs() / f64::EPSILON));
            worst = worst.max(e);
        };
        for i in -200_000..=200_000 {
            check(f64::from(i) * 1e-4);
        }
        for i in 0..100_000 {
            let x = 823_000.0 * f64::from(i) / 100_000.0 + 0.123;
            check(x);
            check(-x);
        }
        assert!(worst <= 2.0, "worst {worst} ulp");
    }

    #[test]
    fn exact_where_the_library_is_exact_and_defers_beyond_the_limit() {
        assert_eq!(sin_cos(0.0), (0.0, 1.0));
        // (The sign of a zero sine is not kept: nothing here divides by it.)
        assert_eq!(sin_cos(-0.0), (0.0, 1.0));
        for x in [1e-300, 1e-20, 1e-9] {
            assert_eq!(sin_cos(x).0, x);
            assert_eq!(sin_cos(x).1, 1.0);
        }
        for x in [1e6, -3e8, 1e300, f64::MAX] {
            assert_eq!(sin_cos(x), x.sin_cos());
        }
        let (s, c) = sin_cos(f64::NAN);
        assert!(s.is_nan() && c.is_nan());
        let (s, c) = sin_cos(f64::INFINITY);
        assert!(s.is_nan() && c.is_nan());
        // Multiples of pi/2 land on the right quadrant.
        for k in -40..=40 {
            let x = f64::from(k) * std::f64::consts::FRAC_PI_2;
            let (s, c) = sin_cos(x);
            let (s0, c0) = x.sin_cos();
            assert!((s - s0).abs() < 1e-15 && (c - c0).abs() < 1e-15, "k = {k}");
        }
    }
}
