//! `mbot sim slam --world NAME`: a route driven on SLAM's pose through a built-in world, in
//! lockstep with the real schedule, SLAM scored against the simulator's ground truth.

use super::outputs::{error_picture_path, save_error_plot, ErrorTrack};
use super::scenario::{insert_path, Scenario};
use anyhow::{bail, Context};
use clap::Args;
use mbot_actors::evaluation::{compare, errors_over_time, Trajectory};
use mbot_actors::mapping::{wire, Grid};
use mbot_runtime::msg::{Path as PathMsg, MAX_PATH_POSES};
use mbot_runtime::topics;
use serde_json::json;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Debug, Args)]
pub struct SimSlamArgs {
    /// A built-in world (`arena`, `obstacles`, `empty`) or a map_server YAML / course .map.
    #[arg(long, default_value = "obstacles")]
    pub world: String,
    /// Waypoints `x,y` in the world's frame, space separated (default: a loop clear of the
    /// obstacles world's obstacles, from the origin and back).
    #[arg(long, value_delimiter = ' ')]
    pub route: Vec<String>,
    /// Times round the route.
    #[arg(long, default_value_t = 2)]
    pub loops: u32,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    #[arg(long, default_value_t = 1000)]
    pub particles: usize,
    /// Stand still this long first (the odometry learns the gyro's bias).
    #[arg(long, default_value_t = 3.0)]
    pub settle_s: f64,
    #[arg(long, default_value_t = 600.0)]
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

/// The default route: a loop through the free middle of the arena and obstacles worlds.
const DEFAULT_ROUTE: [[f64; 2]; 6] = [
    [1.2, 0.0],
    [1.2, 1.0],
    [-1.2, 1.0],
    [-1.2, -1.5],
    [0.0, -1.5],
    [0.0, 0.0],
];

fn parse_route(words: &[String]) -> anyhow::Result<Vec<[f64; 2]>> {
    if words.is_empty() {
        return Ok(DEFAULT_ROUTE.to_vec());
    }
    words
        .iter()
        .filter(|w| !w.is_empty())
        .map(|w| {
            let (x, y) = w
                .split_once(',')
                .with_context(|| format!("waypoint '{w}' is not x,y"))?;
            Ok([
                x.trim()
                    .parse()
                    .with_context(|| format!("waypoint '{w}': x"))?,
                y.trim()
                    .parse()
                    .with_context(|| format!("waypoint '{w}': y"))?,
            ])
        })
        .collect()
}

pub fn run(args: &SimSlamArgs) -> anyhow::Result<()> {
    let route = parse_route(&args.route)?;
    let waypoints = route.len() * args.loops as usize;
    if waypoints == 0 || waypoints > MAX_PATH_POSES {
        bail!("{waypoints} waypoints: a path carries 1 to {MAX_PATH_POSES}");
    }
    let mut scenario = Scenario::load(&args.schedule, &args.robot, args.seed)?;
    scenario.set_param("driver_read", "world", args.world.clone())?;
    scenario.apply_settings("driver_read", &args.sim_settings)?;
    let driver = scenario.schedule.params_of("driver_read");
    let start = match driver.get("start_pose").and_then(|v| v.as_array()) {
        Some(a) if a.len() == 3 => {
            let f = |i: usize| a[i].as_float().or(a[i].as_integer().map(|v| v as f64));
            [f(0), f(1), f(2)].map(|v| v.unwrap_or(0.0))
        }
        _ => [0.0; 3],
    };
    let start_value = toml::Value::Array(start.iter().map(|&v| v.into()).collect());
    scenario.set_param("slam", "start_pose", start_value)?;
    let mut slam_params = scenario.schedule.params_of("slam");
    insert_path(
        &mut slam_params,
        &["slam".into(), "filter".into(), "particles".into()],
        (args.particles as i64).into(),
    )?;
    scenario.schedule.params.insert("slam".into(), slam_params);

    let (bus, mut lockstep) = scenario.start()?;
    let truth_sub = bus.subscriber(topics::TRUE_POSE)?;
    let poses = bus.subscriber(topics::POSE)?;
    let odometry_sub = bus.subscriber(topics::ODOMETRY)?;
    let scans_sub = bus.subscriber(topics::SCAN)?;
    let maps = bus.subscriber(topics::MAP)?;
    let mut watch = super::outputs::RunWatch::new(&bus)?;
    let paths = bus.publisher(topics::PATH)?;

    let wall = Instant::now();
    lockstep.step()?;
    lockstep.run_until((args.settle_s.max(0.0) * 1e9) as u64)?;
    paths.publish_with(|path: &mut PathMsg| {
        path.stamp_ns = 0;
        path._reserved = 0;
        path.pose_count = waypoints as u32;
        for (slot, p) in path.poses.iter_mut().zip(route.iter().cycle()) {
            *slot = [p[0] as f32, p[1] as f32, 0.0];
        }
    })?;

    let (mut truth, mut ours, mut odometry) = (
        Trajectory::default(),
        Trajectory::default(),
        Trajectory::default(),
    );
    let (mut beams, mut scans_seen) = (0usize, 0usize);
    let mut grid: Option<Grid> = None;
    let limit_ns = (args.max_sim_s * 1e9) as u64;
    let finished = loop {
        let t = lockstep.step()?;
        while let Some(p) = truth_sub.receive()? {
            truth.push(p.stamp_ns as f64 * 1e-9, [p.x_m, p.y_m, p.theta_rad]);
        }
        while let Some(p) = poses.receive()? {
            ours.push(p.stamp_ns as f64 * 1e-9, [p.x_m, p.y_m, p.theta_rad]);
        }
        while let Some(p) = odometry_sub.receive()? {
            odometry.push(p.stamp_ns as f64 * 1e-9, [p.x_m, p.y_m, p.theta_rad]);
        }
        while let Some(s) = scans_sub.receive()? {
            let sensor = mbot_actors::localization::SensorConfig::default();
            beams += s
                .beams()
                .filter(|&(r, _, _)| {
                    let r = f64::from(r);
                    r >= sensor.min_range_m && r <= sensor.max_range_m
                })
                .count();
            scans_seen += 1;
        }
        if let Some(m) = maps.latest()? {
            grid = Some(wire::from_wire(&m)?);
        }
        if watch.poll()? {
            break true;
        }
        if t >= limit_ns {
            break false;
        }
    };
    let sim_s = lockstep.clock().now_ns() as f64 * 1e-9;
    let wall_s = wall.elapsed().as_secs_f64();
    let totals = lockstep.stop();
    let slam = totals
        .iter()
        .find(|t| t.name() == "slam")
        .context("the schedule has no slam executor")?;
    let updates = slam.total_ticks;
    let mean_update_ms = slam.run_total_ns as f64 / updates.max(1) as f64 * 1e-6;

    // One clock (the simulator's) and one frame (SLAM starts at the true start pose).
    let stats = compare(&ours, &truth).context("SLAM published no pose")?;
    let odo_truth = truth.aligned_to(truth.t_s[0], [0.0; 3]);
    let odometry_stats = odo_truth.as_ref().and_then(|t| compare(&odometry, t));
    let slam_errors = errors_over_time(&ours, &truth, f64::INFINITY);
    let odometry_errors = odo_truth
        .as_ref()
        .map(|t| errors_over_time(&odometry, t, f64::INFINITY))
        .unwrap_or_default();
    let max = stats.max_axis;

    let grid = grid.context("SLAM published no map")?;
    let (truth_xy, ours_xy) = (truth.xy(), ours.xy());
    let (yaml, png) = super::outputs::save_map(
        &grid,
        &args.map_out,
        &[
            (&truth_xy, super::outputs::TRUTH_RGB),
            (&ours_xy, super::outputs::ESTIMATE_RGB),
        ],
    )?;
    let error_png = error_picture_path(&args.map_out);
    save_error_plot(
        &error_png,
        &[
            ErrorTrack {
                name: "SLAM",
                rows: &slam_errors,
                rgb: super::outputs::ESTIMATE_RGB,
            },
            ErrorTrack {
                name: "odometry",
                rows: &odometry_errors,
                rgb: super::outputs::ODOMETRY_RGB,
            },
        ],
        &[],
    )?;
    let pictures = [png.display().to_string(), error_png.display().to_string()];
    let mean_beams = beams as f64 / scans_seen.max(1) as f64;
    let realtime_factor = sim_s / wall_s.max(1e-9);

    if args.json {
        println!(
            "{}",
            json!({
                "world": args.world,
                "seed": args.seed,
                "finished": finished,
                "scans": updates,
                "particles": args.particles,
                "beams": mean_beams,
                "rmse_x": stats.rmse_x_m,
                "rmse_y": stats.rmse_y_m,
                "rmse_theta": stats.rmse_theta_rad,
                "max_err_x": max[0],
                "max_err_y": max[1],
                "max_err_theta": max[2],
                "final_err_xy": stats.final_xy_m,
                "odometry_rmse_xy": odometry_stats.map(|s| s.rmse_xy_m),
                "collisions": watch.collisions,
                "mean_update_ms": mean_update_ms,
                "p99_update_ms": slam.run_p99_ns as f64 * 1e-6,
                "realtime_factor": realtime_factor,
                "sim_time_s": sim_s,
                "map": yaml.display().to_string(),
                "picture": png.display().to_string(),
                "pictures": pictures,
            })
        );
    } else {
        println!(
            "{} world, {} waypoints, seed {}{}: {updates} scans, {} particles, {mean_beams:.0} beams a scan",
            args.world,
            waypoints,
            args.seed,
            if finished { "" } else { " (did not finish)" },
            args.particles
        );
        println!(
            "SLAM against ground truth: rmse x {:.4} m, y {:.4} m, theta {:.4} rad; max {:.3} m, {:.3} m, {:.3} rad",
            stats.rmse_x_m, stats.rmse_y_m, stats.rmse_theta_rad, max[0], max[1], max[2]
        );
        if let Some(o) = odometry_stats {
            println!("odometry alone: rmse xy {:.4} m", o.rmse_xy_m);
        }
        println!("collisions: {}", watch.collisions);
        println!(
            "update: mean {mean_update_ms:.3} ms, p99 {:.3} ms; simulated {sim_s:.1} s at {realtime_factor:.0}x real time",
            slam.run_p99_ns as f64 * 1e-6
        );
        println!(
            "map: {} (+ .pgm), picture: {} (blue truth, red SLAM)",
            yaml.display(),
            pictures[0]
        );
        println!(
            "error over time: {} (red SLAM, orange odometry alone)",
            pictures[1]
        );
    }
    Ok(())
}
