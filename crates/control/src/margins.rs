//! Stability margins of a single-input single-output loop transfer `L`, given as a
//! state-space system, continuous or discrete: the gain margins at every crossing of
//! -180 degrees, the phase margins and delay margins at every crossing of unit gain,
//! the stability margin (the least distance of the Nyquist curve to -1), and the disk
//! margins. The loop is closed by negative unit feedback, `u = -y`, as
//! python-control's `stability_margins` and `disk_margins` assume; the conventions of
//! their results are those (see [`StabilityMargins::summary`]).
//!
//! The crossings are found on the frequency response computed from the state space
//! (a complex linear solve per frequency), not on transfer-function polynomials: a
//! twelfth-order discrete loop with poles near `z = 1` has polynomial coefficients
//! that lose most of their digits, which is why python-control itself falls back to
//! a sampled response for such loops. The response is sampled on a logarithmic grid
//! that spans the loop's own time scales (from its poles and closed-loop poles) and
//! each sign change is refined by bisection; a crossing pair closer together than the
//! grid's spacing (0.5 % in frequency) can be missed, a tangency is.
//!
//! # Example
//! ```
//! use nalgebra::DMatrix;
//! use standstill_control::margins::{LoopTransfer, stability_margins};
//! // L(s) = 2 / (s + 1)^3: -180 degrees at w = sqrt(3), where |L| = 1/4.
//! let a = DMatrix::from_row_slice(3, 3, &[-1.0, 1.0, 0.0, 0.0, -1.0, 1.0, 0.0, 0.0, -1.0]);
//! let b = DMatrix::from_column_slice(3, 1, &[0.0, 0.0, 2.0]);
//! let c = DMatrix::from_row_slice(1, 3, &[1.0, 0.0, 0.0]);
//! let l = LoopTransfer::new(a, b, c, 0.0, None)?;
//! let margins = stability_margins(&l)?;
//! let summary = margins.summary();
//! assert!((summary.gain_margin - 4.0).abs() < 1e-9);
//! assert!((summary.phase_crossover_frequency - 3f64.sqrt()).abs() < 1e-9);
//! # Ok::<(), standstill_control::ControlError>(())
//! ```

use nalgebra::DMatrix;

use crate::analysis::eigenvalues;
use crate::linalg::{check_finite, check_shape};
use crate::{Complex64, ControlError};

/// Grid points per decade of frequency (a spacing of 0.46 %).
const POINTS_PER_DECADE: f64 = 500.0;
/// Decades of frequency below the loop's slowest and above its fastest time scale.
const MARGIN_DECADES: f64 = 3.0;
/// Bisection steps of a crossing (a bracket of 0.5 % shrinks below 1e-15).
const BISECTIONS: usize = 60;
/// Relative differences below this are rounding (of a response computed to about
/// 1e-13): no crossing, no local minimum, is made of them.
const NOISE: f64 = 1e-9;
/// A refined crossing is accepted when its residual is below this (relative): a sign
/// change across a pole on the axis refines to the pole, where it is not small.
const CROSSING_TOLERANCE: f64 = 1e-6;

/// A SISO loop transfer `L = C (sI - A)^-1 B + D` (continuous) or
/// `C (zI - A)^-1 B + D` (discrete, period `dt`).
#[derive(Debug, Clone, PartialEq)]
pub struct LoopTransfer {
    /// `A`, `n x n` (`n` may be 0: a static gain).
    pub a: DMatrix<f64>,
    /// `B`, `n x 1`.
    pub b: DMatrix<f64>,
    /// `C`, `1 x n`.
    pub c: DMatrix<f64>,
    /// The feedthrough `D`.
    pub d: f64,
    /// The sample period, s; `None` for a continuous system.
    pub dt: Option<f64>,
}

impl LoopTransfer {
    /// Checks the shapes (`A` square, `B` a column, `C` a row), the entries (finite) and
    /// the period (positive and finite).
    ///
    /// # Errors
    /// [`ControlError::Shape`], [`ControlError::NonFinite`], or
    /// [`ControlError::InvalidArgument`] for the period.
    pub fn new(
        a: DMatrix<f64>,
        b: DMatrix<f64>,
        c: DMatrix<f64>,
        d: f64,
        dt: Option<f64>,
    ) -> Result<Self, ControlError> {
        let n = a.nrows();
        check_shape(&a, "A", n, n)?;
        check_shape(&b, "B", n, 1)?;
        check_shape(&c, "C", 1, n)?;
        check_finite(&a, "a")?;
        check_finite(&b, "b")?;
        check_finite(&c, "c")?;
        if !d.is_finite() {
            return Err(ControlError::NonFinite { what: "d" });
        }
        if let Some(dt) = dt.filter(|dt| !(dt.is_finite() && *dt > 0.0)) {
            return Err(ControlError::InvalidArgument {
                what: "dt",
                reason: format!("the sample period must be positive and finite, got {dt}"),
            });
        }
        Ok(Self { a, b, c, d, dt })
    }

