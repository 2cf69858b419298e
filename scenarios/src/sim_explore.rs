//! The whole stack (control, SLAM, exploration, planning) in lockstep on the simulator, from
//! a start inside a world it has never seen; scored against the world.

use crate::error::{invalid, Context, Result};
use crate::evaluation::{compare, errors_over_time};
use crate::harness::{insert_path, pose_value, PoseTracks, RunWatch, Scenario};
use crate::pictures::{self, ErrorTrack};
use crate::scoring::{coverage, reachable_free, roomiest_free_cell, score_map};
use mbot_actors::mapping::MapInbox;
use mbot_drivers::sim::World;
use mbot_maps::Grid;
use mbot_runtime::executor::lockstep::Lockstep;
use mbot_runtime::msg::{ExplorationState, ExplorationStatus, MapTile};
use mbot_runtime::{topics, Subscriber};
use serde::Serialize;
use std::path::PathBuf;
use std::time::Instant;

/// The built-in worlds exploration makes sense in (`empty` has no walls to map).
pub const EXPLORE_WORLDS: [&str; 4] = ["arena", "obstacles", "maze", "warehouse"];

#[derive(Debug, Clone)]
pub struct Params {
    /// A built-in world; or, with `world_file`, none.
    pub world: Option<String>,
    /// A map_server YAML (+ PGM) of a connected indoor space.
    pub world_file: Option<PathBuf>,
    /// Start pose in the world's frame (default: the origin in a built-in world, the free
    /// cell farthest from walls in a world file).
    pub start: Option<[f64; 3]>,
    pub seed: u64,
    /// Give up after this much simulated time.
    pub max_sim_s: f64,
    pub schedule: PathBuf,
    pub robot: PathBuf,
    /// Simulator settings, `key=value` as in `[params.driver_read]`.
    pub sim_settings: Vec<String>,
    /// The final map (PREFIX.png with the driven path, PREFIX.yaml + .pgm) and SLAM's error
    /// over time (PREFIX-error.png).
    pub map_out: PathBuf,
}

/// What `mbot sim explore --json` prints (keys in the order printed).
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub collisions: u64,
    pub coverage: f64,
    /// Frontiers in the final map (each also under its reason below).
    pub frontiers_left: u32,
    /// Why each frontier left (and each border too small to be one) is not explored.
    pub frontiers_left_by_reason: FrontiersLeft,
    /// Frontiers the robot could still drive to: none when the state is COMPLETED.
    pub frontiers_left_reachable: u32,
    pub map: String,
    pub map_agreement: f64,
    /// `path_length_m` over `sim_time_s`.
    pub mean_speed_mps: f64,
    pub path_length_m: f64,
    pub picture: String,
    pub pictures: Vec<String>,
    pub return_home_error_m: f64,
    pub seed: u64,
    pub sim_time_s: f64,
    pub slam_max_xy: f64,
    pub slam_rmse_xy: f64,
    /// Simulated time the robot stood (or turned on the spot): slower than
    /// [`STANDING_MPS`] over a sample of the ground truth.
    pub standing_s: f64,
    pub state: String,
    pub targets: u32,
    /// Simulated time at which the coverage first reached 0.95 (checked every
    /// [`COVERAGE_EVERY_S`]); None if it never did.
    pub time_to_95_s: Option<f64>,
    /// The yardstick for `path_length_m`: a tour from home through every square metre of
    /// the final map's reachable free area and back ([`crate::tour`]).
    pub tour_length_m: Option<f64>,
    pub wall_time_s: f64,
    pub world: String,
}

/// The frontiers left at the end, by reason (the explorer's `ExplorationStatus`).
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct FrontiersLeft {
    pub inside_clearance: u32,
    pub seen_from_there: u32,
    pub timed_out: u32,
    pub too_small: u32,
    pub unreachable: u32,
}

/// Slower than this the robot counts as standing.
pub const STANDING_MPS: f64 = 0.02;

