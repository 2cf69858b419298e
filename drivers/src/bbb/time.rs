//! The clock the drivers read and sleep on, behind a trait so tests run on a fake one:
//! the IMU's bias wait and its `dt`, the LIDAR's byte arrival times and timeouts.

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
