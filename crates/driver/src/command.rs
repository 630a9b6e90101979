//! The driver's obligations towards the motor, without any transport: the newest
//! command's voltage (clamped to the hardware's limit, zero unless in voltage mode),
//! zeroed once that command's own `valid_until_ns` has passed (a stalled or dead
//! daemon stops the motor within about two control periods), and, as a last resort,
//! when no command at all has come for the dead-man's timeout.

use standstill_contract::{COMMAND_MODE_VOLTAGE, MotorCommand};

/// The dead-man engaged: no command for the timeout.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeadMan {
    /// When the last command arrived, `CLOCK_MONOTONIC` ns.
    pub last_command_ns: u64,
    /// How long ago that was, s.
    pub since_last_command_s: f64,
}

/// The newest command ran out (`valid_until_ns` passed with no newer one).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Expired {
    /// The command's limit, `CLOCK_MONOTONIC` ns.
    pub valid_until_ns: u64,
    /// How long ago it arrived, s.
    pub since_last_command_s: f64,
}

/// What changed in one look at the commands, each at most once until it clears.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CommandEvents {
    /// A command arrived after the dead-man had engaged: the motor follows again.
    pub dead_man_cleared: bool,
    /// The dead-man engaged now.
    pub dead_man: Option<DeadMan>,
    /// The newest command ran out now.
    pub expired: Option<Expired>,
}

/// The newest command and what the motor may do with it.
#[derive(Debug, Clone)]
pub struct CommandWatch {
    voltage_limit_v: f64,
    dead_man_ns: u64,
    voltage_v: f64,
    newest: Option<MotorCommand>,
    last_command_ns: Option<u64>,
    dead_man_active: bool,
    expired: bool,
}

impl CommandWatch {
    /// A watch that clamps to `voltage_limit_v` and zeroes the motor after
    /// `dead_man_s` without a command. The motor is at zero until the first command.
    pub fn new(voltage_limit_v: f64, dead_man_s: f64) -> Self {
        Self {
            voltage_limit_v: voltage_limit_v.abs(),
            dead_man_ns: (dead_man_s.max(0.0) * 1e9).round() as u64,
            voltage_v: 0.0,
            newest: None,
            last_command_ns: None,
            dead_man_active: false,
            expired: false,
        }
    }

    /// A command that arrived at `now_ns`: its voltage (clamped; zero unless in voltage
    /// mode with a finite voltage) from now on, and its limit. Clears the dead-man.
    pub fn take(&mut self, command: &MotorCommand, now_ns: u64) -> CommandEvents {
        self.newest = Some(*command);
        self.last_command_ns = Some(now_ns);
        self.expired = false;
        self.voltage_v = if command.mode == COMMAND_MODE_VOLTAGE && command.voltage_v.is_finite() {
            command
                .voltage_v
                .clamp(-self.voltage_limit_v, self.voltage_limit_v)
        } else {
            0.0
        };
        let cleared = std::mem::take(&mut self.dead_man_active);
        CommandEvents {
            dead_man_cleared: cleared,
            ..CommandEvents::default()
        }
    }

    /// The limits at `now_ns`: the dead-man (no command for its timeout) and the newest
    /// command's own `valid_until_ns` (0 = none) each zero the motor; each is reported
    /// once, when it starts.
    pub fn watch(&mut self, now_ns: u64) -> CommandEvents {
        let mut events = CommandEvents::default();
        if let Some(last) = self.last_command_ns
            && !self.dead_man_active
            && now_ns.saturating_sub(last) > self.dead_man_ns
        {
            self.dead_man_active = true;
            events.dead_man = Some(DeadMan {
                last_command_ns: last,
                since_last_command_s: (now_ns - last) as f64 * 1e-9,
            });
        }
        if self.dead_man_active {
            self.voltage_v = 0.0;
        }
        let valid_until_ns = self.newest.map_or(0, |c| c.valid_until_ns);
        if valid_until_ns != 0 && now_ns > valid_until_ns {
            if !self.expired {
                self.expired = true;
                events.expired = Some(Expired {
                    valid_until_ns,
                    since_last_command_s: self
                        .last_command_ns
                        .map_or(0.0, |last| now_ns.saturating_sub(last) as f64 * 1e-9),
                });
            }
            self.voltage_v = 0.0;
        }
        events
    }

