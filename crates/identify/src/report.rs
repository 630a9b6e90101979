//! What a fit says: the parameters, the combinations the rides determine with their
//! intervals, the directions they do not see, the residuals.

use serde::Serialize;
use standstill_dynamics::nalgebra::{DMatrix, DVector};

use crate::params::{self, COMBINATIONS, N_THETA, Physical};

/// The two-sided 95 % quantile of the normal distribution.
pub const Z95: f64 = 1.959_963_984_540_054;

/// A singular value of the (weighted) Jacobian below this fraction of the largest marks
/// a direction the rides do not see.
pub const NULL_TOLERANCE: f64 = 1e-6;

/// A combination whose gradient has more than this fraction outside what the rides see
/// is not identifiable.
pub const NULL_FRACTION: f64 = 1e-3;

/// One fitted parameter of the preset.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ParameterEstimate {
    /// Its dotted name in a preset.
    pub name: String,
    /// Its value at the start.
    pub start: f64,
    /// Its fitted value.
    pub value: f64,
    /// Whether the rides determine it on its own.
    pub identifiable: bool,
    /// The 95 % interval, where identifiable.
    pub interval: Option<[f64; 2]>,
}

/// A combination of parameters and what the rides say of it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CombinationEstimate {
    /// Its name, with its unit.
    pub name: String,
    /// What it is.
    pub description: String,
    /// Its value at the start.
    pub start: f64,
    /// Its fitted value.
    pub value: f64,
    /// Whether the rides determine it.
    pub identifiable: bool,
    /// The 95 % interval, where identifiable.
    pub interval: Option<[f64; 2]>,
    /// The interval's width over the value, where identifiable.
    pub relative_width: Option<f64>,
}

/// A direction in the parameters' logarithms that the rides do not see: the product
/// `prod p_i^w_i` can change without changing any residual.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Direction {
    /// `(parameter, exponent)`, the exponents of unit norm, the small ones left out.
    pub components: Vec<(String, f64)>,
}

impl Direction {
    /// As a product, e.g. `bike.bike_mass_kg^0.71 bike.bike_com_height_m^-0.71`.
    pub fn product(&self) -> String {
        self.components
            .iter()
            .map(|(n, w)| format!("{n}^{w:+.2}"))
            .collect::<Vec<_>>()
            .join(" ")
    }
}

/// One channel's residual.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ChannelResidual {
    /// The channel.
    pub channel: String,
    /// Its unit.
    pub unit: String,
    /// The residual's RMS over the segments kept, in the unit.
    pub rms: f64,
}

/// The whole outcome.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Identification {
    /// The fitted parameters.
    pub parameters: Vec<ParameterEstimate>,
    /// The combinations.
    pub combinations: Vec<CombinationEstimate>,
    /// The directions the rides do not see.
    pub unidentifiable: Vec<Direction>,
    /// The residuals.
    pub residuals: Vec<ChannelResidual>,
    /// The gyro's fitted bias, rad/s.
    pub gyro_bias_rad_s: f64,
    /// The current sense's fitted offset, A.
    pub current_offset_a: f64,
    /// Segments fitted.
    pub segments_used: usize,
    /// Segments left out because the model did not fit them (a push, a hand).
    pub segments_dropped: usize,
    /// Residual rows (four values each).
    pub rows: usize,
    /// The residuals' variance factor, the weighted sum of squares over its degrees of
    /// freedom (about 1 when the model and the noise figures fit).
    pub variance_factor: f64,
    /// The optimizer's evaluations, over both passes.
    pub evaluations: usize,
    /// How the last pass stopped.
    pub termination: String,
    /// Whether the optimizer counts that as converged (when not, the values are where
    /// it stopped, and the intervals are those of that point).
    pub converged: bool,
    /// The fitted bicycle, as a preset (see [`crate::fitted_preset`]).
    #[serde(skip)]
    pub fitted: Physical,
}

impl Identification {
    /// The combination called `name`.
    pub fn combination(&self, name: &str) -> Option<&CombinationEstimate> {
        self.combinations.iter().find(|c| c.name == name)
    }

    /// The parameter called `name` (dotted).
    pub fn parameter(&self, name: &str) -> Option<&ParameterEstimate> {
        self.parameters.iter().find(|p| p.name == name)
    }

