//! # standstill-driver-c
//!
//! The driver kit's C ABI (`libstandstill_driver.so` and `libstandstill_driver.a`,
//! declared in `include/standstill_driver.h`): a motor driver in C or C++ opens a link
//! to `standstilld`, polls it for the voltage to apply (the newest command, zero when
//! it runs out or none came for the dead-man's timeout), sets its flags and publishes
//! its samples, all through `standstill_driver::DriverLink`, the one implementation the
//! simulated driver uses too.
//!
//! Every function checks its pointers for null, never unwinds into C (a panic is caught
//! and reported as `STANDSTILL_ERR_PANIC`), and reports a failure as a negative code
//! with its message kept per thread for [`standstill_driver_last_error`].
#![deny(clippy::undocumented_unsafe_blocks)]

/// The contract's payloads (`standstill-contract`), as the header mirrors them.
pub use driver_kit::contract;

use std::cell::RefCell;
use std::ffi::{CStr, CString, c_char, c_int};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;

use driver_kit::contract::{RawSensorSample, SensorSample};
use driver_kit::{
    DEFAULT_DEAD_MAN_S, DriverError, DriverLink, DriverSettings, IpcConfig, SampleKind,
};

/// Success.
pub const STANDSTILL_OK: c_int = 0;
/// A required pointer was null.
pub const STANDSTILL_ERR_NULL: c_int = -1;
/// A setting or the configuration file is wrong (the message names the key).
pub const STANDSTILL_ERR_SETTINGS: c_int = -2;
/// The runtime directory or `/dev/shm` is not the user's own.
pub const STANDSTILL_ERR_UNSAFE_RUNTIME: c_int = -3;
/// Another driver publishes on the services already.
pub const STANDSTILL_ERR_ALREADY_RUNNING: c_int = -4;
/// iceoryx2 failed.
pub const STANDSTILL_ERR_IPC: c_int = -5;
/// A sample of the other kind than the link publishes.
pub const STANDSTILL_ERR_WRONG_KIND: c_int = -6;
/// An operating-system call failed (a file could not be read).
pub const STANDSTILL_ERR_OS: c_int = -7;
/// The kit panicked (a bug of the kit's): the link must not be used again.
pub const STANDSTILL_ERR_PANIC: c_int = -8;

/// `StandstillDriverOptions::sample_kind`: as the configuration's `sensors.mode`.
pub const STANDSTILL_SAMPLES_FROM_CONFIG: u32 = 0;
/// `StandstillDriverOptions::sample_kind`: the exact state (`<prefix>/sensor`).
pub const STANDSTILL_SAMPLES_STATE: u32 = 1;
/// `StandstillDriverOptions::sample_kind`: raw measurements (`<prefix>/raw`).
pub const STANDSTILL_SAMPLES_RAW: u32 = 2;

/// `StandstillActuation::events`: a new command was taken in this poll.
pub const STANDSTILL_EVENT_COMMAND: u32 = 1 << 0;
/// `StandstillActuation::events`: the dead-man engaged in this poll.
pub const STANDSTILL_EVENT_DEAD_MAN: u32 = 1 << 1;
/// `StandstillActuation::events`: the newest command ran out in this poll.
pub const STANDSTILL_EVENT_EXPIRED: u32 = 1 << 2;
/// `StandstillActuation::events`: a command cleared the dead-man in this poll.
pub const STANDSTILL_EVENT_DEAD_MAN_CLEARED: u32 = 1 << 3;

/// `StandstillActuation::state`: the dead-man holds the motor at zero.
pub const STANDSTILL_MOTOR_DEAD_MAN: u32 = 1 << 0;
/// `StandstillActuation::state`: the newest command has run out.
pub const STANDSTILL_MOTOR_EXPIRED: u32 = 1 << 1;
/// `StandstillActuation::state`: no command has come yet.
pub const STANDSTILL_MOTOR_NO_COMMAND: u32 = 1 << 2;

/// How to open a link (`standstill_driver_options_init` fills the defaults).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct StandstillDriverOptions {
    /// The daemon's configuration file, whose `[ipc]` and `sensors.mode` the driver
    /// follows; null: the built-in defaults.
    pub config_path: *const c_char,
    /// Overrides `ipc.service_prefix`; null: the file's.
    pub service_prefix: *const c_char,
    /// Overrides `ipc.runtime_dir`; null: the file's.
    pub runtime_dir: *const c_char,
    /// `STANDSTILL_SAMPLES_*`.
    pub sample_kind: u32,
    /// Zero.
    pub reserved: u32,
    /// The hardware's voltage limit, V; every command is clamped to it. Must be set
    /// (finite, positive).
    pub voltage_limit_v: f64,
    /// No command for this long, s: the motor is zeroed; 0: the default (0.05 s).
    pub dead_man_s: f64,
}

