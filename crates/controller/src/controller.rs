//! The controller as one value: its parameters, the safety state machine's state, the
//! estimator (raw mode) and the MPC (`controller = "mpc"`), and the one composition of
//! a tick that the daemon's loop, the offline closed loop, a log's replay and the
//! Python wheel all run ([`Controller::tick`]).
//!
//! A tick, in this order:
//!
//! 1. the measurement is kept as the newest (a tick without one keeps the last: the
//!    step judges its age by its own stamp);
//! 2. raw mode: the estimator runs on every raw sample that arrived since the
//!    previous tick and predicts on to the tick's time, every tick; its estimate
//!    becomes the sample the step sees (its sequence number, stamp and flags are the
//!    newest raw sample's), and until it has converged an arm is refused;
//! 3. `controller = "mpc"`: the MPC is solved in the ticks whose step can end
//!    balancing ([`MpcController::solves_in`]), timed by the caller's [`Clock`]
//!    against its budget;
//! 4. [`step()`] decides the command;
//! 5. the estimator learns the command, which acts on the plant from its stamp.
//!
//! A replay gives [`Measurement::Logged`]: the sample the loop used, its estimator
//! fault and its MPC proposal as logged, so that nothing is estimated or solved again
//! and the same parameters give the logged commands bit for bit.

use standstill_log::ControllerRecord;

use crate::ControllerError;
use crate::config::{LoadedConfig, SensorMode};
use crate::contract::{MotorCommand, RawSensorSample, SensorSample};
use crate::estimator::{Estimate, Estimator, EstimatorFault, RawBatch};
use crate::estimator_design::{EstimatorDesign, design_estimator};
use crate::gains::{self, Synthesis};
use crate::law::Proposal;
use crate::mpc::MpcController;
use crate::safety::{ArmAction, Mode};
use crate::step::{ControllerParams, ControllerState, TickInput, step};

/// What reached the controller for a tick.
// A raw batch is 3.3 kB inline: boxing it would allocate every tick, and the tick is
// allocation-free; it is built once a tick and moved once.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Measurement {
    /// No new sample: the newest one is used again (and ages).
    #[default]
    Nothing,
    /// A sample of the state (`sensors.mode = "ideal"`).
    State(SensorSample),
    /// The raw samples that arrived since the previous tick, for the estimator
    /// (`sensors.mode = "raw"`); a controller without an estimator keeps the newest
    /// but steps on its newest state sample.
    Raw(RawBatch),
    /// A logged tick, replayed (see the module docs).
    Logged(LoggedTick),
}

/// A tick as a log holds it: what the step was given besides the time and the request.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LoggedTick {
    /// The sample the step used (raw mode: the estimate as a sample).
    pub sample: SensorSample,
    /// The estimator's fault in that tick.
    pub estimator_fault: Option<EstimatorFault>,
    /// The estimator had not converged in that tick (an arm was refused for it).
    pub estimator_not_converged: bool,
    /// The MPC's proposal in that tick.
    pub proposal: Proposal,
}

/// When a tick runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TickTime {
    /// Tick number (advances over skipped ticks too).
    pub tick: u64,
    /// The tick's time, `CLOCK_MONOTONIC`, ns (the command's stamp is this plus the
    /// time the tick took to form it, [`TickOutput::latency_ns`]).
    pub now_ns: u64,
    /// Ticks skipped before this one because the loop overran.
    pub missed_ticks: u32,
}

/// The clock that times the MPC's solve against its budget, and the tick up to its
/// command (the time from which the estimator lets the voltage act).
pub trait Clock {
    /// Now, ns (any fixed origin).
    fn now_ns(&self) -> u64;
}

/// No clock: every solve takes no time (the offline loop, which shows what the law
/// does, not what the machine's timing does).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct NoClock;

impl Clock for NoClock {
    fn now_ns(&self) -> u64 {
        0
    }
}

/// What a tick gives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickOutput {
    /// The command to publish.
    pub command: MotorCommand,
    /// The step's record of the tick.
    pub record: ControllerRecord,
    /// The sample the step used (raw mode: the estimate as a sample).
    pub sample: SensorSample,
    /// Raw mode: the raw sample the estimate came from.
    pub raw: Option<RawSensorSample>,
    /// Raw mode: the estimator's output.
    pub estimate: Option<Estimate>,
    /// The safety mode before the tick.
    pub previous_mode: Mode,
    /// The controller's state after the tick.
    pub state: ControllerState,
    /// The MPC's solve time, ns (at least 1 when it was solved, 0 when not).
    pub mpc_ns: u64,
    /// From the tick's start to the command's being formed, by the tick's clock, ns (0
    /// with [`NoClock`]): the command is stamped at the tick's time plus this, and its
    /// voltage acts from then. The log keeps it (`/timing`'s `command_latency_ns`), so
    /// that a replay finds the tick's time again.
    pub latency_ns: u64,
}