    /// The state dimension.
    pub fn order(&self) -> usize {
        self.a.nrows()
    }

    /// The point of the boundary of stability at frequency `omega` (rad/s): `j omega`,
    /// or `exp(j omega dt)` for a discrete system.
    fn point(&self, omega: f64) -> Complex64 {
        match self.dt {
            None => Complex64::new(0.0, omega),
            Some(dt) => Complex64::from_polar(1.0, omega * dt),
        }
    }

    /// `L` at the complex point `s` (or `z`); infinite at a pole.
    pub fn evaluate(&self, s: Complex64) -> Complex64 {
        let n = self.order();
        if n == 0 {
            return Complex64::new(self.d, 0.0);
        }
        let m = DMatrix::from_fn(n, n, |i, j| {
            let diagonal = if i == j { s } else { Complex64::new(0.0, 0.0) };
            diagonal - self.a[(i, j)]
        });
        let b = DMatrix::from_fn(n, 1, |i, _| Complex64::new(self.b[i], 0.0));
        match m.lu().solve(&b) {
            Some(x) => (0..n)
                .map(|i| x[i] * self.c[i])
                .fold(Complex64::new(self.d, 0.0), |acc, v| acc + v),
            None => Complex64::new(f64::INFINITY, f64::INFINITY),
        }
    }

    /// The frequency response `L(j omega)` (or `L(exp(j omega dt))`), `omega` in rad/s.
    pub fn response(&self, omega: f64) -> Complex64 {
        self.evaluate(self.point(omega))
    }

    /// The state matrix of the loop closed by `u = -y`: `A - B C / (1 + D)`.
    ///
    /// # Errors
    /// [`ControlError::InvalidArgument`] when `1 + D = 0` (the loop is not well posed).
    pub fn closed_loop_matrix(&self) -> Result<DMatrix<f64>, ControlError> {
        let gain = 1.0 + self.d;
        if gain == 0.0 {
            return Err(ControlError::InvalidArgument {
                what: "d",
                reason: "1 + D = 0: the closed loop is not well posed".into(),
            });
        }
        Ok(&self.a - &self.b * &self.c / gain)
    }

    /// The Nyquist frequency of a discrete system, rad/s.
    fn nyquist(&self) -> Option<f64> {
        self.dt.map(|dt| std::f64::consts::PI / dt)
    }

    /// The frequencies the response is sampled at, ascending: a logarithmic grid over the
    /// loop's time scales (and 0 first, and the Nyquist frequency last, for a discrete
    /// system).
    fn grid(&self) -> Result<Vec<f64>, ControlError> {
        let mut scales = Vec::new();
        if self.order() > 0 {
            let mut matrices = vec![self.a.clone()];
            if let Ok(closed) = self.closed_loop_matrix() {
                matrices.push(closed);
            }
            for m in &matrices {
                for z in eigenvalues(m)? {
                    let rate = match self.dt {
                        None => z.norm(),
                        Some(dt) if z.norm() > 0.0 => z.ln().norm() / dt,
                        Some(_) => 0.0,
                    };
                    if rate > 0.0 && rate.is_finite() {
                        scales.push(rate);
                    }
                }
            }
        }
        let slowest = scales.iter().copied().fold(f64::INFINITY, f64::min);
        let fastest = scales.iter().copied().fold(0.0, f64::max);
        let (mut low, mut high) = if scales.is_empty() {
            (1.0, 1.0)
        } else {
            (slowest, fastest)
        };
        low /= 10f64.powf(MARGIN_DECADES);
        high *= 10f64.powf(MARGIN_DECADES);
        if let Some(nyquist) = self.nyquist() {
            high = nyquist;
            low = low.min(nyquist * 1e-6);
        }
        let decades = (high / low).log10();
        let count = (decades * POINTS_PER_DECADE).ceil().max(2.0) as usize;
        let mut grid = Vec::with_capacity(count + 2);
        if self.dt.is_some() {
            grid.push(0.0);
        }
        grid.extend((0..count).map(|i| low * 10f64.powf(decades * i as f64 / (count - 1) as f64)));
        if let (Some(nyquist), Some(last)) = (self.nyquist(), grid.last_mut()) {
            // The last point of the logarithmic grid is the Nyquist frequency, exactly.
            *last = nyquist;
        }
        Ok(grid)
    }
}

