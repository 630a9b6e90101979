//! Integrators: fixed-step RK4 with a zero-order-hold input, and adaptive
//! Dormand-Prince 5(4) for analysis.

use nalgebra::SVector;

use crate::{DynamicsError, Model};

/// One classical Runge-Kutta step of length `dt` with the input held constant (ZOH).
///
/// Four evaluations of `f`, no allocation, deterministic: what the simulator and the
/// daemon use. The local error is `O(dt^5)`, the global error `O(dt^4)`.
///
/// # Example
/// ```
/// # use standstill_dynamics::{builtin_preset, rk4_step, BikeParams, LateralBike};
/// # use standstill_dynamics::nalgebra::{Vector1, Vector4};
/// let BikeParams::Lateral(p) = builtin_preset("small-bike-lateral")?.bike else { unreachable!() };
/// let bike = LateralBike::new(p);
/// let mut x = Vector4::new(0.0, 30f64.to_radians(), 0.0, 0.0);
/// for _ in 0..100 {
///     x = rk4_step(&bike, &x, &Vector1::new(0.0), 1e-3);
/// }
/// assert!(x[0] > 0.0); // it rolled on
/// # Ok::<(), standstill_dynamics::DynamicsError>(())
/// ```
#[inline]
pub fn rk4_step<M, const NX: usize, const NU: usize>(
    model: &M,
    x: &SVector<f64, NX>,
    u: &SVector<f64, NU>,
    dt: f64,
) -> SVector<f64, NX>
where
    M: Model<NX, NU> + ?Sized,
{
    let half = 0.5 * dt;
    let k1 = model.f(x, u);
    let k2 = model.f(&(x + k1 * half), u);
    let k3 = model.f(&(x + k2 * half), u);
    let k4 = model.f(&(x + k3 * dt), u);
    x + (k1 + (k2 + k3) * 2.0 + k4) * (dt / 6.0)
}

/// Settings of [`dopri5`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DopriOptions {
    /// Relative tolerance (> 0).
    pub rtol: f64,
    /// Absolute tolerance (> 0).
    pub atol: f64,
    /// First step to try, s; `None` picks one.
    pub h_init: Option<f64>,
    /// Smallest step allowed, s; a smaller one is [`DynamicsError::StepTooSmall`].
    pub h_min: f64,
    /// Largest step allowed, s.
    pub h_max: f64,
    /// Step budget; past it, [`DynamicsError::TooManySteps`].
    pub max_steps: usize,
    /// How the output times are reached.
    ///
    /// `false` (the default), dense output: the integrator steps at its own pace, stops
    /// only at the last grid time, and interpolates every other grid time from the
    /// accepted step that covers it (the Dormand-Prince continuous extension, fourth
    /// order; the interpolation error is of the order of the tolerance). Cheap on a
    /// dense grid: the number of steps does not grow with the number of output times.
    ///
    /// `true`, landing: every step that would pass a grid time is shortened to end on
    /// it, so that no step straddles a grid time. Choose it when the input jumps at
    /// grid times (a zero-order hold read from `t`, a switch): with dense output a step
    /// across the jump would smear it. It costs at least one step per output time.
    pub land_on_grid: bool,
}

impl Default for DopriOptions {
    fn default() -> Self {
        Self {
            rtol: 1e-9,
            atol: 1e-12,
            h_init: None,
            h_min: 1e-12,
            h_max: f64::INFINITY,
            max_steps: 10_000_000,
            land_on_grid: false,
        }
    }
}

/// What an adaptive integration cost.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DopriStats {
    /// Accepted steps.
    pub accepted: usize,
    /// Rejected steps.
    pub rejected: usize,
    /// Evaluations of `f`.
    pub evaluations: usize,
}

// Dormand-Prince 5(4) tableau (Dormand & Prince 1980; Hairer, Norsett & Wanner, table 5.2).
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
// Fifth-order weights (also the last row of A: first same as last).
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
// Fifth minus fourth order weights: the embedded error estimate.
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
// The continuous extension of Shampine (1986) in the form of Hairer, Norsett & Wanner's
// DOPRI5 (II.6, its routine CONTD5): over a step from `(t, y)` of length `h`, with
// `theta = (t* - t) / h`, `theta1 = 1 - theta`, `dy = y_new - y`, `b = h k1 - dy`,
//   y(t*) = y + theta (dy + theta1 (b + theta ((dy - h k7 - b) + theta1 h sum D_i k_i))).
// It matches `y`, `y_new` and the slopes `k1`, `k7` at both ends, and is of order 4.
// (scipy's RK45 uses the same interpolant; these are the last column of its matrix P.)
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

