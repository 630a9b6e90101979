//! The VESC reference driver against the real daemon on raw sensors: the driver (in
//! this process, as `standstill-vesc` runs it) talks to the simulated VESC through a
//! pty pair, the kernel's real tty path, and reads a simulated IIO IMU; the daemon
//! estimates, is armed, and its voltage reaches the VESC as a duty cycle of the
//! supply; when the daemon is killed the duty goes to zero in the driver's first period
//! after the last command ran out. Times are the processes' own `CLOCK_MONOTONIC`
//! stamps.

mod common;

use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use common::*;
use nalgebra::SVector;
use standstill_controller::gains;
use standstill_daemon::config::DaemonConfig;
use standstill_driver_vesc::config::VescConfig;
use standstill_driver_vesc::driver::VescDriver;
use standstill_driver_vesc::simulated::{Plant, SharedPlant, SimulatedImu, SimulatedVesc};
use standstill_dynamics::sensors::FrameImu;
use standstill_dynamics::{GRAVITY_M_S2, LateralBike, Model, WithMotor, rk4_step, state};

const SUPPLY_V: f64 = 24.0;

/// The bicycle behind the simulated VESC and IMU: the daemon's own model of its preset
/// (as `standstilld sim` integrates it), held upright by hand until the motor first
/// gets a voltage, then free; on the ground at 80 deg.
struct Bicycle {
    model: WithMotor<LateralBike>,
    imu: FrameImu,
    torque_constant_nm_per_a: f64,
    x: SVector<f64, 5>,
    voltage_v: f64,
    free: bool,
}

impl Plant for Bicycle {
    fn step(&mut self, voltage_v: f64, dt_s: f64) {
        self.voltage_v = voltage_v;
        self.free |= voltage_v != 0.0;
        if self.free && self.x[state::ROLL].abs() < 80f64.to_radians() {
            self.x = rk4_step(
                &self.model,
                &self.x,
                &SVector::<f64, 1>::new(voltage_v),
                dt_s,
            );
        }
    }
    fn pendulum_angle_rad(&self) -> f64 {
        self.x[state::PENDULUM_ANGLE]
    }
    fn motor_current_a(&self) -> f64 {
        // The fifth state is the motor's torque.
        self.x[4] / self.torque_constant_nm_per_a
    }
    fn imu(&self) -> ([f64; 3], [f64; 3]) {
        let x_dot = self
            .model
            .f(&self.x, &SVector::<f64, 1>::new(self.voltage_v));
        let r = self.imu.reading(
            self.x[state::ROLL],
            self.x[state::ROLL_RATE],
            x_dot[state::ROLL_RATE],
        );
        (r.gyro_rad_s, r.accel_m_s2)
    }
}

