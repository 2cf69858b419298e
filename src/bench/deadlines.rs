//! `mbot bench deadlines`: whether the 50 Hz control chain keeps its deadlines while SLAM
//! runs beside it. The real schedule (control chain on the simulator in real time, SLAM on
//! every scan) runs on the threaded executors for a while, then the same schedule without
//! the SLAM executor, round after round; the figures are the executors' own telemetry. Each
//! round ends with a bare timer at the executor's rate, priority and core
//! ([`super::bare_timer`]): what the machine itself misses, to tell its stalls from ours.

use super::bare_timer::{self, BareTimerRun};
use super::scheduler::combine_windows;
use anyhow::{anyhow, Context, Result};
use clap::Args;
use mbot_actors::control::PathController;
use mbot_drivers::DriverKind;
use mbot_runtime::bus::{Bus, Subscriber, Transport};
use mbot_runtime::clock::monotonic_ns;
use mbot_runtime::duration::saturating_ns_from_s;
use mbot_runtime::executor::threaded::{ThreadedConfig, ThreadedRun};
use mbot_runtime::msg::ExecutorStats;
use mbot_runtime::safety::MotorSafety;
use mbot_runtime::shutdown::StopToken;
use mbot_runtime::{topics, ActorRegistry, RobotConfig, Schedule};
use serde_json::{json, Value};
use std::path::PathBuf;
use std::time::Duration;

#[derive(Debug, Args)]
pub struct DeadlinesArgs {
    /// The schedule: a fixed-rate executor under test beside the others.
    #[arg(long, default_value = "schedules/slam.toml")]
    pub schedule: PathBuf,
    /// The executor whose deadlines are measured.
    #[arg(long, default_value = "control")]
    pub executor: String,
    /// Seconds per run.
    #[arg(long, default_value_t = 10.0, allow_hyphen_values = true)]
    pub seconds: f64,
    /// Rounds of (with the others, alone).
    #[arg(long, default_value_t = 3, allow_hyphen_values = true, value_parser = crate::cli::values::count(1, 1000))]
    pub rounds: usize,
    /// Run every executor on this one core, as on the robot's single-core board (the
    /// priorities alone then keep the chain on time).
    #[arg(long)]
    pub core: Option<usize>,
    /// Each round, run the schedule once more with the seed's waypoint controller
    /// (`[motion] controller = "waypoints"`), to set the follower's run time against it
    /// (with the others, so that a planner gives the chain paths to follow).
    #[arg(long)]
    pub compare_controllers: bool,
    #[arg(long)]
    pub json: bool,
}

/// One run's figures.
#[derive(Debug, Clone)]
struct Run {
    with_others: bool,
    /// `[motion] controller` of the run.
    controller: PathController,
    ticks: u64,
    missed: u64,
    late_p50_ns: u64,
    late_p99_ns: u64,
    late_max_ns: u64,
    run_p50_ns: u64,
    run_p99_ns: u64,
    fifo: bool,
    /// Largest resident memory sampled during the run (bytes).
    rss_max_bytes: u64,
    /// Ticks and worst-window run-time p99 of every other executor.
    others: Vec<(String, u64, u64)>,
}

fn measure(
    args: &DeadlinesArgs,
    with_others: bool,
    controller: PathController,
    round: usize,
) -> Result<Run> {
    let registry = crate::cli::registry(DriverKind::Sim);
    let schedule = schedule_for(args, with_others, &registry)?;
    let robot = format!(
        "deadlines{}-{round}-{with_others}-{}",
        std::process::id(),
        controller.as_str()
    );
    let mut robot_config = RobotConfig::with_name(&robot);
    robot_config
        .sections
        .entry("motion".into())
        .or_default()
        .insert("controller".into(), controller.as_str().into());
    let bus = Bus::new(Transport::Local, &robot, "bench")?;
    let stats = bus.subscriber(topics::EXECUTOR_STATS)?;
    mbot_runtime::rt::lock_memory(schedule.lock_memory);
    let config = ThreadedConfig {
        schedule,
        robot: robot_config,
        registry,
        safety: MotorSafety::new(),
        seed: 1,
        transport: Transport::Local,
    };
    let run = ThreadedRun::start(config, StopToken::new()).context("starting the schedule")?;
    let mut windows: Vec<ExecutorStats> = Vec::new();
    let rss_max_bytes = sample_while_running(&run, &stats, args.seconds, &mut windows)?;
    let report = run.stop_and_join();
    if let Some(failure) = report.failure {
        return Err(anyhow!(failure).context("an executor failed"));
    }
    // The last windows are published as the executors stop.
    drain(&stats, &mut windows)?;
    summarize(
        args,
        (with_others, controller),
        &windows,
        &report.executors,
        rss_max_bytes,
    )
}

