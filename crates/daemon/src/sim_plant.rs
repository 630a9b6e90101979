//! The simulated bicycle itself: the preset's `WithMotor<LateralBike>` with what
//! [`PlantConfig`] says the real one has beyond it (other parameters, friction at the
//! pendulum's joint, backlash in the gearbox, a swapped motor lead, an actuation
//! delay), integrated with RK4. The simulated driver and the offline loop both drive
//! it; the sensors' side of the plant (the IMU's mounting, the signs of the readings,
//! the encoder's zero) is `raw_sensors`'.
//!
//! # The drive
//!
//! Without backlash the motor's output is rigid on the pendulum, and the model is the
//! preset's five states `[roll, roll_rate, pendulum_angle, pendulum_rate,
//! motor_torque]` with the joint's friction taken from the torque that reaches the
//! pendulum: `U - c_v n' - c_c tanh(n' / 0.01 rad/s)` (Coulomb friction, smoothed over
//! a hundredth of a radian a second so that RK4 can integrate it). With no friction it
//! is the preset's model, evaluated by the same code, bit for bit.
//!
//! With backlash the motor's side of the gearbox is a state of its own (angle `m`,
//! rate `m'`, the rotor's inertia `J` seen at the joint, `gearbox_inertia_kg_m2`): the
//! motor's torque accelerates it, the back-EMF is its rate's, and it pushes the
//! pendulum only across the play, through a stiff contact (a spring and damper at
//! [`CONTACT_HZ`] with the inertia `J`, damping ratio [`CONTACT_DAMPING`], that pushes
//! and never pulls). The contact is stiff, so the steps are cut to at most
//! [`MAX_GEARED_STEP_S`].
//!
//! # The voltage
//!
//! The driver [`schedule`](SimPlant::schedule)s the voltage it applies from an instant
//! on; the motor's terminals see it `actuation_delay_ms` later, times `motor_sign` and
//! `voltage_gain`.
//! A [`step`](SimPlant::step) integrates each piece between two changes with its own
//! voltage (a command that arrives inside a step acts from its instant, not from the
//! step's boundary).

use std::collections::VecDeque;

use nalgebra::{SMatrix, SVector};
use standstill_controller::ControllerError;
use standstill_dynamics::{LateralBike, Model, MotorParams, Preset, WithMotor, rk4_step, state};

use crate::plant_config::PlantConfig;

/// The frequency of the gearbox's contact with the rotor's inertia, Hz: well above the
/// loop's bandwidth, so that an engaged gearbox is nearly rigid.
pub const CONTACT_HZ: f64 = 150.0;
/// The damping ratio of the gearbox's contact.
pub const CONTACT_DAMPING: f64 = 0.5;
/// The longest RK4 step of a plant with backlash, s (the contact's period is 6.7 ms).
pub const MAX_GEARED_STEP_S: f64 = 1e-4;
/// The rate over which Coulomb friction changes sign, rad/s.
const COULOMB_SMOOTHING_RAD_S: f64 = 0.01;

/// Friction at the pendulum's joint.
#[derive(Debug, Clone, Copy, PartialEq)]
struct JointFriction {
    coulomb_nm: f64,
    viscous_nm_s: f64,
}

impl JointFriction {
    fn is_zero(&self) -> bool {
        self.coulomb_nm == 0.0 && self.viscous_nm_s == 0.0
    }

    /// The friction torque at pendulum rate `rate`, N m, and its derivative.
    fn torque(&self, rate: f64) -> (f64, f64) {
        let t = (rate / COULOMB_SMOOTHING_RAD_S).tanh();
        (
            self.viscous_nm_s * rate + self.coulomb_nm * t,
            self.viscous_nm_s + self.coulomb_nm * (1.0 - t * t) / COULOMB_SMOOTHING_RAD_S,
        )
    }
}

/// The preset's model with the joint's friction (no backlash): five states.
#[derive(Debug, Clone, Copy, PartialEq)]
struct RigidDrive {
    model: WithMotor<LateralBike>,
    friction: JointFriction,
}

impl RigidDrive {
    /// `x` with the torque that reaches the pendulum in place of the motor's.
    fn at_the_joint(&self, x: &SVector<f64, 5>) -> (SVector<f64, 5>, f64) {
        let (friction, slope) = self.friction.torque(x[state::PENDULUM_RATE]);
        let mut joint = *x;
        joint[state::MOTOR_TORQUE] -= friction;
        (joint, slope)
    }
}

