//! `mbot sim drive-square`: arguments and printing of [`mbot_scenarios::drive_square`].

use crate::cli::values;
use clap::{Args, ValueEnum};
use mbot_actors::control::PathController;
use mbot_scenarios::drive_square::{self, Params, Report, WheelMode};
use std::path::PathBuf;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum WheelModeArg {
    Closed,
    Open,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ControllerArg {
    /// The regulated pure pursuit: speed carried through the corners.
    Follower,
    /// The seed's TURN/STRAIGHT machine: a turn on the spot at every corner.
    Waypoints,
}

#[derive(Debug, Args)]
pub struct DriveSquareArgs {
    #[arg(long, default_value_t = 4, allow_hyphen_values = true, value_parser = values::count_u32(1, mbot_runtime::msg::MAX_PATH_POSES as u64))]
    pub loops: u32,
    /// Side of the square in metres.
    #[arg(long, default_value_t = 1.0, allow_hyphen_values = true, value_parser = values::length_m)]
    pub side: f64,
    /// Wheel control: closed loop (PID on the feedforward) or open loop (calibration only).
    #[arg(long, value_enum, default_value_t = WheelModeArg::Closed)]
    pub mode: WheelModeArg,
    /// The path controller, for comparison (the robot config's `[motion] controller` by
    /// default).
    #[arg(long, value_enum)]
    pub controller: Option<ControllerArg>,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Stand still this long before driving (the odometry learns the gyro's bias then, as a
    /// robot does when it starts).
    #[arg(long, default_value_t = 3.0, allow_hyphen_values = true, value_parser = values::sim_seconds_or_zero)]
    pub settle_s: f64,
    /// Give up after this much simulated time.
    #[arg(long, default_value_t = 600.0, allow_hyphen_values = true, value_parser = values::sim_seconds)]
    pub max_sim_s: f64,
    #[arg(long, default_value = "schedules/control.toml")]
    pub schedule: PathBuf,
    #[arg(long, default_value = "configs/robots/sim.toml")]
    pub robot: PathBuf,
    /// Simulator settings, `key=value` as in `[params.driver_read]` (e.g. `bumps.rate_hz=0.2`).
    #[arg(long = "sim", value_name = "KEY=VALUE")]
    pub sim_settings: Vec<String>,
    /// Where to write the picture of the run (its error over time goes beside it, in
    /// NAME-error.png).
    #[arg(long, default_value = "drive-square.png")]
    pub plot: PathBuf,
    #[arg(long)]
    pub json: bool,
}

impl DriveSquareArgs {
    fn params(&self) -> Params {
        Params {
            loops: self.loops,
            side_m: self.side,
            mode: match self.mode {
                WheelModeArg::Closed => WheelMode::Closed,
                WheelModeArg::Open => WheelMode::Open,
            },
            controller: self.controller.map(|c| match c {
                ControllerArg::Follower => PathController::Follower,
                ControllerArg::Waypoints => PathController::Waypoints,
            }),
            seed: self.seed,
            settle_s: self.settle_s,
            max_sim_s: self.max_sim_s,
            schedule: self.schedule.clone(),
            robot: self.robot.clone(),
            sim_settings: self.sim_settings.clone(),
            plot: self.plot.clone(),
        }
    }
}

pub fn run(args: &DriveSquareArgs) -> anyhow::Result<()> {
    let report = drive_square::run(&args.params())?;
    super::super::print_report(&report, args.json, print_text)
}

fn print_text(r: &Report) {
    println!(
        "{} loop, {}, {} loops of a {} m square, seed {}{}",
        r.mode,
        r.controller,
        r.loops,
        r.side_m,
        r.seed,
        if r.finished { "" } else { " (did not finish)" }
    );
    println!("final error against ground truth: {:.3} m", r.final_error_m);
    println!(
        "odometry's own final error:       {:.3} m",
        r.odometry_final_error_m
    );
    println!(
        "max cross-track error:            {:.3} m",
        r.max_cross_track_m
    );
    println!(
        "on the straights:                 {:.3} m",
        r.max_cross_track_straight_m
    );
    println!(
        "corners passed at most:           {:.3} m off",
        r.max_corner_offset_m
    );
    println!(
        "wheel speed error (RMS):          {:.4} m/s",
        r.wheel_speed_rmse_mps
    );
    println!("collisions with the world:        {}", r.collisions);
    println!(
        "simulated {:.1} s in {:.2} s ({:.0}x real time)",
        r.sim_time_s,
        r.wall_time_s,
        r.sim_time_s / r.wall_time_s.max(1e-9)
    );
    println!(
        "picture: {} (green reference, blue ground truth, orange odometry)",
        r.pictures[0]
    );
    println!(
        "error over time: {} (green off the square, orange odometry against the truth)",
        r.pictures[1]
    );
}
