//! `mbot daemon`: runs a schedule, in real time on threads or in lockstep on a simulated clock.

use crate::cli::values;
use anyhow::{bail, Context};
use clap::Args;
use mbot_drivers::DriverKind;
use mbot_runtime::bus::{Bus, Transport};
use mbot_runtime::clock::{Clock, SimClock};
use mbot_runtime::duration::{deadline_from_s, positive_ns_from_s};
use mbot_runtime::executor::lockstep::Lockstep;
use mbot_runtime::executor::threaded::{ThreadedConfig, ThreadedRun};
use mbot_runtime::executor::RunContext;
use mbot_runtime::msg::ExecutorStats;
use mbot_runtime::robot_lock::RobotLock;
use mbot_runtime::safety::MotorSafety;
use mbot_runtime::shutdown::{self, StopToken};
use mbot_runtime::{discovery, topics, RobotConfig, Schedule};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::{Duration, Instant};

#[derive(Debug, Args)]
pub struct DaemonArgs {
    /// The schedule: executors, triggers, priorities, cores and actor order.
    #[arg(long, default_value = "schedules/demo.toml")]
    pub schedule: PathBuf,
    /// The robot config: geometry, calibration, gains.
    #[arg(long, default_value = "configs/robots/sim.toml")]
    pub robot: PathBuf,
    /// Hardware behind the driver actors.
    #[arg(long, default_value = "sim")]
    pub driver: DriverKind,
    /// Run in simulated time, as fast as the CPU allows, deterministically.
    #[arg(long)]
    pub lockstep: bool,
    /// Stop after this many seconds (simulated in lockstep, where it defaults to 60).
    #[arg(long, allow_hyphen_values = true, value_parser = values::seconds)]
    pub duration_s: Option<f64>,
    /// Seed of every random generator of the run.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Use this robot name for the topics instead of the config's (several daemons side by side).
    #[arg(long)]
    pub robot_name: Option<String>,
    /// Record the daemon's own topics to this MCAP file (replaced if it exists).
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Topics to record, comma separated (default: every topic).
    #[arg(long, value_delimiter = ',', requires = "record")]
    pub record_topics: Vec<String>,
    /// Serve the Foxglove live view (Foxglove WebSocket protocol) on ADDR:PORT; given alone,
    /// on the loopback at 127.0.0.1:8765.
    #[arg(long, value_name = "ADDR:PORT", num_args = 0..=1, default_missing_value = "127.0.0.1:8765")]
    pub foxglove: Option<SocketAddr>,
    /// Check everything and start nothing: the flags, the robot config, the schedule and
    /// every actor's parameters (its executors are built on the simulator's driver, on
    /// topics of their own), then exit.
    #[arg(long)]
    pub dry_run: bool,
}

pub fn run(args: &DaemonArgs) -> anyhow::Result<()> {
    let registry = super::registry(args.driver);
    let mut robot = super::load_robot(&args.robot)?;
    if let Some(name) = &args.robot_name {
        mbot_runtime::bus::validate_name(name)?;
        robot.name = name.clone();
    }
    let schedule = Schedule::load(&args.schedule, &registry)?;
    if let (true, Some(d)) = (args.lockstep, args.duration_s) {
        if d > values::MAX_SIM_S {
            bail!(
                "--duration-s: must be a positive number of simulated seconds, at most 86400 \
                 (a day) for one lockstep run, got {d}"
            );
        }
    }
    if args.dry_run {
        return dry_run(args, &schedule, &robot);
    }

    // Before any iceoryx2 node or service: two daemons started at the same instant would
    // both find no running one below. Declared before the bus and the executors, so it is
    // dropped after them, once the robot's services are gone.
    let _lock = RobotLock::acquire(&robot.name)?;
    let cleaned = discovery::cleanup_dead_nodes().context("cleaning up after dead processes")?;
    if cleaned > 0 {
        tracing::info!("removed the resources of {cleaned} dead node(s)");
    }
    if let Some((_, pid)) = discovery::running_daemons()?
        .into_iter()
        .find(|(r, _)| *r == robot.name)
    {
        bail!(
            "a daemon for robot '{}' is already running (pid {pid})",
            robot.name
        );
    }
    let live = super::live::start(args.foxglove, args.lockstep, &robot.name)?;
    // The daemon's own node marks the robot as running for monitors, and carries lockstep.
    let bus = Bus::new(Transport::Ipc, &robot.name, "daemon")?;
    shutdown::install_signal_handlers();
    let safety = MotorSafety::new();
    let started = Instant::now();
    // A recording that failed while the robot ran is said after the run's summary.
    let (totals, recording) = if args.lockstep {
        (
            run_lockstep(args, &schedule, &robot, &registry, &bus, safety)?,
            Ok(()),
        )
    } else {
        run_threaded(args, schedule.clone(), robot.clone(), registry, safety)?
    };
    print_summary(
        &robot.name,
        &schedule.name,
        args.lockstep,
        started.elapsed(),
        &totals,
    );
    super::live::stop(live);
    recording
}