impl Model<5, 1> for RigidDrive {
    fn f(&self, x: &SVector<f64, 5>, u: &SVector<f64, 1>) -> SVector<f64, 5> {
        let motor = self.model.f(x, u);
        if self.friction.is_zero() {
            return motor;
        }
        // The bicycle moves under the torque at the joint; the motor's own law is the
        // motor's torque's.
        let (joint, _) = self.at_the_joint(x);
        let mut xdot = self.model.f(&joint, u);
        xdot[state::MOTOR_TORQUE] = motor[state::MOTOR_TORQUE];
        xdot
    }

    fn jacobians(
        &self,
        x: &SVector<f64, 5>,
        u: &SVector<f64, 1>,
    ) -> (SMatrix<f64, 5, 5>, SMatrix<f64, 5, 1>) {
        let (joint, slope) = self.at_the_joint(x);
        let (mut a, b) = self.model.jacobians(&joint, u);
        // d/d(rate) of the joint's torque is -slope: through the torque's column.
        for i in 0..4 {
            a[(i, state::PENDULUM_RATE)] -= a[(i, state::MOTOR_TORQUE)] * slope;
        }
        (a, b)
    }

    fn energy(&self, x: &SVector<f64, 5>) -> f64 {
        self.model.energy(x)
    }

    fn state_names(&self) -> [&'static str; 5] {
        self.model.state_names()
    }

    fn input_names(&self) -> [&'static str; 1] {
        self.model.input_names()
    }
}

/// Indices of the geared drive's two extra states.
const MOTOR_ANGLE: usize = 5;
const MOTOR_RATE: usize = 6;

/// The bicycle with the gearbox's play (see the module docs): seven states, the
/// preset's five and the motor side's angle and rate.
#[derive(Debug, Clone, Copy, PartialEq)]
struct GearedDrive {
    bike: LateralBike,
    motor: MotorParams,
    friction: JointFriction,
    half_play_rad: f64,
    inertia_kg_m2: f64,
    stiffness_nm_rad: f64,
    damping_nm_s: f64,
}

impl GearedDrive {
    fn new(
        bike: LateralBike,
        motor: MotorParams,
        friction: JointFriction,
        plant: &PlantConfig,
    ) -> Self {
        let inertia = plant.gearbox_inertia_kg_m2;
        let omega = std::f64::consts::TAU * CONTACT_HZ;
        Self {
            bike,
            motor,
            friction,
            half_play_rad: 0.5 * plant.gearbox_backlash_deg.to_radians(),
            inertia_kg_m2: inertia,
            stiffness_nm_rad: inertia * omega * omega,
            damping_nm_s: 2.0 * CONTACT_DAMPING * inertia * omega,
        }
    }

    /// How far the contact is pressed in, rad (0 inside the play).
    fn penetration(&self, x: &SVector<f64, 7>) -> f64 {
        let gap = x[MOTOR_ANGLE] - x[state::PENDULUM_ANGLE];
        if gap > self.half_play_rad {
            gap - self.half_play_rad
        } else if gap < -self.half_play_rad {
            gap + self.half_play_rad
        } else {
            0.0
        }
    }

    /// The torque the motor's side puts on the pendulum, N m.
    fn contact_torque(&self, x: &SVector<f64, 7>) -> f64 {
        let p = self.penetration(x);
        if p == 0.0 {
            return 0.0;
        }
        let rate = x[MOTOR_RATE] - x[state::PENDULUM_RATE];
        let torque = self.stiffness_nm_rad * p + self.damping_nm_s * rate;
        // A contact pushes; it never pulls the two sides together.
        if p > 0.0 {
            torque.max(0.0)
        } else {
            torque.min(0.0)
        }
    }
}

