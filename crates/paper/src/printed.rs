//! The paper's printed discrete plant (read from the preset) and its sampled simulation.

use nalgebra::{SMatrix, SVector};
use standstill_control::ControlError;
use standstill_control::simulation::{Termination, Trajectory};
use standstill_dynamics::Preset;

use crate::presets::dlqr_study;

/// The paper's printed discrete motor-model plant (its implementation section), state
/// `[x_r, x_r', n, n', U]`, input the voltage, as `preset`'s `[dlqr.printed_plant]`
/// holds it.
///
/// # Example
/// ```
/// # use standstill_dynamics::builtin_preset;
/// let (a, b) = standstill_paper::printed_plant(&builtin_preset("small-bike-lateral")?)?;
/// assert_eq!((a[(3, 0)], b[4]), (-1.0151, 0.0518));
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
///
/// # Errors
/// A preset without a DLQR study or without a printed plant.
pub fn printed_plant(
    preset: &Preset,
) -> Result<(SMatrix<f64, 5, 5>, SMatrix<f64, 5, 1>), ControlError> {
    let plant = dlqr_study(preset)?.printed_plant.as_ref().ok_or_else(|| {
        ControlError::InvalidArgument {
            what: "preset",
            reason: format!("`{}` has no [dlqr.printed_plant]", preset.name),
        }
    })?;
    // The preset checked the shape on load; the fallback only guards a hand-built one.
    let bad_shape = || ControlError::InvalidArgument {
        what: "preset",
        reason: format!("`{}`: dlqr.printed_plant must be 5x5 and 5x1", preset.name),
    };
    if plant.a.len() != 5 || plant.a.iter().any(|row| row.len() != 5) || plant.b.len() != 5 {
        return Err(bad_shape());
    }
    let a = SMatrix::<f64, 5, 5>::from_fn(|i, j| plant.a[i][j]);
    let b = SMatrix::<f64, 5, 1>::from_column_slice(&plant.b);
    Ok((a, b))
}

/// The paper's printed discrete plant under `u = sat(-K x)` from `x0`, sample by sample
/// over `steps` periods of `dt_s`, stopping at |roll| > `max_roll_rad`.
#[allow(clippy::too_many_arguments)]
pub fn simulate_discrete_linear(
    a: &SMatrix<f64, 5, 5>,
    b: &SMatrix<f64, 5, 1>,
    k: &SMatrix<f64, 1, 5>,
    x0: &SVector<f64, 5>,
    dt_s: f64,
    steps: usize,
    voltage_limit_v: f64,
    max_roll_rad: f64,
) -> (Trajectory<5, 1>, Termination) {
    let mut tr = Trajectory::with_capacity(steps + 1);
    let mut x = *x0;
    let mut termination = Termination::Completed;
    for i in 0..=steps {
        let t = i as f64 * dt_s;
        let u = (-(k * x)).map(|v| v.clamp(-voltage_limit_v, voltage_limit_v));
        tr.push(t, x, u);
        if x.iter().any(|v| !v.is_finite()) {
            termination = Termination::NonFinite { t_s: t };
            break;
        }
        if x[0].abs() > max_roll_rad {
            termination = Termination::RollLimit { t_s: t };
            break;
        }
        x = a * x + b * u;
    }
    (tr, termination)
}