/// A crossing of the negative real axis: the gain margin there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GainCrossing {
    /// `1 / |L|`: the factor on the loop gain that puts the Nyquist curve on -1 here
    /// (infinite where `L = 0`).
    pub gain_margin: f64,
    /// The frequency, rad/s.
    pub frequency: f64,
}

/// A crossing of unit gain: the phase margin and the delay margin there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhaseCrossing {
    /// `arg L + 180` degrees, in `[-180, 180)`.
    pub phase_margin_deg: f64,
    /// The frequency, rad/s.
    pub frequency: f64,
    /// The delay that turns the curve onto -1 here: the phase margin (taken in
    /// `[0, 360)` degrees) over the frequency, s.
    pub delay_margin_s: f64,
}

/// A local minimum of `|1 + L|` over frequency.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StabilityMinimum {
    /// `|1 + L|` there.
    pub distance: f64,
    /// The frequency, rad/s.
    pub frequency: f64,
}

/// Every margin of a loop, each crossing with its frequency, ascending in frequency.
#[derive(Debug, Clone, PartialEq)]
pub struct StabilityMargins {
    /// The crossings of the negative real axis (frequency 0 included when `L(0)` is
    /// real and not positive).
    pub gain_crossings: Vec<GainCrossing>,
    /// The crossings of unit gain.
    pub phase_crossings: Vec<PhaseCrossing>,
    /// The local minima of `|1 + L|`: at frequencies above 0 for a continuous system (as
    /// python-control reports them), over `[0, Nyquist]` for a discrete one.
    pub stability_minima: Vec<StabilityMinimum>,
}

/// The margins of python-control's `stability_margins(sys)`: each the one a designer
/// looks at, infinite (frequency NaN) when there is no crossing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MarginSummary {
    /// The gain margin nearest to 1 (least `|log gm|`): `gm`.
    pub gain_margin: f64,
    /// The phase margin of least magnitude, degrees: `pm`.
    pub phase_margin_deg: f64,
    /// The least `|1 + L|`: `sm`.
    pub stability_margin: f64,
    /// `wpc`, rad/s.
    pub phase_crossover_frequency: f64,
    /// `wgc`, rad/s.
    pub gain_crossover_frequency: f64,
    /// `wms`, rad/s.
    pub stability_margin_frequency: f64,
}

impl StabilityMargins {
    /// python-control's `stability_margins(sys, returnall=False)`.
    pub fn summary(&self) -> MarginSummary {
        let finite: Vec<&GainCrossing> = self
            .gain_crossings
            .iter()
            .filter(|g| g.gain_margin.is_finite())
            .collect();
        let gain = finite.iter().min_by(|x, y| {
            x.gain_margin
                .ln()
                .abs()
                .total_cmp(&y.gain_margin.ln().abs())
        });
        let phase = self.phase_crossings.iter().min_by(|x, y| {
            x.phase_margin_deg
                .abs()
                .total_cmp(&y.phase_margin_deg.abs())
        });
        let stability = self
            .stability_minima
            .iter()
            .min_by(|x, y| x.distance.total_cmp(&y.distance));
        MarginSummary {
            gain_margin: gain.map_or(f64::INFINITY, |g| g.gain_margin),
            phase_crossover_frequency: gain.map_or(f64::NAN, |g| g.frequency),
            phase_margin_deg: phase.map_or(f64::INFINITY, |p| p.phase_margin_deg),
            gain_crossover_frequency: phase.map_or(f64::NAN, |p| p.frequency),
            stability_margin: stability.map_or(f64::INFINITY, |s| s.distance),
            stability_margin_frequency: stability.map_or(f64::NAN, |s| s.frequency),
        }
    }