impl Model<7, 1> for GearedDrive {
    fn f(&self, x: &SVector<f64, 7>, u: &SVector<f64, 1>) -> SVector<f64, 7> {
        let contact = self.contact_torque(x);
        let (friction, _) = self.friction.torque(x[state::PENDULUM_RATE]);
        let bike_x = SVector::<f64, 4>::new(x[0], x[1], x[2], x[3]);
        let bike = self
            .bike
            .f(&bike_x, &SVector::<f64, 1>::new(contact - friction));
        let m = &self.motor;
        let kt = m.torque_constant_nm_per_a;
        let torque_rate = (-m.resistance_ohm * x[state::MOTOR_TORQUE] + kt * u[0]
            - kt * kt * x[MOTOR_RATE])
            / m.inductance_h;
        let motor_acc = (x[state::MOTOR_TORQUE] - contact) / self.inertia_kg_m2;
        SVector::<f64, 7>::from([
            bike[0],
            bike[1],
            bike[2],
            bike[3],
            torque_rate,
            x[MOTOR_RATE],
            motor_acc,
        ])
    }

    /// Central differences: the simulator never linearizes this model; the trait asks
    /// for them.
    fn jacobians(
        &self,
        x: &SVector<f64, 7>,
        u: &SVector<f64, 1>,
    ) -> (SMatrix<f64, 7, 7>, SMatrix<f64, 7, 1>) {
        let h = 1e-6;
        let mut a = SMatrix::<f64, 7, 7>::zeros();
        for j in 0..7 {
            let mut plus = *x;
            let mut minus = *x;
            plus[j] += h;
            minus[j] -= h;
            a.set_column(j, &((self.f(&plus, u) - self.f(&minus, u)) / (2.0 * h)));
        }
        let b = (self.f(x, &(u + SVector::<f64, 1>::new(h)))
            - self.f(x, &(u - SVector::<f64, 1>::new(h))))
            / (2.0 * h);
        (a, b)
    }

    fn energy(&self, x: &SVector<f64, 7>) -> f64 {
        let bike_x = SVector::<f64, 4>::new(x[0], x[1], x[2], x[3]);
        let p = self.penetration(x);
        self.bike.energy(&bike_x)
            + 0.5 * self.inertia_kg_m2 * x[MOTOR_RATE] * x[MOTOR_RATE]
            + 0.5 * self.stiffness_nm_rad * p * p
    }

    fn state_names(&self) -> [&'static str; 7] {
        [
            "roll",
            "roll_rate",
            "pendulum_angle",
            "pendulum_rate",
            "motor_torque",
            "motor_angle",
            "motor_rate",
        ]
    }

    fn input_names(&self) -> [&'static str; 1] {
        ["voltage"]
    }
}

/// The drive of a plant, with its state.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Drive {
    Rigid(RigidDrive, SVector<f64, 5>),
    Geared(GearedDrive, SVector<f64, 7>),
}

/// The voltage at the motor's terminals: the driver's, delayed and signed.
#[derive(Debug, Clone, PartialEq)]
struct Terminals {
    voltage_v: f64,
    /// Changes to come: (instant, voltage), in order.
    pending: VecDeque<(u64, f64)>,
    delay_ns: u64,
    /// The motor's sign times the voltage's gain.
    gain: f64,
}

/// The simulated bicycle (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct SimPlant {
    drive: Drive,
    terminals: Terminals,
    torque_constant_nm_per_a: f64,
}

impl SimPlant {
    /// The bicycle `preset` describes as `plant` changes it, upright and at rest with
    /// no voltage; `origin` names the configuration in errors.
    ///
    /// # Errors
    /// A preset that is not a lateral-pendulum bicycle.
    pub fn new(
        preset: &Preset,
        plant: &PlantConfig,
        origin: &str,
    ) -> Result<Self, ControllerError> {
        let model = standstill_controller::gains::plant(preset, origin)?;
        let bike = LateralBike::new(plant.bike_params(&model.bike.params));
        let motor = plant.motor_params(&model.motor);
        let friction = JointFriction {
            coulomb_nm: plant.joint_coulomb_friction_nm,
            viscous_nm_s: plant.joint_viscous_friction_nm_s,
        };
        let drive = if plant.gearbox_backlash_deg > 0.0 {
            Drive::Geared(
                GearedDrive::new(bike, motor, friction, plant),
                SVector::zeros(),
            )
        } else {
            Drive::Rigid(
                RigidDrive {
                    model: WithMotor::new(bike, motor),
                    friction,
                },
                SVector::zeros(),
            )
        };
        Ok(Self {
            drive,
            terminals: Terminals {
                voltage_v: 0.0,
                pending: VecDeque::new(),
                delay_ns: (plant.actuation_delay_ms * 1e6).round() as u64,
                gain: f64::from(plant.motor_sign) * plant.voltage_gain,
            },
            torque_constant_nm_per_a: motor.torque_constant_nm_per_a,
        })
    }