    /// The voltage to apply now, V.
    pub fn voltage_v(&self) -> f64 {
        self.voltage_v
    }

    /// The newest command taken, if any.
    pub fn newest(&self) -> Option<&MotorCommand> {
        self.newest.as_ref()
    }

    /// Whether the dead-man holds the motor at zero.
    pub fn dead_man_active(&self) -> bool {
        self.dead_man_active
    }

    /// Whether the newest command has run out.
    pub fn expired(&self) -> bool {
        self.expired
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use standstill_contract::COMMAND_MODE_OFF;

    fn command(voltage_v: f64, valid_until_ns: u64) -> MotorCommand {
        MotorCommand {
            seq: 1,
            stamp_ns: 0,
            valid_until_ns,
            voltage_v,
            mode: COMMAND_MODE_VOLTAGE,
            reserved: 0,
        }
    }

    #[test]
    fn a_command_is_clamped_and_zero_unless_in_voltage_mode() {
        let mut watch = CommandWatch::new(12.0, 0.05);
        assert_eq!(watch.voltage_v(), 0.0, "nothing before the first command");
        watch.take(&command(30.0, 0), 0);
        assert_eq!(watch.voltage_v(), 12.0);
        watch.take(&command(-30.0, 0), 0);
        assert_eq!(watch.voltage_v(), -12.0);
        watch.take(&command(f64::NAN, 0), 0);
        assert_eq!(watch.voltage_v(), 0.0);
        let off = MotorCommand {
            mode: COMMAND_MODE_OFF,
            ..command(5.0, 0)
        };
        watch.take(&off, 0);
        assert_eq!(watch.voltage_v(), 0.0);
    }

    #[test]
    fn the_motor_stops_when_the_command_runs_out_and_once_it_is_reported() {
        let mut watch = CommandWatch::new(24.0, 1.0);
        watch.take(&command(6.0, 20_000_000), 10_000_000);
        assert!(
            watch.watch(20_000_000).expired.is_none(),
            "valid up to its limit"
        );
        assert_eq!(watch.voltage_v(), 6.0);
        let events = watch.watch(20_000_001);
        let expired = events.expired.expect("ran out");
        assert_eq!(expired.valid_until_ns, 20_000_000);
        assert!((expired.since_last_command_s - 0.010_000_001).abs() < 1e-12);
        assert_eq!(watch.voltage_v(), 0.0);
        assert!(watch.watch(30_000_000).expired.is_none(), "reported once");
        assert_eq!(watch.voltage_v(), 0.0);
        // A newer command moves the motor again.
        watch.take(&command(3.0, 50_000_000), 40_000_000);
        assert!(watch.watch(40_000_000).expired.is_none());
        assert_eq!(watch.voltage_v(), 3.0);
    }

    #[test]
    fn the_dead_man_engages_without_commands_and_clears_with_the_next() {
        let mut watch = CommandWatch::new(24.0, 0.05);
        assert_eq!(
            watch.watch(10_000_000_000),
            CommandEvents::default(),
            "no command yet: nothing to time"
        );
        watch.take(&command(6.0, 0), 0);
        assert!(watch.watch(50_000_000).dead_man.is_none());
        let events = watch.watch(50_000_001);
        assert_eq!(
            events.dead_man,
            Some(DeadMan {
                last_command_ns: 0,
                since_last_command_s: 0.050_000_001
            })
        );
        assert!(watch.dead_man_active());
        assert_eq!(watch.voltage_v(), 0.0);
        assert!(watch.watch(60_000_000).dead_man.is_none(), "reported once");
        let events = watch.take(&command(2.0, 0), 70_000_000);
        assert!(events.dead_man_cleared);
        assert_eq!(watch.voltage_v(), 2.0);
        assert!(!watch.dead_man_active());
    }
}
