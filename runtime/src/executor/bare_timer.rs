//! The machine's own floor: a thread with an executor's priority and core that sleeps to the
//! same absolute deadlines and does nothing else. Whatever it misses, the scheduler and the
//! host did to it, not the runtime; on a virtual machine whose vCPU is descheduled for tens
//! of milliseconds at a time this is what tells the two apart. `bench deadlines` runs it
//! beside the executors, and the tests hold the executors to it.

use crate::clock::{monotonic_ns, sleep_until_ns, Deadlines};
use crate::stats::percentile;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;

/// What the bare timer saw, in the executor's terms.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BareTimerRun {
    pub ticks: u64,
    pub missed: u64,
    pub late_p50_ns: u64,
    pub late_p99_ns: u64,
    pub late_max_ns: u64,
    pub fifo: bool,
}

/// A bare timer running on its own thread until stopped.
pub struct BareTimer {
    stop: Arc<AtomicBool>,
    thread: JoinHandle<BareTimerRun>,
}

impl BareTimer {
    /// Ticks at `period_ns` on a thread set up like an executor's (`priority`, `core`), with
    /// the executors' rule for a miss ([`Deadlines`]). Lateness is kept for the first
    /// `max_ticks` ticks, in memory sized before the first deadline; misses are counted to
    /// the end.
    pub fn start(
        period_ns: u64,
        priority: Option<i32>,
        core: Option<usize>,
        max_ticks: usize,
    ) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let thread = std::thread::spawn(move || {
            let granted = crate::rt::apply_to_current_thread("bare timer", priority, core);
            let mut late_ns: Vec<u64> = Vec::with_capacity(max_ticks);
            let mut missed = 0;
            let mut deadlines = Deadlines::after(monotonic_ns(), period_ns);
            while !flag.load(Ordering::Relaxed) {
                let deadline = deadlines.next_ns();
                sleep_until_ns(deadline);
                let woke = monotonic_ns();
                if late_ns.len() < max_ticks {
                    late_ns.push(woke.saturating_sub(deadline));
                }
                missed += deadlines.advance(woke);
            }
            summarize(late_ns, missed, granted.fifo)
        });
        Self { stop, thread }
    }

    /// Stops the timer and says what it saw.
    pub fn stop(self) -> BareTimerRun {
        self.stop.store(true, Ordering::Relaxed);
        // A panicked timer thread is not a run that missed nothing: pass the panic on.
        self.thread
            .join()
            .unwrap_or_else(|panic| std::panic::resume_unwind(panic))
    }
}

/// Runs a bare timer for `seconds`.
pub fn measure(
    period_ns: u64,
    seconds: f64,
    priority: Option<i32>,
    core: Option<usize>,
) -> BareTimerRun {
    let duration_ns = crate::duration::saturating_ns_from_s(seconds);
    let ticks = duration_ns.div_ceil(period_ns.max(1)) as usize + 1;
    let timer = BareTimer::start(period_ns, priority, core, ticks);
    std::thread::sleep(std::time::Duration::from_nanos(duration_ns));
    timer.stop()
}

fn summarize(mut late_ns: Vec<u64>, missed: u64, fifo: bool) -> BareTimerRun {
    late_ns.sort_unstable();
    let at = |q: f64| percentile(&late_ns, q).unwrap_or(0);
    BareTimerRun {
        ticks: late_ns.len() as u64,
        missed,
        late_p50_ns: at(0.5),
        late_p99_ns: at(0.99),
        late_max_ns: late_ns.last().copied().unwrap_or(0),
        fifo,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_and_misses_are_taken_from_the_wake_ups() {
        let late: Vec<u64> = (1..=100).collect();
        let r = summarize(late, 3, true);
        assert_eq!((r.ticks, r.missed), (100, 3));
        assert_eq!((r.late_p50_ns, r.late_p99_ns, r.late_max_ns), (50, 99, 100));
        let empty = summarize(Vec::new(), 0, false);
        assert_eq!((empty.ticks, empty.late_max_ns), (0, 0));
    }

    #[test]
    fn a_short_run_ticks_once_per_period_or_counts_the_periods_it_missed() {
        let period_ns = 10_000_000;
        let t0 = monotonic_ns();
        let r = measure(period_ns, 0.2, None, None);
        let elapsed_ns = monotonic_ns() - t0;
        // Every deadline that passed is a tick or a miss, never both, never neither: a
        // stalled machine shifts ticks into misses, never adds deadlines.
        assert!(r.ticks >= 1, "{r:?}");
        assert!(
            r.ticks + r.missed <= elapsed_ns / period_ns + 1,
            "{r:?} in {elapsed_ns} ns"
        );
        assert!(r.ticks + r.missed >= 19, "0.2 s holds 20 deadlines: {r:?}");
    }
}
