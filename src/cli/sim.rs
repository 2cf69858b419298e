//! `mbot sim ...`: scenarios on the simulator, with the real schedules, in lockstep.

use super::scenario::Scenario;
use anyhow::{bail, Context};
use clap::{Args, Subcommand, ValueEnum};
use mbot_actors::evaluation::{distance_to_polyline, errors_over_time, Trajectory};
use mbot_runtime::geometry::relative_to;
use mbot_runtime::msg::{Path as PathMsg, MAX_PATH_POSES};
use mbot_runtime::topics;
use serde_json::json;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Debug, Subcommand)]
pub enum SimCommand {
    /// Drive a square with the motion stack and measure how far off it ends.
    DriveSquare(DriveSquareArgs),
    /// Drive a route on SLAM's pose through a world and score SLAM against ground truth.
    Slam(super::sim_slam::SimSlamArgs),
    /// Explore a world with the whole stack, come home, and score the map against the world.
    Explore(super::sim_explore::SimExploreArgs),
    /// Localize from unknown start poses on a given map, trial after trial.
    Localize(super::sim_localize::SimLocalizeArgs),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum WheelModeArg {
    Closed,
    Open,
}

#[derive(Debug, Args)]
pub struct DriveSquareArgs {
    #[arg(long, default_value_t = 4)]
    pub loops: u32,
    /// Side of the square in metres.
    #[arg(long, default_value_t = 1.0)]
    pub side: f64,
    /// Wheel control: closed loop (PID on the feedforward) or open loop (calibration only).
    #[arg(long, value_enum, default_value_t = WheelModeArg::Closed)]
    pub mode: WheelModeArg,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Stand still this long before driving (the odometry learns the gyro's bias then, as a
    /// robot does when it starts).
    #[arg(long, default_value_t = 3.0)]
    pub settle_s: f64,
    /// Give up after this much simulated time.
    #[arg(long, default_value_t = 600.0)]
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

pub fn run(cmd: &SimCommand) -> anyhow::Result<()> {
    match cmd {
        SimCommand::DriveSquare(args) => drive_square(args),
        SimCommand::Slam(args) => super::sim_slam::run(args),
        SimCommand::Explore(args) => super::sim_explore::run(args),
        SimCommand::Localize(args) => super::sim_localize::run(args),
    }
}

/// The reference square's corners, counter-clockwise from the start, ending where it began.
fn square(side: f64) -> [[f64; 2]; 5] {
    [
        [0.0, 0.0],
        [side, 0.0],
        [side, side],
        [0.0, side],
        [0.0, 0.0],
    ]
}

fn drive_square(args: &DriveSquareArgs) -> anyhow::Result<()> {
    if !(args.side > 0.0 && args.side.is_finite()) || args.loops == 0 {
        bail!("--side must be positive and --loops at least 1");
    }
    let corners = square(args.side);
    let waypoints = (args.loops as usize) * 4;
    if waypoints > MAX_PATH_POSES {
        bail!(
            "{} loops need {waypoints} waypoints; a path carries at most {MAX_PATH_POSES}",
            args.loops
        );
    }
    let mut scenario = Scenario::load(&args.schedule, &args.robot, args.seed)?;
    let mode = match args.mode {
        WheelModeArg::Closed => "closed",
        WheelModeArg::Open => "open",
    };
    scenario.set_param("wheel_control", "mode", mode)?;
    scenario.apply_settings("driver_read", &args.sim_settings)?;

    let (bus, mut lockstep) = scenario.start()?;
    let truth_sub = bus.subscriber(topics::TRUE_POSE)?;
    let odometry_sub = bus.subscriber(topics::ODOMETRY)?;
    let setpoints = bus.subscriber(topics::WHEEL_SPEED_CMD)?;
    let measured = bus.subscriber(topics::WHEEL_SPEEDS)?;
    let mut watch = super::outputs::RunWatch::new(&bus)?;
    let paths = bus.publisher(topics::PATH)?;

    let wall = Instant::now();
    // Stand still (at least one tick, so the driver publishes the start pose).
    lockstep.step()?;
    lockstep.run_until((args.settle_s.max(0.0) * 1e9) as u64)?;
    let start = truth_sub
        .latest()?
        .map(|p| [p.x_m, p.y_m, p.theta_rad])
        .context("the simulator published no ground truth")?;
    paths.publish_with(|path: &mut PathMsg| {
        path.stamp_ns = 0;
        path._reserved = 0;
        path.pose_count = waypoints as u32;
        for (i, slot) in path.poses.iter_mut().take(waypoints).enumerate() {
            // Corners in the robot's start frame, then into the world.
            let [cx, cy] = corners[1 + i % 4];
            let (c, s) = (start[2].cos(), start[2].sin());
            *slot = [
                (start[0] + c * cx - s * cy) as f32,
                (start[1] + s * cx + c * cy) as f32,
                0.0,
            ];
        }
    })?;

    let (mut truth, mut odometry) = (Trajectory::default(), Trajectory::default());
    // How well the wheels follow their set points, while driving.
    let (mut speed_sq, mut speed_n) = (0.0f64, 0u64);
    let limit_ns = (args.max_sim_s * 1e9) as u64;
    let finished = loop {
        let t = lockstep.step()?;
        while let Some(p) = truth_sub.receive()? {
            let pose = relative_to(start, [p.x_m, p.y_m, p.theta_rad]);
            truth.push(p.stamp_ns as f64 * 1e-9, pose);
        }
        while let Some(p) = odometry_sub.receive()? {
            odometry.push(p.stamp_ns as f64 * 1e-9, [p.x_m, p.y_m, p.theta_rad]);
        }
        if let (Some(sp), Some(m)) = (setpoints.latest()?, measured.latest()?) {
            if sp.left_mps != 0.0 || sp.right_mps != 0.0 {
                speed_sq += f64::from(sp.left_mps - m.left_mps).powi(2)
                    + f64::from(sp.right_mps - m.right_mps).powi(2);
                speed_n += 2;
            }
        }
        // Done when the controller has been idle for a second after driving.
        if watch.poll()? {
            break true;
        }
        if t >= limit_ns {
            break false;
        }
    };
    let sim_s = lockstep.clock().now_ns() as f64 * 1e-9;
    let wall_s = wall.elapsed().as_secs_f64();
    lockstep.stop();

    let end_truth = *truth.poses.last().context("no ground truth")?;
    let end_odometry = *odometry.poses.last().context("no odometry")?;
    let final_error_m = end_truth[0].hypot(end_truth[1]);
    let odometry_final_error_m =
        (end_odometry[0] - end_truth[0]).hypot(end_odometry[1] - end_truth[1]);
    let wheel_speed_rmse_mps = if speed_n > 0 {
        (speed_sq / speed_n as f64).sqrt()
    } else {
        0.0
    };
    // Off the reference square, over time (a distance: no heading).
    let cross_track: Vec<[f64; 3]> = truth
        .t_s
        .iter()
        .zip(&truth.poses)
        .map(|(&t, p)| [t, distance_to_polyline([p[0], p[1]], &corners), f64::NAN])
        .collect();
    let max_cross_track_m = cross_track.iter().map(|r| r[1]).fold(0.0, f64::max);

    plot(&args.plot, &corners, &truth.poses, &odometry.poses)?;
    // Odometry and truth share the start frame and the simulator's clock.
    let odometry_errors = errors_over_time(&odometry, &truth, f64::INFINITY);
    let error_png = super::outputs::error_picture_path(&args.plot);
    super::outputs::save_error_plot(
        &error_png,
        &[
            super::outputs::ErrorTrack {
                name: "cross-track",
                rows: &cross_track,
                rgb: super::outputs::REFERENCE_RGB,
            },
            super::outputs::ErrorTrack {
                name: "odometry",
                rows: &odometry_errors,
                rgb: super::outputs::ODOMETRY_RGB,
            },
        ],
        &[],
    )?;
    let pictures = [args.plot.clone(), error_png];
    if args.json {
        println!(
            "{}",
            json!({
                "mode": mode,
                "loops": args.loops,
                "side_m": args.side,
                "seed": args.seed,
                "finished": finished,
                "final_error_m": final_error_m,
                "odometry_final_error_m": odometry_final_error_m,
                "max_cross_track_m": max_cross_track_m,
                "wheel_speed_rmse_mps": wheel_speed_rmse_mps,
                "collisions": watch.collisions,
                "sim_time_s": sim_s,
                "wall_time_s": wall_s,
                "plot": args.plot.display().to_string(),
                "pictures": pictures.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
            })
        );
    } else {
        println!(
            "{mode} loop, {} loops of a {} m square, seed {}{}",
            args.loops,
            args.side,
            args.seed,
            if finished { "" } else { " (did not finish)" }
        );
        println!("final error against ground truth: {final_error_m:.3} m");
        println!("odometry's own final error:       {odometry_final_error_m:.3} m");
        println!("max cross-track error:            {max_cross_track_m:.3} m");
        println!("wheel speed error (RMS):          {wheel_speed_rmse_mps:.4} m/s");
        println!("collisions with the world:        {}", watch.collisions);
        println!(
            "simulated {sim_s:.1} s in {wall_s:.2} s ({:.0}x real time)",
            sim_s / wall_s.max(1e-9)
        );
        println!(
            "picture: {} (green reference, blue ground truth, orange odometry)",
            pictures[0].display()
        );
        println!(
            "error over time: {} (green off the square, orange odometry against the truth)",
            pictures[1].display()
        );
    }
    Ok(())
}

fn plot(
    path: &std::path::Path,
    corners: &[[f64; 2]],
    truth: &[[f64; 3]],
    odometry: &[[f64; 3]],
) -> anyhow::Result<()> {
    let xy = |v: &[[f64; 3]]| v.iter().map(|p| [p[0], p[1]]).collect::<Vec<_>>();
    let (truth, odometry) = (xy(truth), xy(odometry));
    let extent = mbot_viz::Extent::around(corners.iter().chain(&truth).chain(&odometry), 0.2)?;
    let mut canvas = mbot_viz::Canvas::new(extent, 800);
    canvas.polyline(corners, 3, mbot_viz::GREEN);
    canvas.polyline(&odometry, 1, mbot_viz::ORANGE);
    canvas.polyline(&truth, 1, mbot_viz::BLUE);
    canvas.marker([0.0, 0.0], 7, mbot_viz::BLACK);
    canvas.save_png(path)?;
    Ok(())
}
