//! The clock the drivers read and sleep on, behind a trait so tests run on a stepped one:
//! the IMU's bias wait and its `dt`, the LIDAR's byte arrival times and timeouts, the
//! self-test's ticks.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

/// Monotonic nanoseconds and a way to wait.
pub trait Clock: Send + Sync {
    fn now_ns(&self) -> u64;
    fn sleep_ns(&self, ns: u64);
}

/// CLOCK_MONOTONIC, the executors' clock, so driver times and tick times agree.
#[derive(Debug, Clone, Copy, Default)]
pub struct MonotonicClock;

impl Clock for MonotonicClock {
    fn now_ns(&self) -> u64 {
        mbot_runtime::clock::monotonic_ns()
    }

    fn sleep_ns(&self, ns: u64) {
        std::thread::sleep(std::time::Duration::from_nanos(ns));
    }
}

/// A clock that moves only when slept on or advanced: the tests' clock, and the
/// simulator's time when the self-test drives it.
#[derive(Debug, Clone, Default)]
pub struct SteppedClock {
    now_ns: Arc<AtomicU64>,
    /// Real time each sleep also takes, at most: lets a fake served by a thread (the
    /// PWM core of a `fake::BoardTree`) answer while the driver polls on stepped time.
    real_pause_ns: u64,
}

impl SteppedClock {
    pub fn new(start_ns: u64) -> Self {
        Self {
            now_ns: Arc::new(AtomicU64::new(start_ns)),
            real_pause_ns: 0,
        }
    }

    /// A clock for a `fake::BoardTree`: each sleep also pauses for real, up to 5 ms, so
    /// the tree's PWM core thread gets the time the real kernel would have had.
    pub fn for_board(start_ns: u64) -> Self {
        Self {
            real_pause_ns: 5_000_000,
            ..Self::new(start_ns)
        }
    }

    pub fn advance(&self, ns: u64) {
        self.now_ns.fetch_add(ns, Ordering::SeqCst);
    }
}

impl Clock for SteppedClock {
    fn now_ns(&self) -> u64 {
        self.now_ns.load(Ordering::SeqCst)
    }

    fn sleep_ns(&self, ns: u64) {
        if self.real_pause_ns > 0 {
            std::thread::sleep(std::time::Duration::from_nanos(ns.min(self.real_pause_ns)));
        }
        self.advance(ns);
    }
}
