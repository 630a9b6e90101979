//! [`DriverLink`]: a driver process's one connection to its daemon: the sample
//! publisher of the configured kind, the command subscriber, the [`CommandWatch`] on
//! the commands, and the status flags every published sample carries.

use standstill_contract::{
    MotorCommand, RawSensorSample, STATUS_ARM_SWITCH, STATUS_DEAD_MAN_ACTIVE, STATUS_MOTOR_FAULT,
    STATUS_SENSOR_FAULT, STATUS_SIMULATED, SensorSample,
};

use crate::command::{CommandEvents, CommandWatch};
use crate::transport::{self, Endpoint, Pub, RuntimeReport, Sub};
use crate::{DriverError, DriverSettings, SampleKind};

/// The status bits a driver sets itself ([`DriverLink::set_flag`]); the kit adds
/// `STATUS_DEAD_MAN_ACTIVE` while its dead-man holds the motor.
pub const DRIVER_FLAGS: u32 =
    STATUS_SENSOR_FAULT | STATUS_MOTOR_FAULT | STATUS_SIMULATED | STATUS_ARM_SWITCH;

/// The publisher of the configured kind.
enum Samples {
    State(Pub<SensorSample>),
    Raw(Pub<RawSensorSample>),
}

/// What one [`DriverLink::poll`] found.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Poll {
    /// The newest command that arrived since the last poll (older ones are skipped).
    pub command: Option<MotorCommand>,
    /// What changed: the dead-man engaged or cleared, the command ran out.
    pub events: CommandEvents,
    /// The voltage to apply from now on, V.
    pub voltage_v: f64,
}

/// A motor driver's connection to standstilld.
///
/// Open it once ([`DriverLink::open`]); then, in the driver's loop, [`poll`](Self::poll)
/// for the voltage to apply (the newest command, zero when it runs out or none came for
/// the dead-man's timeout), keep the flags current ([`set_arm_switch`](Self::set_arm_switch),
/// [`set_flag`](Self::set_flag)) and publish each measurement
/// ([`publish_state`](Self::publish_state) or [`publish_raw`](Self::publish_raw)) with its
/// own stamps: the kit numbers the samples and adds the flags.
pub struct DriverLink {
    samples: Samples,
    commands: Sub<MotorCommand>,
    watch: CommandWatch,
    flags: u32,
    seq: u64,
    endpoint: Endpoint,
}

impl std::fmt::Debug for DriverLink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DriverLink")
            .field("samples", &self.sample_kind())
            .field("flags", &self.flags)
            .field("seq", &self.seq)
            .field("watch", &self.watch)
            .field("runtime", &self.endpoint.runtime)
            .finish_non_exhaustive()
    }
}

impl DriverLink {
    /// Checks the settings and the runtime directory, creates the node and opens the
    /// services: one publisher of the configured kind (a second driver on the same
    /// prefix is refused), one command subscriber.
    ///
    /// # Errors
    /// [`DriverError::Settings`]; [`DriverError::UnsafeRuntime`];
    /// [`DriverError::AlreadyRunning`]; [`DriverError::Ipc`].
    pub fn open(settings: &DriverSettings) -> Result<Self, DriverError> {
        settings.validate()?;
        let endpoint = transport::create_node(&settings.node_name, &settings.ipc)?;
        let prefix = &settings.ipc.service_prefix;
        let samples = match settings.samples {
            SampleKind::State => {
                Samples::State(transport::SENSOR.publisher(&endpoint.node, prefix)?)
            }
            SampleKind::Raw => Samples::Raw(transport::RAW.publisher(&endpoint.node, prefix)?),
        };
        let commands = transport::COMMAND.subscriber(&endpoint.node, prefix)?;
        Ok(Self {
            samples,
            commands,
            watch: CommandWatch::new(settings.voltage_limit_v, settings.dead_man_s),
            flags: 0,
            seq: 0,
            endpoint,
        })
    }

    /// Which samples this link publishes.
    pub fn sample_kind(&self) -> SampleKind {
        match self.samples {
            Samples::State(_) => SampleKind::State,
            Samples::Raw(_) => SampleKind::Raw,
        }
    }

