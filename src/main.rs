//! The `mbot` command: the runtime daemon, monitors, scenarios and benchmarks.

mod bench;

use clap::{Parser, Subcommand};

#[derive(Debug, Parser)]
#[command(name = "mbot", version, about = "Real-time actor runtime and autonomy stack for the MBot")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Measurements.
    #[command(subcommand)]
    Bench(BenchCommand),
}

#[derive(Debug, Subcommand)]
enum BenchCommand {
    /// Cross-process topic latency and 50 Hz executor lateness.
    Latency(bench::latency::LatencyArgs),
    /// The subscriber side of `bench latency`, started by it in a second process.
    #[command(hide = true)]
    LatencyPeer(bench::latency::PeerArgs),
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Bench(BenchCommand::Latency(args)) => bench::latency::run(&args),
        Command::Bench(BenchCommand::LatencyPeer(args)) => bench::latency::peer(&args),
    }
}