    /// The report as text, a line a fact.
    pub fn text(&self) -> String {
        let mut out = String::new();
        let push = |out: &mut String, line: String| {
            out.push_str(&line);
            out.push('\n');
        };
        push(
            &mut out,
            format!(
                "fitted {} segments ({} rows; {} left out as not the model's), variance factor {:.2}, {}",
                self.segments_used,
                self.rows,
                self.segments_dropped,
                self.variance_factor,
                self.termination
            ),
        );
        push(
            &mut out,
            "identifiable combinations (95 % intervals):".into(),
        );
        for c in &self.combinations {
            match (c.interval, c.relative_width) {
                (Some([lo, hi]), Some(w)) => push(
                    &mut out,
                    format!(
                        "  {:<30} {:>12.6} in [{:.6}, {:.6}] ({:.2} % wide; start {:.6})",
                        c.name,
                        c.value,
                        lo,
                        hi,
                        100.0 * w,
                        c.start
                    ),
                ),
                _ => push(
                    &mut out,
                    format!("  {:<30} not identifiable from these rides", c.name),
                ),
            }
        }
        push(&mut out, "parameters:".into());
        for p in &self.parameters {
            let what = match p.interval {
                Some([lo, hi]) => format!("in [{lo:.6}, {hi:.6}]"),
                None => "not identifiable alone (kept near the start)".into(),
            };
            push(
                &mut out,
                format!(
                    "  {:<36} {:>12.6} {what} (start {:.6})",
                    p.name, p.value, p.start
                ),
            );
        }
        if !self.unidentifiable.is_empty() {
            push(
                &mut out,
                "not seen by these rides (any value of these products fits):".into(),
            );
            for d in &self.unidentifiable {
                push(&mut out, format!("  {}", d.product()));
            }
        }
        push(&mut out, "residual RMS:".into());
        for r in &self.residuals {
            push(
                &mut out,
                format!("  {:<8} {:.3e} {}", r.channel, r.rms, r.unit),
            );
        }
        push(
            &mut out,
            format!(
                "gyro bias {:.3e} rad/s, current offset {:.3e} A",
                self.gyro_bias_rad_s, self.current_offset_a
            ),
        );
        out
    }
}

/// The rides' information in the parameters: the eigen-decomposition of `J^T J`,
/// split into what they see and what they do not.
pub struct Information {
    /// Unit eigenvectors the rides see, with their eigenvalues.
    pub seen: Vec<(DVector<f64>, f64)>,
    /// Unit eigenvectors they do not.
    pub unseen: Vec<DVector<f64>>,
    /// The residuals' variance factor.
    pub variance_factor: f64,
}

impl Information {
    /// From the projected, weighted Jacobian and the data's sum of squares with its
    /// degrees of freedom.
    pub fn of(jacobian: &DMatrix<f64>, sum_of_squares: f64, dof: f64) -> Self {
        let normal = jacobian.transpose() * jacobian;
        let eigen = normal.symmetric_eigen();
        let largest = eigen.eigenvalues.iter().fold(0.0f64, |a, &b| a.max(b));
        let mut seen = Vec::new();
        let mut unseen = Vec::new();
        for (k, &lambda) in eigen.eigenvalues.iter().enumerate() {
            let v = eigen.eigenvectors.column(k).into_owned();
            if lambda > largest * NULL_TOLERANCE * NULL_TOLERANCE {
                seen.push((v, lambda));
            } else {
                unseen.push(v);
            }
        }
        Self {
            seen,
            unseen,
            variance_factor: if dof > 0.0 {
                sum_of_squares / dof
            } else {
                f64::NAN
            },
        }
    }

    /// For a quantity with gradient `g` in the parameter vector: `Some(variance)` when
    /// the rides see it, `None` when part of it lies where they do not.
    pub fn variance(&self, g: &DVector<f64>) -> Option<f64> {
        let norm = g.norm();
        if norm == 0.0 {
            return None;
        }
        let unseen: f64 = self
            .unseen
            .iter()
            .map(|v| v.dot(g).powi(2))
            .sum::<f64>()
            .sqrt();
        if unseen > NULL_FRACTION * norm {
            return None;
        }
        let var: f64 = self.seen.iter().map(|(v, l)| v.dot(g).powi(2) / l).sum();
        Some(var * self.variance_factor.max(0.0))
    }

    /// The unseen directions restricted to the physical parameters, in their names.
    pub fn directions(&self) -> Vec<Direction> {
        self.unseen
            .iter()
            .map(|v| {
                let phys = v.rows(0, params::FITTED.len()).into_owned();
                let norm = phys.norm().max(f64::MIN_POSITIVE);
                // A sign that makes the largest exponent positive, for a stable text.
                let largest = phys
                    .iter()
                    .copied()
                    .fold(0.0f64, |a, b| if b.abs() > a.abs() { b } else { a });
                let sign = if largest < 0.0 { -1.0 } else { 1.0 };
                Direction {
                    components: params::FITTED
                        .iter()
                        .zip(phys.iter())
                        .filter(|(_, w)| (*w / norm).abs() >= 0.05)
                        .map(|(n, w)| ((*n).to_owned(), sign * w / norm))
                        .collect(),
                }
            })
            .filter(|d| !d.components.is_empty())
            .collect()
    }
}

