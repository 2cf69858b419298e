//! The machine's own floor for `bench deadlines` and `bench monitors`: the runtime's bare
//! timer, at the priority and core of the executor under test.

use anyhow::{Context, Result};
pub use mbot_runtime::executor::bare_timer::{measure, BareTimerRun};
use std::path::Path;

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
