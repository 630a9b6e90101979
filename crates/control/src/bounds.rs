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
//! A plant with two real unstable modes `lambda_1 != lambda_2` (the vertical pendulum's
//! bicycle: 4.97 and 0.58 1/s on `small-bike-vertical`, the pendulum itself being
//! inverted) has a bounded region in the plane of their coordinates `z_i = w_i' x`
//! instead ([`null_controllable_plane`]): the set of `z(0) = -int_0^inf e^(-L t) beta u dt`
//! over `|u| <= u_max` (`L = diag(lambda)`, `beta_i = w_i' b`), convex and symmetric. Its
//! support function is `h(eta) = u_max int_0^inf |eta_1 beta_1 e^(-lambda_1 t) + eta_2
//! beta_2 e^(-lambda_2 t)| dt`, in closed form (the integrand changes sign at most once),
//! and the extent along a direction `v` of that plane is `min h(eta) / eta' v` over the
//! `eta` with `eta' v > 0`. Its edge is the curve `z_i(tau) = u_max beta_i (1 - 2
//! e^(-lambda_i tau)) / lambda_i` and its mirror image, traced by the inputs that switch
//! once, at `tau` ([`NullControllablePlane::edge_point`]), which the tests use as the
//! independent check.
//!
//! With several inputs, each bounded by `u_max` on its own, the plane's region is the
//! Minkowski sum of the inputs' own regions and its support function the sum of theirs
//! (the handlebar and a pendulum together on the benchmark bicycle).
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
    check_plant(a, b, u_max, Inputs::One)?;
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
    let (w, wb) = left_eigenvector(a, b, lambda.re, scale)?;
    Ok((lambda.re, w, wb[0]))
}

/// How many inputs a bound takes: the strip one, the plane any number.
#[derive(Clone, Copy, PartialEq)]
enum Inputs {
    One,
    Any,
}