#[test]
fn the_vesc_driver_is_armed_commanded_and_zeroed_when_the_daemon_dies() {
    let dir = scratch_dir("vesc");
    let prefix = format!("standstill-test-vesc-{}", std::process::id());
    let daemon_config = dir.join("standstilld.toml");
    std::fs::write(
        &daemon_config,
        format!("[ipc]\nservice_prefix = \"{prefix}\"\n[sensors]\nmode = \"raw\"\n"),
    )
    .expect("the daemon's file");
    let loaded = DaemonConfig::load(Some(&daemon_config)).expect("the daemon's configuration");
    let preset = gains::load_preset(&loaded.controller).expect("its preset");
    let bicycle = Bicycle {
        model: gains::plant(&preset, &loaded.controller.origin).expect("its model"),
        imu: FrameImu {
            height_m: loaded.controller.config.sensors.imu_height_m,
            gravity_m_s2: GRAVITY_M_S2,
        },
        torque_constant_nm_per_a: preset.motor.torque_constant_nm_per_a,
        x: SVector::zeros(),
        voltage_v: 0.0,
        free: false,
    };
    let plant: SharedPlant = Arc::new(Mutex::new(bicycle));
    let vesc = SimulatedVesc::start(plant.clone(), SUPPLY_V, 2100).expect("a pty pair");
    let imu = SimulatedImu::start(&dir.join("iio"), plant).expect("the IIO files");
    std::fs::write(dir.join("switch"), "1\n").expect("the arming switch");
    std::fs::write(
        dir.join("vesc.toml"),
        format!(
            "daemon_config = \"standstilld.toml\"\nserial_port = \"{}\"\niio_device = \"iio\"\ncounts_per_rev = 2100\nvoltage_limit_v = 24.0\narm_switch_file = \"switch\"\nrate_hz = 500.0\nreply_timeout_ms = 100\n",
            vesc.serial_port().display()
        ),
    )
    .expect("vesc.toml");
    // The simulated VESC is a thread of this process: on a loaded machine its reply can
    // come later than a real VESC's 5 ms (the default), and the test asserts every one
    // came.
    let config = VescConfig::load(&dir.join("vesc.toml")).expect("a valid vesc.toml");

    // The driver's loop, as the binary runs it; its kit's expiries kept.
    let stop = Arc::new(AtomicBool::new(false));
    let expiries = Arc::new(Mutex::new(Vec::<(u64, u64, f64)>::new()));
    let driver = {
        let (stop, expiries) = (stop.clone(), expiries.clone());
        std::thread::spawn(move || {
            let mut driver = VescDriver::open(config).expect("the driver opens");
            let period = Duration::from_secs_f64(driver.period_s());
            while !stop.load(Ordering::Relaxed) {
                let now_ns = standstill_driver::monotonic_ns();
                let done = driver.period(now_ns).expect("a period");
                if let Some(expired) = done.events.expired
                    && let Ok(mut e) = expiries.lock()
                {
                    e.push((now_ns, expired.valid_until_ns, done.duty));
                }
                std::thread::sleep(period);
            }
            driver.stop_motor().expect("the motor stops");
            driver.missed_replies()
        })
    };

    let mut run = Command::new(BIN)
        .args(["run", "--stop-after-s", "120", "--config"])
        .arg(&daemon_config)
        .arg("--log")
        .arg(dir.join("run.mcap"))
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start run");
    // Before the arm, nothing moves.
    wait_for_status(&prefix, Duration::from_secs(20), "estimating", |s| {
        s["estimator_converged"] == true
    });
    assert!(
        vesc.duties().iter().all(|&(_, d)| d == 0.0),
        "it moved before the arm"
    );
    arm(&prefix);
    wait_for_balancing_ticks(&prefix, 50);
    let moving: Vec<f64> = vesc
        .duties()
        .iter()
        .map(|&(_, d)| d)
        .filter(|d| *d != 0.0)
        .collect();
    assert!(
        !moving.is_empty(),
        "the daemon's voltage never reached the VESC"
    );
    assert!(
        moving.iter().all(|d| d.abs() <= 24.0 / SUPPLY_V),
        "beyond the limit: {moving:?}"
    );

    run.kill().expect("SIGKILL run"); // no last command
    let _ = run.wait();
    let deadline = std::time::Instant::now() + Duration::from_secs(10);
    let expired = loop {
        if let Some(&e) = expiries
            .lock()
            .ok()
            .and_then(|e| e.first().copied())
            .as_ref()
        {
            break e;
        }
        assert!(
            std::time::Instant::now() < deadline,
            "the command never ran out"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    let (noticed_ns, valid_until_ns, duty) = expired;
    assert_eq!(duty, 0.0, "the duty after the command ran out");
    // Noticed in the first period (2 ms) after the limit, with slack for a loaded machine.
    assert!(
        noticed_ns > valid_until_ns && noticed_ns - valid_until_ns < 50_000_000,
        "noticed {} ms after the limit",
        (noticed_ns - valid_until_ns) as f64 * 1e-6
    );
    // The VESC got the zero duty then, and nothing but zero after.
    let duties = vesc.duties();
    let after: Vec<f64> = duties
        .iter()
        .filter(|&&(t, _)| t >= noticed_ns)
        .map(|&(_, d)| d)
        .collect();
    assert!(!after.is_empty(), "no duty after the expiry");
    assert!(
        after.iter().all(|&d| d == 0.0),
        "it moved after the daemon died: {after:?}"
    );
    let first_zero = duties
        .iter()
        .find(|&&(t, d)| t >= valid_until_ns && d == 0.0)
        .expect("a zero");
    assert!(
        first_zero.0 - valid_until_ns < 60_000_000,
        "the VESC got zero late"
    );

    stop.store(true, Ordering::Relaxed);
    let missed = driver.join().expect("the driver's thread");
    assert_eq!(missed, 0, "the VESC always replied");
    assert_eq!(
        vesc.duties().last().map(|&(_, d)| d),
        Some(0.0),
        "stopped at zero"
    );
    drop(imu);
    let _ = std::fs::remove_dir_all(&dir);
}
