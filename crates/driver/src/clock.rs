//! The clock both sides stamp with.

use nix::time::{ClockId, clock_gettime};

/// `CLOCK_MONOTONIC` in nanoseconds: the clock of every stamp of the contract, shared
/// by the daemon and its driver on one machine. Zero only if the clock cannot be read,
/// which Linux does not allow for `CLOCK_MONOTONIC`.
pub fn monotonic_ns() -> u64 {
    clock_gettime(ClockId::CLOCK_MONOTONIC).map_or(0, |t| {
        (t.tv_sec() as u64) * 1_000_000_000 + t.tv_nsec() as u64
    })
}
