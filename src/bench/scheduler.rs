//! 50 Hz executor wake-up lateness, measured by the real executor machinery: a schedule of
//! one no-op actor run by `ThreadedRun` (its `run_fixed_rate` loop sleeps to absolute
//! deadlines with clock_nanosleep TIMER_ABSTIME), pinned to the last core with SCHED_FIFO.
//! The figures are the executor's own telemetry, read from its `executor_stats` topic.

use anyhow::{anyhow, Context, Result};
use mbot_runtime::actor::{Actor, ActorError, ActorRegistry, BuildContext, TickContext};
use mbot_runtime::bus::{Bus, Transport};
use mbot_runtime::clock::monotonic_ns;
use mbot_runtime::duration::saturating_ns_from_s;
use mbot_runtime::executor::threaded::{ThreadedConfig, ThreadedRun};
use mbot_runtime::msg::ExecutorStats;
use mbot_runtime::rt;
use mbot_runtime::safety::MotorSafety;
use mbot_runtime::shutdown::StopToken;
use mbot_runtime::{topics, RobotConfig, Schedule};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

pub const RATE_HZ: u32 = 50;
/// High enough to preempt everything but kernel threads, as the robot's control loop would be.
pub const PRIORITY: i32 = 80;
/// The longest stats window the schedule allows: one window covers a whole run of < 60 s.
const STATS_PERIOD_S: f64 = 60.0;
/// How often the bench thread drains the stats topic while the executor runs.
const DRAIN_PERIOD: Duration = Duration::from_millis(100);
/// Time the hog threads get to reach their cores before the executor starts.
const HOG_SETTLE: Duration = Duration::from_millis(200);

/// What else runs on the machine during a measurement.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Load {
    Idle,
    /// One busy-spinning thread per core at normal priority.
    Hog,
}

impl Load {
    pub fn as_str(self) -> &'static str {
        match self {
            Load::Idle => "idle",
            Load::Hog => "hog",
        }
    }
}

/// The executor's figures for one run.
#[derive(Debug, Clone)]
pub struct SchedResult {
    pub load: Load,
    pub ticks: u64,
    pub p50_late_ns: u64,
    pub p99_late_ns: u64,
    pub max_late_ns: u64,
    pub missed: u64,
    pub fifo: bool,
    /// The core the executor was pinned to, if pinning was granted.
    pub core: Option<usize>,
    /// Hog threads (one per core), 0 when idle.
    pub hog_threads: usize,
    /// Stats windows the figures come from (1 unless the run was longer than a window).
    pub windows: usize,
}

/// Does nothing: the bench measures the executor, not an actor.
struct Noop;

impl Actor for Noop {
    fn name(&self) -> &str {
        "noop"
    }
    fn tick(&mut self, _ctx: &TickContext) -> Result<(), ActorError> {
        Ok(())
    }
}

fn build_noop(_ctx: &mut BuildContext) -> Result<Box<dyn Actor>, ActorError> {
    Ok(Box::new(Noop))
}

fn schedule_toml(core: usize) -> String {
    format!(
        "name = \"bench-latency\"\n\
         stats_period_s = {STATS_PERIOD_S:.1}\n\
         [[executor]]\n\
         name = \"tick50\"\n\
         trigger = {{ fixed_rate = {{ rate_hz = {RATE_HZ}.0 }} }}\n\
         priority = {PRIORITY}\n\
         core = {core}\n\
         actors = [\"noop\"]\n"
    )
}

/// Busy-spinning threads, one pinned to each core; they stop and are joined on drop.
struct CpuHog {
    stop: Arc<AtomicBool>,
    threads: Vec<JoinHandle<()>>,
}

impl CpuHog {
    fn start(cores: usize) -> Result<Self> {
        let mut hog = CpuHog {
            stop: Arc::new(AtomicBool::new(false)),
            threads: Vec::new(),
        };
        for core in 0..cores {
            let stop = hog.stop.clone();
            let thread = std::thread::Builder::new()
                .name(format!("hog-{core}"))
                .spawn(move || spin(core, &stop))
                .with_context(|| format!("cannot start the hog thread for core {core}"))?;
            hog.threads.push(thread);
        }
        Ok(hog)
    }
}

fn spin(core: usize, stop: &AtomicBool) {
    // Normal priority: the point is to see whether SCHED_FIFO wins against it.
    rt::apply_to_current_thread("cpu hog", None, Some(core));
    let mut x = 1u64;
    while !stop.load(Ordering::Relaxed) {
        // Real work rather than spin_loop(), whose pause would yield a hyperthread sibling.
        for _ in 0..1000 {
            x = core::hint::black_box(x.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1));
        }
    }
}

impl Drop for CpuHog {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for thread in self.threads.drain(..) {
            let _ = thread.join();
        }
    }
}

/// Lateness over the stats windows: exact for one window. Over several, p50 is the
/// tick-weighted mean of the window p50s and p99 the worst window's p99 (an upper bound).
pub(crate) fn combine_windows(windows: &[ExecutorStats]) -> (u64, u64, u64) {
    let used: Vec<_> = windows.iter().filter(|w| w.window_ticks > 0).collect();
    let ticks: u64 = used.iter().map(|w| w.window_ticks).sum();
    if ticks == 0 {
        return (0, 0, 0);
    }
    let weighted: u128 = used
        .iter()
        .map(|w| u128::from(w.late_p50_ns) * u128::from(w.window_ticks))
        .sum();
    let p50 = (weighted / u128::from(ticks)) as u64;
    let p99 = used.iter().map(|w| w.late_p99_ns).max().unwrap_or(0);
    let max = used.iter().map(|w| w.late_max_ns).max().unwrap_or(0);
    (p50, p99, max)
}

