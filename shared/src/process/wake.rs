//! How a periodic loop waits (docs/architecture.md §3): for its next sample, by blocking on the stream's
//! event, by polling, or (hybrid) by sleeping to an absolute deadline `ipc.spin_margin` before
//! the sample is due and polling from there; and, for reference-gen, for its next deadline.

use std::time::Duration;

use crate::clock::{monotonic_ns, sleep_until};
use crate::config::{Config, Wake};
use crate::ipc::{Inlet, IpcError};

/// Longest a wait blocks before the loop looks at its stop flag again.
pub const WAIT_SLICE: Duration = Duration::from_millis(10);

/// A realtime spin or hybrid loop's poll while no sample is expected yet (before the first one, or
/// after a peer restarted): a short sleep, not a spin. Spinning processes at SCHED_FIFO that
/// outnumber the cores starve every normal task for as long as they spin (the whole start-up,
/// while the set connects); the kernel's fair server (or RT throttling on older kernels) then
/// takes the CPUs from every real-time task for tens of milliseconds at once, which is how
/// the first periods of a run were lost. The first sample costs at most this much more.
pub const IDLE_POLL: Duration = Duration::from_micros(50);

/// A loop alone on its CPUs ([`Waker::alone`]) still yields once in this many polls: its
/// process's other threads at its priority (systemd's watchdog) get the CPU within about
/// 0.1 ms while a peer is gone.
pub const ALONE_YIELD_EVERY: u32 = 1024;

/// Whether poll number `poll` of a spinning wait yields the CPU: every poll lets another
/// runnable process have the core first, since a machine with fewer cores than spinning
/// processes would otherwise stall the chain; a loop alone on its CPUs at SCHED_FIFO has no
/// one to let but its own threads, and a yield costs a system call (1.7 µs on this VM one
/// night) between two looks at the stream: one in [`ALONE_YIELD_EVERY`].
#[inline]
fn yields_at(poll: u32, alone: bool) -> bool {
    !alone || poll.is_multiple_of(ALONE_YIELD_EVERY)
}

/// The wait of one loop for its next sample.
#[derive(Debug, Clone, Copy)]
pub struct Waker {
    wake: Wake,
    margin_ns: u64,
    /// When the next sample is due (CLOCK_MONOTONIC ns; 0: not known, poll at once).
    due_ns: u64,
    /// Hybrid: slept to the margin of an expected sample, polling until it comes.
    polling: bool,
    /// Realtime: with nothing expected, poll in [`IDLE_POLL`] sleeps (lockstep polls at once).
    idle_sleeps: bool,
    /// Alone at SCHED_FIFO on its CPUs: polls seldom yield ([`yields_at`]).
    alone: bool,
    /// Polls so far (for [`yields_at`]).
    polls: u32,
}

impl Waker {
    pub fn new(cfg: &Config) -> Self {
        Waker {
            wake: cfg.wake,
            margin_ns: cfg.spin_margin_ns,
            due_ns: 0,
            polling: false,
            idle_sleeps: cfg.mode == crate::config::Mode::Realtime,
            alone: false,
            polls: 0,
        }
    }

    /// When `alone`, this loop is the only one at SCHED_FIFO on its CPUs (the plant side with
    /// the split layout): its polls look again at once instead of yielding, which would hand
    /// the CPU to nobody, but once in [`ALONE_YIELD_EVERY`] (its process's own threads).
    pub fn alone(mut self, alone: bool) -> Self {
        self.alone = alone;
        self
    }

    /// One poll of a spinning wait ([`yields_at`]).
    #[inline]
    fn pause(&mut self) {
        std::hint::spin_loop();
        self.polls = self.polls.wrapping_add(1);
        if yields_at(self.polls, self.alone) {
            std::thread::yield_now();
        }
    }

    /// How this loop wakes.
    #[inline]
    pub fn mode(&self) -> Wake {
        self.wake
    }

    /// The next sample is due at `due_ns` (hybrid: sleep until `spin_margin` before it).
    #[inline]
    pub fn expect(&mut self, due_ns: u64) {
        self.due_ns = due_ns;
        self.polling = false;
    }

    /// When a hybrid wait would stop sleeping, if it would sleep at all.
    pub fn sleeps_until(&self) -> Option<u64> {
        (self.wake == Wake::Hybrid && self.due_ns != 0)
            .then(|| self.due_ns.saturating_sub(self.margin_ns))
    }