/// What the configuration's design produced beside the controller: the gains'
/// synthesis and, in raw mode, the estimator's design (for the start-up report and
/// the log's start-up event).
#[derive(Debug, Clone)]
pub struct Design {
    /// The gains and the plant they were synthesized on.
    pub synthesis: Synthesis,
    /// Raw mode: the estimator's design.
    pub estimator: Option<EstimatorDesign>,
}

/// The deployed controller (see the module docs).
#[derive(Debug)]
pub struct Controller {
    params: ControllerParams,
    state: ControllerState,
    estimator: Option<Estimator>,
    mpc: Option<MpcController>,
    sample: SensorSample,
    raw: RawSensorSample,
}

impl Controller {
    /// The controller of a configuration, in its `sensors.mode`.
    ///
    /// # Errors
    /// As [`Controller::with_sensor_mode`].
    pub fn from_config(loaded: &LoadedConfig) -> Result<(Self, Design), ControllerError> {
        Self::with_sensor_mode(loaded, loaded.config.sensors.mode)
    }

    /// The controller of a configuration with the sensor mode `mode` (the offline
    /// loop's override): the gains synthesized and checked, the estimator designed and
    /// checked with the whole loop (raw mode), the MPC set up (`controller = "mpc"`).
    ///
    /// # Errors
    /// Gains that cannot be synthesized or do not stabilize, an estimator whose loop
    /// is unstable, an MPC problem the control crate refuses.
    pub fn with_sensor_mode(
        loaded: &LoadedConfig,
        mode: SensorMode,
    ) -> Result<(Self, Design), ControllerError> {
        let synthesis = gains::synthesize(loaded)?;
        let params = synthesis.controller_params(loaded);
        let mpc = MpcController::from_config(loaded, &synthesis)?;
        let (estimator, design) = match mode {
            SensorMode::Ideal => (None, None),
            SensorMode::Raw => {
                let design = design_estimator(loaded, &synthesis)?;
                let model = gains::plant(&synthesis.preset, &loaded.origin)?;
                (
                    Some(Estimator::new(design.params.clone(), model)),
                    Some(design),
                )
            }
        };
        let controller = Self {
            estimator,
            mpc,
            ..Self::for_replay(params)
        };
        Ok((
            controller,
            Design {
                synthesis,
                estimator: design,
            },
        ))
    }

    /// A controller of the step alone, with `params`: no estimator, no MPC (a replay
    /// feeds [`Measurement::Logged`]).
    pub fn for_replay(params: ControllerParams) -> Self {
        Self {
            params,
            state: ControllerState::new(),
            estimator: None,
            mpc: None,
            sample: SensorSample::default(),
            raw: RawSensorSample::default(),
        }
    }

    /// The step's parameters.
    pub fn params(&self) -> &ControllerParams {
        &self.params
    }

    /// The safety machine's state.
    pub fn state(&self) -> &ControllerState {
        &self.state
    }

    /// The MPC, with `controller = "mpc"`.
    pub fn mpc(&self) -> Option<&MpcController> {
        self.mpc.as_ref()
    }

    /// The estimator, in raw mode.
    pub fn estimator(&self) -> Option<&Estimator> {
        self.estimator.as_ref()
    }