    /// Only the crossings python-control's `epsw` keeps: those of -180 degrees at
    /// frequencies `>= epsw`, of unit gain at `> epsw`, and for a continuous loop
    /// (`discrete` false) the minima at `> epsw` (python-control does not filter a
    /// discrete loop's).
    pub fn above(&self, epsw: f64, discrete: bool) -> Self {
        Self {
            gain_crossings: self
                .gain_crossings
                .iter()
                .filter(|g| g.frequency >= epsw)
                .copied()
                .collect(),
            phase_crossings: self
                .phase_crossings
                .iter()
                .filter(|p| p.frequency > epsw)
                .copied()
                .collect(),
            stability_minima: self
                .stability_minima
                .iter()
                .filter(|m| discrete || m.frequency > epsw)
                .copied()
                .collect(),
        }
    }

    /// The least gain margin above 1 (the factor by which the gain may grow), infinite
    /// when none.
    pub fn upper_gain_margin(&self) -> f64 {
        self.gain_crossings
            .iter()
            .map(|g| g.gain_margin)
            .filter(|&g| g > 1.0)
            .fold(f64::INFINITY, f64::min)
    }

    /// The greatest gain margin below 1 (the factor by which the gain may shrink), 0
    /// when none.
    pub fn lower_gain_margin(&self) -> f64 {
        self.gain_crossings
            .iter()
            .map(|g| g.gain_margin)
            .filter(|&g| g < 1.0)
            .fold(0.0, f64::max)
    }

    /// The least delay margin over the unit-gain crossings, s (infinite when none).
    pub fn delay_margin_s(&self) -> f64 {
        self.phase_crossings
            .iter()
            .map(|p| p.delay_margin_s)
            .fold(f64::INFINITY, f64::min)
    }
}

