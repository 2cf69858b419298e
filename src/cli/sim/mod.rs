//! `mbot sim ...`: scenarios on the simulator, with the real schedules, in lockstep (the
//! scenarios themselves are `mbot_scenarios`'s; here are their arguments and printing).

pub mod explore;
pub mod localize;
pub mod slam;
pub mod square;

use clap::{Args, Subcommand};
use std::path::PathBuf;

/// Which world a scenario runs in.
#[derive(Debug, Args)]
pub struct WorldArgs {
    /// A built-in world (`--list` prints them).
    #[arg(long = "world", id = "world", conflicts_with = "world_file")]
    pub name: Option<String>,
    /// A map_server YAML (+ PGM) of a connected indoor space.
    #[arg(long = "world-file", id = "world_file")]
    pub file: Option<PathBuf>,
    /// Print the built-in worlds, one name a line.
    #[arg(long)]
    pub list: bool,
}

#[derive(Debug, Subcommand)]
pub enum SimCommand {
    /// Drive a square with the motion stack and measure how far off it ends.
    DriveSquare(square::DriveSquareArgs),
    /// Drive a route on SLAM's pose through a world and score SLAM against ground truth.
    Slam(slam::SimSlamArgs),
    /// Explore a world with the whole stack, come home, and score the map against the world.
    Explore(explore::SimExploreArgs),
    /// Localize from unknown start poses on a given map, trial after trial.
    Localize(localize::SimLocalizeArgs),
}

pub fn run(cmd: &SimCommand) -> anyhow::Result<()> {
    match cmd {
        SimCommand::DriveSquare(args) => square::run(args),
        SimCommand::Slam(args) => slam::run(args),
        SimCommand::Explore(args) => explore::run(args),
        SimCommand::Localize(args) => localize::run(args),
    }
}
