//! The gains the loop uses: synthesized by [`digital_lqr`] on the linearized,
//! discretized motor model of the configured preset, or given explicitly; checked for
//! closed-loop stability either way.

use nalgebra::{DMatrix, SMatrix, SVector, Vector1, Vector5};
use standstill_control::Complex64;
use standstill_control::analysis::{eigenvalues, spectral_radius};
use standstill_control::digital::digital_lqr;
use standstill_control::margins::{LoopTransfer, stability_margins, worst_disk_margin};
use standstill_dynamics::{LateralBike, Preset, WithMotor, builtin_preset, discrete_linearization};
use std::path::Path;

use crate::ControllerError;
use crate::config::LoadedConfig;
use crate::safety::SafetyLimits;
use crate::step::ControllerParams;

/// Where the gains came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GainSource {
    /// `dlqr` from the configured weights.
    Dlqr,
    /// Given explicitly in the configuration.
    Explicit,
}

/// The result of start-up synthesis: the gains and the evidence that they stabilize the
/// linearized plant.
#[derive(Debug, Clone, PartialEq)]
pub struct Synthesis {
    /// The preset the plant came from.
    pub preset: Preset,
    /// The gain row `K` (the law is `V = -K x`).
    pub gains: [f64; 5],
    /// How `gains` was obtained.
    pub source: GainSource,
    /// The discrete plant `A` at the loop's period.
    pub a_discrete: DMatrix<f64>,
    /// The discrete plant `B` at the loop's period.
    pub b_discrete: DMatrix<f64>,
    /// Eigenvalues of `A - B K`.
    pub closed_loop_eigenvalues: Vec<Complex64>,
    /// Their largest modulus (< 1 for a stable loop).
    pub spectral_radius: f64,
    /// The loop's period, s.
    pub dt_s: f64,
}

/// Loads the preset a configuration names: a built-in name, or a `.toml` path relative
/// to the configuration file.
///
/// # Errors
/// [`ControllerError::Preset`] naming the configuration file.
pub fn load_preset(loaded: &LoadedConfig) -> Result<Preset, ControllerError> {
    let name = loaded.config.preset.as_str();
    let result = if name.ends_with(".toml") {
        let path = Path::new(name);
        let path = if path.is_absolute() {
            path.to_path_buf()
        } else {
            loaded.base_dir.join(path)
        };
        Preset::load(&path)
    } else {
        builtin_preset(name)
    };
    result.map_err(|source| ControllerError::Preset {
        path: loaded.origin.clone(),
        source,
    })
}

/// The motor-driven lateral bicycle of a preset (the only kind this daemon balances).
///
/// # Errors
/// [`ControllerError::ConfigValue`] for a preset of another kind.
pub fn plant(preset: &Preset, origin: &str) -> Result<WithMotor<LateralBike>, ControllerError> {
    match preset.bike {
        standstill_dynamics::BikeParams::Lateral(params) => {
            Ok(WithMotor::new(LateralBike::new(params), preset.motor))
        }
        standstill_dynamics::BikeParams::Vertical(_) => Err(ControllerError::ConfigValue {
            path: origin.to_owned(),
            key: "preset".to_owned(),
            reason: format!(
                "preset `{}` is a vertical-pendulum bicycle; standstilld balances lateral-pendulum bicycles",
                preset.name
            ),
        }),
    }
}

/// Synthesizes (or takes) the gains for a configuration and checks the closed loop.
///
/// # Errors
/// A bad preset, a failed `dlqr`, or [`ControllerError::UnstableClosedLoop`] when the
/// spectral radius of `A - B K` is not below 1.
pub fn synthesize(loaded: &LoadedConfig) -> Result<Synthesis, ControllerError> {
    let config = &loaded.config;
    let preset = load_preset(loaded)?;
    let model = plant(&preset, &loaded.origin)?;
    let dt_s = 1.0 / config.rate_hz;
    let synthesis_error = |step| move |source| ControllerError::Synthesis { step, source };
    let (ad, bd, gains, source) = match (config.gains.k, config.gains.q_diag, config.gains.r) {
        (Some(k), _, _) => {
            let (ad, bd) =
                discrete_linearization(&model, &Vector5::zeros(), &Vector1::zeros(), dt_s)
                    .map_err(|e| synthesis_error("c2d")(e.into()))?;
            (ad, bd, k, GainSource::Explicit)
        }
        (None, Some(q), Some(r)) => {
            let lqr = digital_lqr(
                &model,
                &Vector5::zeros(),
                &Vector1::zeros(),
                dt_s,
                &SMatrix::<f64, 5, 5>::from_diagonal(&SVector::from(q)),
                &SMatrix::<f64, 1, 1>::new(r),
            )
            .map_err(synthesis_error("dlqr"))?;
            let k: [f64; 5] = std::array::from_fn(|i| lqr.k[(0, i)]);
            (lqr.a, lqr.b, k, GainSource::Dlqr)
        }
        _ => {
            return Err(ControllerError::ConfigValue {
                path: loaded.origin.clone(),
                key: "gains".to_owned(),
                reason: "give either `k` or both `q_diag` and `r`".to_owned(),
            });
        }
    };
    let ad = DMatrix::from_column_slice(5, 5, ad.as_slice());
    let bd = DMatrix::from_column_slice(5, 1, bd.as_slice());
    let k = DMatrix::from_row_slice(1, 5, &gains);
    let closed = &ad - &bd * &k;
    let closed_loop_eigenvalues =
        eigenvalues(&closed).map_err(synthesis_error("eigenvalues of A - B K"))?;
    let rho = spectral_radius(&closed).map_err(synthesis_error("spectral radius of A - B K"))?;
    if rho.is_nan() || rho >= 1.0 {
        return Err(ControllerError::UnstableClosedLoop {
            spectral_radius: rho,
            gains,
        });
    }
    Ok(Synthesis {
        preset,
        gains,
        source,
        a_discrete: ad,
        b_discrete: bd,
        closed_loop_eigenvalues,
        spectral_radius: rho,
        dt_s,
    })
}

