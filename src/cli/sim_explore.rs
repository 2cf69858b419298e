//! `mbot sim explore`: the whole stack (control, SLAM, exploration, planning) in lockstep on
//! the simulator, from a start inside a world it has never seen; scored against the world.

use super::outputs::{error_picture_path, save_error_plot, ErrorTrack};
use super::scenario::{insert_path, Scenario};
use anyhow::{bail, Context};
use clap::Args;
use mbot_actors::evaluation::{compare, errors_over_time, Trajectory};
use mbot_actors::mapping::{wire, Grid};
use mbot_drivers::sim::World;
use mbot_runtime::msg::{ExplorationState, Pose2D};
use mbot_runtime::{topics, Subscriber};
use serde_json::json;
use std::collections::VecDeque;
use std::path::PathBuf;
use std::time::Instant;

/// The built-in worlds exploration makes sense in (`empty` has no walls to map).
pub const EXPLORE_WORLDS: [&str; 3] = ["arena", "obstacles", "maze"];

#[derive(Debug, Args)]
pub struct SimExploreArgs {
    /// A built-in world (`--list` prints them).
    #[arg(long, conflicts_with = "world_file")]
    pub world: Option<String>,
    /// A map_server YAML (+ PGM) of a connected indoor space.
    #[arg(long)]
    pub world_file: Option<PathBuf>,
    /// Print the built-in worlds, one name a line.
    #[arg(long)]
    pub list: bool,
    /// Start pose `x,y,theta` in the world's frame (default: the origin in a built-in world,
    /// the free cell farthest from walls in a world file).
    #[arg(long)]
    pub start: Option<String>,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Give up after this much simulated time.
    #[arg(long, default_value_t = 3600.0)]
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

fn parse_start(text: &str) -> anyhow::Result<[f64; 3]> {
    let v: Vec<f64> = text
        .split(',')
        .map(|s| s.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .with_context(|| format!("--start '{text}' is not x,y,theta"))?;
    match v[..] {
        [x, y, t] if v.iter().all(|f| f.is_finite()) => Ok([x, y, t]),
        _ => bail!("--start '{text}' is not x,y,theta"),
    }
}

/// Free cells of `world` 4-connected to `start` (row-major flags), within the world's grid.
fn reachable_free(world: &World, start: [f64; 2]) -> Vec<bool> {
    let (w, h) = (world.width(), world.height());
    let mut seen = vec![false; w * h];
    let (sx, sy) = world.cell_of(start[0], start[1]);
    if sx < 0 || sy < 0 || sx as usize >= w || sy as usize >= h || world.cell_occupied(sx, sy) {
        return seen;
    }
    let mut queue = VecDeque::from([(sx as usize, sy as usize)]);
    seen[sy as usize * w + sx as usize] = true;
    while let Some((x, y)) = queue.pop_front() {
        for (dx, dy) in [(1i64, 0i64), (-1, 0), (0, 1), (0, -1)] {
            let (nx, ny) = (x as i64 + dx, y as i64 + dy);
            if nx < 0 || ny < 0 || nx as usize >= w || ny as usize >= h {
                continue;
            }
            let i = ny as usize * w + nx as usize;
            if !seen[i] && !world.cell_occupied(nx, ny) {
                seen[i] = true;
                queue.push_back((nx as usize, ny as usize));
            }
        }
    }
    seen
}

/// The centre of world cell (x, y), assuming an unrotated world grid.
fn world_center(world: &World, x: usize, y: usize) -> [f64; 2] {
    let o = world.origin();
    let r = world.resolution_m();
    [o[0] + (x as f64 + 0.5) * r, o[1] + (y as f64 + 0.5) * r]
}

/// The free cell farthest from any occupied cell (a brushfire of 8-connected steps).
fn roomiest_free_cell(world: &World) -> Option<[f64; 2]> {
    let (w, h) = (world.width(), world.height());
    let mut dist = vec![u32::MAX; w * h];
    let mut queue = VecDeque::new();
    for y in 0..h {
        for x in 0..w {
            if world.cell_occupied(x as i64, y as i64) {
                dist[y * w + x] = 0;
                queue.push_back((x, y));
            }
        }
    }
    while let Some((x, y)) = queue.pop_front() {
        let d = dist[y * w + x] + 1;
        for dy in -1i64..=1 {
            for dx in -1i64..=1 {
                let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                if nx < 0 || ny < 0 || nx as usize >= w || ny as usize >= h {
                    continue;
                }
                let i = ny as usize * w + nx as usize;
                if dist[i] > d {
                    dist[i] = d;
                    queue.push_back((nx as usize, ny as usize));
                }
            }
        }
    }
    // Cells that no wall encloses touch the grid's edge: prefer the enclosed ones by
    // treating the edge as a wall too.
    let best = (0..w * h)
        .filter(|&i| dist[i] != 0 && dist[i] != u32::MAX)
        .max_by_key(|&i| {
            let (x, y) = (i % w, i / w);
            let edge = x.min(y).min(w - 1 - x).min(h - 1 - y) as u32;
            (dist[i].min(edge), std::cmp::Reverse(i))
        })?;
    Some(world_center(world, best % w, best / w))
}

pub fn run(args: &SimExploreArgs) -> anyhow::Result<()> {
    if args.list {
        for w in EXPLORE_WORLDS {
            println!("{w}");
        }
        return Ok(());
    }
    let world_param = match (&args.world, &args.world_file) {
        (Some(w), None) => {
            if !EXPLORE_WORLDS.contains(&w.as_str()) {
                bail!(
                    "no built-in world '{w}' to explore (built in: {}); a map file goes with --world-file",
                    EXPLORE_WORLDS.join(", ")
                );
            }
            w.clone()
        }
        (None, Some(f)) => f.display().to_string(),
        _ => bail!("give --world NAME or --world-file YAML (--list prints the built-in worlds)"),
    };
    let world = World::load(&world_param).with_context(|| format!("world '{world_param}'"))?;
    if world.origin()[2] != 0.0 {
        bail!("world '{world_param}': a rotated map origin is not supported here");
    }
    let start = match (&args.start, &args.world) {
        (Some(s), _) => parse_start(s)?,
        (None, Some(_)) => [0.0; 3],
        (None, None) => {
            let [x, y] = roomiest_free_cell(&world)
                .with_context(|| format!("world '{world_param}' has no free cell"))?;
            [x, y, 0.0]
        }
    };
    if world.disc_overlaps(start[0], start[1], 0.15) {
        bail!(
            "the start ({:.2}, {:.2}) is not free: it is within 0.15 m of a wall",
            start[0],
            start[1]
        );
    }

    let mut scenario = Scenario::load(&args.schedule, &args.robot, args.seed)?;
    let mut driver = scenario.schedule.params_of("driver_read");
    driver.insert("world".into(), world_param.clone().into());
    driver.insert(
        "start_pose".into(),
        toml::Value::Array(start.iter().map(|&v| v.into()).collect()),
    );
    scenario
        .schedule
        .params
        .insert("driver_read".into(), driver);
    scenario.apply_settings("driver_read", &args.sim_settings)?;
    // SLAM starts at the true start (the map's frame is the world's), its map centred there.
    let mut slam = scenario.schedule.params_of("slam");
    slam.insert(
        "start_pose".into(),
        toml::Value::Array(start.iter().map(|&v| v.into()).collect()),
    );
    let mapper_path = |k: &str| vec!["slam".to_string(), "mapper".into(), k.into()];
    let mapper = slam
        .get("slam")
        .and_then(|s| s.get("mapper"))
        .and_then(|m| m.as_table())
        .cloned()
        .unwrap_or_default();
    let cells = |k: &str| mapper.get(k).and_then(|v| v.as_integer()).unwrap_or(200) as f64;
    let resolution = mapper
        .get("resolution_m")
        .and_then(|v| v.as_float())
        .unwrap_or(0.05);
    let (half_w, half_h) = (
        cells("width_cells") * resolution / 2.0,
        cells("height_cells") * resolution / 2.0,
    );
    // Cell-aligned with the world's grid, so the two compare cell for cell.
    let snap = |v: f64, o: f64| o + ((v - o) / resolution).round() * resolution;
    let origin = [
        snap(start[0] - half_w, world.origin()[0]),
        snap(start[1] - half_h, world.origin()[1]),
    ];
    insert_path(
        &mut slam,
        &mapper_path("origin_m"),
        toml::Value::Array(origin.iter().map(|&v| v.into()).collect()),
    )?;
    scenario.schedule.params.insert("slam".into(), slam);

    let (bus, mut lockstep) = scenario.start()?;
    let truth_sub = bus.subscriber(topics::TRUE_POSE)?;
    let poses = bus.subscriber(topics::POSE)?;
    let odometry_sub = bus.subscriber(topics::ODOMETRY)?;
    let maps = bus.subscriber(topics::MAP)?;
    let status = bus.subscriber(topics::EXPLORATION)?;
    let mut watch = super::outputs::RunWatch::new(&bus)?;
    let wall = Instant::now();
    let limit_ns = (args.max_sim_s * 1e9) as u64;
    let mut grid = None::<Grid>;
    let mut tracks = Tracks::default();
    let mut state = ExplorationState::Initializing;
    let (mut targets, mut frontiers) = (0u32, 0u32);
    loop {
        let t = lockstep.step()?;
        tracks.receive(&truth_sub, &poses, &odometry_sub)?;
        if let Some(m) = maps.latest()? {
            grid = Some(wire::from_wire(&m)?);
        }
        watch.poll()?;
        if let Some(s) = status.latest()? {
            state = s.state().unwrap_or(state);
            (targets, frontiers) = (s.targets, s.frontiers);
        }
        if state.is_final() || t >= limit_ns {
            break;
        }
    }
    // Let the robot settle, and the last map arrive.
    let settle_ns = lockstep.clock().now_ns() + 2_000_000_000;
    while lockstep.clock().now_ns() < settle_ns {
        lockstep.step()?;
        watch.poll()?;
        tracks.receive(&truth_sub, &poses, &odometry_sub)?;
        if let Some(m) = maps.latest()? {
            grid = Some(wire::from_wire(&m)?);
        }
    }
    let sim_s = lockstep.clock().now_ns() as f64 * 1e-9;
    let wall_s = wall.elapsed().as_secs_f64();
    lockstep.stop();

    let collisions = watch.collisions;
    let grid = grid.context("SLAM published no map")?;
    let truth = &tracks.truth;
    let end = *truth
        .poses
        .last()
        .context("the simulator published no ground truth")?;
    let return_home_error_m = (end[0] - start[0]).hypot(end[1] - start[1]);
    let path_length_m: f64 = truth
        .poses
        .windows(2)
        .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
        .sum();
    let (coverage, map_agreement) = score_map(&world, &grid, [start[0], start[1]]);

    let driven = truth.xy();
    let (yaml, png) = super::outputs::save_map(
        &grid,
        &args.map_out,
        &[(&driven, super::outputs::TRUTH_RGB)],
    )?;
    // SLAM starts at the true start, in the world's frame and on the simulator's clock;
    // odometry starts at zero, so the truth is moved there to score it.
    let slam_stats = compare(&tracks.slam, truth).context("SLAM published no pose")?;
    let slam_errors = errors_over_time(&tracks.slam, truth, f64::INFINITY);
    let odometry_errors = truth
        .aligned_to(truth.t_s[0], [0.0; 3])
        .map(|t| errors_over_time(&tracks.odometry, &t, f64::INFINITY))
        .unwrap_or_default();
    let error_png = error_picture_path(&args.map_out);
    save_error_plot(
        &error_png,
        &[
            ErrorTrack {
                name: "odometry",
                rows: &odometry_errors,
                rgb: super::outputs::ODOMETRY_RGB,
            },
            ErrorTrack {
                name: "SLAM",
                rows: &slam_errors,
                rgb: super::outputs::ESTIMATE_RGB,
            },
        ],
        &[],
    )?;
    let pictures = [png.display().to_string(), error_png.display().to_string()];

    let name = args.world.clone().unwrap_or_else(|| world_param.clone());
    if args.json {
        println!(
            "{}",
            json!({
                "world": name,
                "seed": args.seed,
                "coverage": coverage,
                "map_agreement": map_agreement,
                "path_length_m": path_length_m,
                "sim_time_s": sim_s,
                "wall_time_s": wall_s,
                "return_home_error_m": return_home_error_m,
                "collisions": collisions,
                "state": state.as_str(),
                "targets": targets,
                "frontiers_left": frontiers,
                "map": yaml.display().to_string(),
                "slam_rmse_xy": slam_stats.rmse_xy_m,
                "slam_max_xy": slam_stats.max_xy_m,
                "picture": png.display().to_string(),
                "pictures": pictures,
            })
        );
    } else {
        println!("{name}: {} after {targets} targets", state.as_str());
        println!(
            "coverage of the reachable free area: {:.1}%",
            coverage * 100.0
        );
        println!(
            "map agreement with the world:       {:.1}%",
            map_agreement * 100.0
        );
        println!("path driven: {path_length_m:.1} m; back home within {return_home_error_m:.3} m; collisions: {collisions}");
        println!(
            "simulated {sim_s:.0} s in {wall_s:.1} s ({:.0}x real time)",
            sim_s / wall_s.max(1e-9)
        );
        println!(
            "SLAM against ground truth: rmse xy {:.3} m, max {:.3} m",
            slam_stats.rmse_xy_m, slam_stats.max_xy_m
        );
        println!(
            "map: {} (+ .pgm), picture: {} (blue: the driven path)",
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

/// The run's poses on the simulator's clock: the truth, SLAM's estimate, odometry.
#[derive(Default)]
struct Tracks {
    truth: Trajectory,
    slam: Trajectory,
    odometry: Trajectory,
}

impl Tracks {
    fn receive(
        &mut self,
        truth: &Subscriber<Pose2D>,
        slam: &Subscriber<Pose2D>,
        odometry: &Subscriber<Pose2D>,
    ) -> anyhow::Result<()> {
        for (sub, track) in [
            (truth, &mut self.truth),
            (slam, &mut self.slam),
            (odometry, &mut self.odometry),
        ] {
            while let Some(p) = sub.receive()? {
                track.push(p.stamp_ns as f64 * 1e-9, [p.x_m, p.y_m, p.theta_rad]);
            }
        }
        Ok(())
    }
}

/// Coverage: the fraction of the world's free cells reachable from `start` that the map
/// knows (free or occupied). Agreement: of the map's known cells inside the world, the
/// fraction whose occupancy matches the world's.
fn score_map(world: &World, grid: &Grid, start: [f64; 2]) -> (f64, f64) {
    let reachable = reachable_free(world, start);
    let (w, h) = (world.width(), world.height());
    let (mut free, mut known) = (0usize, 0usize);
    for y in 0..h {
        for x in 0..w {
            if !reachable[y * w + x] {
                continue;
            }
            free += 1;
            let [cx, cy] = world_center(world, x, y);
            let (gx, gy) = grid.cell_of(cx, cy);
            known += usize::from(grid.get(gx, gy).is_some_and(|v| v != 0));
        }
    }
    let (mut compared, mut agree) = (0usize, 0usize);
    for gy in 0..grid.height() as i64 {
        for gx in 0..grid.width() as i64 {
            let v = grid.get(gx, gy).unwrap_or(0);
            if v == 0 {
                continue;
            }
            let [cx, cy] = grid.center_of(gx, gy);
            let (wx, wy) = world.cell_of(cx, cy);
            if wx < 0 || wy < 0 || wx as usize >= w || wy as usize >= h {
                continue;
            }
            compared += 1;
            agree += usize::from((v > 0) == world.cell_occupied(wx, wy));
        }
    }
    let ratio = |a: usize, b: usize| if b == 0 { 0.0 } else { a as f64 / b as f64 };
    (ratio(known, free), ratio(agree, compared))
}