/// What one poll says the motor must do.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StandstillActuation {
    /// The voltage to apply from now on, V.
    pub voltage_v: f64,
    /// The newest command's sequence number (0: none yet).
    pub command_seq: u64,
    /// The newest command's stamp, `CLOCK_MONOTONIC` ns.
    pub command_stamp_ns: u64,
    /// The newest command's limit, `CLOCK_MONOTONIC` ns (0: none).
    pub valid_until_ns: u64,
    /// `STANDSTILL_EVENT_*`: what happened in this poll.
    pub events: u32,
    /// `STANDSTILL_MOTOR_*`: the motor's state after it.
    pub state: u32,
}

/// An open link (opaque to C).
pub struct StandstillDriver {
    link: DriverLink,
}

thread_local! {
    static LAST_ERROR: RefCell<CString> = RefCell::new(CString::default());
}

/// Keeps `message` as this thread's last error.
fn remember(message: String) {
    let message = CString::new(message.replace('\0', " ")).unwrap_or_default();
    LAST_ERROR.with(|last| *last.borrow_mut() = message);
}

/// The code of an error, after keeping its message.
fn fail(error: DriverError) -> c_int {
    let code = match &error {
        DriverError::Settings { .. } => STANDSTILL_ERR_SETTINGS,
        DriverError::UnsafeRuntime { .. } => STANDSTILL_ERR_UNSAFE_RUNTIME,
        DriverError::AlreadyRunning { .. } => STANDSTILL_ERR_ALREADY_RUNNING,
        DriverError::WrongSampleKind { .. } => STANDSTILL_ERR_WRONG_KIND,
        DriverError::Os { .. } => STANDSTILL_ERR_OS,
        _ => STANDSTILL_ERR_IPC,
    };
    remember(error.to_string());
    code
}

/// Runs `body`, turning a panic into `STANDSTILL_ERR_PANIC`.
fn guarded(body: impl FnOnce() -> c_int) -> c_int {
    catch_unwind(AssertUnwindSafe(body)).unwrap_or_else(|_| {
        remember("standstill_driver: internal error (a panic in the kit)".into());
        STANDSTILL_ERR_PANIC
    })
}

/// A setting's error.
fn settings_error(key: &str, problem: impl Into<String>) -> DriverError {
    DriverError::Settings {
        path: None,
        key: key.to_owned(),
        problem: problem.into(),
    }
}

/// The string behind `pointer` (null: none).
///
/// # Safety
/// `pointer` is null or a NUL-terminated string valid for reads.
unsafe fn optional_str<'a>(
    pointer: *const c_char,
    key: &str,
) -> Result<Option<&'a str>, DriverError> {
    if pointer.is_null() {
        return Ok(None);
    }
    // SAFETY: the caller promises a NUL-terminated string.
    let text = unsafe { CStr::from_ptr(pointer) };
    text.to_str()
        .map(Some)
        .map_err(|_| settings_error(key, "is not UTF-8"))
}

/// The settings the options describe.
///
/// # Safety
/// The options' strings are null or NUL-terminated.
unsafe fn settings_of(options: &StandstillDriverOptions) -> Result<DriverSettings, DriverError> {
    // SAFETY: forwarded from the caller.
    let config_path = unsafe { optional_str(options.config_path, "config_path") }?;
    let mut settings = match config_path {
        Some(path) => DriverSettings::load(Path::new(path), options.voltage_limit_v)?,
        None => DriverSettings::new(
            IpcConfig::default(),
            SampleKind::State,
            options.voltage_limit_v,
        ),
    };
    // SAFETY: forwarded from the caller.
    if let Some(prefix) = unsafe { optional_str(options.service_prefix, "service_prefix") }? {
        settings.ipc.service_prefix = prefix.to_owned();
    }
    // SAFETY: forwarded from the caller.
    if let Some(dir) = unsafe { optional_str(options.runtime_dir, "runtime_dir") }? {
        settings.ipc.runtime_dir = Some(dir.into());
    }
    settings.samples = match options.sample_kind {
        STANDSTILL_SAMPLES_FROM_CONFIG => settings.samples,
        STANDSTILL_SAMPLES_STATE => SampleKind::State,
        STANDSTILL_SAMPLES_RAW => SampleKind::Raw,
        other => {
            return Err(settings_error(
                "sample_kind",
                format!("{other} is none of STANDSTILL_SAMPLES_FROM_CONFIG, _STATE, _RAW"),
            ));
        }
    };
    settings.dead_man_s = if options.dead_man_s == 0.0 {
        DEFAULT_DEAD_MAN_S
    } else {
        options.dead_man_s
    };
    settings.validate()?;
    Ok(settings)
}