/// The shapes and values every bound needs: `A` square, `b` one column of its size (or
/// at least one, for [`Inputs::Any`]), both finite, a positive finite limit.
fn check_plant(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    u_max: f64,
    inputs: Inputs,
) -> Result<(), ControlError> {
    let n = a.nrows();
    if a.ncols() != n || n == 0 {
        return Err(ControlError::Shape {
            what: format!("A is {}x{}, expected square", a.nrows(), a.ncols()),
        });
    }
    let columns_ok = match inputs {
        Inputs::One => b.ncols() == 1,
        Inputs::Any => b.ncols() >= 1,
    };
    if b.nrows() != n || !columns_ok {
        let expected = match inputs {
            Inputs::One => format!("{n}x1 (one input)"),
            Inputs::Any => format!("{n}xm with m >= 1"),
        };
        return Err(ControlError::Shape {
            what: format!("b is {}x{}, expected {expected}", b.nrows(), b.ncols()),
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
    Ok(())
}

/// The unit left eigenvector `w` of the real eigenvalue `lambda`, signed so that the
/// first input that reaches the mode has `w' b_j > 0`, and `w' b_j` for every input
/// column `j`; an error when no input reaches the mode.
fn left_eigenvector(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    lambda: f64,
    scale: f64,
) -> Result<(DVector<f64>, Vec<f64>), ControlError> {
    let n = a.nrows();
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
    // A fixed sign, so that the figures do not depend on the SVD's.
    let reaches = 1e-12 * b.norm();
    let mut wb: Vec<f64> = b.column_iter().map(|column| w.dot(&column)).collect();
    if wb
        .iter()
        .find(|g| g.abs() > reaches)
        .is_some_and(|g| *g < 0.0)
    {
        w = -w;
        wb.iter_mut().for_each(|g| *g = -*g);
    }
    let residual = (a.transpose() * &w - &w * lambda).norm();
    if residual > 1e-8 * scale {
        return Err(ControlError::Inaccurate {
            what: "the left eigenvector",
            detail: format!("|A' w - lambda w| = {residual:e}"),
        });
    }
    if wb.iter().all(|g| g.abs() <= reaches) {
        return Err(ControlError::InvalidArgument {
            what: "b",
            reason: format!(
                "the input does not reach the unstable mode {lambda} (w' b = 0): nothing is recoverable"
            ),
        });
    }
    Ok((w, wb))
}

/// The null-controllable region of a plant with two real, distinct unstable modes under
/// `|u_j| <= input_limit` on each input, in the plane of the modes' coordinates (see the
/// module docs). With several inputs it is the Minkowski sum of each input's own region
/// (the inputs act independently), so its support function is the sum of theirs.
#[derive(Debug, Clone, PartialEq)]
pub struct NullControllablePlane {
    /// The two unstable eigenvalues, 1/s, the faster first.
    pub unstable_eigenvalues: [f64; 2],
    /// Their unit left eigenvectors, the rows of the map `x -> z`.
    pub left_eigenvectors: [DVector<f64>; 2],
    /// Per input column `j`: `[w_1' b_j, w_2' b_j]`.
    pub input_gains: Vec<[f64; 2]>,
    /// The input limit `u_max`.
    pub input_limit: f64,
}

impl NullControllablePlane {
    /// The modes' coordinates `z = [w_1' x, w_2' x]`.
    pub fn coordinates(&self, x: &DVector<f64>) -> [f64; 2] {
        [
            self.left_eigenvectors[0].dot(x),
            self.left_eigenvectors[1].dot(x),
        ]
    }

    /// The support function `h(eta)` of the region in the modes' plane: the sum of the
    /// inputs' own.
    pub fn support(&self, eta: [f64; 2]) -> f64 {
        self.input_gains
            .iter()
            .map(|gains| self.input_support(*gains, eta))
            .sum()
    }

    /// The support function of one input's region, whose gains are `gains`.
    fn input_support(&self, gains: [f64; 2], eta: [f64; 2]) -> f64 {
        let [l1, l2] = self.unstable_eigenvalues;
        let (a1, a2) = (eta[0] * gains[0], eta[1] * gains[1]);
        // The antiderivative of a1 e^(-l1 t) + a2 e^(-l2 t) that vanishes at infinity.
        let g = |t: f64| -a1 / l1 * (-l1 * t).exp() - a2 / l2 * (-l2 * t).exp();
        let crossing = if a1 * a2 < 0.0 {
            Some((-a2 / a1).ln() / (l2 - l1)).filter(|t| *t > 0.0 && t.is_finite())
        } else {
            None
        };
        let integral = match crossing {
            Some(t) => (g(t) - g(0.0)).abs() + g(t).abs(),
            None => g(0.0).abs(),
        };
        self.input_limit * integral
    }

    /// The point of the edge of input `input`'s own region reached by that input at
    /// `+u_max` up to `tau`, `-u_max` after (`tau` infinite: `+u_max` throughout); the
    /// mirror image is the edge's other half. For a single-input plant that is the
    /// region's edge. `None` for an input the plant does not have.
    pub fn edge_point(&self, input: usize, tau: f64) -> Option<[f64; 2]> {
        let gains = self.input_gains.get(input)?;
        Some(std::array::from_fn(|i| {
            let l = self.unstable_eigenvalues[i];
            let tail = if tau.is_finite() {
                2.0 * (-l * tau).exp()
            } else {
                0.0
            };
            -self.input_limit * gains[i] * (1.0 - tail) / l
        }))
    }

    /// The region's extent along the state direction `direction` (not normalized): the
    /// largest `s` with `s direction` inside; infinite when neither mode sees it.
    pub fn extent_along(&self, direction: &DVector<f64>) -> f64 {
        let v = self.coordinates(direction);
        if v == [0.0, 0.0] {
            return f64::INFINITY;
        }
        // min over the half circle eta' v > 0 of h(eta) / eta' v: a scan, then golden
        // section on the best interval (the ratio is smooth and unimodal there).
        let ratio = |theta: f64| {
            let eta = [theta.cos(), theta.sin()];
            let along = eta[0] * v[0] + eta[1] * v[1];
            if along > 1e-300 {
                self.support(eta) / along
            } else {
                f64::INFINITY
            }
        };
        let centre = v[1].atan2(v[0]);
        let half = std::f64::consts::FRAC_PI_2;
        let samples = 720;
        let step = 2.0 * half / f64::from(samples);
        let (best, _) = (1..samples)
            .map(|k| {
                let theta = centre - half + step * f64::from(k);
                (theta, ratio(theta))
            })
            .fold((centre, f64::INFINITY), |acc, (t, r)| {
                if r < acc.1 { (t, r) } else { acc }
            });
        let (mut lo, mut hi) = (best - step, best + step);
        let golden = 0.5 * (5f64.sqrt() - 1.0);
        for _ in 0..100 {
            let m1 = hi - golden * (hi - lo);
            let m2 = lo + golden * (hi - lo);
            if ratio(m1) < ratio(m2) {
                hi = m2;
            } else {
                lo = m1;
            }
        }
        ratio(0.5 * (lo + hi))
    }

    /// The extent along state axis `i`: [`Self::extent_along`] `e_i`.
    pub fn extent_along_axis(&self, i: usize) -> f64 {
        let n = self.left_eigenvectors[0].len();
        if i >= n {
            return f64::INFINITY;
        }
        let mut e = DVector::zeros(n);
        e[i] = 1.0;
        self.extent_along(&e)
    }
}

/// The null-controllable region of the continuous plant `x' = A x + B u`, `|u_j| <= u_max`
/// on each of `B`'s columns (one or more inputs), with exactly two real, distinct
/// unstable eigenvalues.
///
/// # Errors
/// As [`null_controllable_strip`], for a plant without exactly two unstable eigenvalues,
/// with complex or equal ones, or an input that misses one of the modes.
pub fn null_controllable_plane(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    u_max: f64,
) -> Result<NullControllablePlane, ControlError> {
    check_plant(a, b, u_max, Inputs::Any)?;
    let scale = a.norm().max(1.0);
    let mut unstable: Vec<_> = eigenvalues(a)?
        .into_iter()
        .filter(|e| e.re > 1e-9 * scale)
        .collect();
    if unstable.len() != 2 || unstable.iter().any(|e| e.im.abs() > 1e-9 * scale) {
        return Err(ControlError::InvalidArgument {
            what: "a",
            reason: format!(
                "the plane needs exactly two real unstable eigenvalues, found {unstable:?}"
            ),
        });
    }
    unstable.sort_by(|x, y| y.re.total_cmp(&x.re));
    let (l1, l2) = (unstable[0].re, unstable[1].re);
    if (l1 - l2).abs() <= 1e-9 * l1 {
        return Err(ControlError::InvalidArgument {
            what: "a",
            reason: format!("the two unstable eigenvalues are equal ({l1})"),
        });
    }
    let (w1, wb1) = left_eigenvector(a, b, l1, scale)?;
    let (w2, wb2) = left_eigenvector(a, b, l2, scale)?;
    Ok(NullControllablePlane {
        unstable_eigenvalues: [l1, l2],
        left_eigenvectors: [w1, w2],
        input_gains: wb1.into_iter().zip(wb2).map(|(g1, g2)| [g1, g2]).collect(),
        input_limit: u_max,
    })
}