    /// Where the services live, as checked at [`open`](Self::open).
    pub fn runtime(&self) -> &RuntimeReport {
        &self.endpoint.runtime
    }

    /// Dead nodes whose leftovers were removed at [`open`](Self::open).
    pub fn dead_nodes_cleaned(&self) -> u64 {
        self.endpoint.dead_nodes_cleaned
    }

    /// Takes the newest command waiting (if any) as arrived at `now_ns`, then applies
    /// the limits at `now_ns`.
    pub fn poll(&mut self, now_ns: u64) -> Poll {
        let command = transport::drain_newest(&self.commands);
        let mut events = command.map_or_else(CommandEvents::default, |command| {
            self.watch.take(&command, now_ns)
        });
        let limits = self.watch.watch(now_ns);
        events.dead_man = limits.dead_man;
        events.expired = limits.expired;
        Poll {
            command,
            events,
            voltage_v: self.watch.voltage_v(),
        }
    }

    /// Samples published so far (the last one's sequence number).
    pub fn published(&self) -> u64 {
        self.seq
    }

    /// The voltage to apply now, as of the last [`poll`](Self::poll), V.
    pub fn voltage_v(&self) -> f64 {
        self.watch.voltage_v()
    }

    /// The commands' state: the newest, the dead-man, the expiry.
    pub fn commands(&self) -> &CommandWatch {
        &self.watch
    }

    /// The arming switch on the bicycle: closed lets the daemon arm
    /// (`STATUS_ARM_SWITCH`); opening it disarms.
    pub fn set_arm_switch(&mut self, closed: bool) {
        self.set_flag(STATUS_ARM_SWITCH, closed);
    }

    /// Sets or clears status bits of [`DRIVER_FLAGS`] (a sensor or power-stage fault,
    /// simulated, the arming switch); other bits are ignored.
    pub fn set_flag(&mut self, flag: u32, on: bool) {
        let flag = flag & DRIVER_FLAGS;
        if on {
            self.flags |= flag;
        } else {
            self.flags &= !flag;
        }
    }

    /// The status bits the next sample carries: the driver's, and
    /// `STATUS_DEAD_MAN_ACTIVE` while the dead-man holds the motor.
    pub fn status_flags(&self) -> u32 {
        let mut flags = self.flags;
        if self.watch.dead_man_active() {
            flags |= STATUS_DEAD_MAN_ACTIVE;
        }
        flags
    }

    /// Publishes the exact state measured at `sample.stamp_ns`: the kit numbers it
    /// (`seq`) and adds [`status_flags`](Self::status_flags) to its own. Returns its
    /// sequence number. A sample nobody receives yet (no daemon) is not an error.
    ///
    /// # Errors
    /// [`DriverError::WrongSampleKind`] on a raw link; [`DriverError::Ipc`].
    pub fn publish_state(&mut self, mut sample: SensorSample) -> Result<u64, DriverError> {
        let (seq, flags) = (self.seq + 1, self.status_flags());
        let Samples::State(publisher) = &self.samples else {
            return Err(DriverError::WrongSampleKind {
                publishes: "raw",
                given: "state",
            });
        };
        self.seq = seq;
        sample.seq = seq;
        sample.status_flags |= flags;
        publisher
            .send_copy(sample)
            .map_err(|e| DriverError::ipc("publishing a sensor sample", e))?;
        Ok(seq)
    }

    /// Publishes raw measurements (the encoder's and current's stamp `stamp_ns`, the
    /// IMU's `imu_stamp_ns`), numbered and flagged as [`publish_state`](Self::publish_state).
    ///
    /// # Errors
    /// [`DriverError::WrongSampleKind`] on a state link; [`DriverError::Ipc`].
    pub fn publish_raw(&mut self, mut sample: RawSensorSample) -> Result<u64, DriverError> {
        let (seq, flags) = (self.seq + 1, self.status_flags());
        let Samples::Raw(publisher) = &self.samples else {
            return Err(DriverError::WrongSampleKind {
                publishes: "state",
                given: "raw",
            });
        };
        self.seq = seq;
        sample.seq = seq;
        sample.status_flags |= flags;
        publisher
            .send_copy(sample)
            .map_err(|e| DriverError::ipc("publishing a raw sample", e))?;
        Ok(seq)
    }
}