/// Fills `options` with the defaults: no file, no overrides, the samples as the file
/// says, the default dead-man, and no voltage limit (which must then be set).
///
/// # Safety
/// `options` is null or points to writable memory for one `StandstillDriverOptions`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn standstill_driver_options_init(
    options: *mut StandstillDriverOptions,
) -> c_int {
    if options.is_null() {
        remember("standstill_driver_options_init: options is null".into());
        return STANDSTILL_ERR_NULL;
    }
    let defaults = StandstillDriverOptions {
        config_path: std::ptr::null(),
        service_prefix: std::ptr::null(),
        runtime_dir: std::ptr::null(),
        sample_kind: STANDSTILL_SAMPLES_FROM_CONFIG,
        reserved: 0,
        voltage_limit_v: 0.0,
        dead_man_s: 0.0,
    };
    // SAFETY: non-null, and the caller promises it is writable.
    unsafe { options.write(defaults) };
    STANDSTILL_OK
}

/// Opens a link as `options` say; on success `*out` is the link (close it with
/// `standstill_driver_close`), on failure `*out` is null and the code says why.
///
/// # Safety
/// `options` is null or points to a valid `StandstillDriverOptions` whose strings are
/// null or NUL-terminated; `out` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn standstill_driver_open(
    options: *const StandstillDriverOptions,
    out: *mut *mut StandstillDriver,
) -> c_int {
    if out.is_null() || options.is_null() {
        remember("standstill_driver_open: options or out is null".into());
        return STANDSTILL_ERR_NULL;
    }
    // SAFETY: non-null and writable, as the caller promises.
    unsafe { out.write(std::ptr::null_mut()) };
    guarded(|| {
        // SAFETY: non-null; valid, as the caller promises.
        let options = unsafe { &*options };
        // SAFETY: the strings are null or NUL-terminated, as the caller promises.
        let opened = unsafe { settings_of(options) }.and_then(|s| DriverLink::open(&s));
        match opened {
            Ok(link) => {
                let driver = Box::into_raw(Box::new(StandstillDriver { link }));
                // SAFETY: as above.
                unsafe { out.write(driver) };
                STANDSTILL_OK
            }
            Err(error) => fail(error),
        }
    })
}

/// Closes a link (null: nothing). The services stay for the next driver.
///
/// # Safety
/// `driver` is null or came from `standstill_driver_open` and is not used again.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn standstill_driver_close(driver: *mut StandstillDriver) {
    if !driver.is_null() {
        // SAFETY: it came from `Box::into_raw` in `standstill_driver_open` and the
        // caller gives it up.
        drop(unsafe { Box::from_raw(driver) });
    }
}

/// The link behind `driver`, or the null error.
///
/// # Safety
/// `driver` is null or a live link of `standstill_driver_open`, not used elsewhere
/// during the call.
unsafe fn link_of<'a>(
    driver: *mut StandstillDriver,
    call: &str,
) -> Result<&'a mut DriverLink, c_int> {
    if driver.is_null() {
        remember(format!("{call}: driver is null"));
        return Err(STANDSTILL_ERR_NULL);
    }
    // SAFETY: non-null and live, as the caller promises.
    Ok(unsafe { &mut (*driver).link })
}

/// Takes the newest command (as arrived at `now_ns`, `CLOCK_MONOTONIC`), applies the
/// limits at `now_ns`, and writes what the motor must do into `*out`. Call it at least
/// once per millisecond or two, and apply `out->voltage_v` at once.
///
/// # Safety
/// `driver` is a live link; `out` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn standstill_driver_poll(
    driver: *mut StandstillDriver,
    now_ns: u64,
    out: *mut StandstillActuation,
) -> c_int {
    // SAFETY: as the caller promises.
    let link = match unsafe { link_of(driver, "standstill_driver_poll") } {
        Ok(link) => link,
        Err(code) => return code,
    };
    if out.is_null() {
        remember("standstill_driver_poll: out is null".into());
        return STANDSTILL_ERR_NULL;
    }
    guarded(|| {
        let poll = link.poll(now_ns);
        let commands = link.commands();
        let newest = commands.newest().copied().unwrap_or_default();
        let mut events = 0;
        let mut state = 0;
        if poll.command.is_some() {
            events |= STANDSTILL_EVENT_COMMAND;
        }
        if poll.events.dead_man.is_some() {
            events |= STANDSTILL_EVENT_DEAD_MAN;
        }
        if poll.events.expired.is_some() {
            events |= STANDSTILL_EVENT_EXPIRED;
        }
        if poll.events.dead_man_cleared {
            events |= STANDSTILL_EVENT_DEAD_MAN_CLEARED;
        }
        if commands.dead_man_active() {
            state |= STANDSTILL_MOTOR_DEAD_MAN;
        }
        if commands.expired() {
            state |= STANDSTILL_MOTOR_EXPIRED;
        }
        if commands.newest().is_none() {
            state |= STANDSTILL_MOTOR_NO_COMMAND;
        }
        let actuation = StandstillActuation {
            voltage_v: poll.voltage_v,
            command_seq: newest.seq,
            command_stamp_ns: newest.stamp_ns,
            valid_until_ns: newest.valid_until_ns,
            events,
            state,
        };
        // SAFETY: non-null and writable, as the caller promises.
        unsafe { out.write(actuation) };
        STANDSTILL_OK
    })
}