/// The gradient of `ln c(theta)` by central differences.
fn log_gradient(
    base: &Physical,
    theta: &[f64; N_THETA],
    c: impl Fn(&Physical) -> f64,
) -> DVector<f64> {
    let step = 1e-6;
    DVector::from_fn(N_THETA, |j, _| {
        let mut up = *theta;
        let mut down = *theta;
        up[j] += step;
        down[j] -= step;
        (c(&base.at(&up)).ln() - c(&base.at(&down)).ln()) / (2.0 * step)
    })
}

/// The interval `[value e^-z s, value e^z s]` of a positive quantity whose logarithm
/// has variance `var`, and its relative width.
fn interval(value: f64, var: f64) -> ([f64; 2], f64) {
    let s = var.sqrt();
    let lo = value * (-Z95 * s).exp();
    let hi = value * (Z95 * s).exp();
    ([lo, hi], (hi - lo) / value)
}

/// The parameters' and combinations' estimates at `theta`.
pub fn estimates(
    base: &Physical,
    start: &[f64; N_THETA],
    theta: &[f64; N_THETA],
    info: &Information,
) -> (Vec<ParameterEstimate>, Vec<CombinationEstimate>) {
    let fitted = base.at(theta);
    let start_values = base.at(start).values();
    let values = fitted.values();
    let parameters = params::FITTED
        .iter()
        .enumerate()
        .map(|(i, name)| {
            let mut g = DVector::zeros(N_THETA);
            g[i] = 1.0;
            let interval = info.variance(&g).map(|v| interval(values[i], v).0);
            ParameterEstimate {
                name: (*name).to_owned(),
                start: start_values[i],
                value: values[i],
                identifiable: interval.is_some(),
                interval,
            }
        })
        .collect();
    let combinations = COMBINATIONS
        .iter()
        .map(|c| {
            let value = (c.value)(&fitted);
            let g = log_gradient(base, theta, c.value);
            let found = info.variance(&g).map(|v| interval(value, v));
            CombinationEstimate {
                name: c.name.to_owned(),
                description: c.description.to_owned(),
                start: (c.value)(&base.at(start)),
                value,
                identifiable: found.is_some(),
                interval: found.map(|f| f.0),
                relative_width: found.map(|f| f.1),
            }
        })
        .collect();
    (parameters, combinations)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A Jacobian whose first two columns are equal (the residuals see only the sum of
    /// those two logarithms, as they see only `M H`) and the others independent.
    fn product_only() -> DMatrix<f64> {
        DMatrix::from_fn(200, N_THETA, |i, j| {
            let t = i as f64 * 0.05;
            match j {
                0 | 1 => t.sin(),
                _ => (t * (j as f64 + 1.3)).cos() + 0.1 * j as f64,
            }
        })
    }

    #[test]
    fn a_product_is_seen_and_its_factors_are_not() {
        let j = product_only();
        let info = Information::of(
            &j,
            200.0 - N_THETA as f64 + 1.0,
            200.0 - N_THETA as f64 + 1.0,
        );
        assert_eq!(info.unseen.len(), 1);
        let mut alone = DVector::zeros(N_THETA);
        alone[0] = 1.0;
        assert!(info.variance(&alone).is_none());
        // The product's logarithm is seen; its variance is that of a fit of one column
        // `a` = the shared one, whose coefficient is the sum: the oracle by least
        // squares on the independent columns with the two merged.
        let mut sum = DVector::zeros(N_THETA);
        sum[0] = 1.0;
        sum[1] = 1.0;
        let var = info.variance(&sum).expect("seen");
        let merged = j.clone().remove_column(1);
        let inverse = (merged.transpose() * &merged)
            .try_inverse()
            .expect("full rank");
        assert!(
            (var - inverse[(0, 0)]).abs() < 1e-9 * inverse[(0, 0)],
            "{var} {}",
            inverse[(0, 0)]
        );
        // The direction is reported with opposite exponents on the two.
        let d = &info.directions()[0];
        let w: Vec<f64> = d.components.iter().map(|(_, w)| *w).collect();
        assert_eq!(d.components.len(), 2);
        assert!((w[0] + w[1]).abs() < 1e-9 && (w[0].abs() - 0.5f64.sqrt()).abs() < 1e-9);
    }

    #[test]
    fn an_interval_is_symmetric_in_the_logarithm() {
        let ([lo, hi], width) = interval(2.0, 0.01f64.powi(2));
        assert!(((hi / 2.0).ln() - Z95 * 0.01).abs() < 1e-12);
        assert!(((2.0 / lo).ln() - Z95 * 0.01).abs() < 1e-12);
        assert!((width - (hi - lo) / 2.0).abs() < 1e-15);
    }
}