/// The schedule as loaded, narrowed to the executor under test when it runs alone.
fn schedule_for(
    args: &DeadlinesArgs,
    with_others: bool,
    registry: &ActorRegistry,
) -> Result<Schedule> {
    let mut schedule = Schedule::load(&args.schedule, registry)?;
    anyhow::ensure!(
        schedule.executors.iter().any(|e| e.name == args.executor),
        "{}: no executor '{}'",
        args.schedule.display(),
        args.executor
    );
    if !with_others {
        schedule.executors.retain(|e| e.name == args.executor);
    }
    if let Some(core) = args.core {
        for e in &mut schedule.executors {
            e.core = Some(core);
        }
    }
    // One stats window for a whole run (up to a minute), so p99 is over all its ticks.
    schedule.stats_period_s = 60.0;
    Ok(schedule)
}

/// Collects stats windows for `seconds` (or until an executor ends); returns the largest
/// resident memory seen.
fn sample_while_running(
    run: &ThreadedRun,
    stats: &Subscriber<ExecutorStats>,
    seconds: f64,
    windows: &mut Vec<ExecutorStats>,
) -> Result<u64> {
    let mut rss_max_bytes = 0;
    let end_ns = monotonic_ns() + saturating_ns_from_s(seconds);
    while monotonic_ns() < end_ns && !run.any_finished() {
        std::thread::sleep(Duration::from_millis(100));
        rss_max_bytes =
            rss_max_bytes.max(mbot_runtime::rt::resident_memory_bytes().map_or(0, |m| m.0));
        drain(stats, windows)?;
    }
    Ok(rss_max_bytes)
}

fn drain(stats: &Subscriber<ExecutorStats>, windows: &mut Vec<ExecutorStats>) -> Result<()> {
    while let Some(s) = stats.receive()? {
        windows.push(*s);
    }
    Ok(())
}

/// One run's figures from its stats windows and the executors' final totals.
fn summarize(
    args: &DeadlinesArgs,
    (with_others, controller): (bool, PathController),
    windows: &[ExecutorStats],
    executors: &[ExecutorStats],
    rss_max_bytes: u64,
) -> Result<Run> {
    let ours: Vec<_> = windows
        .iter()
        .filter(|w| w.name() == args.executor)
        .copied()
        .collect();
    let totals = executors
        .iter()
        .find(|t| t.name() == args.executor)
        .context("the executor reported nothing")?;
    let (late_p50_ns, late_p99_ns, late_max_ns) = combine_windows(&ours);
    let others = executors
        .iter()
        .filter(|t| t.name() != args.executor)
        .map(|t| {
            let p99 = windows
                .iter()
                .filter(|w| w.name() == t.name())
                .map(|w| w.run_p99_ns)
                .max()
                .unwrap_or(0);
            (t.name().to_string(), t.total_ticks, p99)
        })
        .collect();
    Ok(Run {
        with_others,
        controller,
        ticks: totals.total_ticks,
        missed: totals.total_missed,
        late_p50_ns,
        late_p99_ns,
        late_max_ns: late_max_ns.max(totals.late_max_total_ns),
        run_p50_ns: median(ours.iter().map(|w| w.run_p50_ns).collect()),
        run_p99_ns: ours.iter().map(|w| w.run_p99_ns).max().unwrap_or(0),
        fifo: totals.fifo != 0,
        rss_max_bytes,
        others,
    })
}

fn median(mut v: Vec<u64>) -> u64 {
    v.sort_unstable();
    mbot_runtime::stats::percentile(&v, 0.5).unwrap_or(0)
}