/// `--dry-run`: builds every executor of the schedule (so every actor reads and checks its
/// parameters, and every trigger its topic) without running one tick.
fn dry_run(args: &DaemonArgs, schedule: &Schedule, robot: &RobotConfig) -> anyhow::Result<()> {
    if args.record.is_some() {
        super::daemon_record::topics(args)?;
    }
    let registry = super::registry(DriverKind::Sim);
    let mut own = robot.clone();
    own.name = format!("check-{}", std::process::id());
    let (_bus, lockstep) =
        Lockstep::start_local(schedule, &own, &registry, MotorSafety::new(), args.seed)?;
    lockstep.stop();
    let actors: usize = schedule.executors.iter().map(|e| e.actors.len()).sum();
    super::print_dry_run(&format!(
        "{}: schedule '{}' on robot '{}': {} executor(s), {actors} actor(s) built",
        args.schedule.display(),
        schedule.name,
        robot.name,
        schedule.executors.len()
    ));
    Ok(())
}

fn run_lockstep(
    args: &DaemonArgs,
    schedule: &Schedule,
    robot: &RobotConfig,
    registry: &mbot_runtime::ActorRegistry,
    bus: &Bus,
    safety: MotorSafety,
) -> anyhow::Result<Vec<ExecutorStats>> {
    let duration_ns = positive_ns_from_s("--duration-s", args.duration_s.unwrap_or(60.0))?;
    let clock = SimClock::new(0);
    let run = RunContext {
        schedule,
        robot,
        registry,
        clock: Clock::Simulated(clock.clone()),
        safety,
        seed: args.seed,
    };
    let truth = bus.subscriber(topics::TRUE_POSE)?;
    let mut recorder = super::daemon_record::start_lockstep(args, bus, &robot.name)?;
    let mut lockstep = Lockstep::start(&run, bus)?;
    tracing::info!(robot = %robot.name, schedule = %schedule.name, "lockstep run of {:.1} s simulated", duration_ns as f64 * 1e-9);
    let wall = Instant::now();
    while !shutdown::requested()
        && lockstep
            .next_deadline_ns()
            .is_some_and(|t| t <= duration_ns)
    {
        let t_ns = lockstep.step()?;
        if let Some(r) = &mut recorder {
            r.poll(t_ns)?;
            r.writer().flush_if_due()?;
        }
    }
    let sim_s = clock.now_ns() as f64 * 1e-9;
    let wall_s = wall.elapsed().as_secs_f64();
    println!(
        "simulated {sim_s:.2} s in {wall_s:.3} s of wall time ({:.0}x real time)",
        sim_s / wall_s.max(1e-9)
    );
    if let Some(p) = truth.latest()? {
        println!(
            "final true pose: x {:.3} m, y {:.3} m, theta {:.3} rad",
            p.x_m, p.y_m, p.theta_rad
        );
    }
    let totals = lockstep.stop();
    if let Some(mut r) = recorder {
        r.poll(clock.now_ns())?;
        super::daemon_record::finish_lockstep(args, r)?;
    }
    Ok(totals)
}

fn run_threaded(
    args: &DaemonArgs,
    schedule: Schedule,
    robot: RobotConfig,
    registry: mbot_runtime::ActorRegistry,
    safety: MotorSafety,
) -> anyhow::Result<(Vec<ExecutorStats>, anyhow::Result<()>)> {
    mbot_runtime::rt::lock_memory(schedule.lock_memory);
    let config = ThreadedConfig {
        schedule,
        robot,
        registry,
        safety,
        seed: args.seed,
        transport: Transport::Ipc,
    };
    let name = config.robot.name.clone();
    // Subscribed before the executors start: the recording begins with their first samples.
    let recorder = super::daemon_record::start_background(args, &name)?;
    let stop = StopToken::new();
    let threads = ThreadedRun::start(config, stop.clone())?;
    tracing::info!(robot = %name, pid = std::process::id(), "daemon running; SIGINT or SIGTERM stops it");
    let deadline = args
        .duration_s
        .map(|d| deadline_from_s("--duration-s", d))
        .transpose()?;
    while !shutdown::requested()
        && !threads.any_finished()
        && deadline.is_none_or(|d| Instant::now() < d)
    {
        std::thread::sleep(Duration::from_millis(20));
    }
    let report = threads.stop_and_join();
    let recording = recorder.map_or(Ok(()), |r| super::daemon_record::finish_background(args, r));
    if let Some(failure) = report.failure {
        return Err(failure.into());
    }
    Ok((report.executors, recording))
}

fn print_summary(
    robot: &str,
    schedule: &str,
    lockstep: bool,
    wall: Duration,
    totals: &[ExecutorStats],
) {
    println!(
        "robot {robot}, schedule {schedule}, {}",
        if lockstep { "lockstep" } else { "real time" }
    );
    println!(
        "{:<12} {:>10} {:>8} {:>9} {:>9} {:>14}",
        "executor", "runs", "missed", "failures", "restarts", "worst_late_us"
    );
    for t in totals {
        println!(
            "{:<12} {:>10} {:>8} {:>9} {:>9} {:>14.1}",
            t.name(),
            t.total_ticks,
            t.total_missed,
            t.total_failures,
            t.total_restarts,
            t.late_max_total_ns as f64 / 1e3
        );
    }
    println!("wall time {:.3} s", wall.as_secs_f64());
    if let Some((_, peak)) = mbot_runtime::rt::resident_memory_bytes() {
        println!("peak resident memory {:.1} MB", peak as f64 / 1048576.0);
    }
}