/// How often the coverage is scored during a run, simulated seconds.
pub const COVERAGE_EVERY_S: f64 = 1.0;

/// A start pose written `x,y,theta`.
pub fn parse_start(text: &str) -> Result<[f64; 3]> {
    let v: Vec<f64> = match text.split(',').map(|s| s.trim().parse::<f64>()).collect() {
        Ok(v) => v,
        Err(_) => invalid!("--start '{text}' is not x,y,theta"),
    };
    match v[..] {
        [x, y, t] if v.iter().all(|f| f.is_finite()) => Ok([x, y, t]),
        _ => invalid!("--start '{text}' is not x,y,theta"),
    }
}

/// The world's `driver_read` parameter: a built-in name or the file's path.
fn world_param(params: &Params) -> Result<String> {
    match (&params.world, &params.world_file) {
        (Some(w), None) => {
            if !EXPLORE_WORLDS.contains(&w.as_str()) {
                invalid!(
                    "no built-in world '{w}' to explore (built in: {}); a map file goes with --world-file",
                    EXPLORE_WORLDS.join(", ")
                );
            }
            Ok(w.clone())
        }
        (None, Some(f)) => Ok(f.display().to_string()),
        _ => invalid!("give --world NAME or --world-file YAML (--list prints the built-in worlds)"),
    }
}

fn start_in(params: &Params, world: &World, world_param: &str) -> Result<[f64; 3]> {
    let start = match (&params.start, &params.world) {
        (Some(s), _) => *s,
        (None, Some(_)) => [0.0; 3],
        (None, None) => {
            let [x, y] = roomiest_free_cell(world)
                .with_context(|| format!("world '{world_param}' has no free cell"))?;
            [x, y, 0.0]
        }
    };
    if world.disc_overlaps(start[0], start[1], 0.15) {
        invalid!(
            "the start ({:.2}, {:.2}) is not free: it is within 0.15 m of a wall",
            start[0],
            start[1]
        );
    }
    Ok(start)
}

/// The schedule with the world and start set, SLAM starting at the true start (the map's
/// frame is the world's) with its map centred there.
fn scenario(
    params: &Params,
    world: &World,
    world_param: &str,
    start: [f64; 3],
) -> Result<Scenario> {
    let mut scenario = Scenario::load(&params.schedule, &params.robot, params.seed)?;
    let mut driver = scenario.schedule.params_of("driver_read");
    driver.insert("world".into(), world_param.into());
    driver.insert("start_pose".into(), pose_value(&start));
    scenario
        .schedule
        .params
        .insert("driver_read".into(), driver);
    scenario.apply_settings("driver_read", &params.sim_settings)?;
    let mut slam = scenario.schedule.params_of("slam");
    slam.insert("start_pose".into(), pose_value(&start));
    let origin = map_origin(&slam, world, start);
    let mapper_path = ["slam".to_string(), "mapper".into(), "origin_m".into()];
    insert_path(&mut slam, &mapper_path, pose_value(&origin))?;
    scenario.schedule.params.insert("slam".into(), slam);
    Ok(scenario)
}

/// The corner of SLAM's map that centres it on `start`, cell-aligned with the world's grid
/// so the two compare cell for cell.
fn map_origin(slam: &toml::Table, world: &World, start: [f64; 3]) -> [f64; 2] {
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
    let snap = |v: f64, o: f64| o + ((v - o) / resolution).round() * resolution;
    [
        snap(start[0] - half_w, world.origin()[0]),
        snap(start[1] - half_h, world.origin()[1]),
    ]
}

/// What the exploration gathered.
struct Explored {
    tracks: PoseTracks,
    grid: Option<Grid>,
    state: ExplorationState,
    targets: u32,
    frontiers: u32,
    reachable: u32,
    left: FrontiersLeft,
    time_to_95_s: Option<f64>,
    collisions: u64,
    sim_s: f64,
    wall_s: f64,
}