/// Bisection of a sign change of `f` on `[lo, hi]` (`f(lo)` and `f(hi)` of opposite
/// signs, or one of them 0).
fn bisect(f: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> f64 {
    let mut f_lo = f(lo);
    if f_lo == 0.0 {
        return lo;
    }
    if f(hi) == 0.0 {
        return hi;
    }
    for _ in 0..BISECTIONS {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        let f_mid = f(mid);
        if f_mid == 0.0 {
            return mid;
        }
        if (f_mid < 0.0) == (f_lo < 0.0) {
            lo = mid;
            f_lo = f_mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Golden-section minimum of `f` on `[lo, hi]`.
fn golden_minimum(f: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> f64 {
    let ratio = 0.5 * (5f64.sqrt() - 1.0);
    let mut x1 = hi - ratio * (hi - lo);
    let mut x2 = lo + ratio * (hi - lo);
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..80 {
        if hi - lo <= 1e-14 * hi.abs().max(f64::MIN_POSITIVE) {
            break;
        }
        if f1 <= f2 {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - ratio * (hi - lo);
            f1 = f(x1);
        } else {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + ratio * (hi - lo);
            f2 = f(x2);
        }
    }
    if f1 <= f2 { x1 } else { x2 }
}

/// Whether `f` changes sign strictly between two samples (a zero at the right end
/// counts, at the left end it was counted by the previous pair), and not only in its
/// rounding: where `L` is real (or of unit gain) to the last digits over a band, as a
/// loop with a large gain at low frequency is, the samples' signs are noise.
fn sign_change(left: f64, right: f64) -> bool {
    left.is_finite()
        && right.is_finite()
        && (left * right < 0.0 || (right == 0.0 && left != 0.0))
        && left.abs().max(right.abs()) > NOISE
}

/// The gain, phase, delay and stability margins of the loop `l` closed by `u = -y`.
///
/// # Errors
/// [`ControlError::NoConvergence`] when an eigenvalue computation for the frequency
/// grid fails.
pub fn stability_margins(l: &LoopTransfer) -> Result<StabilityMargins, ControlError> {
    let grid = l.grid()?;
    let values: Vec<Complex64> = grid.iter().map(|&w| l.response(w)).collect();
    let nyquist = l.nyquist();
    // sin(arg L): changes sign where L crosses the real axis; bounded, so that the
    // bisection does not chase the magnitude.
    let imaginary = |w: f64| {
        let v = l.response(w);
        v.im / v.norm()
    };
    let log_gain = |w: f64| l.response(w).norm().ln();
    let distance = |w: f64| (l.response(w) + 1.0).norm();

    let mut gain_crossings = Vec::new();
    let mut phase_crossings = Vec::new();
    let mut stability_minima = Vec::new();
    // At frequency 0 the response of a real system is real: a crossing when it is not
    // positive (python-control counts it too); infinite at an integrator's pole.
    let at_zero = l.response(0.0);
    if at_zero.re.is_finite() && at_zero.re <= 0.0 {
        gain_crossings.push(GainCrossing {
            gain_margin: 1.0 / at_zero.norm(),
            frequency: 0.0,
        });
    }
    for i in 1..grid.len() {
        let (w0, w1) = (grid[i - 1], grid[i]);
        let (v0, v1) = (values[i - 1], values[i]);
        // The response is real at the Nyquist frequency too; python-control counts
        // crossings below it only, and so does this.
        let at_nyquist = nyquist == Some(w1);
        if !at_nyquist && sign_change(v0.im / v0.norm(), v1.im / v1.norm()) {
            let w = bisect(imaginary, w0, w1);
            let v = l.response(w);
            if v.re <= 0.0 && v.im.abs() <= CROSSING_TOLERANCE * v.norm() {
                gain_crossings.push(GainCrossing {
                    gain_margin: 1.0 / v.norm(),
                    frequency: w,
                });
            }
        }
        if !at_nyquist && sign_change(v0.norm().ln(), v1.norm().ln()) {
            let w = bisect(log_gain, w0, w1);
            let v = l.response(w);
            if (v.norm() - 1.0).abs() <= CROSSING_TOLERANCE {
                let phase_margin_deg = v.arg().to_degrees().rem_euclid(360.0) - 180.0;
                phase_crossings.push(PhaseCrossing {
                    phase_margin_deg,
                    frequency: w,
                    delay_margin_s: phase_margin_deg.rem_euclid(360.0).to_radians() / w,
                });
            }
        }
    }
    // Local minima of |1 + L|: interior ones, and for a discrete system the ends of
    // [0, Nyquist] too (python-control minimizes over the whole circle there); each
    // rising on both sides by more than rounding.
    let d: Vec<f64> = values.iter().map(|v| (v + 1.0).norm()).collect();
    let last = grid.len() - 1;
    // Samples equal to rounding are one run (where |1 + L| is flat to the last digits,
    // as near frequency 0, their order is noise): (first, last, least) indices.
    let mut runs: Vec<(usize, usize, usize)> = Vec::new();
    for i in 0..=last {
        match runs.last_mut() {
            Some((first, end, least)) if (d[i] - d[*first]).abs() <= NOISE * d[*first] => {
                *end = i;
                if d[i] < d[*least] {
                    *least = i;
                }
            }
            _ => runs.push((i, i, i)),
        }
    }
    for (k, &(first, end, least)) in runs.iter().enumerate() {
        let left = if k == 0 {
            f64::INFINITY
        } else {
            d[runs[k - 1].2]
        };
        let right = runs.get(k + 1).map_or(f64::INFINITY, |r| d[r.2]);
        let at_end = first == 0 || end == last;
        if (at_end && l.dt.is_none())
            || !d[least].is_finite()
            || left <= d[least]
            || right <= d[least]
        {
            continue;
        }
        let w = if least == 0 || least == last {
            grid[least]
        } else {
            golden_minimum(distance, grid[least - 1], grid[least + 1])
        };
        let (distance, frequency) = if distance(w) <= d[least] {
            (distance(w), w)
        } else {
            (d[least], grid[least])
        };
        stability_minima.push(StabilityMinimum {
            distance,
            frequency,
        });
    }
    Ok(StabilityMargins {
        gain_crossings,
        phase_crossings,
        stability_minima,
    })
}

/// The disk margin at one frequency: python-control's `disk_margins(..., returnall=True)`
/// for one frequency.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiskMargin {
    /// `alpha = 1 / |S + (skew - 1) / 2|` with `S = 1 / (1 + L)`.
    pub alpha: f64,
    /// The disk's gain margin, dB (infinite when the disk reaches gain 0 or infinity).
    pub gain_margin_db: f64,
    /// The disk's phase margin, degrees (infinite when the disk covers every phase).
    pub phase_margin_deg: f64,
}

impl DiskMargin {
    /// The disk margin of the loop value `l` (the loop's response at one frequency)
    /// with skew `skew` (0: balanced, 1: the sensitivity `S`, -1: the complementary
    /// sensitivity `T`).
    pub fn of_value(l: Complex64, skew: f64) -> Self {
        let s = (l + 1.0).inv();
        let alpha = 1.0 / (s + 0.5 * (skew - 1.0)).norm();
        Self::of_alpha(alpha, skew)
    }

    /// The gain and phase margins of the disk of size `alpha` and skew `skew`: the disk
    /// crosses the real axis at `gamma_min` and `gamma_max`; its gain margin is the
    /// nearer of the two in ratio, its phase margin the angle at which it crosses the
    /// unit circle.
    pub fn of_alpha(alpha: f64, skew: f64) -> Self {
        let gamma_min = (1.0 - 0.5 * alpha * (1.0 - skew)) / (1.0 + 0.5 * alpha * (1.0 + skew));
        let gamma_max = (1.0 + 0.5 * alpha * (1.0 - skew)) / (1.0 - 0.5 * alpha * (1.0 + skew));
        let (lower, upper) = (1.0 / gamma_min, gamma_max);
        // A negative end means the disk reaches past gain 0 or infinity: no gain margin
        // bounds it (NaN in the ratio's logarithm, infinite margin).
        let ratio = if lower.is_nan() || upper.is_nan() {
            f64::NAN
        } else {
            lower.min(upper)
        };
        let mut gain_margin_db = 20.0 * ratio.log10();
        if gain_margin_db.is_nan() {
            gain_margin_db = f64::INFINITY;
        }
        let phase_margin_deg = if gamma_max.is_infinite() {
            90.0
        } else {
            let cos = (1.0 + gamma_min * gamma_max) / (gamma_min + gamma_max);
            if cos.abs() >= 1.0 {
                f64::INFINITY
            } else {
                cos.acos().to_degrees()
            }
        };
        Self {
            alpha,
            gain_margin_db,
            phase_margin_deg,
        }
    }

    /// The worst of several, as python-control's `disk_margins(..., returnall=False)`:
    /// the least of each figure separately (all infinite for none).
    pub fn worst(margins: &[DiskMargin]) -> DiskMargin {
        let least = |f: fn(&DiskMargin) -> f64| {
            margins
                .iter()
                .map(f)
                .filter(|x| !x.is_nan())
                .fold(f64::INFINITY, f64::min)
        };
        DiskMargin {
            alpha: least(|m| m.alpha),
            gain_margin_db: least(|m| m.gain_margin_db),
            phase_margin_deg: least(|m| m.phase_margin_deg),
        }
    }
}

/// The disk margins of `l` at each frequency of `omega` (rad/s, not negative) with
/// skew `skew`: python-control's `disk_margins(L, omega, skew, returnall=True)` for a
/// SISO loop.
///
/// # Errors
/// [`ControlError::InvalidArgument`] for a negative or non-finite frequency or a
/// non-finite skew.
pub fn disk_margins(
    l: &LoopTransfer,
    omega: &[f64],
    skew: f64,
) -> Result<Vec<DiskMargin>, ControlError> {
    if !skew.is_finite() {
        return Err(ControlError::InvalidArgument {
            what: "skew",
            reason: format!("must be finite, got {skew}"),
        });
    }
    if let Some(w) = omega.iter().find(|w| !(w.is_finite() && **w >= 0.0)) {
        return Err(ControlError::InvalidArgument {
            what: "omega",
            reason: format!("frequencies must be finite and not negative, got {w}"),
        });
    }
    Ok(omega
        .iter()
        .map(|&w| DiskMargin::of_value(l.response(w), skew))
        .collect())
}

/// The least disk margin of `l` over all frequencies (the margins' grid, the minimum
/// refined), and the frequency where it is, rad/s.
///
/// # Errors
/// As [`disk_margins`] and [`stability_margins`].
pub fn worst_disk_margin(l: &LoopTransfer, skew: f64) -> Result<(DiskMargin, f64), ControlError> {
    let grid = l.grid()?;
    let margins = disk_margins(l, &grid, skew)?;
    let alpha = |w: f64| DiskMargin::of_value(l.response(w), skew).alpha;
    let (best, _) = margins
        .iter()
        .enumerate()
        .filter(|(_, m)| !m.alpha.is_nan())
        .min_by(|(_, x), (_, y)| x.alpha.total_cmp(&y.alpha))
        .ok_or(ControlError::InvalidArgument {
            what: "l",
            reason: "the disk margin is undefined at every frequency".into(),
        })?;
    let w = if best == 0 || best + 1 == grid.len() {
        grid[best]
    } else {
        let w = golden_minimum(alpha, grid[best - 1], grid[best + 1]);
        if alpha(w) <= margins[best].alpha {
            w
        } else {
            grid[best]
        }
    };
    Ok((DiskMargin::of_value(l.response(w), skew), w))
}
