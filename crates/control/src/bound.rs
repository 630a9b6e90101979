//! The bound no controller can beat: the null-controllable region of a plant with one
//! real unstable mode under an input limit.
//!
//! Let `lambda > 0` be the plant's only unstable eigenvalue, real, and `w` its left
//! eigenvector (`w' A = lambda w'`). The mode's coordinate `z = w' x` obeys
//! `z' = lambda z + (w' b) u` whatever the other states do, so with `|u| <= u_max`
//! its speed towards zero is at most `u_max |w' b| - lambda |z|`: from
//! `|z| >= u_max |w' b| / lambda` no admissible input brings it back, and from inside
//! the strip `|w' x| < u_max |w' b| / lambda` the full input opposing `z` does. The
//! other modes are stable or marginal, and a bounded input brings such modes to zero
//! from anywhere given time, so the strip is the whole null-controllable region of the
//! linearization (Hu and Lin's characterization, for one exponentially unstable mode).
//!
//! The sampled plant's strip: with zero-order hold at `dt` the coordinate steps as
//! `z+ = e^(lambda dt) z + (w' b_d) u`, so the half-width is
//! `u_max |w' b_d| / (e^(lambda dt) - 1)`. Since `w' b_d = (e^(lambda dt) - 1) / lambda
//! w' b`, that is the continuous strip at every period: on the edge the best input is
//! the constant full one, which a held input loses nothing of. (A sampled controller
//! loses its margin elsewhere: it cannot react within a period to what it did not
//! measure.)
//!
//! A plant with two unstable modes (the vertical pendulum's bicycle: 4.97 and 0.58 1/s
//! on `small-bike-vertical`) has a bounded null-controllable region in the plane of
//! those modes instead of a strip; it is refused here.
//!
//! A figure "along an axis" is the strip's extent along that unit direction: the largest
//! `s` with `s d` inside, `half_width / |w' d|` (unbounded when the mode does not see the
//! direction).

use nalgebra::{DMatrix, DVector};

use crate::ControlError;
use crate::analysis::eigenvalues;

/// The null-controllable strip `{x : |w' x| < half_width}` of a plant with one real
/// unstable mode under `|u| <= input_limit`.
#[derive(Debug, Clone, PartialEq)]
pub struct NullControllableStrip {
    /// The unstable eigenvalue: `lambda` (1/s) for the continuous plant, `e^(lambda dt)`
    /// for the sampled one.
    pub unstable_eigenvalue: f64,
    /// The left eigenvector `w` of that eigenvalue, of unit length.
    pub left_eigenvector: DVector<f64>,
    /// `w' b`: how strongly the input drives the unstable mode.
    pub input_gain: f64,
    /// The input limit `u_max`.
    pub input_limit: f64,
    /// `u_max |w' b| / lambda` (continuous) or `u_max |w' b_d| / (e^(lambda dt) - 1)`
    /// (sampled), in the units of `w' x`.
    pub half_width: f64,
}

impl NullControllableStrip {
    /// The unstable mode's coordinate `w' x`.
    pub fn unstable_coordinate(&self, x: &DVector<f64>) -> f64 {
        self.left_eigenvector.dot(x)
    }

    /// Whether `x` is strictly inside the strip (recoverable by some admissible input).
    pub fn contains(&self, x: &DVector<f64>) -> bool {
        self.unstable_coordinate(x).abs() < self.half_width
    }

    /// The strip's extent along `direction` (not normalized by this function): the
    /// largest `s` with `s direction` on the strip's edge; infinite when the unstable
    /// mode does not see the direction.
    pub fn extent_along(&self, direction: &DVector<f64>) -> f64 {
        let seen = self.unstable_coordinate(direction).abs();
        if seen == 0.0 {
            f64::INFINITY
        } else {
            self.half_width / seen
        }
    }

    /// The extent along state axis `i` (e.g. the roll rate): [`Self::extent_along`] the
    /// unit vector `e_i`.
    pub fn extent_along_axis(&self, i: usize) -> f64 {
        let seen = self.left_eigenvector.get(i).map_or(0.0, |w| w.abs());
        if seen == 0.0 {
            f64::INFINITY
        } else {
            self.half_width / seen
        }
    }

    /// The input that drives the unstable coordinate towards zero as fast as the limit
    /// allows: `-u_max sign(w' b) sign(w' x)` (0 on the mode's zero).
    pub fn bang_bang_input(&self, x: &DVector<f64>) -> f64 {
        let z = self.unstable_coordinate(x);
        if z == 0.0 {
            0.0
        } else {
            -self.input_limit * self.input_gain.signum() * z.signum()
        }
    }
}

/// The null-controllable strip of the continuous plant `x' = A x + b u`, `|u| <= u_max`.
///
/// # Errors
/// [`ControlError::Shape`] when `A` is not square or `b` not one column of its size,
/// [`ControlError::NonFinite`], [`ControlError::InvalidArgument`] for a limit that is
/// not positive and finite, or a plant without exactly one unstable eigenvalue or with
/// a complex one (the strip is the region of that case only), or an input that does not
/// reach the unstable mode.
pub fn null_controllable_strip(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    u_max: f64,
) -> Result<NullControllableStrip, ControlError> {
    let (lambda, w, wb) = unstable_mode(a, b, u_max, 0.0)?;
    Ok(NullControllableStrip {
        unstable_eigenvalue: lambda,
        left_eigenvector: w,
        input_gain: wb,
        input_limit: u_max,
        half_width: u_max * wb.abs() / lambda,
    })
}