    /// Wait for the next sample of `inlet` (or a slice of time): the caller then looks.
    pub fn wait<T: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend + 'static>(
        &mut self,
        inlet: &Inlet<T>,
    ) -> Result<(), IpcError> {
        super::sd::beat();
        match self.wake {
            Wake::Event => inlet.wait(WAIT_SLICE),
            Wake::Spin => {
                // Spin once a sample is expected; before the first one, poll in sleeps.
                if self.due_ns != 0 || !self.idle_sleeps {
                    self.pause();
                } else {
                    std::thread::sleep(IDLE_POLL);
                }
                Ok(())
            }
            Wake::Hybrid => {
                if let Some(wake_at) = self.sleeps_until() {
                    let now = monotonic_ns();
                    let slice_end = now + WAIT_SLICE.as_nanos() as u64;
                    if now < wake_at {
                        sleep_until(wake_at.min(slice_end));
                    }
                    if wake_at <= slice_end {
                        // Slept to the margin: poll from here until the sample arrives.
                        self.due_ns = 0;
                        self.polling = true;
                    }
                    return Ok(());
                }
                if self.polling || !self.idle_sleeps {
                    self.pause();
                } else {
                    std::thread::sleep(IDLE_POLL);
                }
                Ok(())
            }
        }
    }
}

/// reference-gen's wait for its absolute deadline: sleep to it, or (hybrid) sleep to
/// `margin_ns` before it and spin the rest, trading a fraction of a core for the timer's
/// wake-up latency.
pub fn pace_until(deadline_ns: u64, wake: Wake, margin_ns: u64) {
    super::sd::beat();
    if wake == Wake::Hybrid {
        sleep_until(deadline_ns.saturating_sub(margin_ns));
        while monotonic_ns() < deadline_ns {
            std::hint::spin_loop();
        }
    } else {
        sleep_until(deadline_ns);
    }
}

/// Keep the core until `done` answers true or CLOCK_MONOTONIC reaches `until_ns`, yielding it
/// between polls to any process of the same priority waiting for it. A loop that would go to
/// sleep right after publishing calls this first when its consumers may share its core: a
/// yield hands the core over in about a microsecond, while going to sleep arms a timer, which
/// costs several on a VM (docs/architecture.md §3). `done` is polled at least once.
pub fn yield_until<E>(mut done: impl FnMut() -> Result<bool, E>, until_ns: u64) -> Result<(), E> {
    loop {
        if done()? || monotonic_ns() >= until_ns {
            return Ok(());
        }
        std::thread::yield_now();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn waker(wake: Wake, margin_ns: u64) -> Waker {
        Waker {
            wake,
            margin_ns,
            due_ns: 0,
            polling: false,
            idle_sleeps: true,
            alone: false,
            polls: 0,
        }
    }

    #[test]
    fn hybrid_sleeps_to_the_margin_once_per_expected_sample() {
        let mut w = waker(Wake::Hybrid, 300_000);
        assert_eq!(w.sleeps_until(), None, "nothing expected: poll");
        w.expect(10_000_000);
        assert_eq!(w.sleeps_until(), Some(9_700_000));
        // A due time in the past: no sleep, and polling from then on.
        w.expect(1);
        assert_eq!(w.sleeps_until(), Some(0));
        let mut spin = waker(Wake::Spin, 300_000);
        spin.expect(10_000_000);
        assert_eq!(spin.sleeps_until(), None, "spin never sleeps");
        let mut ev = waker(Wake::Event, 300_000);
        ev.expect(10_000_000);
        assert_eq!(ev.sleeps_until(), None, "event blocks on the event");
    }

    #[test]
    fn a_loop_alone_yields_once_in_a_while_the_others_every_poll() {
        let every = (1..=4096).filter(|p| yields_at(*p, false)).count();
        assert_eq!(every, 4096);
        let alone: Vec<u32> = (1..=4096).filter(|p| yields_at(*p, true)).collect();
        assert_eq!(alone, [1024, 2048, 3072, 4096]);
        // Across the counter's wrap too.
        assert!(yields_at(0, true) && !yields_at(u32::MAX, true));
    }

    #[test]
    fn pace_until_reaches_the_deadline_in_both_ways() {
        for wake in [Wake::Event, Wake::Hybrid] {
            let deadline = monotonic_ns() + 2_000_000;
            pace_until(deadline, wake, 500_000);
            assert!(monotonic_ns() >= deadline, "{wake:?} returned early");
        }
    }

    #[test]
    fn yield_until_stops_at_done_or_at_the_bound() {
        // Done on the third poll: returned then, the bound an hour away.
        let mut polls = 0;
        let hour = monotonic_ns() + 3_600_000_000_000;
        let r: Result<(), ()> = yield_until(
            || {
                polls += 1;
                Ok(polls == 3)
            },
            hour,
        );
        assert_eq!((r, polls), (Ok(()), 3));
        // Never done: returned at the bound, not before.
        let until = monotonic_ns() + 2_000_000;
        let r: Result<(), ()> = yield_until(|| Ok(false), until);
        assert!(r.is_ok() && monotonic_ns() >= until);
        // A bound in the past polls once; an error is returned as it is.
        let mut polls = 0;
        let r: Result<(), ()> = yield_until(
            || {
                polls += 1;
                Ok(false)
            },
            0,
        );
        assert_eq!((r, polls), (Ok(()), 1));
        assert_eq!(yield_until(|| Err("gone"), hour), Err("gone"));
    }
}
