//! The MPC of `controller = "mpc"`: the control crate's clarabel [`Mpc`] on the same
//! discrete plant as the DLQR ([`Synthesis`]), set up from `[mpc]` at start-up.
//!
//! The [`crate::Controller`]'s tick solves it in each tick that can end balancing,
//! before the step, and times the solve with the caller's clock; the step stays pure
//! and allocation-free and only decides whether the proposal acts ([`crate::Proposal`],
//! [`crate::Law`]). A solve allocates
//! inside clarabel: that is accepted for `controller = "mpc"` only; the default DLQR
//! loop never calls it.

use nalgebra::{DMatrix, DVector};
use standstill_control::constrained::{Mpc, MpcSettings, StateBound};

use crate::ControllerError;
use crate::config::{ControllerKind, LoadedConfig};
use crate::contract::SensorSample;
use crate::gains::Synthesis;
use crate::safety::{ArmAction, Mode};
use crate::step::state_vector;

/// The pendulum angle's index in the state `[roll, roll_rate, pendulum_angle,
/// pendulum_rate, motor_torque]`.
const PENDULUM_ANGLE: usize = 2;

/// The MPC the loop solves, with its budget.
#[derive(Debug)]
pub struct MpcController {
    mpc: Mpc,
    /// The state of the tick, written in place.
    x: DVector<f64>,
    torque_constant_nm_per_a: f64,
    budget_ns: u64,
    weights: ([f64; 5], f64),
    max_iterations: u32,
}

impl MpcController {
    /// The MPC of a configuration with `controller = "mpc"`; `None` for the DLQR.
    ///
    /// # Errors
    /// [`ControllerError::Synthesis`] (step `mpc`) when the control crate refuses the
    /// problem (weights, plant, horizon), [`ControllerError::ConfigValue`] when no
    /// weights are given.
    pub fn from_config(
        loaded: &LoadedConfig,
        synthesis: &Synthesis,
    ) -> Result<Option<Self>, ControllerError> {
        match loaded.config.controller {
            ControllerKind::Dlqr => Ok(None),
            ControllerKind::Mpc => Self::new(loaded, synthesis).map(Some),
        }
    }

    /// The MPC of `loaded`'s `[mpc]` section, whatever `controller` says (so that
    /// `standstilld check` can show it).
    ///
    /// # Errors
    /// As [`MpcController::from_config`].
    pub fn new(loaded: &LoadedConfig, synthesis: &Synthesis) -> Result<Self, ControllerError> {
        let config = &loaded.config;
        let m = &config.mpc;
        let (q, r) = m
            .weights(&config.gains)
            .ok_or_else(|| ControllerError::ConfigValue {
                path: loaded.origin.clone(),
                key: "mpc.q_diag".to_owned(),
                reason: "explicit gains `k` give no weights; give `mpc.q_diag` and `mpc.r`"
                    .to_owned(),
            })?;
        let settings = MpcSettings {
            horizon: m.horizon,
            input_limit: vec![synthesis.voltage_limit_v()],
            state_bounds: m
                .max_pendulum_angle_deg
                .map(|deg| StateBound {
                    state_index: PENDULUM_ANGLE,
                    limit: deg.to_radians(),
                })
                .into_iter()
                .collect(),
            max_iterations: m.max_iterations,
        };
        let mpc = Mpc::new(
            &synthesis.a_discrete,
            &synthesis.b_discrete,
            &DMatrix::from_diagonal(&DVector::from_column_slice(&q)),
            &DMatrix::from_element(1, 1, r),
            &settings,
        )
        .map_err(|source| ControllerError::Synthesis {
            step: "mpc",
            source,
        })?;
        Ok(Self {
            mpc,
            x: DVector::zeros(5),
            torque_constant_nm_per_a: synthesis.torque_constant_nm_per_a(),
            budget_ns: (m.budget_ms * 1e6).round() as u64,
            weights: (q, r),
            max_iterations: m.max_iterations,
        })
    }

    /// Solves from the state of `sample` (as the step forms it); the first move, V, or
    /// `None` when the solve does not succeed (clarabel's status not solved, or a state
    /// the solver refuses, such as a non-finite one).
    pub fn solve(&mut self, sample: &SensorSample) -> Option<f64> {
        let x = state_vector(sample, self.torque_constant_nm_per_a);
        self.x.copy_from_slice(&x);
        let step = self.mpc.control(&self.x).ok()?;
        step.status.is_solved().then(|| step.input[0])
    }