    /// One tick (see the module docs). Allocation-free unless the MPC is solved.
    pub fn tick(
        &mut self,
        measurement: Measurement,
        request: ArmAction,
        time: TickTime,
        clock: &impl Clock,
    ) -> TickOutput {
        let entered_ns = clock.now_ns();
        let mut logged = None;
        let mut batch_of_tick = RawBatch::default();
        match measurement {
            Measurement::Nothing => {}
            Measurement::State(sample) => self.sample = sample,
            Measurement::Raw(batch) => {
                // The newest by its stamp (a sample out of order is the estimator's to
                // drop).
                for raw in batch.samples() {
                    if raw.seq != 0 && (self.raw.seq == 0 || raw.stamp_ns > self.raw.stamp_ns) {
                        self.raw = *raw;
                    }
                }
                batch_of_tick = batch;
            }
            Measurement::Logged(tick) => {
                self.sample = tick.sample;
                logged = Some(tick);
            }
        }
        let estimate = match (&mut self.estimator, logged) {
            (Some(estimator), None) => {
                let out = estimator.update(&batch_of_tick, time.now_ns);
                self.sample = out.as_sample(&self.raw, self.params.torque_constant_nm_per_a);
                Some(out)
            }
            _ => None,
        };
        let (proposal, mpc_ns) = match (logged, &mut self.mpc) {
            (Some(tick), _) => (tick.proposal, 0),
            (None, Some(mpc)) if MpcController::solves_in(self.state.mode, request) => {
                let start_ns = clock.now_ns();
                let voltage_v = mpc.solve(&self.sample);
                let elapsed_ns = clock.now_ns().saturating_sub(start_ns);
                (
                    Proposal::of_solve(voltage_v, elapsed_ns, mpc.budget_ns()),
                    // At least 1: the log's `mpc_ns` is 0 only in ticks without a solve.
                    elapsed_ns.max(1),
                )
            }
            (None, _) => (Proposal::None, 0),
        };
        let (estimator_fault, estimator_not_converged) = match logged {
            Some(tick) => (tick.estimator_fault, tick.estimator_not_converged),
            None => (
                estimate.and_then(|e| e.fault),
                estimate.is_some_and(|e| !e.converged),
            ),
        };
        let input = TickInput {
            tick: time.tick,
            now_ns: time.now_ns,
            missed_ticks: time.missed_ticks,
            request,
            estimator_fault,
            estimator_not_converged,
            proposal,
        };
        let previous_mode = self.state.mode;
        let (next, mut command, record) = step(&self.state, &self.sample, input, &self.params);
        self.state = next;
        // Stamped when it is formed, after the estimate, the MPC's solve (about 1 ms) and
        // the step: its voltage reaches the motor no sooner, and the estimator lets it
        // act from then (stamped at the tick's time, it would be early by the solve).
        let latency_ns = clock.now_ns().saturating_sub(entered_ns);
        command.stamp_ns = time.now_ns.saturating_add(latency_ns);
        if let Some(estimator) = &mut self.estimator {
            estimator.commanded(&command);
        }
        TickOutput {
            command,
            record,
            sample: self.sample,
            raw: estimate.map(|_| self.raw),
            estimate,
            previous_mode,
            state: next,
            mpc_ns,
            latency_ns,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contract::{COMMAND_MODE_VOLTAGE, STATUS_ARM_SWITCH};

    fn loaded(text: &str) -> LoadedConfig {
        LoadedConfig::from_toml_str(text, "test.toml").expect("valid config")
    }

    fn at(tick: u64) -> TickTime {
        TickTime {
            tick,
            now_ns: 1_000_000_000 + tick * 10_000_000,
            missed_ticks: 0,
        }
    }

    fn sample(tick: u64) -> SensorSample {
        SensorSample {
            seq: tick + 1,
            stamp_ns: at(tick).now_ns,
            // Changing values: identical ones would be a frozen sensor.
            roll_rad: 0.01 + 1e-4 * tick as f64,
            status_flags: STATUS_ARM_SWITCH,
            ..Default::default()
        }
    }

    /// The composition is the step's: a controller of the step alone commands what
    /// [`step()`] does, tick by tick, from the same state.
    #[test]
    fn an_ideal_tick_is_the_step() {
        let (mut controller, _) = Controller::from_config(&loaded("")).expect("controller");
        let params = *controller.params();
        let mut state = ControllerState::new();
        for tick in 0..20 {
            let request = if tick == 3 {
                ArmAction::Arm
            } else {
                ArmAction::None
            };
            let out = controller.tick(
                Measurement::State(sample(tick)),
                request,
                at(tick),
                &NoClock,
            );
            let input = TickInput {
                tick,
                now_ns: at(tick).now_ns,
                request,
                ..Default::default()
            };
            let (next, command, record) = step(&state, &sample(tick), input, &params);
            assert_eq!(
                (out.command, out.record, out.state),
                (command, record, next)
            );
            state = next;
        }
        assert_eq!(state.mode, Mode::Balancing);
        assert_eq!(controller.state().mode, Mode::Balancing);
    }

    /// A tick without a measurement steps on the newest one, which ages by its stamp
    /// until the step goes safe for a stale sample.
    #[test]
    fn a_tick_without_a_sample_reuses_the_newest() {
        let (mut controller, _) = Controller::from_config(&loaded("")).expect("controller");
        controller.tick(
            Measurement::State(sample(0)),
            ArmAction::None,
            at(0),
            &NoClock,
        );
        let out = controller.tick(
            Measurement::State(sample(1)),
            ArmAction::Arm,
            at(1),
            &NoClock,
        );
        assert_eq!(out.state.mode, Mode::Balancing);
        assert_eq!(out.command.mode, COMMAND_MODE_VOLTAGE);
        let mut tick = 2;
        let out = loop {
            let out = controller.tick(Measurement::Nothing, ArmAction::None, at(tick), &NoClock);
            assert_eq!(out.sample, sample(1));
            if matches!(out.state.mode, Mode::Safe(_)) || tick > 200 {
                break out;
            }
            tick += 1;
        };
        assert!(
            matches!(
                out.state.mode,
                Mode::Safe(crate::safety::SafeReason::StaleSample { .. })
            ),
            "{:?}",
            out.state.mode
        );
    }

    /// Raw mode: the estimate becomes the sample, with the raw sample's sequence number
    /// and flags, and the output carries the raw sample and the estimate.
    #[test]
    fn a_raw_tick_steps_on_the_estimate() {
        let (mut controller, design) =
            Controller::from_config(&loaded("[sensors]\nmode = \"raw\"\n")).expect("controller");
        assert!(design.estimator.is_some() && controller.estimator().is_some());
        let raw = RawSensorSample {
            seq: 7,
            stamp_ns: at(0).now_ns,
            imu_stamp_ns: at(0).now_ns,
            accel_m_s2: [0.0, 0.0, 9.81],
            encoder_counts_per_rev: 4096,
            status_flags: STATUS_ARM_SWITCH,
            ..Default::default()
        };
        let out = controller.tick(
            Measurement::Raw(RawBatch::of(raw)),
            ArmAction::None,
            at(0),
            &NoClock,
        );
        let estimate = out.estimate.expect("an estimate");
        assert_eq!(out.raw, Some(raw));
        assert_eq!(
            out.sample,
            estimate.as_sample(&raw, controller.params().torque_constant_nm_per_a)
        );
        assert_eq!(
            (out.sample.seq, out.sample.status_flags),
            (7, STATUS_ARM_SWITCH)
        );
    }

    /// A clock that moves on by `step_ns` each time it is read.
    struct SteppingClock {
        now_ns: std::cell::Cell<u64>,
        step_ns: u64,
    }

    impl Clock for SteppingClock {
        fn now_ns(&self) -> u64 {
            let now = self.now_ns.get() + self.step_ns;
            self.now_ns.set(now);
            now
        }
    }

    /// The command is stamped when it is formed: the tick's time plus what the tick's
    /// clock measured from its start, the MPC's solve among it.
    #[test]
    fn a_command_is_stamped_when_it_is_formed() {
        for (text, reads) in [("", 2), ("controller = \"mpc\"", 4)] {
            let (mut controller, _) = Controller::from_config(&loaded(text)).expect("controller");
            let clock = SteppingClock {
                now_ns: std::cell::Cell::new(5),
                step_ns: 300_000,
            };
            controller.tick(
                Measurement::State(sample(0)),
                ArmAction::None,
                at(0),
                &clock,
            );
            let out = controller.tick(Measurement::State(sample(1)), ArmAction::Arm, at(1), &clock);
            // Read at the start and at the command, and around the solve.
            assert_eq!(out.latency_ns, (reads - 1) * 300_000, "{text}");
            assert!(out.latency_ns >= out.mpc_ns, "{text}");
            assert_eq!(
                out.command.stamp_ns,
                at(1).now_ns + out.latency_ns,
                "{text}"
            );
            assert_eq!(out.command.mode, COMMAND_MODE_VOLTAGE, "{text}");
        }
        // Without a clock the command is stamped at the tick's time.
        let (mut controller, _) = Controller::from_config(&loaded("")).expect("controller");
        let out = controller.tick(
            Measurement::State(sample(0)),
            ArmAction::None,
            at(0),
            &NoClock,
        );
        assert_eq!((out.latency_ns, out.command.stamp_ns), (0, at(0).now_ns));
    }

    /// A logged tick is stepped as logged: its proposal is used, nothing is solved.
    #[test]
    fn a_logged_tick_is_not_solved_again() {
        let (controller, _) =
            Controller::from_config(&loaded("controller = \"mpc\"")).expect("controller");
        let mut replay = Controller::for_replay(*controller.params());
        replay.tick(
            Measurement::State(sample(0)),
            ArmAction::None,
            at(0),
            &NoClock,
        );
        let logged = LoggedTick {
            sample: sample(1),
            estimator_fault: None,
            estimator_not_converged: false,
            proposal: Proposal::Voltage(1.25),
        };
        let out = replay.tick(Measurement::Logged(logged), ArmAction::Arm, at(1), &NoClock);
        assert_eq!(out.mpc_ns, 0);
        assert_eq!(out.command.voltage_v, 1.25);
        assert_eq!(out.record.law, crate::law::Law::Mpc.code());
    }
}
