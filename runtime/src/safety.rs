//! The motor-safety hook: whoever detects a failure stops the motors first.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

type Stopper = Box<dyn Fn() + Send + Sync>;

/// Shared by every executor of a daemon. Drivers register a stopper that zeroes the motors from
/// any thread, and check [`MotorSafety::is_engaged`] before each write.
#[derive(Clone, Default)]
pub struct MotorSafety {
    inner: Arc<Inner>,
}

#[derive(Default)]
struct Inner {
    engaged: AtomicBool,
    engagements: AtomicU64,
    stoppers: Mutex<Vec<Stopper>>,
}

impl MotorSafety {
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a function that stops the motors at once (called from any thread).
    pub fn register_stopper(&self, stop: impl Fn() + Send + Sync + 'static) {
        self.inner
            .stoppers
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .push(Box::new(stop));
    }

    /// Stops the motors and keeps them stopped until [`MotorSafety::release`].
    pub fn engage(&self) {
        self.inner.engaged.store(true, Ordering::SeqCst);
        self.inner.engagements.fetch_add(1, Ordering::Relaxed);
        // A stopper that panicked poisoned the lock: stopping the motors still matters more.
        let stoppers = self
            .inner
            .stoppers
            .lock()
            .unwrap_or_else(|p| p.into_inner());
        for stop in stoppers.iter() {
            stop();
        }
    }

    /// Lets drivers command the motors again.
    pub fn release(&self) {
        self.inner.engaged.store(false, Ordering::SeqCst);
    }

    pub fn is_engaged(&self) -> bool {
        self.inner.engaged.load(Ordering::SeqCst)
    }

    /// How many times the motors were stopped by this hook.
    pub fn engagements(&self) -> u64 {
        self.inner.engagements.load(Ordering::Relaxed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn engage_runs_every_stopper_and_holds_until_released() {
        let safety = MotorSafety::new();
        let calls = Arc::new(AtomicU64::new(0));
        for _ in 0..2 {
            let calls = calls.clone();
            safety.register_stopper(move || {
                calls.fetch_add(1, Ordering::SeqCst);
            });
        }
        assert!(!safety.is_engaged());
        safety.engage();
        assert!(safety.is_engaged());
        assert_eq!(calls.load(Ordering::SeqCst), 2);
        assert_eq!(safety.engagements(), 1);
        safety.release();
        assert!(!safety.is_engaged());
    }
}