/// Step-size control: safety factor and bounds of the change per step.
const SAFETY: f64 = 0.9;
const FAC_MIN: f64 = 0.2;
const FAC_MAX: f64 = 10.0;

/// The RMS norm of `v` scaled componentwise by `atol + rtol * max(|x_a|, |x_b|)`.
#[inline(always)]
fn scaled_rms<const NX: usize>(
    v: &SVector<f64, NX>,
    x_a: &SVector<f64, NX>,
    x_b: &SVector<f64, NX>,
    rtol: f64,
    atol: f64,
) -> f64 {
    let mut sum = 0.0;
    for i in 0..NX {
        let scale = atol + rtol * x_a[i].abs().max(x_b[i].abs());
        let r = v[i] / scale;
        sum += r * r;
    }
    (sum / NX as f64).sqrt()
}

/// The continuous extension over one accepted step, ready to evaluate.
struct Interpolant<const NX: usize> {
    t: f64,
    h: f64,
    y: SVector<f64, NX>,
    dy: SVector<f64, NX>,
    b: SVector<f64, NX>,
    c: SVector<f64, NX>,
    d: SVector<f64, NX>,
}

impl<const NX: usize> Interpolant<NX> {
    /// The state at `t_out`, inside the step.
    #[inline(always)]
    fn at(&self, t_out: f64) -> SVector<f64, NX> {
        let theta = (t_out - self.t) / self.h;
        let theta1 = 1.0 - theta;
        self.y + (self.dy + (self.b + (self.c + self.d * theta1) * theta) * theta1) * theta
    }
}