/// One sample through `publish` (the link's `publish_state` or `publish_raw`), for the
/// two C entry points: the null checks, the copy, the sequence number out.
///
/// # Safety
/// As `standstill_driver_publish_state`.
unsafe fn publish_sample<T>(
    driver: *mut StandstillDriver,
    sample: *const T,
    seq: *mut u64,
    call: &str,
    publish: impl FnOnce(&mut DriverLink, T) -> Result<u64, DriverError>,
) -> c_int {
    // SAFETY: as the caller promises.
    let link = match unsafe { link_of(driver, call) } {
        Ok(link) => link,
        Err(code) => return code,
    };
    if sample.is_null() {
        remember(format!("{call}: sample is null"));
        return STANDSTILL_ERR_NULL;
    }
    // SAFETY: non-null and valid, as the caller promises.
    let sample = unsafe { sample.read() };
    guarded(|| match publish(link, sample) {
        Ok(number) => {
            if !seq.is_null() {
                // SAFETY: non-null and writable, as the caller promises.
                unsafe { seq.write(number) };
            }
            STANDSTILL_OK
        }
        Err(error) => fail(error),
    })
}

/// Publishes the exact state (`seq` is the kit's; the link's flags are added); the
/// sequence number goes to `*seq` when it is not null.
///
/// # Safety
/// `driver` is a live link; `sample` points to a valid sample; `seq` is null or
/// writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn standstill_driver_publish_state(
    driver: *mut StandstillDriver,
    sample: *const SensorSample,
    seq: *mut u64,
) -> c_int {
    // SAFETY: forwarded from the caller.
    unsafe {
        publish_sample(
            driver,
            sample,
            seq,
            "standstill_driver_publish_state",
            |link, s| link.publish_state(s),
        )
    }
}

/// Publishes raw measurements, as `standstill_driver_publish_state`.
///
/// # Safety
/// As `standstill_driver_publish_state`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn standstill_driver_publish_raw(
    driver: *mut StandstillDriver,
    sample: *const RawSensorSample,
    seq: *mut u64,
) -> c_int {
    // SAFETY: forwarded from the caller.
    unsafe {
        publish_sample(
            driver,
            sample,
            seq,
            "standstill_driver_publish_raw",
            |link, s| link.publish_raw(s),
        )
    }
}

/// The bicycle's arming switch: non-zero = closed (the daemon may arm); opening it
/// disarms the daemon.
///
/// # Safety
/// `driver` is a live link.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn standstill_driver_set_arm_switch(
    driver: *mut StandstillDriver,
    closed: c_int,
) -> c_int {
    // SAFETY: as the caller promises.
    match unsafe { link_of(driver, "standstill_driver_set_arm_switch") } {
        Ok(link) => {
            link.set_arm_switch(closed != 0);
            STANDSTILL_OK
        }
        Err(code) => code,
    }
}

/// Sets (`on` non-zero) or clears status bits (`STANDSTILL_STATUS_SENSOR_FAULT`,
/// `_MOTOR_FAULT`, `_SIMULATED`, `_ARM_SWITCH`; other bits are ignored) that every
/// sample carries from now on.
///
/// # Safety
/// `driver` is a live link.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn standstill_driver_set_flag(
    driver: *mut StandstillDriver,
    flag: u32,
    on: c_int,
) -> c_int {
    // SAFETY: as the caller promises.
    match unsafe { link_of(driver, "standstill_driver_set_flag") } {
        Ok(link) => {
            link.set_flag(flag, on != 0);
            STANDSTILL_OK
        }
        Err(code) => code,
    }
}

/// The status bits the next sample carries (0 for a null link).
///
/// # Safety
/// `driver` is null or a live link.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn standstill_driver_status_flags(driver: *mut StandstillDriver) -> u32 {
    // SAFETY: as the caller promises.
    unsafe { link_of(driver, "standstill_driver_status_flags") }
        .map_or(0, |link| link.status_flags())
}

/// `CLOCK_MONOTONIC` now, ns: the clock of every stamp.
#[unsafe(no_mangle)]
pub extern "C" fn standstill_monotonic_ns() -> u64 {
    driver_kit::monotonic_ns()
}

/// The message of this thread's last failed call ("" when none failed yet); valid
/// until the thread's next failing call.
#[unsafe(no_mangle)]
pub extern "C" fn standstill_driver_last_error() -> *const c_char {
    LAST_ERROR.with(|last| last.borrow().as_ptr())
}
