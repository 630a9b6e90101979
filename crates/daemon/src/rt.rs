//! The crate's only `unsafe` code: thin wrappers over the POSIX calls the loop needs
//! (absolute sleeps, real-time scheduling, memory locking,
//! signal handlers, sending signals). Each call is one libc function with plain
//! arguments; the wrappers turn their status into `io::Error`s.
#![allow(unsafe_code)]

use std::io;
use std::sync::atomic::{AtomicBool, Ordering};

/// `CLOCK_MONOTONIC` now, ns: the driver kit's clock, the one every stamp of the
/// contract is in.
pub use standstill_driver::monotonic_ns;

/// Sleeps until `CLOCK_MONOTONIC` reaches `deadline_ns` (absolute, so a late wake-up
/// does not shift later deadlines); returns at once if it has passed. Interruptions by
/// a signal resume the sleep unless `stop` has been set.
pub fn sleep_until_ns(deadline_ns: u64, stop: &AtomicBool) {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    loop {
        // SAFETY: `ts` is a valid timespec and the remaining-time pointer may be null
        // with TIMER_ABSTIME; the call only reads `ts`.
        let rc = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                std::ptr::null_mut(),
            )
        };
        if rc != libc::EINTR || stop.load(Ordering::Relaxed) {
            return;
        }
    }
}

/// What [`enable_realtime`] achieved (the start-up event's `realtime`); the warnings
/// say what was not permitted.
pub use standstill_controller::events::RealtimeReport;

/// Applies the real-time settings to the calling thread (and `mlockall` to the
/// process). Nothing here is fatal: a development machine without the privileges
/// runs with warnings.
pub fn enable_realtime(priority: u32, cpu: Option<usize>, mlock: bool) -> RealtimeReport {
    let mut report = RealtimeReport::default();
    if mlock {
        // SAFETY: mlockall takes flags only and changes no memory contents.
        let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
        if rc == 0 {
            report.mlocked = true;
        } else {
            report.warnings.push(format!(
                "mlockall failed ({}): pages may fault on the loop path; grant CAP_IPC_LOCK or raise LimitMEMLOCK",
                io::Error::last_os_error()
            ));
        }
    }
    if let Some(cpu) = cpu {
        // SAFETY: `set` is a zeroed cpu_set_t owned by this frame; CPU_SET writes one bit
        // of it (cpu < 1024 = CPU_SETSIZE is checked by the config), and
        // sched_setaffinity(0, ...) reads it for the calling thread.
        let rc = unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            libc::CPU_SET(cpu, &mut set);
            libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
        };
        if rc == 0 {
            report.pinned = true;
        } else {
            report.warnings.push(format!(
                "cannot pin the control thread to CPU {cpu}: {}",
                io::Error::last_os_error()
            ));
        }
    }
    if priority > 0 {
        let param = libc::sched_param {
            sched_priority: priority as libc::c_int,
        };
        // SAFETY: `param` is a valid sched_param; pid 0 is the calling thread on Linux.
        let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
        if rc == 0 {
            report.sched_fifo = true;
        } else {
            report.warnings.push(format!(
                "SCHED_FIFO priority {priority} not permitted ({}): running with the normal scheduler, expect more jitter; grant CAP_SYS_NICE or LimitRTPRIO",
                io::Error::last_os_error()
            ));
        }
    }
    report
}

/// How much of the stack [`prefault_stack`] touches: far more than the loop's deepest
/// call (the step, IPC receive and send, a queue push) needs.
pub const PREFAULT_STACK_BYTES: usize = 256 * 1024;

/// Writes [`PREFAULT_STACK_BYTES`] of the calling thread's stack, so that those pages
/// are resident (and, after `mlockall(MCL_FUTURE)`, locked) before the loop runs.
#[inline(never)]
pub fn prefault_stack() {
    let mut buffer = [0u8; PREFAULT_STACK_BYTES];
    // Through black_box the writes cannot be optimized away.
    std::hint::black_box(&mut buffer);
}

static TERMINATION_REQUESTED: AtomicBool = AtomicBool::new(false);

extern "C" fn on_termination_signal(_signal: libc::c_int) {
    // Only an atomic store: async-signal-safe.
    TERMINATION_REQUESTED.store(true, Ordering::SeqCst);
}

/// Installs handlers for SIGTERM and SIGINT that set a flag (see [`termination_flag`]).
///
/// # Errors
/// The `sigaction` call's error.
pub fn install_termination_handlers() -> io::Result<()> {
    for signal in [libc::SIGTERM, libc::SIGINT] {
        // SAFETY: the handler only stores to an atomic (async-signal-safe); `action` is
        // zero-initialised and then filled with a valid handler and an empty mask; no
        // SA_RESTART, so blocking calls return EINTR and the loops check the flag.
        let rc = unsafe {
            let mut action: libc::sigaction = std::mem::zeroed();
            action.sa_sigaction = on_termination_signal as *const () as libc::sighandler_t;
            libc::sigemptyset(&mut action.sa_mask);
            action.sa_flags = 0;
            libc::sigaction(signal, &action, std::ptr::null_mut())
        };
        if rc != 0 {
            return Err(io::Error::last_os_error());
        }
    }
    Ok(())
}

/// The flag the termination handlers set.
pub fn termination_flag() -> &'static AtomicBool {
    &TERMINATION_REQUESTED
}

/// Sends `signal` (e.g. `libc::SIGTERM`) to process `pid`.
///
/// # Errors
/// The `kill` call's error (no such process, not permitted).
pub fn send_signal(pid: u32, signal: libc::c_int) -> io::Result<()> {
    let pid = libc::pid_t::try_from(pid)
        .map_err(|_| io::Error::new(io::ErrorKind::InvalidInput, "pid out of range"))?;
    // SAFETY: kill takes plain integers; a wrong pid is reported as an error.
    let rc = unsafe { libc::kill(pid, signal) };
    if rc == 0 {
        Ok(())
    } else {
        Err(io::Error::last_os_error())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn absolute_sleep_reaches_its_deadline() {
        let stop = AtomicBool::new(false);
        let start = monotonic_ns();
        let deadline = start + 5_000_000;
        sleep_until_ns(deadline, &stop);
        let woke = monotonic_ns();
        assert!(woke >= deadline, "woke {} ns early", deadline - woke);
        // A deadline in the past returns at once.
        let before = monotonic_ns();
        sleep_until_ns(start, &stop);
        assert!(monotonic_ns() - before < 50_000_000);
    }

    #[test]
    fn the_monotonic_clock_agrees_with_std() {
        let a = monotonic_ns();
        let t = std::time::Instant::now();
        std::thread::sleep(std::time::Duration::from_millis(20));
        let b = monotonic_ns();
        let std_ns = t.elapsed().as_nanos() as i128;
        assert!(((b - a) as i128 - std_ns).abs() < 5_000_000);
    }
}