/// Adaptive Dormand-Prince 5(4) from `x0` at `t_grid[0]`, returning the state at every
/// time of `t_grid` (increasing). The input is `u(t, x)`, so it may be state feedback;
/// it is evaluated only at the stages of the steps, never at an output time between
/// them.
///
/// The step is controlled on the RMS norm of the embedded error scaled by
/// `atol + rtol * |x|`, and the seventh stage is reused as the next step's first (FSAL).
/// How the grid is reached is [`DopriOptions::land_on_grid`]:
///
/// - dense output (the default): the steps go at their own pace and only the last one is
///   shortened to end on the last grid time (as `t_bound` in scipy's `solve_ivp`); every
///   other grid time is interpolated by the fourth-order continuous extension of the
///   step that covers it, and a grid time that a step ends on exactly gets that step's
///   state. A 1 kHz grid costs no more steps than a single end time.
/// - landing: steps are shortened to end exactly on every grid time, so an input that
///   switches at grid times (like a zero-order hold) is integrated exactly, at the cost
///   of at least one step per output time.
///
/// # Errors
/// Bad tolerances or grid, non-finite state, [`DynamicsError::StepTooSmall`],
/// [`DynamicsError::TooManySteps`].
///
/// - [`DynamicsError::InvalidArgument`]: `rtol` or `atol` not finite and > 0, `h_min`
///   negative or not finite, `h_max` not > 0 or below `h_min`, `h_init` not finite and
///   > 0, `max_steps` zero, `t_grid` empty, not finite or not strictly increasing.
/// - [`DynamicsError::NonFinite`]: `x0` has a NaN or infinite entry.
/// - [`DynamicsError::NonFiniteState`]: the solution became non-finite (a blow-up).
///
/// # Example
/// ```
/// # use standstill_dynamics::{builtin_preset, dopri5, BikeParams, DopriOptions, LateralBike, Model};
/// # use standstill_dynamics::nalgebra::{Vector1, Vector4};
/// let BikeParams::Lateral(p) = builtin_preset("small-bike-lateral")?.bike else { unreachable!() };
/// let bike = LateralBike::new(p);
/// let x0 = Vector4::new(0.05, 0.0, 0.0, 0.0);
/// // 1 s at 1 kHz: dense output steps at its own pace and interpolates.
/// let grid: Vec<f64> = (0..=1000).map(|i| 1e-3 * i as f64).collect();
/// let options = DopriOptions { rtol: 1e-11, atol: 1e-12, ..DopriOptions::default() };
/// let (xs, stats) = dopri5(&bike, &x0, |_t, _x| Vector1::new(0.0), &grid, &options)?;
/// assert_eq!(xs.len(), grid.len());
/// // Unforced, the energy is a first integral.
/// let e0 = bike.energy(&x0);
/// assert!(xs.iter().all(|x| ((bike.energy(x) - e0) / e0).abs() < 1e-9));
/// // Landing on every grid time costs at least a step per output time.
/// let landing = DopriOptions { land_on_grid: true, ..options };
/// let (_, landed) = dopri5(&bike, &x0, |_t, _x| Vector1::new(0.0), &grid, &landing)?;
/// assert!(landed.accepted >= 1000 && stats.accepted < 500);
/// # Ok::<(), standstill_dynamics::DynamicsError>(())
/// ```
pub fn dopri5<M, F, const NX: usize, const NU: usize>(
    model: &M,
    x0: &SVector<f64, NX>,
    mut u: F,
    t_grid: &[f64],
    options: &DopriOptions,
) -> Result<(Vec<SVector<f64, NX>>, DopriStats), DynamicsError>
where
    M: Model<NX, NU> + ?Sized,
    F: FnMut(f64, &SVector<f64, NX>) -> SVector<f64, NU>,
{
    check_options(options)?;
    check_grid(t_grid)?;
    if x0.iter().any(|v| !v.is_finite()) {
        return Err(DynamicsError::NonFinite { what: "x0" });
    }
    let DopriOptions {
        rtol,
        atol,
        h_min,
        h_max,
        max_steps,
        land_on_grid,
        ..
    } = *options;
    let mut stats = DopriStats::default();
    let mut out = Vec::with_capacity(t_grid.len());
    out.push(*x0);
    let (Some(&t_start), Some(&t_end)) = (t_grid.first(), t_grid.last()) else {
        // check_grid rejects an empty grid.
        return Ok((out, stats));
    };
    let mut rhs = |t: f64, x: &SVector<f64, NX>, stats: &mut DopriStats| {
        stats.evaluations += 1;
        let input = u(t, x);
        model.f(x, &input)
    };
    let norm = |v: &SVector<f64, NX>, x_a: &SVector<f64, NX>, x_b: &SVector<f64, NX>| {
        scaled_rms(v, x_a, x_b, rtol, atol)
    };

    let mut t = t_start;
    let mut x = *x0;
    let mut k1 = rhs(t, &x, &mut stats);
    let mut h = match options.h_init {
        Some(h) => h,
        None => {
            // Hairer, Norsett & Wanner, II.4: a step whose Euler error is about the tolerance.
            let d0 = norm(&x, &x, &x);
            let d1 = norm(&k1, &x, &x);
            let h0 = if d0 < 1e-5 || d1 < 1e-5 {
                1e-6
            } else {
                0.01 * d0 / d1
            };
            let h0 = h0.min(h_max);
            let x1 = x + k1 * h0;
            let f1 = rhs(t + h0, &x1, &mut stats);
            let d2 = norm(&(f1 - k1), &x, &x) / h0;
            let h1 = if d1.max(d2) <= 1e-15 {
                (h0 * 1e-3).max(1e-6)
            } else {
                (0.01 / d1.max(d2)).powf(0.2)
            };
            (100.0 * h0).min(h1)
        }
    }
    .min(h_max)
    .max(h_min);

    // The index of the next grid time to output.
    let mut next = 1;
    while next < t_grid.len() {
        // Where the step must not pass: the next grid time when landing, else the end.
        let target = if land_on_grid { t_grid[next] } else { t_end };
        if stats.accepted + stats.rejected >= max_steps {
            return Err(DynamicsError::TooManySteps { t, max_steps });
        }
        if h < h_min {
            return Err(DynamicsError::StepTooSmall { t, h, h_min });
        }
        let remaining = target - t;
        // Land on the target; stretch by up to 1 % rather than leave a sliver.
        let lands = 1.01 * h >= remaining;
        let step = if lands { remaining } else { h };

        let x2 = x + k1 * (A21 * step);
        let k2 = rhs(t + C2 * step, &x2, &mut stats);
        let x3 = x + (k1 * A31 + k2 * A32) * step;
        let k3 = rhs(t + C3 * step, &x3, &mut stats);
        let x4 = x + (k1 * A41 + k2 * A42 + k3 * A43) * step;
        let k4 = rhs(t + C4 * step, &x4, &mut stats);
        let x5 = x + (k1 * A51 + k2 * A52 + k3 * A53 + k4 * A54) * step;
        let k5 = rhs(t + C5 * step, &x5, &mut stats);
        let x6 = x + (k1 * A61 + k2 * A62 + k3 * A63 + k4 * A64 + k5 * A65) * step;
        let k6 = rhs(t + step, &x6, &mut stats);
        let x_new = x + (k1 * A71 + k3 * A73 + k4 * A74 + k5 * A75 + k6 * A76) * step;
        let t_new = if lands { target } else { t + step };
        let k7 = rhs(t_new, &x_new, &mut stats);
        let error = (k1 * E1 + k3 * E3 + k4 * E4 + k5 * E5 + k6 * E6 + k7 * E7) * step;
        let err = norm(&error, &x, &x_new);

        if err.is_finite() && err <= 1.0 {
            stats.accepted += 1;
            if x_new.iter().any(|v| !v.is_finite()) || k7.iter().any(|v| !v.is_finite()) {
                return Err(DynamicsError::NonFiniteState { t: t_new });
            }
            if land_on_grid {
                if lands {
                    out.push(x_new);
                    next += 1;
                }
            } else {
                if t_grid.get(next).is_some_and(|&t_out| t_out < t_new) {
                    // Grid times inside the step: from its continuous extension, built
                    // once per step and only for a step that covers one.
                    let dy = x_new - x;
                    let b = k1 * step - dy;
                    let interpolant = Interpolant {
                        t,
                        h: step,
                        y: x,
                        dy,
                        b,
                        c: dy - k7 * step - b,
                        d: (k1 * D1 + k3 * D3 + k4 * D4 + k5 * D5 + k6 * D6 + k7 * D7) * step,
                    };
                    while let Some(&t_out) = t_grid.get(next).filter(|&&t_out| t_out < t_new) {
                        out.push(interpolant.at(t_out));
                        next += 1;
                    }
                }
                // A grid time the step ends on exactly (the last one, which the final
                // step lands on, among them) gets the step's own state.
                if t_grid.get(next) == Some(&t_new) {
                    out.push(x_new);
                    next += 1;
                }
            }
            t = t_new;
            x = x_new;
            k1 = k7;
            let fac = if err == 0.0 {
                FAC_MAX
            } else {
                (SAFETY * err.powf(-0.2)).clamp(FAC_MIN, FAC_MAX)
            };
            let proposal = step * fac;
            // A step shortened to land on the grid says little about the next one.
            h = if lands { proposal.max(h) } else { proposal }.min(h_max);
        } else {
            stats.rejected += 1;
            let fac = if err.is_finite() {
                (SAFETY * err.powf(-0.2)).clamp(FAC_MIN, 1.0)
            } else {
                FAC_MIN
            };
            h = step * fac;
        }
    }
    Ok((out, stats))
}

