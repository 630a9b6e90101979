//! A simulated VESC on the master side of a pty pair, for the tests and for trying
//! the driver without hardware: it decodes the driver's packets through the kernel's
//! real tty path, keeps every duty cycle it is sent with its `CLOCK_MONOTONIC` arrival,
//! drives a [`Plant`] with the voltage (duty x supply) and answers each telemetry
//! request from it (the tachometer counts the pendulum's angle). A [`SimulatedImu`]
//! writes the same plant's IMU reading, with noise, as IIO sysfs files.
//!
//! The plant is the caller's: the tests against the daemon give the bicycle's own
//! model; [`HeldPendulum`] is a bicycle held still on a stand whose pendulum follows
//! the voltage with a first-order lag.

use std::fs::File;
use std::io::{Read, Write};
use std::os::fd::{AsFd, OwnedFd};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

use nix::poll::{PollFd, PollFlags, PollTimeout, poll};
use nix::sys::termios::{self, SetArg};
use standstill_driver::monotonic_ns;

use crate::commands::{self, COMM_GET_VALUES, Values};
use crate::packet::{self, Decoder};

/// What the simulated VESC drives and the simulated IMU senses.
pub trait Plant: Send {
    /// Advances by `dt_s` with `voltage_v` across the motor.
    fn step(&mut self, voltage_v: f64, dt_s: f64);
    /// The pendulum's angle relative to the frame, rad.
    fn pendulum_angle_rad(&self) -> f64;
    /// The motor current now, A.
    fn motor_current_a(&self) -> f64;
    /// The IMU's exact reading now, in the body frame: angular rate (rad/s) and
    /// specific force (m/s^2).
    fn imu(&self) -> ([f64; 3], [f64; 3]);
}

/// A plant shared by the simulated VESC and the simulated IMU.
pub type SharedPlant = Arc<Mutex<dyn Plant>>;

/// A bicycle held still and upright on a stand, its pendulum free: the pendulum's
/// speed follows the voltage with a first-order lag (0.02 rad/s per volt, 50 ms), the
/// current is the voltage less the back-EMF (0.5 V s/rad) over 2 ohm.
#[derive(Debug, Clone, Default)]
pub struct HeldPendulum {
    angle_rad: f64,
    rate_rad_s: f64,
    voltage_v: f64,
}

impl Plant for HeldPendulum {
    fn step(&mut self, voltage_v: f64, dt_s: f64) {
        self.voltage_v = voltage_v;
        self.rate_rad_s += dt_s * (0.02 * voltage_v - self.rate_rad_s) / 0.05;
        self.angle_rad += dt_s * self.rate_rad_s;
    }
    fn pendulum_angle_rad(&self) -> f64 {
        self.angle_rad
    }
    fn motor_current_a(&self) -> f64 {
        (self.voltage_v - 0.5 * self.rate_rad_s) / 2.0
    }
    fn imu(&self) -> ([f64; 3], [f64; 3]) {
        ([0.0; 3], [0.0, 0.0, 9.806_65])
    }
}

/// What the simulated VESC saw.
#[derive(Debug, Default)]
struct Seen {
    duties: Vec<(u64, f64)>,
}

/// A simulated VESC serving one pty pair.
pub struct SimulatedVesc {
    slave_path: PathBuf,
    seen: Arc<Mutex<Seen>>,
    requests: Arc<AtomicU64>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    // The slave end stays open here so that the pty lives while the driver reopens it.
    _slave: OwnedFd,
}

impl SimulatedVesc {
    /// A pty pair with the simulated VESC on its master, driving `plant` from a supply
    /// of `supply_v`, its tachometer counting `counts_per_rev` a turn of the pendulum.
    ///
    /// # Errors
    /// An OS error opening the pty.
    pub fn start(plant: SharedPlant, supply_v: f64, counts_per_rev: u32) -> std::io::Result<Self> {
        let pty = nix::pty::openpty(None, None).map_err(std::io::Error::from)?;
        let slave_path = nix::unistd::ttyname(&pty.slave).map_err(std::io::Error::from)?;
        let mut settings = termios::tcgetattr(pty.master.as_fd()).map_err(std::io::Error::from)?;
        termios::cfmakeraw(&mut settings);
        termios::tcsetattr(pty.master.as_fd(), SetArg::TCSANOW, &settings)
            .map_err(std::io::Error::from)?;
        let seen = Arc::new(Mutex::new(Seen::default()));
        let requests = Arc::new(AtomicU64::new(0));
        let stop = Arc::new(AtomicBool::new(false));
        let thread = {
            let (seen, requests, stop) = (seen.clone(), requests.clone(), stop.clone());
            let master = File::from(pty.master);
            std::thread::spawn(move || {
                serve(
                    master,
                    &plant,
                    supply_v,
                    counts_per_rev,
                    &seen,
                    &requests,
                    &stop,
                )
            })
        };
        Ok(Self {
            slave_path,
            seen,
            requests,
            stop,
            thread: Some(thread),
            _slave: pty.slave,
        })
    }

    /// The serial line a driver opens (`/dev/pts/N`).
    pub fn serial_port(&self) -> &std::path::Path {
        &self.slave_path
    }

    /// Every duty cycle received, with its arrival (`CLOCK_MONOTONIC` ns).
    pub fn duties(&self) -> Vec<(u64, f64)> {
        self.seen
            .lock()
            .map(|s| s.duties.clone())
            .unwrap_or_default()
    }

    /// Telemetry requests answered.
    pub fn requests(&self) -> u64 {
        self.requests.load(Ordering::Relaxed)
    }
}

