//! The adaptive integrator as it was before dense output (commit 4e2b1f6 of
//! `crates/dynamics/src/integrate.rs`, checks of the arguments left out): it shortens
//! every step to land on the next grid time. The oracle that `land_on_grid: true` must
//! reproduce bit for bit.
#![allow(dead_code, clippy::all)]

use nalgebra::SVector;
use standstill_dynamics::{DopriOptions, DopriStats, DynamicsError, Model};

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

/// Step-size control: safety factor and bounds of the change per step.
const SAFETY: f64 = 0.9;
const FAC_MIN: f64 = 0.2;
const FAC_MAX: f64 = 10.0;

pub fn dopri5_landing<M, F, const NX: usize, const NU: usize>(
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
    if x0.iter().any(|v| !v.is_finite()) {
        return Err(DynamicsError::NonFinite { what: "x0" });
    }
    let DopriOptions {
        rtol,
        atol,
        h_min,
        h_max,
        max_steps,
        ..
    } = *options;
    let mut stats = DopriStats::default();
    let mut out = Vec::with_capacity(t_grid.len());
    out.push(*x0);
    let Some((&t_start, targets)) = t_grid.split_first() else {
        // check_grid rejects an empty grid.
        return Ok((out, stats));
    };
    let mut rhs = |t: f64, x: &SVector<f64, NX>, stats: &mut DopriStats| {
        stats.evaluations += 1;
        let input = u(t, x);
        model.f(x, &input)
    };
    let scaled_rms = |v: &SVector<f64, NX>, x_a: &SVector<f64, NX>, x_b: &SVector<f64, NX>| {
        let mut sum = 0.0;
        for i in 0..NX {
            let scale = atol + rtol * x_a[i].abs().max(x_b[i].abs());
            let r = v[i] / scale;
            sum += r * r;
        }
        (sum / NX as f64).sqrt()
    };

    let mut t = t_start;
    let mut x = *x0;
    let mut k1 = rhs(t, &x, &mut stats);
    let mut h = match options.h_init {
        Some(h) => h,
        None => {
            // Hairer, Norsett & Wanner, II.4: a step whose Euler error is about the tolerance.
            let d0 = scaled_rms(&x, &x, &x);
            let d1 = scaled_rms(&k1, &x, &x);
            let h0 = if d0 < 1e-5 || d1 < 1e-5 {
                1e-6
            } else {
                0.01 * d0 / d1
            };
            let h0 = h0.min(h_max);
            let x1 = x + k1 * h0;
            let f1 = rhs(t + h0, &x1, &mut stats);
            let d2 = scaled_rms(&(f1 - k1), &x, &x) / h0;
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

    for &target in targets {
        while t < target {
            if stats.accepted + stats.rejected >= max_steps {
                return Err(DynamicsError::TooManySteps { t, max_steps });
            }
            if h < h_min {
                return Err(DynamicsError::StepTooSmall { t, h, h_min });
            }
            let remaining = target - t;
            // Land on the grid time; stretch by up to 1 % rather than leave a sliver.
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
            let err = scaled_rms(&error, &x, &x_new);

            if err.is_finite() && err <= 1.0 {
                stats.accepted += 1;
                t = t_new;
                x = x_new;
                k1 = k7;
                if x.iter().any(|v| !v.is_finite()) || k1.iter().any(|v| !v.is_finite()) {
                    return Err(DynamicsError::NonFiniteState { t });
                }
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
        out.push(x);
    }
    Ok((out, stats))
}
