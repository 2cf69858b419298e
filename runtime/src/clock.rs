//! Time for actors: the monotonic clock on a robot, a simulated one in lockstep.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

/// Nanoseconds on CLOCK_MONOTONIC, the clock every process on the machine shares.
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid timespec to write into; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Sleeps until CLOCK_MONOTONIC reaches `deadline_ns`: an absolute deadline, so a periodic
/// loop does not drift by the time its own work takes.
pub fn sleep_until_ns(deadline_ns: u64) {
    let ts = libc::timespec {
        // `as _`: the fields are 32-bit on 32-bit ARM.
        tv_sec: (deadline_ns / 1_000_000_000) as _,
        tv_nsec: (deadline_ns % 1_000_000_000) as _,
    };
    loop {
        // SAFETY: `ts` is a valid timespec; a null remainder is allowed with TIMER_ABSTIME.
        let rc = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                core::ptr::null_mut(),
            )
        };
        if rc != libc::EINTR {
            return;
        }
    }
}

/// The time source of an executor and its actors.
#[derive(Debug, Clone)]
pub enum Clock {
    /// Real time (CLOCK_MONOTONIC).
    Monotonic,
    /// Simulated time, advanced by the lockstep loop.
    Simulated(SimClock),
}

impl Clock {
    pub fn now_ns(&self) -> u64 {
        match self {
            Clock::Monotonic => monotonic_ns(),
            Clock::Simulated(sim) => sim.now_ns(),
        }
    }

    pub fn is_simulated(&self) -> bool {
        matches!(self, Clock::Simulated(_))
    }
}

/// A clock that moves only when told to.
#[derive(Debug, Clone, Default)]
pub struct SimClock {
    now_ns: Arc<AtomicU64>,
}

impl SimClock {
    pub fn new(start_ns: u64) -> Self {
        Self {
            now_ns: Arc::new(AtomicU64::new(start_ns)),
        }
    }

    pub fn now_ns(&self) -> u64 {
        self.now_ns.load(Ordering::Acquire)
    }

    /// Moves the clock forward to `t_ns`; time never runs backwards.
    pub fn advance_to(&self, t_ns: u64) {
        self.now_ns.fetch_max(t_ns, Ordering::AcqRel);
    }
}

/// Absolute deadlines every `period_ns`, with the one rule for a miss that the executors,
/// the bare timer of `bench deadlines` and the tests all count by: once a deadline is
/// served, every later deadline already passed is skipped and counted as missed, so a
/// stall never turns into a burst of catch-up ticks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Deadlines {
    next_ns: u64,
    period_ns: u64,
}

impl Deadlines {
    /// The first deadline one period after `now_ns`.
    pub fn after(now_ns: u64, period_ns: u64) -> Self {
        let period_ns = period_ns.max(1);
        Self {
            next_ns: now_ns.saturating_add(period_ns),
            period_ns,
        }
    }

    /// The deadline to sleep to.
    pub fn next_ns(&self) -> u64 {
        self.next_ns
    }

    /// Moves past the deadline just served, at `now_ns` (when its work ended). Returns how
    /// many deadlines `now_ns` had already passed: those are skipped.
    pub fn advance(&mut self, now_ns: u64) -> u64 {
        self.next_ns = self.next_ns.saturating_add(self.period_ns);
        if now_ns < self.next_ns {
            return 0;
        }
        let missed = (now_ns - self.next_ns) / self.period_ns + 1;
        self.next_ns = self
            .next_ns
            .saturating_add(missed.saturating_mul(self.period_ns));
        missed
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sim_clock_only_moves_forward() {
        let clock = SimClock::new(5);
        clock.advance_to(20);
        clock.advance_to(10);
        assert_eq!(clock.now_ns(), 20);
        assert_eq!(Clock::Simulated(clock).now_ns(), 20);
    }

    #[test]
    fn absolute_sleep_reaches_its_deadline() {
        let deadline = monotonic_ns() + 2_000_000;
        sleep_until_ns(deadline);
        assert!(monotonic_ns() >= deadline);
        // A deadline in the past returns at once.
        let before = monotonic_ns();
        sleep_until_ns(before - 1_000_000);
        assert!(monotonic_ns() - before < 1_000_000_000);
    }

    #[test]
    fn deadlines_skip_those_a_late_run_passed() {
        let mut d = Deadlines::after(1_000, 100);
        assert_eq!(d.next_ns(), 1_100);
        // On time: the next deadline is one period on.
        assert_eq!(d.advance(1_150), 0);
        assert_eq!(d.next_ns(), 1_200);
        // Ending exactly on the next deadline misses it.
        assert_eq!(d.advance(1_300), 1);
        assert_eq!(d.next_ns(), 1_400);
        // Ending 2.5 periods after the deadline served skips the two it passed (1500 and
        // 1600) and keeps the phase.
        assert_eq!(d.advance(1_650), 2);
        assert_eq!(d.next_ns(), 1_700);
    }
}