impl Drop for SimulatedVesc {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// The simulated VESC's loop: read, decode, integrate, answer.
fn serve(
    mut master: File,
    plant: &Mutex<dyn Plant>,
    supply_v: f64,
    counts_per_rev: u32,
    seen: &Mutex<Seen>,
    requests: &AtomicU64,
    stop: &AtomicBool,
) {
    let mut decoder = Decoder::new();
    let mut duty = 0.0_f64;
    let mut last_ns = monotonic_ns();
    let mut buffer = [0u8; 512];
    while !stop.load(Ordering::Relaxed) {
        let mut fds = [PollFd::new(master.as_fd(), PollFlags::POLLIN)];
        if !matches!(poll(&mut fds, PollTimeout::from(2u8)), Ok(n) if n > 0) {
            continue;
        }
        match master.read(&mut buffer) {
            Ok(n) if n > 0 => decoder.push(&buffer[..n]),
            // The driver closed its end (EIO on a pty master): wait for it to reopen.
            _ => {
                std::thread::sleep(std::time::Duration::from_millis(2));
                continue;
            }
        }
        while let Some(payload) = decoder.next_payload() {
            let now_ns = monotonic_ns();
            // The motor between the last packet and this one, in steps of at most 1 ms.
            let mut left_s = now_ns.saturating_sub(last_ns) as f64 * 1e-9;
            last_ns = now_ns;
            let Ok(mut plant) = plant.lock() else {
                return;
            };
            while left_s > 0.0 {
                let dt = left_s.min(1e-3);
                plant.step(duty * supply_v, dt);
                left_s -= dt;
            }
            if let Some(d) = commands::parse_set_duty(&payload) {
                duty = d;
                if let Ok(mut s) = seen.lock() {
                    s.duties.push((now_ns, d));
                }
            } else if payload.first() == Some(&COMM_GET_VALUES) {
                let values = Values {
                    temp_fet_c: 30.0,
                    temp_motor_c: 25.0,
                    motor_current_a: plant.motor_current_a(),
                    duty,
                    input_voltage_v: supply_v,
                    tachometer: (plant.pendulum_angle_rad() / std::f64::consts::TAU
                        * f64::from(counts_per_rev))
                    .round() as i32,
                    ..Values::default()
                };
                if master.write_all(&packet::encode(&values.encode())).is_ok() {
                    requests.fetch_add(1, Ordering::Relaxed);
                }
            }
        }
    }
}

/// A simulated IIO IMU: a directory of the IIO sysfs files of the plant's IMU,
/// rewritten every millisecond with white noise of about
/// the datasheet figures the daemon assumes (0.003 rad/s on each gyro axis, 0.03 m/s^2
/// on each accelerometer axis), each file replaced whole (a reader never sees half of
/// one).
pub struct SimulatedImu {
    dir: PathBuf,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

/// The simulated IMU's scales: rad/s and m/s^2 per count.
const GYRO_SCALE: f64 = 1e-5;
const ACCEL_SCALE: f64 = 1e-4;

impl SimulatedImu {
    /// Creates the files in `dir` (made if missing) and starts rewriting them.
    ///
    /// # Errors
    /// An OS error writing the files.
    pub fn start(dir: &std::path::Path, plant: SharedPlant) -> std::io::Result<Self> {
        std::fs::create_dir_all(dir)?;
        std::fs::write(dir.join("in_anglvel_scale"), format!("{GYRO_SCALE}\n"))?;
        std::fs::write(dir.join("in_accel_scale"), format!("{ACCEL_SCALE}\n"))?;
        let mut noise = Noise(0x9e37_79b9_7f4a_7c15);
        write_reading(dir, &plant, &mut noise)?;
        let stop = Arc::new(AtomicBool::new(false));
        let thread = {
            let (dir, stop) = (dir.to_path_buf(), stop.clone());
            std::thread::spawn(move || {
                while !stop.load(Ordering::Relaxed) {
                    let _ = write_reading(&dir, &plant, &mut noise);
                    std::thread::sleep(std::time::Duration::from_millis(1));
                }
            })
        };
        Ok(Self {
            dir: dir.to_path_buf(),
            stop,
            thread: Some(thread),
        })
    }

    /// The IIO device directory.
    pub fn dir(&self) -> &std::path::Path {
        &self.dir
    }
}

impl Drop for SimulatedImu {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// A small deterministic generator (xorshift64*), uniform in [-1, 1).
struct Noise(u64);

impl Noise {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let bits = self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11;
        bits as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// One reading of the plant's IMU, each channel's file replaced.
fn write_reading(
    dir: &std::path::Path,
    plant: &Mutex<dyn Plant>,
    noise: &mut Noise,
) -> std::io::Result<()> {
    let (gyro, accel) = plant
        .lock()
        .map(|p| p.imu())
        .map_err(|_| std::io::Error::other("the plant's lock is poisoned"))?;
    // Uniform noise of half-width a has the standard deviation a / sqrt(3).
    let gyro_half_width = 0.003 * 3f64.sqrt();
    let accel_half_width = 0.03 * 3f64.sqrt();
    for (i, axis) in ["x", "y", "z"].iter().enumerate() {
        let gyro_counts = (gyro[i] + gyro_half_width * noise.next()) / GYRO_SCALE;
        let accel_counts = (accel[i] + accel_half_width * noise.next()) / ACCEL_SCALE;
        for (name, value) in [
            (format!("in_anglvel_{axis}_raw"), gyro_counts),
            (format!("in_accel_{axis}_raw"), accel_counts),
        ] {
            let temporary = dir.join(format!(".{name}.new"));
            std::fs::write(&temporary, format!("{}\n", value.round() as i64))?;
            std::fs::rename(&temporary, dir.join(name))?;
        }
    }
    Ok(())
}