    /// Whether a tick that starts in `mode` with the request `action` solves the MPC:
    /// exactly the ticks whose step can end balancing (balancing and not disarmed, or an
    /// arm while waiting), so that no solve is wasted on a tick whose motor stays off.
    /// [`crate::Controller::tick`] asks this, so the daemon's loop and the offline loop
    /// solve in the same ticks.
    pub fn solves_in(mode: Mode, action: ArmAction) -> bool {
        matches!(
            (mode, action),
            (Mode::Balancing, ArmAction::None | ArmAction::Arm) | (Mode::Waiting, ArmAction::Arm)
        )
    }

    /// The time a solve may take, ns.
    pub fn budget_ns(&self) -> u64 {
        self.budget_ns
    }

    /// The horizon, ticks.
    pub fn horizon(&self) -> usize {
        self.mpc.horizon()
    }

    /// The MPC's law where no constraint is active (near upright): `u = -K x` with the
    /// DLQR gain of its own weights, its terminal law, since its terminal weight is the
    /// Riccati solution.
    pub fn unconstrained_gains(&self) -> [f64; 5] {
        let k = self.mpc.terminal_gain();
        std::array::from_fn(|i| k[(0, i)])
    }

    /// One line for the operator: horizon, budget, boxes, weights.
    pub fn describe(&self) -> String {
        let bound = match self.mpc.state_bounds().first() {
            Some(b) => format!("|pendulum angle| <= {:.1} deg", b.limit.to_degrees()),
            None => "none".to_owned(),
        };
        format!(
            "controller mpc: horizon {} ticks, budget {:.3} ms, |V| <= {} V, state box {bound}, Q = diag({}), R = {:e}, at most {} iterations; the DLQR law K acts in any tick whose solve fails, is not finite or overruns the budget",
            self.horizon(),
            self.budget_ns as f64 / 1e6,
            self.mpc.input_limit()[0],
            self.weights
                .0
                .iter()
                .map(|q| format!("{q:e}"))
                .collect::<Vec<_>>()
                .join(", "),
            self.weights.1,
            self.max_iterations,
        )
    }

    /// The same as JSON, for the start-up event.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "horizon": self.horizon(),
            "budget_ns": self.budget_ns,
            "input_limit_v": self.mpc.input_limit()[0],
            "max_pendulum_angle_rad": self.mpc.state_bounds().first().map(|b| b.limit),
            "q_diag": self.weights.0,
            "r": self.weights.1,
            "max_iterations": self.max_iterations,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gains::synthesize;

    fn loaded(text: &str) -> LoadedConfig {
        LoadedConfig::from_toml_str(text, "test.toml").expect("valid config")
    }

    #[test]
    fn near_upright_the_mpc_proposes_the_dlqr_law() {
        let loaded = loaded("controller = \"mpc\"");
        let synthesis = synthesize(&loaded).expect("gains");
        let mut mpc = MpcController::from_config(&loaded, &synthesis)
            .expect("mpc")
            .expect("controller = mpc");
        assert_eq!(mpc.horizon(), 50);
        assert_eq!(mpc.budget_ns(), 3_000_000);
        let sample = SensorSample {
            seq: 1,
            roll_rad: 1e-3,
            roll_rate_rad_s: 2e-3,
            ..Default::default()
        };
        let v = mpc.solve(&sample).expect("solved");
        let x = state_vector(&sample, synthesis.torque_constant_nm_per_a());
        let dlqr: f64 = -x
            .iter()
            .zip(synthesis.gains)
            .map(|(x, k)| x * k)
            .sum::<f64>();
        assert!(
            (v - dlqr).abs() < 1e-4 * dlqr.abs().max(1.0),
            "{v} vs {dlqr}"
        );
        // A state the solver refuses is no proposal.
        let bad = SensorSample {
            roll_rad: f64::NAN,
            ..sample
        };
        assert_eq!(mpc.solve(&bad), None);
        assert!(
            MpcController::from_config(&self::loaded(""), &synthesis)
                .expect("dlqr")
                .is_none()
        );
    }
}