pub fn run(args: &DeadlinesArgs) -> Result<()> {
    super::bench_seconds("--seconds", args.seconds)?;
    anyhow::ensure!(args.rounds > 0, "--rounds must be at least 1");
    let (runs, bare) = measure_rounds(args)?;
    let follower = PathController::Follower;
    let (with, alone) = (
        summary(&runs, true, follower),
        summary(&runs, false, follower),
    );
    let waypoints = args
        .compare_controllers
        .then(|| summary(&runs, true, PathController::Waypoints));
    let bare = bare_summary(&bare);
    if args.json {
        print_json(args, &runs, [&with, &alone, &bare], waypoints.as_ref());
    } else {
        print_text(args, &runs, [&with, &alone, &bare], waypoints.as_ref());
    }
    Ok(())
}

/// Every round: the executor with the others, alone, then a bare timer at its rate.
fn measure_rounds(args: &DeadlinesArgs) -> Result<(Vec<Run>, Vec<BareTimerRun>)> {
    let (period_ns, priority, core) = bare_timer::timing_of(&args.schedule, &args.executor)?;
    let core = args.core.or(core);
    let mut runs = Vec::new();
    let mut bare = Vec::new();
    let per_round = 3 + u64::from(args.compare_controllers);
    let progress = crate::cli::progress::bar("deadlines", per_round * args.rounds as u64, "runs");
    for round in 0..args.rounds {
        for with_others in [true, false] {
            eprintln!(
                "round {}: '{}' {} for {} s",
                round + 1,
                args.executor,
                if with_others {
                    "with the others"
                } else {
                    "alone"
                },
                args.seconds
            );
            runs.push(measure(args, with_others, PathController::Follower, round)?);
            progress.inc(1);
        }
        if args.compare_controllers {
            eprintln!(
                "round {}: '{}' with the others and the waypoint controller for {} s",
                round + 1,
                args.executor,
                args.seconds
            );
            runs.push(measure(args, true, PathController::Waypoints, round)?);
            progress.inc(1);
        }
        eprintln!(
            "round {}: a bare timer at its rate for {} s",
            round + 1,
            args.seconds
        );
        bare.push(bare_timer::measure(period_ns, args.seconds, priority, core));
        progress.inc(1);
    }
    progress.finish_and_clear();
    Ok((runs, bare))
}

/// Medians over the runs with (or without) the others and with `controller`; misses and
/// ticks summed.
fn summary(runs: &[Run], with: bool, controller: PathController) -> Value {
    let rs: Vec<&Run> = runs
        .iter()
        .filter(|r| r.with_others == with && r.controller == controller)
        .collect();
    let m = |f: fn(&Run) -> u64| median(rs.iter().map(|r| f(r)).collect());
    json!({
        "late_p50_us": m(|r| r.late_p50_ns) as f64 * 1e-3,
        "late_p99_us": m(|r| r.late_p99_ns) as f64 * 1e-3,
        "late_max_us": m(|r| r.late_max_ns) as f64 * 1e-3,
        "run_p50_us": m(|r| r.run_p50_ns) as f64 * 1e-3,
        "run_p99_us": m(|r| r.run_p99_ns) as f64 * 1e-3,
        "missed": rs.iter().map(|r| r.missed).sum::<u64>(),
        "ticks": rs.iter().map(|r| r.ticks).sum::<u64>(),
        "rss_max_mb": rs.iter().map(|r| r.rss_max_bytes).max().unwrap_or(0) as f64 / 1048576.0,
    })
}

fn bare_summary(bare: &[BareTimerRun]) -> Value {
    let bare_m = |f: fn(&BareTimerRun) -> u64| median(bare.iter().map(f).collect());
    json!({
        "late_p50_us": bare_m(|r| r.late_p50_ns) as f64 * 1e-3,
        "late_p99_us": bare_m(|r| r.late_p99_ns) as f64 * 1e-3,
        "late_max_us": bare_m(|r| r.late_max_ns) as f64 * 1e-3,
        "missed": bare.iter().map(|r| r.missed).sum::<u64>(),
        "ticks": bare.iter().map(|r| r.ticks).sum::<u64>(),
        "fifo": bare.iter().all(|r| r.fifo),
    })
}