/// One step: the poses, the map's tiles, collisions.
fn step(
    lockstep: &mut Lockstep,
    tracks: &mut PoseTracks,
    maps: &Subscriber<MapTile>,
    inbox: &mut MapInbox,
    watch: &mut RunWatch,
) -> Result<u64> {
    let t = lockstep.step()?;
    tracks.receive()?;
    inbox.drain(maps)?;
    watch.poll()?;
    Ok(t)
}

fn explore(
    scenario: &Scenario,
    params: &Params,
    world: &World,
    start: [f64; 3],
) -> Result<Explored> {
    let (bus, mut lockstep) = scenario.start()?;
    let mut tracks = PoseTracks::new(&bus)?;
    let maps = bus.subscriber(topics::MAP)?;
    let status = bus.subscriber(topics::EXPLORATION)?;
    let mut watch = RunWatch::new(&bus)?;
    let wall = Instant::now();
    let limit_ns = mbot_runtime::duration::positive_ns_from_s("max_sim_s", params.max_sim_s)?;
    let mut inbox = MapInbox::new();
    let mut state = ExplorationState::Initializing;
    let mut last = ExplorationStatus::default();
    let every_ns = mbot_runtime::duration::saturating_ns_from_s(COVERAGE_EVERY_S);
    let reachable = reachable_free(world, [start[0], start[1]]);
    let (mut next_score_ns, mut time_to_95_s) = (every_ns, None);
    loop {
        let t = step(&mut lockstep, &mut tracks, &maps, &mut inbox, &mut watch)?;
        if let Some(s) = status.latest()? {
            state = s.state().unwrap_or(state);
            last = *s;
        }
        if t >= next_score_ns && time_to_95_s.is_none() {
            next_score_ns += every_ns;
            if let Some(map) = inbox.map() {
                if coverage(world, &reachable, map) >= 0.95 {
                    time_to_95_s = Some(t as f64 * 1e-9);
                }
            }
        }
        if state.is_final() || t >= limit_ns {
            break;
        }
    }
    // Let the robot settle, and the last map arrive.
    let settle_ns = lockstep.clock().now_ns() + 2_000_000_000;
    while lockstep.clock().now_ns() < settle_ns {
        step(&mut lockstep, &mut tracks, &maps, &mut inbox, &mut watch)?;
    }
    let sim_s = lockstep.clock().now_ns() as f64 * 1e-9;
    let wall_s = wall.elapsed().as_secs_f64();
    lockstep.stop();
    Ok(Explored {
        tracks,
        grid: inbox.map().cloned(),
        state,
        targets: last.targets,
        frontiers: last.frontiers,
        reachable: last.reachable_frontiers,
        left: FrontiersLeft {
            inside_clearance: last.inside_clearance_frontiers,
            seen_from_there: last.seen_from_there_frontiers,
            timed_out: last.timed_out_frontiers,
            too_small: last.too_small_frontiers,
            unreachable: last.unreachable_frontiers,
        },
        time_to_95_s,
        collisions: watch.collisions,
        sim_s,
        wall_s,
    })
}

pub fn run(params: &Params) -> Result<Report> {
    let world_param = world_param(params)?;
    let world = World::load(&world_param).with_context(|| format!("world '{world_param}'"))?;
    if world.origin()[2] != 0.0 {
        invalid!("world '{world_param}': a rotated map origin is not supported here");
    }
    let start = start_in(params, &world, &world_param)?;
    let scenario = scenario(params, &world, &world_param, start)?;
    let run = explore(&scenario, params, &world, start)?;
    let name = params.world.clone().unwrap_or(world_param);
    // The tour keeps the planner's distance from walls.
    let robot_radius_m = scenario
        .schedule
        .params_of("astar_planner")
        .get("robot_radius_m")
        .and_then(toml::Value::as_float)
        .unwrap_or(mbot_actors::planning::PlannerConfig::default().robot_radius_m);
    report(params, &world, start, name, run, robot_radius_m)
}