fn check_options(o: &DopriOptions) -> Result<(), DynamicsError> {
    let bad =
        |what: &'static str, reason: String| Err(DynamicsError::InvalidArgument { what, reason });
    if !(o.rtol.is_finite() && o.rtol > 0.0) {
        return bad("rtol", format!("must be finite and > 0, got {}", o.rtol));
    }
    if !(o.atol.is_finite() && o.atol > 0.0) {
        return bad("atol", format!("must be finite and > 0, got {}", o.atol));
    }
    if !(o.h_min.is_finite() && o.h_min >= 0.0) {
        return bad("h_min", format!("must be finite and >= 0, got {}", o.h_min));
    }
    if o.h_max.is_nan() || o.h_max <= 0.0 || o.h_max < o.h_min {
        return bad(
            "h_max",
            format!("must be > 0 and >= h_min = {}, got {}", o.h_min, o.h_max),
        );
    }
    if let Some(h) = o.h_init {
        if !(h.is_finite() && h > 0.0) {
            return bad("h_init", format!("must be finite and > 0, got {h}"));
        }
    }
    if o.max_steps == 0 {
        return bad("max_steps", "must be > 0".to_owned());
    }
    Ok(())
}

fn check_grid(t_grid: &[f64]) -> Result<(), DynamicsError> {
    let bad = |reason: String| {
        Err(DynamicsError::InvalidArgument {
            what: "t_grid",
            reason,
        })
    };
    if t_grid.is_empty() {
        return bad("must hold at least the initial time".to_owned());
    }
    if let Some((i, t)) = t_grid.iter().enumerate().find(|(_, t)| !t.is_finite()) {
        return bad(format!("entry {i} is not finite: {t}"));
    }
    if let Some(i) = t_grid.windows(2).position(|w| w[1] <= w[0]) {
        return bad(format!(
            "must be strictly increasing, but t[{}] = {} follows t[{i}] = {}",
            i + 1,
            t_grid[i + 1],
            t_grid[i]
        ));
    }
    Ok(())
}
