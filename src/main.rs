//! The `mbot` command: the runtime daemon, monitors and benchmarks.

mod bench;
mod cli;

use clap::{Parser, Subcommand};

#[derive(Debug, Parser)]
#[command(
    name = "mbot",
    version,
    about = "Real-time actor runtime and autonomy stack for the MBot"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run a schedule: the runtime daemon.
    Daemon(cli::daemon::DaemonArgs),
    /// Attach to a running daemon (on this machine, or through its bridge with --zenoh).
    Monitor(cli::monitor::MonitorArgs),
    /// Odometry and gyrodometry recomputed from a log, against its ground truth.
    Odometry(cli::odometry::OdometryArgs),
    /// Calibrate the motors: sweep the duty, fit the motor model, write it to the config.
    Calibrate(cli::calibrate::CalibrateArgs),
    /// Scenarios on the simulator, in lockstep.
    #[command(subcommand)]
    Sim(cli::sim::SimCommand),
    /// SLAM on a recorded log, scored against its ground truth.
    Slam(cli::slam::SlamArgs),
    /// Global localization from an unknown start: on a recorded log against a map
    /// (--log, --map), or, without --log, the running daemon's localizer starts over.
    Localize(cli::localize::LocalizeArgs),
    /// Send the running daemon's planner a goal (map frame, metres).
    Goal(cli::goal::GoalArgs),
    /// Drive the running daemon's robot at (V m/s, W rad/s) for a while (teleoperation).
    Drive(cli::drive::DriveArgs),
    /// Stop the running daemon's robot: drop its path, end teleoperation, pause exploration.
    Stop(cli::command::StopArgs),
    /// Pause or resume the running daemon's exploration.
    Explore(cli::command::ExploreArgs),
    /// Recorded logs.
    #[command(subcommand)]
    Log(cli::log::LogCommand),
    /// Record a running daemon's topics to an MCAP file (a monitor process).
    Record(cli::record::RecordArgs),
    /// Publish an MCAP recording's topics again, bit for bit, in real time or in lockstep.
    Replay(cli::replay::ReplayArgs),
    /// Put the robot's topics on the network (Zenoh) for monitors on other machines.
    #[cfg(feature = "zenoh")]
    Bridge(cli::bridge::BridgeArgs),
    /// Measurements.
    #[command(subcommand)]
    Bench(BenchCommand),
    /// The robot's own hardware.
    #[command(subcommand)]
    Hw(cli::hw::HwCommand),
    /// Install a systemd unit that starts the daemon at boot (on the robot).
    InstallService(cli::install::InstallServiceArgs),
}

#[derive(Debug, Subcommand)]
enum BenchCommand {
    /// Cross-process topic latency and 50 Hz executor lateness.
    Latency(bench::latency::LatencyArgs),
    /// Particle-filter update time on a log's real scans (the seed's Table V).
    Pf(bench::pf::PfArgs),
    /// Whether the control chain keeps its deadlines while SLAM runs beside it.
    Deadlines(bench::deadlines::DeadlinesArgs),
    /// Whether monitors attached to a running daemon disturb its 50 Hz executor or its recording.
    Monitors(bench::monitors::MonitorsArgs),
    /// Latency and scan throughput through the Zenoh bridge, over the loopback.
    #[cfg(feature = "zenoh")]
    Bridge(bench::bridge::BridgeBenchArgs),
    /// A* planning time and the course's pass rule on its six test grids (Table VII).
    Astar(bench::astar::AstarArgs),
    /// SLAM on every benchmark log of the data folder, scored by its relations, over seeds.
    Slam(bench::slam::SlamBenchArgs),
    /// Global localization on every world with walls and on generated floors, many trials each.
    Localize(bench::localize::LocalizeBenchArgs),
    /// Resident memory of the daemon with SLAM mapping a hall of a building's size.
    MapMemory(bench::map_memory::MapMemoryArgs),
    /// The subscriber side of `bench latency`, started by it in a second process.
    #[command(hide = true)]
    LatencyPeer(bench::latency::PeerArgs),
}

fn main() -> std::process::ExitCode {
    // Like any Unix tool, end quietly when the reader of our output goes away (`| head`).
    // SAFETY: restoring the default disposition of SIGPIPE before any thread exists.
    unsafe { libc::signal(libc::SIGPIPE, libc::SIG_DFL) };
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        // Colours only for a person at a terminal, never in a log file or a pipe.
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("MBOT_LOG")
                .unwrap_or_else(|_| "info,zenoh=error".into()),
        )
        .init();
    // iceoryx2 reports through its own logger; keep it to real problems.
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Error);
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Daemon(args) => cli::daemon::run(args),
        Command::Hw(cmd) => cli::hw::run(cmd),
        Command::InstallService(args) => cli::install::run(args),
        Command::Monitor(cmd) => cli::monitor::run(cmd),
        Command::Log(cmd) => cli::log::run(cmd),
        Command::Record(args) => cli::record::run(args),
        #[cfg(feature = "zenoh")]
        Command::Bridge(args) => cli::bridge::run(args),
        Command::Replay(args) => cli::replay::run(args),
        Command::Slam(args) => cli::slam::run(args),
        Command::Localize(args) => cli::localize::run(args),
        Command::Goal(args) => cli::goal::run(args),
        Command::Drive(args) => cli::drive::run(args),
        Command::Stop(args) => cli::command::stop(args),
        Command::Explore(args) => cli::command::explore(args),
        Command::Sim(cmd) => cli::sim::run(cmd),
        Command::Calibrate(args) => cli::calibrate::run(args),
        Command::Odometry(args) => cli::odometry::run(args),
        Command::Bench(BenchCommand::Latency(args)) => bench::latency::run(args),
        Command::Bench(BenchCommand::LatencyPeer(args)) => bench::latency::peer(args),
        Command::Bench(BenchCommand::Pf(args)) => bench::pf::run(args),
        Command::Bench(BenchCommand::Deadlines(args)) => bench::deadlines::run(args),
        Command::Bench(BenchCommand::Astar(args)) => bench::astar::run(args),
        Command::Bench(BenchCommand::Slam(args)) => bench::slam::run(args),
        Command::Bench(BenchCommand::Localize(args)) => bench::localize::run(args),
        Command::Bench(BenchCommand::MapMemory(args)) => bench::map_memory::run(args),
        Command::Bench(BenchCommand::Monitors(args)) => bench::monitors::run(args),
        #[cfg(feature = "zenoh")]
        Command::Bench(BenchCommand::Bridge(args)) => bench::bridge::run(args),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", cli::error_text::error_text(&e));
            std::process::ExitCode::from(2)
        }
    }
}