/// The null-controllable strip of the sampled plant `x+ = A_d x + b_d u` (for instance
/// [`standstill_dynamics::c2d`] of the continuous one), `|u| <= u_max`: the unstable
/// eigenvalue is the one outside the unit circle.
///
/// # Errors
/// As [`null_controllable_strip`], with "unstable" meaning `|eigenvalue| > 1`.
pub fn null_controllable_strip_discrete(
    a_d: &DMatrix<f64>,
    b_d: &DMatrix<f64>,
    u_max: f64,
) -> Result<NullControllableStrip, ControlError> {
    let (mu, w, wb) = unstable_mode(a_d, b_d, u_max, 1.0)?;
    if mu <= 1.0 {
        return Err(ControlError::InvalidArgument {
            what: "a",
            reason: format!(
                "the sampled plant's unstable eigenvalue {mu} is not above 1 (a negative one has no strip)"
            ),
        });
    }
    Ok(NullControllableStrip {
        unstable_eigenvalue: mu,
        left_eigenvector: w,
        input_gain: wb,
        input_limit: u_max,
        half_width: u_max * wb.abs() / (mu - 1.0),
    })
}

/// The one real eigenvalue beyond `boundary` (0 for the real part, continuous; 1 for
/// the modulus, sampled), its unit left eigenvector and `w' b`.
fn unstable_mode(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    u_max: f64,
    boundary: f64,
) -> Result<(f64, DVector<f64>, f64), ControlError> {
    let n = a.nrows();
    if a.ncols() != n || n == 0 {
        return Err(ControlError::Shape {
            what: format!("A is {}x{}, expected square", a.nrows(), a.ncols()),
        });
    }
    if b.nrows() != n || b.ncols() != 1 {
        return Err(ControlError::Shape {
            what: format!(
                "b is {}x{}, expected {n}x1 (one input)",
                b.nrows(),
                b.ncols()
            ),
        });
    }
    if a.iter().any(|v| !v.is_finite()) {
        return Err(ControlError::NonFinite { what: "A" });
    }
    if b.iter().any(|v| !v.is_finite()) {
        return Err(ControlError::NonFinite { what: "b" });
    }
    if !(u_max.is_finite() && u_max > 0.0) {
        return Err(ControlError::InvalidArgument {
            what: "u_max",
            reason: format!("{u_max} is not a positive, finite input limit"),
        });
    }
    let eigen = eigenvalues(a)?;
    let scale = a.norm().max(1.0);
    let unstable: Vec<_> = if boundary == 0.0 {
        eigen
            .iter()
            .filter(|e| e.re > 1e-9 * scale)
            .copied()
            .collect()
    } else {
        eigen
            .iter()
            .filter(|e| e.norm() > boundary + 1e-12 * scale)
            .copied()
            .collect()
    };
    let [lambda] = unstable[..] else {
        return Err(ControlError::InvalidArgument {
            what: "a",
            reason: format!(
                "the strip needs exactly one unstable eigenvalue, found {}: {unstable:?}",
                unstable.len()
            ),
        });
    };
    if lambda.im.abs() > 1e-9 * scale {
        return Err(ControlError::InvalidArgument {
            what: "a",
            reason: format!("the unstable eigenvalue {lambda} is complex"),
        });
    }
    let lambda = lambda.re;
    // The left eigenvector spans the null space of A' - lambda I: the right singular
    // vector of its smallest singular value.
    let shifted = a.transpose() - DMatrix::<f64>::identity(n, n) * lambda;
    let svd = shifted.svd(false, true);
    let v_t = svd.v_t.ok_or_else(|| ControlError::Inaccurate {
        what: "the left eigenvector",
        detail: "the SVD gave no singular vectors".into(),
    })?;
    let smallest = svd
        .singular_values
        .iter()
        .enumerate()
        .min_by(|x, y| x.1.total_cmp(y.1))
        .map_or(0, |(i, _)| i);
    let mut w: DVector<f64> = v_t.row(smallest).transpose();
    // A fixed sign, so that the figures do not depend on the SVD's: w' b >= 0.
    let mut wb = w.dot(&b.column(0));
    if wb < 0.0 {
        w = -w;
        wb = -wb;
    }
    let residual = (a.transpose() * &w - &w * lambda).norm();
    if residual > 1e-8 * scale {
        return Err(ControlError::Inaccurate {
            what: "the left eigenvector",
            detail: format!("|A' w - lambda w| = {residual:e}"),
        });
    }
    if wb <= 1e-12 * b.norm() {
        return Err(ControlError::InvalidArgument {
            what: "b",
            reason: "the input does not reach the unstable mode (w' b = 0): nothing is recoverable"
                .into(),
        });
    }
    Ok((lambda, w, wb))
}