impl Synthesis {
    /// A human-readable report: gains, eigenvalues, spectral radius.
    pub fn report(&self) -> String {
        let source = match self.source {
            GainSource::Dlqr => "dlqr from the configured weights",
            GainSource::Explicit => "given explicitly",
        };
        let mut out = format!(
            "preset {}; period {} s; gains ({source}):\n  K = [{}]  (V per rad, rad/s, rad, rad/s, N m)\nclosed-loop eigenvalues of A - B K:\n",
            self.preset.name,
            self.dt_s,
            self.gains
                .iter()
                .map(|k| format!("{k:.6e}"))
                .collect::<Vec<_>>()
                .join(", ")
        );
        out.push_str(&eigenvalue_lines(&self.closed_loop_eigenvalues));
        out.push_str(&format!(
            "spectral radius {:.6} < 1: the closed loop is stable",
            self.spectral_radius
        ));
        out
    }

    /// The loop at the plant's input with ideal sensors (state feedback): `L(z) = K
    /// (zI - A)^-1 B` on the discrete plant, for the gain row `gains`.
    ///
    /// # Errors
    /// [`ControllerError::Synthesis`] for a plant the margins refuse (not finite).
    pub fn state_feedback_loop(&self, gains: &[f64; 5]) -> Result<LoopTransfer, ControllerError> {
        LoopTransfer::new(
            self.a_discrete.clone(),
            self.b_discrete.clone(),
            DMatrix::from_row_slice(1, 5, gains),
            0.0,
            Some(self.dt_s),
        )
        .map_err(|source| ControllerError::Synthesis {
            step: "the state-feedback loop at the plant input",
            source,
        })
    }

    /// The same as JSON, for the start-up event of the log.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "preset": self.preset.name,
            "dt_s": self.dt_s,
            "gains": self.gains,
            "source": match self.source { GainSource::Dlqr => "dlqr", GainSource::Explicit => "explicit" },
            "closed_loop_eigenvalues": self
                .closed_loop_eigenvalues
                .iter()
                .map(|z| [z.re, z.im])
                .collect::<Vec<_>>(),
            "spectral_radius": self.spectral_radius,
        })
    }

    /// The motor torque constant of the preset, N m/A.
    pub fn torque_constant_nm_per_a(&self) -> f64 {
        self.preset.motor.torque_constant_nm_per_a
    }

    /// The voltage limit of the preset's motor, V.
    pub fn voltage_limit_v(&self) -> f64 {
        self.preset.motor.voltage_limit_v
    }

    /// The controller's parameters: these gains, the preset's motor and the
    /// configured limits.
    pub fn controller_params(&self, loaded: &LoadedConfig) -> ControllerParams {
        ControllerParams {
            gains: self.gains,
            torque_constant_nm_per_a: self.torque_constant_nm_per_a(),
            voltage_limit_v: self.voltage_limit_v(),
            limits: SafetyLimits::from_config(&loaded.config.limits),
            require_arm_switch: loaded.config.arming.require_driver_switch,
            // Two periods: one late tick is tolerated, a stalled loop is not.
            command_validity_ns: (2e9 / loaded.config.rate_hz).round() as u64,
        }
    }
}

/// Discrete eigenvalues for a report, one line each: `  re im i  |z| = modulus`.
pub fn eigenvalue_lines(eigenvalues: &[Complex64]) -> String {
    eigenvalues
        .iter()
        .map(|z| format!("  {:+.6} {:+.6}i  |z| = {:.6}\n", z.re, z.im, z.norm()))
        .collect()
}