fn run_json(r: &Run) -> Value {
    json!({
        "with_others": r.with_others,
        "ticks": r.ticks,
        "missed": r.missed,
        "late_p50_us": r.late_p50_ns as f64 * 1e-3,
        "late_p99_us": r.late_p99_ns as f64 * 1e-3,
        "late_max_us": r.late_max_ns as f64 * 1e-3,
        "run_p50_us": r.run_p50_ns as f64 * 1e-3,
        "run_p99_us": r.run_p99_ns as f64 * 1e-3,
        "fifo": r.fifo,
        "rss_max_mb": r.rss_max_bytes as f64 / 1048576.0,
        "others": r.others.iter().map(|(n, t, p)| json!({"name": n, "ticks": t, "run_p99_us": *p as f64 * 1e-3})).collect::<Vec<_>>(),
    })
}

/// The follower's run-time p50 over the waypoint controller's, both with the others.
fn run_ratio(with: &Value, waypoints: &Value) -> Option<f64> {
    let (f, w) = (
        with["run_p50_us"].as_f64()?,
        waypoints["run_p50_us"].as_f64()?,
    );
    (w > 0.0).then(|| f / w)
}

fn print_json(
    args: &DeadlinesArgs,
    runs: &[Run],
    [with, alone, bare]: [&Value; 3],
    waypoints: Option<&Value>,
) {
    let list: Vec<_> = runs.iter().map(run_json).collect();
    let mut out = json!({"schedule": args.schedule.display().to_string(), "executor": args.executor,
               "core": args.core, "seconds": args.seconds, "runs": list, "with_others": with, "alone": alone,
               "bare_timer": bare});
    if let Some(w) = waypoints {
        out["with_others_waypoints"] = w.clone();
        out["follower_over_waypoints_run_p50"] = json!(run_ratio(with, w));
    }
    println!("{out}");
}

fn print_text(
    args: &DeadlinesArgs,
    runs: &[Run],
    [with, alone, bare]: [&Value; 3],
    waypoints: Option<&Value>,
) {
    println!(
        "{} '{}', {} rounds of {} s (medians; misses summed)",
        args.schedule.display(),
        args.executor,
        args.rounds,
        args.seconds
    );
    if let Some(core) = args.core {
        println!("every executor on core {core}");
    }
    print_table(with, alone, bare);
    if let Some(w) = waypoints {
        println!(
            "with others, waypoint controller: run p50 {:.1} us; the follower's is {:.2}x that",
            w["run_p50_us"].as_f64().unwrap_or(0.0),
            run_ratio(with, w).unwrap_or(f64::NAN)
        );
    }
    for r in runs.iter().filter(|r| r.with_others) {
        for (name, ticks, p99) in &r.others {
            println!(
                "  beside it: '{name}' ran {ticks} times, run p99 {:.1} us",
                *p99 as f64 * 1e-3
            );
        }
    }
}

fn print_table(with: &Value, alone: &Value, bare: &Value) {
    println!(
        "{:<12} {:>8} {:>7} {:>12} {:>12} {:>12} {:>11} {:>7}",
        "", "ticks", "missed", "late_p50_us", "late_p99_us", "late_max_us", "run_p50_us", "rss_mb"
    );
    for (label, s) in [("with others", with), ("alone", alone)] {
        println!(
            "{label:<12} {:>8} {:>7} {:>12.1} {:>12.1} {:>12.1} {:>11.1} {:>7.1}",
            s["ticks"],
            s["missed"],
            s["late_p50_us"].as_f64().unwrap_or(0.0),
            s["late_p99_us"].as_f64().unwrap_or(0.0),
            s["late_max_us"].as_f64().unwrap_or(0.0),
            s["run_p50_us"].as_f64().unwrap_or(0.0),
            s["rss_max_mb"].as_f64().unwrap_or(0.0)
        );
    }
    // The bare timer runs no actor, so it has no run time or memory of its own.
    println!(
        "{:<12} {:>8} {:>7} {:>12.1} {:>12.1} {:>12.1} {:>11} {:>7}",
        "bare timer",
        bare["ticks"],
        bare["missed"],
        bare["late_p50_us"].as_f64().unwrap_or(0.0),
        bare["late_p99_us"].as_f64().unwrap_or(0.0),
        bare["late_max_us"].as_f64().unwrap_or(0.0),
        "-",
        "-"
    );
}