/// Runs the 50 Hz executor for `seconds` under `load`.
pub fn measure(load: Load, seconds: f64) -> Result<SchedResult> {
    let cores = rt::available_cores();
    let core = cores - 1;
    let hog = match load {
        Load::Hog => Some(CpuHog::start(cores)?),
        Load::Idle => None,
    };
    if hog.is_some() {
        std::thread::sleep(HOG_SETTLE);
    }
    let robot = format!("sched{}-{}", std::process::id(), load.as_str());
    let (schedule, registry) = bench_schedule(core)?;
    // In-process transport: no machine-wide state; subscribed before the executor starts so
    // no window is missed.
    let bus = Bus::new(Transport::Local, &robot, "bench")?;
    let stats = bus.subscriber(topics::EXECUTOR_STATS)?;
    let config = ThreadedConfig {
        schedule,
        robot: RobotConfig::with_name(&robot),
        registry,
        safety: MotorSafety::new(),
        seed: 0,
        transport: Transport::Local,
    };
    let run =
        ThreadedRun::start(config, StopToken::new()).context("cannot start the 50 Hz executor")?;
    let mut windows = Vec::new();
    sample_while_running(&run, &stats, seconds, &mut windows)?;
    let report = run.stop_and_join();
    drop(hog);
    if let Some(failure) = report.failure {
        return Err(anyhow!(failure).context("the 50 Hz executor failed"));
    }
    drain(&stats, &mut windows)?;
    let totals = report
        .executors
        .first()
        .ok_or_else(|| anyhow!("the executor reported nothing"))?;
    let (p50_late_ns, p99_late_ns, max_late_ns) = combine_windows(&windows);
    Ok(SchedResult {
        load,
        ticks: totals.total_ticks,
        p50_late_ns,
        p99_late_ns,
        max_late_ns: max_late_ns.max(totals.late_max_total_ns),
        missed: totals.total_missed,
        fifo: totals.fifo != 0,
        core: usize::try_from(totals.core).ok(),
        hog_threads: if load == Load::Hog { cores } else { 0 },
        windows: windows.iter().filter(|w| w.window_ticks > 0).count(),
    })
}

/// The one noop actor's 50 Hz schedule on `core`, with the registry that builds it.
fn bench_schedule(core: usize) -> Result<(Schedule, ActorRegistry)> {
    let mut registry = ActorRegistry::default();
    registry.register("noop", build_noop);
    let schedule = Schedule::parse(
        Path::new("<bench latency>"),
        &schedule_toml(core),
        &registry,
    )
    .context("the bench schedule is invalid")?;
    Ok((schedule, registry))
}

/// Drains the stats windows every [`DRAIN_PERIOD`] for `seconds` or until the executor ends.
fn sample_while_running(
    run: &ThreadedRun,
    stats: &mbot_runtime::Subscriber<ExecutorStats>,
    seconds: f64,
    windows: &mut Vec<ExecutorStats>,
) -> Result<()> {
    let end_ns = monotonic_ns() + saturating_ns_from_s(seconds);
    while monotonic_ns() < end_ns && !run.any_finished() {
        let left = Duration::from_nanos(end_ns.saturating_sub(monotonic_ns()));
        std::thread::sleep(left.min(DRAIN_PERIOD));
        drain(stats, windows)?;
    }
    Ok(())
}

fn drain(
    stats: &mbot_runtime::Subscriber<ExecutorStats>,
    into: &mut Vec<ExecutorStats>,
) -> Result<()> {
    while let Some(sample) = stats.receive()? {
        into.push(*sample);
    }
    Ok(())
}

/// Idle, then with the hog.
pub fn measure_all(seconds: f64) -> Result<Vec<SchedResult>> {
    [Load::Idle, Load::Hog]
        .into_iter()
        .map(|load| {
            eprintln!("scheduler: {RATE_HZ} Hz for {seconds} s, {}", load.as_str());
            measure(load, seconds).with_context(|| format!("50 Hz executor, {}", load.as_str()))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn window(ticks: u64, p50: u64, p99: u64, max: u64) -> ExecutorStats {
        ExecutorStats {
            window_ticks: ticks,
            late_p50_ns: p50,
            late_p99_ns: p99,
            late_max_ns: max,
            ..Default::default()
        }
    }

    #[test]
    fn one_window_is_taken_as_is_and_empty_ones_are_ignored() {
        let w = [window(0, 9, 9, 9), window(100, 50, 90, 120)];
        assert_eq!(combine_windows(&w), (50, 90, 120));
        assert_eq!(combine_windows(&[]), (0, 0, 0));
    }

    #[test]
    fn several_windows_weight_p50_and_keep_the_worst_p99() {
        let w = [window(300, 10, 20, 30), window(100, 50, 90, 80)];
        assert_eq!(combine_windows(&w), (20, 90, 80));
    }

    #[test]
    fn the_schedule_parses() {
        let mut registry = ActorRegistry::default();
        registry.register("noop", build_noop);
        let s = Schedule::parse(Path::new("t"), &schedule_toml(1), &registry).unwrap();
        assert_eq!(s.executors[0].trigger.period_ns(), 20_000_000);
        assert_eq!(
            (s.executors[0].priority, s.executors[0].core),
            (Some(PRIORITY), Some(1))
        );
    }
}