    /// The plant's own torque constant, N m/A (its current is its torque over it).
    pub fn torque_constant_nm_per_a(&self) -> f64 {
        self.torque_constant_nm_per_a
    }

    /// The driver applies `voltage_v` from `at_ns` on (the terminals see it the
    /// actuation delay later, signed). Instants before one already scheduled are
    /// taken as that one.
    pub fn schedule(&mut self, at_ns: u64, voltage_v: f64) {
        let t = &mut self.terminals;
        let mut at = at_ns.saturating_add(t.delay_ns);
        if let Some(&(last, _)) = t.pending.back() {
            at = at.max(last);
        }
        t.pending.push_back((at, t.gain * voltage_v));
    }

    /// Integrates the step from `start_ns` of `step_ns` (`step_s` seconds), each piece
    /// between two voltage changes with its own voltage.
    pub fn step(&mut self, start_ns: u64, step_ns: u64, step_s: f64) {
        let end_ns = start_ns.saturating_add(step_ns);
        let mut done_s = 0.0;
        while let Some(&(at_ns, voltage_v)) = self.terminals.pending.front() {
            if at_ns > end_ns {
                break;
            }
            self.terminals.pending.pop_front();
            let offset_s = (at_ns.saturating_sub(start_ns) as f64 * 1e-9).min(step_s);
            if offset_s > done_s {
                self.integrate(self.terminals.voltage_v, offset_s - done_s);
                done_s = offset_s;
            }
            self.terminals.voltage_v = voltage_v;
        }
        if step_s - done_s > 0.0 {
            self.integrate(self.terminals.voltage_v, step_s - done_s);
        }
    }

    /// Takes the voltage changes due by `end_ns` without moving (a bicycle held, or
    /// on the ground).
    pub fn hold_until(&mut self, end_ns: u64) {
        while let Some(&(at_ns, voltage_v)) = self.terminals.pending.front() {
            if at_ns > end_ns {
                break;
            }
            self.terminals.pending.pop_front();
            self.terminals.voltage_v = voltage_v;
        }
    }

    fn integrate(&mut self, voltage_v: f64, dt: f64) {
        let u = SVector::<f64, 1>::new(voltage_v);
        match &mut self.drive {
            Drive::Rigid(model, x) => *x = rk4_step(model, x, &u, dt),
            Drive::Geared(model, x) => {
                let pieces = (dt / MAX_GEARED_STEP_S).ceil().max(1.0);
                let h = dt / pieces;
                for _ in 0..pieces as usize {
                    *x = rk4_step(model, x, &u, h);
                }
            }
        }
    }

    /// The voltage at the motor's terminals now, V.
    #[cfg(test)]
    pub fn terminal_voltage_v(&self) -> f64 {
        self.terminals.voltage_v
    }

    /// The true state `[roll, roll_rate, pendulum_angle, pendulum_rate, motor_torque]`.
    pub fn state(&self) -> SVector<f64, 5> {
        match &self.drive {
            Drive::Rigid(_, x) => *x,
            Drive::Geared(_, x) => SVector::<f64, 5>::new(x[0], x[1], x[2], x[3], x[4]),
        }
    }

    /// What the sensors see, and its derivative at the terminals' voltage: the state,
    /// with the motor's side of the gearbox as the pendulum's angle and rate when there
    /// is backlash (the encoder is on the motor).
    pub fn sensed(&self) -> (SVector<f64, 5>, SVector<f64, 5>) {
        let u = SVector::<f64, 1>::new(self.terminals.voltage_v);
        match &self.drive {
            Drive::Rigid(model, x) => (*x, model.f(x, &u)),
            Drive::Geared(model, x) => {
                let d = model.f(x, &u);
                (
                    SVector::<f64, 5>::new(x[0], x[1], x[MOTOR_ANGLE], x[MOTOR_RATE], x[4]),
                    SVector::<f64, 5>::new(d[0], d[1], d[MOTOR_ANGLE], d[MOTOR_RATE], d[4]),
                )
            }
        }
    }

    /// The whole state, the drive's own (five or seven values): its first five are
    /// the model's.
    fn state_mut(&mut self) -> &mut [f64] {
        match &mut self.drive {
            Drive::Rigid(_, x) => x.as_mut_slice(),
            Drive::Geared(_, x) => x.as_mut_slice(),
        }
    }

