//! `mbot sim slam --world NAME`: arguments and printing of [`mbot_scenarios::sim_slam`].

use crate::cli::values;
use clap::Args;
use mbot_scenarios::sim_slam::{self, parse_route, Params, Report};
use std::path::PathBuf;

#[derive(Debug, Args)]
pub struct SimSlamArgs {
    /// A built-in world (`arena`, `obstacles`, `maze`, `warehouse`, `empty`) or a map_server YAML / course .map.
    #[arg(long, default_value = "obstacles")]
    pub world: String,
    /// Waypoints `x,y` in the world's frame, space separated (default: a loop clear of the
    /// obstacles world's obstacles, from the origin and back).
    #[arg(long, value_delimiter = ' ')]
    pub route: Vec<String>,
    /// Times round the route.
    #[arg(long, default_value_t = 2, allow_hyphen_values = true, value_parser = values::count_u32(1, mbot_runtime::msg::MAX_PATH_POSES as u64))]
    pub loops: u32,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    #[arg(long, default_value_t = 1000, allow_hyphen_values = true, value_parser = values::count(1, mbot_actors::localization::filter::MAX_FILTER_PARTICLES as u64))]
    pub particles: usize,
    /// Stand still this long first (the odometry learns the gyro's bias).
    #[arg(long, default_value_t = 3.0, allow_hyphen_values = true, value_parser = values::sim_seconds_or_zero)]
    pub settle_s: f64,
    #[arg(long, default_value_t = 600.0, allow_hyphen_values = true, value_parser = values::sim_seconds)]
    pub max_sim_s: f64,
    #[arg(long, default_value = "schedules/navigate.toml")]
    pub schedule: PathBuf,
    #[arg(long, default_value = "configs/robots/sim.toml")]
    pub robot: PathBuf,
    /// Simulator settings, `key=value` as in `[params.driver_read]`.
    #[arg(long = "sim", value_name = "KEY=VALUE")]
    pub sim_settings: Vec<String>,
    /// Write the map as PREFIX.yaml + PREFIX.pgm, a picture as PREFIX.png, and the error
    /// over time as PREFIX-error.png.
    #[arg(long, default_value = "sim-slam-map")]
    pub map_out: PathBuf,
    #[arg(long)]
    pub json: bool,
}

impl SimSlamArgs {
    fn params(&self) -> anyhow::Result<Params> {
        Ok(Params {
            world: self.world.clone(),
            route: parse_route(&self.route)?,
            loops: self.loops,
            seed: self.seed,
            particles: self.particles,
            settle_s: self.settle_s,
            max_sim_s: self.max_sim_s,
            schedule: self.schedule.clone(),
            robot: self.robot.clone(),
            sim_settings: self.sim_settings.clone(),
            map_out: self.map_out.clone(),
        })
    }
}

pub fn run(args: &SimSlamArgs) -> anyhow::Result<()> {
    let params = args.params()?;
    let report = sim_slam::run(&params)?;
    super::super::print_report(&report, args.json, |r| print_text(r, params.waypoints()))
}

fn print_text(r: &Report, waypoints: usize) {
    println!(
        "{} world, {} waypoints, seed {}{}: {} scans, {} particles, {:.0} beams a scan",
        r.world,
        waypoints,
        r.seed,
        if r.finished { "" } else { " (did not finish)" },
        r.scans,
        r.particles,
        r.beams
    );
    println!(
        "SLAM against ground truth: rmse x {:.4} m, y {:.4} m, theta {:.4} rad; max {:.3} m, {:.3} m, {:.3} rad",
        r.errors.rmse_x, r.errors.rmse_y, r.errors.rmse_theta, r.errors.max_err_x, r.errors.max_err_y, r.errors.max_err_theta
    );
    if let Some(o) = r.odometry_rmse_xy {
        println!("odometry alone: rmse xy {o:.4} m");
    }
    println!("collisions: {}", r.collisions);
    println!(
        "update: mean {:.3} ms, p99 {:.3} ms; simulated {:.1} s at {:.0}x real time",
        r.mean_update_ms, r.p99_update_ms, r.sim_time_s, r.realtime_factor
    );
    crate::cli::slam::print_files(&r.files, "red SLAM, orange odometry alone");
}