fn report(
    params: &Params,
    world: &World,
    start: [f64; 3],
    name: String,
    run: Explored,
    robot_radius_m: f64,
) -> Result<Report> {
    let grid = run.grid.context("SLAM published no map")?;
    let (truth, slam, odometry) = (
        &run.tracks.truth,
        &run.tracks.estimate,
        &run.tracks.odometry,
    );
    let end = *truth
        .poses
        .last()
        .context("the simulator published no ground truth")?;
    let path_length_m: f64 = truth
        .poses
        .windows(2)
        .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
        .sum();
    let standing_s: f64 = truth
        .t_s
        .windows(2)
        .zip(truth.poses.windows(2))
        .map(|(t, p)| (t[1] - t[0], (p[1][0] - p[0][0]).hypot(p[1][1] - p[0][1])))
        .filter(|&(dt, d)| dt > 0.0 && d < STANDING_MPS * dt)
        .map(|(dt, _)| dt)
        .sum();
    let score = score_map(world, &grid, [start[0], start[1]]);
    let driven = truth.xy();
    let (yaml, png) =
        pictures::save_map(&grid, &params.map_out, &[(&driven, pictures::TRUTH_RGB)])?;
    // SLAM starts at the true start, in the world's frame and on the simulator's clock;
    // odometry starts at zero, so the truth is moved there to score it.
    let slam_stats = compare(slam, truth).context("SLAM published no pose")?;
    let slam_errors = errors_over_time(slam, truth, f64::INFINITY);
    let odometry_errors = truth
        .aligned_to(truth.t_s[0], [0.0; 3])
        .map(|t| errors_over_time(odometry, &t, f64::INFINITY))
        .unwrap_or_default();
    let error_png = pictures::error_picture_path(&params.map_out);
    pictures::save_error_plot(
        &error_png,
        &[
            ErrorTrack::new("odometry", &odometry_errors, pictures::ODOMETRY_RGB),
            ErrorTrack::new("SLAM", &slam_errors, pictures::ESTIMATE_RGB),
        ],
        &[],
    )?;
    Ok(Report {
        collisions: run.collisions,
        coverage: score.coverage,
        frontiers_left: run.frontiers,
        frontiers_left_by_reason: run.left,
        frontiers_left_reachable: run.reachable,
        map: yaml.display().to_string(),
        map_agreement: score.agreement,
        mean_speed_mps: path_length_m / run.sim_s.max(1e-9),
        path_length_m,
        picture: png.display().to_string(),
        pictures: vec![png.display().to_string(), error_png.display().to_string()],
        return_home_error_m: (end[0] - start[0]).hypot(end[1] - start[1]),
        seed: params.seed,
        sim_time_s: run.sim_s,
        slam_max_xy: slam_stats.max_xy_m,
        slam_rmse_xy: slam_stats.rmse_xy_m,
        standing_s,
        state: run.state.as_str().to_string(),
        targets: run.targets,
        time_to_95_s: run.time_to_95_s,
        tour_length_m: crate::tour::tour_length_m(&grid, [start[0], start[1]], robot_radius_m),
        wall_time_s: run.wall_s,
        world: name,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn starts_parse_as_three_finite_numbers() {
        assert_eq!(parse_start("1, -2,0.5").unwrap(), [1.0, -2.0, 0.5]);
        assert!(parse_start("1,2").is_err());
        assert!(parse_start("1,2,inf").is_err());
        assert!(parse_start("a,b,c").is_err());
    }

    #[test]
    fn the_map_is_centred_on_the_start_and_aligned_with_the_world() {
        let world = World::new(4, 4, 0.05, [0.01, 0.0, 0.0], vec![false; 16]);
        let slam: toml::Table = toml::from_str(
            "[slam.mapper]\nwidth_cells = 10\nheight_cells = 20\nresolution_m = 0.1\n",
        )
        .unwrap();
        let o = map_origin(&slam, &world, [1.0, 1.0, 0.0]);
        assert!(
            (o[0] - 0.51).abs() < 1e-9 && (o[1] - 0.0).abs() < 1e-9,
            "{o:?}"
        );
    }
}