    /// Changes the roll rate by `delta_rad_s` (a push).
    pub fn push(&mut self, delta_rad_s: f64) {
        self.state_mut()[state::ROLL_RATE] += delta_rad_s;
    }

    /// Puts the bicycle at rest at `roll_rad` (upright: 0; on the ground: its roll),
    /// the pendulum centred and the motor without torque.
    pub fn rest_at(&mut self, roll_rad: f64) {
        let x = self.state_mut();
        x.fill(0.0);
        x[state::ROLL] = roll_rad;
    }

    /// The mechanical energy (frame, pendulum, and the gearbox's motor side), J.
    pub fn energy(&self) -> f64 {
        match &self.drive {
            Drive::Rigid(model, x) => model.energy(x),
            Drive::Geared(model, x) => model.energy(x),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use standstill_dynamics::builtin_preset;

    fn preset() -> Preset {
        builtin_preset("small-bike-lateral").expect("a preset")
    }

    fn plant(text: &str) -> SimPlant {
        let config = PlantConfig::from_toml_str(text, "p.toml").expect("a plant");
        SimPlant::new(&preset(), &config, "p.toml").expect("lateral")
    }

    /// With nothing given, a step through the schedule is the preset's model bit for
    /// bit: one RK4 step before the change and one after.
    #[test]
    fn the_default_plant_is_the_model_bit_for_bit() {
        let model = standstill_controller::gains::plant(&preset(), "p").expect("lateral");
        let mut sim = plant("");
        sim.push(0.2);
        sim.schedule(1_000_400_000, 12.0);
        sim.step(1_000_000_000, 1_000_000, 1e-3);
        let x0 = SVector::<f64, 5>::new(0.0, 0.2, 0.0, 0.0, 0.0);
        let mid = rk4_step(&model, &x0, &SVector::<f64, 1>::new(0.0), 0.4e-3);
        let end = rk4_step(&model, &mid, &SVector::<f64, 1>::new(12.0), 1e-3 - 0.4e-3);
        assert_eq!(sim.state().map(f64::to_bits), end.map(f64::to_bits));
        let (_, d) = sim.sensed();
        assert_eq!(d, model.f(&end, &SVector::<f64, 1>::new(12.0)));
    }

    /// A change scheduled inside a step acts from its instant: the step matches a fine
    /// integration with the voltage switched there; one before the step drives it
    /// whole, one after it waits for a later step.
    #[test]
    fn a_step_switches_the_voltage_at_its_instant() {
        let model = standstill_controller::gains::plant(&preset(), "p").expect("lateral");
        let x0 = SVector::<f64, 5>::from([0.02, 0.1, 0.05, -0.3, 0.2]);
        let (start_ns, step_ns) = (5_000_000, 1_000_000);
        let fine = |switch_us: u32| {
            let mut x = x0;
            for k in 0..1000 {
                let u = if k < switch_us { -20.0 } else { 20.0 };
                x = rk4_step(&model, &x, &SVector::<f64, 1>::new(u), 1e-6);
            }
            x
        };
        let stepped = |at_ns: u64| {
            let mut sim = plant("");
            if let Drive::Rigid(_, x) = &mut sim.drive {
                *x = x0;
            }
            sim.schedule(0, -20.0);
            sim.hold_until(start_ns);
            sim.schedule(at_ns, 20.0);
            sim.step(start_ns, step_ns, 1e-3);
            sim.state()
        };
        for (at_ns, switch_us) in [(5_300_000, 300), (4_900_000, 0), (6_200_000, 1000)] {
            let error = (stepped(at_ns) - fine(switch_us)).amax();
            assert!(error < 1e-9, "at {at_ns}: {error}");
        }
        // Rounded to the step's start, the 0.3 ms switch is 0.3 ms early, and far from
        // the fine integration: the oracle tells the two apart.
        let error = (stepped(start_ns) - fine(300)).amax();
        assert!(error > 1e-4, "{error}");
    }

    /// The actuation delay, the motor's sign and the voltage's gain act on the
    /// terminals.
    #[test]
    fn the_terminals_see_the_voltage_late_and_signed() {
        let mut sim = plant("actuation_delay_ms = 3.0\nmotor_sign = -1\nvoltage_gain = 1.5");
        sim.schedule(0, 10.0);
        for k in 0..3 {
            sim.step(k * 1_000_000, 1_000_000, 1e-3);
            assert_eq!(sim.state()[state::MOTOR_TORQUE], 0.0, "step {k}");
            // The change is due at 3 ms, the end of the third step.
            let expected = if k < 2 { 0.0 } else { -15.0 };
            assert_eq!(sim.terminal_voltage_v(), expected, "step {k}");
        }
        sim.step(3_000_000, 1_000_000, 1e-3);
        assert_eq!(sim.terminal_voltage_v(), -15.0);
        assert!(sim.state()[state::MOTOR_TORQUE] < 0.0);
    }

    /// Friction takes energy: the pendulum swinging freely (the frame still, the motor
    /// open) loses its kinetic energy, and faster with more friction; the analytic
    /// Jacobian of the rigid drive with friction agrees with central differences.
    #[test]
    fn joint_friction_dissipates_and_its_jacobian_is_right() {
        let swing = |text: &str| {
            let mut sim = plant(text);
            if let Drive::Rigid(_, x) = &mut sim.drive {
                x[state::PENDULUM_RATE] = 2.0;
            }
            let e0 = sim.energy();
            for k in 0..200 {
                sim.step(k * 1_000_000, 1_000_000, 1e-3);
            }
            (e0, sim.energy())
        };
        let (e0, free) = swing("");
        let (_, some) =
            swing("joint_coulomb_friction_nm = 0.05\njoint_viscous_friction_nm_s = 0.02");
        let (_, more) =
            swing("joint_coulomb_friction_nm = 0.2\njoint_viscous_friction_nm_s = 0.05");
        assert!(some < free && more < some, "{e0} {free} {some} {more}");
        let sim = plant("joint_coulomb_friction_nm = 0.2\njoint_viscous_friction_nm_s = 0.05");
        let Drive::Rigid(model, _) = sim.drive else {
            panic!("rigid");
        };
        let x = SVector::<f64, 5>::new(0.05, -0.1, 0.2, 0.03, 0.4);
        let u = SVector::<f64, 1>::new(3.0);
        let (a, _) = model.jacobians(&x, &u);
        for j in 0..5 {
            let h = 1e-7;
            let mut plus = x;
            let mut minus = x;
            plus[j] += h;
            minus[j] -= h;
            let column = (model.f(&plus, &u) - model.f(&minus, &u)) / (2.0 * h);
            assert!(
                (column - a.column(j)).norm() < 1e-4 * (1.0 + column.norm()),
                "column {j}: {column} vs {}",
                a.column(j)
            );
        }
    }

    /// Backlash: a small voltage turns the motor's side across the play before the
    /// pendulum moves at all; once engaged, both turn together, and the geared plant
    /// stays close to the rigid one.
    #[test]
    fn backlash_is_crossed_before_the_pendulum_moves() {
        let mut geared = plant("gearbox_backlash_deg = 2.0");
        let mut rigid = plant("");
        // A bicycle held: only the pendulum's and the motor's states move here, since
        // the frame's roll is what the contact's reaction changes; compare early.
        geared.schedule(0, 2.0);
        rigid.schedule(0, 2.0);
        let mut first_pendulum_motion_ms = None;
        for k in 0..200u64 {
            geared.step(k * 1_000_000, 1_000_000, 1e-3);
            rigid.step(k * 1_000_000, 1_000_000, 1e-3);
            let (sensed, _) = geared.sensed();
            let true_angle = geared.state()[state::PENDULUM_ANGLE];
            if first_pendulum_motion_ms.is_none() && true_angle.abs() > 1e-6 {
                first_pendulum_motion_ms = Some(k);
                // By then the motor's side has crossed the play.
                assert!(
                    (sensed[state::PENDULUM_ANGLE] - true_angle).abs() > 0.9 * 1f64.to_radians(),
                    "motor side {} vs pendulum {true_angle}",
                    sensed[state::PENDULUM_ANGLE]
                );
            }
        }
        let first = first_pendulum_motion_ms.expect("the pendulum moves");
        assert!(first > 5, "the play took {first} ms");
        let g = geared.state()[state::PENDULUM_ANGLE];
        let r = rigid.state()[state::PENDULUM_ANGLE];
        assert!(
            g.signum() == r.signum() && (g - r).abs() < 0.5 * r.abs(),
            "{g} vs {r}"
        );
    }
}
