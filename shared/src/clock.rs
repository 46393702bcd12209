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

/// The kernel's scheduler tick falls on whole milliseconds of CLOCK_MONOTONIC on every CPU
/// at once (HZ 100, 250 or 1000: `tick_sched_timer` is aligned to the tick period, and ticks
/// are not skewed by default); the grid this module places deadlines against.
const TICK_GRID_NS: u64 = 1_000_000;

/// Below this step between the tick's phases in a period there is no phase to prefer.
const SMALLEST_TICK_STEP_NS: u64 = 40_000;

fn gcd(a: u64, b: u64) -> u64 {
    if b == 0 {
        a
    } else {
        gcd(b, a % b)
    }
}

/// The first absolute deadline of a loop of `period_ns` started at `now_ns`: at least a period
/// from now, placed so the kernel's ticks fall a quarter of their step after a deadline, when
/// the period's chain is done and its processes sleep, not in the microseconds after the
/// deadline (a tick costs 10-50 µs on a virtual machine). The ticks' phases in the period
/// are `g` apart, `g` = gcd(period, 1 ms): one phase, a quarter period after the deadline,
/// for a period that divides a millisecond. A period with no such step (gcd under 40 µs)
/// starts a period from now.
pub fn first_deadline(now_ns: u64, period_ns: u64) -> u64 {
    let earliest = now_ns.saturating_add(period_ns);
    let g = gcd(period_ns, TICK_GRID_NS);
    if g < SMALLEST_TICK_STEP_NS {
        return earliest;
    }
    // Deadlines at 3g/4 modulo g: the grid's points are then g/4 after one.
    let phase = g - g / 4;
    let offset = (phase + g - earliest % g) % g;
    earliest + offset
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every whole millisecond over `periods` deadlines from `first`: its distance after the
    /// deadline before it.
    fn tick_offsets(first: u64, period: u64, periods: u64) -> Vec<u64> {
        let end = first + periods * period;
        let mut t = first.div_ceil(TICK_GRID_NS) * TICK_GRID_NS;
        let mut v = Vec::new();
        while t < end {
            v.push((t - first) % period);
            t += TICK_GRID_NS;
        }
        v
    }

    #[test]
    fn ticks_fall_a_quarter_step_after_a_deadline() {
        for now in [0, 1, 123_456_789, 999_999, 42_086_699_566_547] {
            // (period, the step between the ticks' phases)
            for (period, g) in [
                (1_000_000, 1_000_000),
                (500_000, 500_000),
                (200_000, 200_000),
                (2_000_000, 1_000_000),
                (1_500_000, 500_000),
                (10_000_000, 1_000_000),
            ] {
                let d = first_deadline(now, period);
                assert!(
                    d >= now + period && d < now + period + g,
                    "{now} {period}: {d}"
                );
                let offsets = tick_offsets(d, period, 40);
                assert!(!offsets.is_empty());
                for o in offsets {
                    // Each tick a quarter step (and whole steps) after a deadline, never on one.
                    assert_eq!(o % g, g / 4, "{now} {period}: tick {o} ns after a deadline");
                }
            }
        }
    }

    #[test]
    fn a_period_with_no_tick_phase_starts_a_period_from_now() {
        // 3 kHz: 333,333 ns, gcd with a millisecond 1 ns.
        assert_eq!(first_deadline(5_000, 333_333), 338_333);
        // 25 kHz: 40 µs, the smallest step kept.
        assert_eq!(first_deadline(0, 40_000) % 40_000, 30_000);
        assert_eq!(first_deadline(7, 30_000), 30_007);
    }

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
