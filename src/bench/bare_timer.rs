//! The machine's own floor for `bench deadlines`: a thread with the executor's priority and
//! core that sleeps to the same absolute deadlines and does nothing else. Whatever it misses
//! the scheduler and the host did to it, not our runtime; on a virtual machine whose vCPU is
//! descheduled for tens of milliseconds at a time this is what tells the two apart.

use anyhow::{Context, Result};
use mbot_runtime::clock::{monotonic_ns, sleep_until_ns, Deadlines};
use mbot_runtime::stats::percentile;
use std::path::Path;

/// What the bare timer saw, in the executor's terms.
#[derive(Debug, Clone, Copy)]
pub struct BareTimerRun {
    pub ticks: u64,
    pub missed: u64,
    pub late_p50_ns: u64,
    pub late_p99_ns: u64,
    pub late_max_ns: u64,
    pub fifo: bool,
}

/// Ticks at `period_ns` for `seconds` on a thread set up like the executor's, with the
/// executor's rule for a miss: a wake-up past the next deadline skips the deadlines it passed.
pub fn measure(
    period_ns: u64,
    seconds: f64,
    priority: Option<i32>,
    core: Option<usize>,
) -> BareTimerRun {
    let expected = (seconds * 1e9 / period_ns as f64).ceil() as usize + 1;
    std::thread::scope(|s| {
        s.spawn(|| {
            let granted = mbot_runtime::rt::apply_to_current_thread("bare timer", priority, core);
            // Sized before the first deadline: the loop itself allocates nothing.
            let mut late_ns: Vec<u64> = Vec::with_capacity(expected);
            let mut missed = 0;
            let end_ns = monotonic_ns() + (seconds * 1e9) as u64;
            let mut deadlines = Deadlines::after(monotonic_ns(), period_ns);
            while deadlines.next_ns() < end_ns && late_ns.len() < expected {
                let deadline = deadlines.next_ns();
                sleep_until_ns(deadline);
                let woke = monotonic_ns();
                late_ns.push(woke.saturating_sub(deadline));
                missed += deadlines.advance(woke);
            }
            summarize(late_ns, missed, granted.fifo)
        })
        .join()
        .expect("the bare timer thread does not panic")
    })
}

/// The period, SCHED_FIFO priority and core of the fixed-rate executor `executor` of the
/// schedule in `schedule`: what a bare timer beside it needs.
pub fn timing_of(schedule: &Path, executor: &str) -> Result<(u64, Option<i32>, Option<usize>)> {
    let registry = crate::cli::registry(mbot_drivers::DriverKind::Sim);
    let loaded = mbot_runtime::Schedule::load(schedule, &registry)?;
    let spec = loaded
        .executors
        .iter()
        .find(|e| e.name == executor)
        .with_context(|| format!("{}: no executor '{executor}'", schedule.display()))?;
    let period_ns = spec.trigger.period_ns();
    anyhow::ensure!(
        period_ns > 0,
        "{}: executor '{executor}' is not fixed-rate; it has no deadlines to keep",
        schedule.display()
    );
    Ok((period_ns, spec.priority, spec.core))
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
