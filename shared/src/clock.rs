//! CLOCK_MONOTONIC time and absolute-deadline sleeping for periodic loops (docs/architecture.md §8: sleep
//! to absolute deadlines with clock_nanosleep(TIMER_ABSTIME), never relative to now).

use nix::errno::Errno;
use nix::sys::time::TimeSpec;
use nix::time::{clock_gettime, clock_nanosleep, ClockId, ClockNanosleepFlags};

/// Time of period k (computed, never accumulated, so every process agrees bit for bit).
#[inline]
pub fn time_of(k: usize, period: f64) -> f64 {
    k as f64 * period
}

/// CLOCK_MONOTONIC in nanoseconds.
#[inline]
pub fn monotonic_ns() -> u64 {
    // CLOCK_MONOTONIC always exists on Linux (the vDSO answers without a system call); the
    // zero fallback is never taken.
    clock_gettime(ClockId::CLOCK_MONOTONIC).map_or(0, |ts| {
        ts.tv_sec() as u64 * 1_000_000_000 + ts.tv_nsec() as u64
    })
}

/// Sleep until CLOCK_MONOTONIC reaches `deadline_ns` (returns at once if it has passed).
/// It yields first: a process of the same priority waiting for this core (the next stage of
/// the chain, on a machine with fewer cores than processes) then runs at once, not after the
/// sleep's timer is armed, which on a VM takes several microseconds (docs/architecture.md §3).
pub fn sleep_until(deadline_ns: u64) {
    std::thread::yield_now();
    let ts = TimeSpec::new(
        (deadline_ns / 1_000_000_000) as i64,
        (deadline_ns % 1_000_000_000) as i64,
    );
    // No remainder is needed with TIMER_ABSTIME: a signal only means sleeping again.
    while clock_nanosleep(
        ClockId::CLOCK_MONOTONIC,
        ClockNanosleepFlags::TIMER_ABSTIME,
        &ts,
    ) == Err(Errno::EINTR)
    {}
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn monotonic_and_sleep_until_reach_the_deadline() {
        let a = monotonic_ns();
        let deadline = a + 2_000_000;
        sleep_until(deadline);
        let b = monotonic_ns();
        assert!(b >= deadline);
        // A deadline in the past returns at once (no assertion on how fast).
        sleep_until(a);
    }
}
