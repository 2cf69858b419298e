//! `mbot sim explore`: arguments and printing of [`mbot_scenarios::sim_explore`].

use crate::cli::values;
use clap::Args;
use mbot_scenarios::sim_explore::{self, parse_start, Params, Report, EXPLORE_WORLDS};
use std::path::PathBuf;

#[derive(Debug, Args)]
pub struct SimExploreArgs {
    #[command(flatten)]
    pub world: super::WorldArgs,
    /// Start pose `x,y,theta` in the world's frame (default: the origin in a built-in world,
    /// the free cell farthest from walls in a world file).
    #[arg(long)]
    pub start: Option<String>,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Give up after this much simulated time.
    #[arg(long, default_value_t = 3600.0, allow_hyphen_values = true, value_parser = values::sim_seconds)]
    pub max_sim_s: f64,
    #[arg(long, default_value = "schedules/explore.toml")]
    pub schedule: PathBuf,
    #[arg(long, default_value = "configs/robots/sim.toml")]
    pub robot: PathBuf,
    /// Simulator settings, `key=value` as in `[params.driver_read]`.
    #[arg(long = "sim", value_name = "KEY=VALUE")]
    pub sim_settings: Vec<String>,
    /// Where to write the final map (PREFIX.png with the driven path, PREFIX.yaml + .pgm)
    /// and SLAM's error over time (PREFIX-error.png).
    #[arg(long, default_value = "explore-map")]
    pub map_out: PathBuf,
    #[arg(long)]
    pub json: bool,
}

impl SimExploreArgs {
    fn params(&self) -> anyhow::Result<Params> {
        Ok(Params {
            world: self.world.name.clone(),
            world_file: self.world.file.clone(),
            start: self.start.as_deref().map(parse_start).transpose()?,
            seed: self.seed,
            max_sim_s: self.max_sim_s,
            schedule: self.schedule.clone(),
            robot: self.robot.clone(),
            sim_settings: self.sim_settings.clone(),
            map_out: self.map_out.clone(),
        })
    }
}

pub fn run(args: &SimExploreArgs) -> anyhow::Result<()> {
    if args.world.list {
        for w in EXPLORE_WORLDS {
            println!("{w}");
        }
        return Ok(());
    }
    let report = sim_explore::run(&args.params()?)?;
    super::super::print_report(&report, args.json, print_text)
}

fn print_text(r: &Report) {
    println!("{}: {} after {} targets", r.world, r.state, r.targets);
    println!(
        "coverage of the reachable free area: {:.1}%",
        r.coverage * 100.0
    );
    println!(
        "map agreement with the world:       {:.1}%",
        r.map_agreement * 100.0
    );
    println!(
        "path driven: {:.1} m at {:.3} m/s on average; back home within {:.3} m; collisions: {}",
        r.path_length_m, r.mean_speed_mps, r.return_home_error_m, r.collisions
    );
    match r.time_to_95_s {
        Some(t) => println!("95% coverage after {t:.0} s"),
        None => println!("95% coverage never reached"),
    }
    let left = &r.frontiers_left_by_reason;
    println!(
        "frontiers left: {} ({} reachable, {} unreachable, {} inside the clearance, {} seen \
         from there, {} timed out; {} borders too small)",
        r.frontiers_left,
        r.frontiers_left_reachable,
        left.unreachable,
        left.inside_clearance,
        left.seen_from_there,
        left.timed_out,
        left.too_small
    );
    println!(
        "simulated {:.0} s in {:.1} s ({:.0}x real time)",
        r.sim_time_s,
        r.wall_time_s,
        r.sim_time_s / r.wall_time_s.max(1e-9)
    );
    println!(
        "SLAM against ground truth: rmse xy {:.3} m, max {:.3} m",
        r.slam_rmse_xy, r.slam_max_xy
    );
    println!(
        "map: {} (+ .pgm), picture: {} (blue: the driven path)",
        r.map, r.pictures[0]
    );
    println!(
        "error over time: {} (red SLAM, orange odometry alone)",
        r.pictures[1]
    );
}