/// The margins of the loop `l` (broken at the plant input, closed by negative unit
/// feedback) for a report, one figure a line: the gain margins (the largest factor
/// below 1 and the least above 1 on the loop gain, and every crossing of -180 degrees),
/// the phase margin and its crossover, the delay margin, the stability margin
/// `min |1 + L|` and the balanced disk margin.
///
/// # Errors
/// [`ControllerError::Synthesis`] when an eigenvalue computation for the frequency grid
/// fails.
pub fn margin_lines(l: &LoopTransfer) -> Result<String, ControllerError> {
    let step = "the loop's margins";
    let error = |source| ControllerError::Synthesis { step, source };
    let margins = stability_margins(l).map_err(error)?;
    let (disk, disk_w) = worst_disk_margin(l, 0.0).map_err(error)?;
    let summary = margins.summary();
    let db = |g: f64| 20.0 * g.log10();
    let crossings = margins
        .gain_crossings
        .iter()
        .map(|g| format!("{:.4} at {:.3} rad/s", g.gain_margin, g.frequency))
        .collect::<Vec<_>>()
        .join(", ");
    let lower = margins.lower_gain_margin();
    let upper = margins.upper_gain_margin();
    let mut out = format!(
        "  gain margin: lower {lower:.4} ({:+.2} dB), upper {upper:.4} ({:+.2} dB); crossings of -180 deg: {}\n",
        db(lower),
        db(upper),
        if crossings.is_empty() {
            "none".to_owned()
        } else {
            crossings
        },
    );
    out.push_str(&format!(
        "  phase margin: {:.2} deg at {:.3} rad/s (unit gain crossed {} times)\n",
        summary.phase_margin_deg,
        summary.gain_crossover_frequency,
        margins.phase_crossings.len()
    ));
    out.push_str(&format!(
        "  delay margin: {:.3} ms\n",
        1e3 * margins.delay_margin_s()
    ));
    out.push_str(&format!(
        "  stability margin: min |1 + L| = {:.4} at {:.3} rad/s\n",
        summary.stability_margin, summary.stability_margin_frequency
    ));
    out.push_str(&format!(
        "  disk margin (balanced): alpha = {:.4} at {disk_w:.3} rad/s: gain {:+.2} dB, phase +-{:.2} deg",
        disk.alpha, disk.gain_margin_db, disk.phase_margin_deg
    ));
    Ok(out)
}

/// The state names of the model, for messages.
pub fn state_names() -> [&'static str; 5] {
    [
        "roll",
        "roll_rate",
        "pendulum_angle",
        "pendulum_rate",
        "motor_torque",
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn loaded(text: &str) -> LoadedConfig {
        LoadedConfig::from_toml_str(text, "test.toml").expect("valid config")
    }

    /// `||(A - B K)^n x0||` for a unit initial state, by plain iteration.
    fn iterate_norm(s: &Synthesis, gains: &[f64; 5], steps: usize) -> f64 {
        let k = DMatrix::from_row_slice(1, 5, gains);
        let closed = &s.a_discrete - &s.b_discrete * k;
        let mut x = nalgebra::DVector::from_element(5, 1.0);
        for _ in 0..steps {
            x = &closed * x;
        }
        x.norm()
    }

    #[test]
    fn the_default_gains_make_the_discrete_loop_decay() {
        let s = synthesize(&loaded("")).expect("the default config synthesizes");
        assert_eq!(s.source, GainSource::Dlqr);
        assert!(s.spectral_radius < 1.0);
        // Independent of the eigenvalue solver: 10 s of the linear closed loop shrink
        // a unit state by about rho^1000.
        let norm = iterate_norm(&s, &s.gains, 1000);
        assert!(norm < 1e-6, "|x| after 10 s = {norm}");
        // The bicycle alone (K = 0) is unstable: the same iteration grows.
        assert!(iterate_norm(&s, &[0.0; 5], 100) > 10.0);
    }

    #[test]
    fn the_parameters_survive_the_log_as_json_bit_for_bit() {
        // The start-up event records the parameters as JSON; a replay must get the very
        // same bits back (serde_json's `float_roundtrip`).
        let loaded = loaded("");
        let params = synthesize(&loaded)
            .expect("gains")
            .controller_params(&loaded);
        let text = serde_json::to_string(&params).expect("serializes");
        let back: ControllerParams = serde_json::from_str(&text).expect("parses");
        for (a, b) in params.gains.iter().zip(back.gains) {
            assert_eq!(a.to_bits(), b.to_bits(), "{text}");
        }
        assert_eq!(back, params);
        // A misspelt field is refused, not defaulted.
        let bad = text.replace("voltage_limit_v", "voltage_limit");
        assert!(serde_json::from_str::<ControllerParams>(&bad).is_err());
    }

    #[test]
    fn explicit_gains_that_do_not_stabilize_are_refused() {
        let err = synthesize(&loaded("[gains]\nk = [0.0, 0.0, 0.0, 0.0, 0.0]"))
            .expect_err("open loop is unstable");
        match err {
            ControllerError::UnstableClosedLoop {
                spectral_radius, ..
            } => assert!(spectral_radius >= 1.0),
            other => panic!("wrong error {other}"),
        }
    }

    #[test]
    fn a_vertical_pendulum_preset_is_named_as_the_problem() {
        let err = synthesize(&loaded("preset = \"small-bike-vertical\""))
            .expect_err("not a lateral bike");
        let text = err.to_string();
        assert!(
            text.contains("`preset`") && text.contains("vertical"),
            "{text}"
        );
        assert!(err.is_config_error());
        let err = synthesize(&loaded("preset = \"no-such-bike\"")).expect_err("unknown");
        assert!(err.to_string().contains("no-such-bike"), "{err}");
    }
}
