//! A route driven on SLAM's pose through a world, in lockstep with the real schedule, SLAM
//! scored against the simulator's ground truth.

use crate::error::{invalid, Context, Result};
use crate::evaluation::{compare, errors_over_time, AxisErrors};
use crate::harness::{self, insert_path, PoseTracks, RunEnd, RunWatch, Scenario};
use crate::pictures::{self, ErrorTrack, MapFiles};
use mbot_actors::localization::SensorConfig;
use mbot_actors::mapping::MapInbox;
use mbot_maps::Grid;
use mbot_runtime::msg::{LidarScan, MAX_PATH_POSES};
use mbot_runtime::topics;
use serde::Serialize;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Debug, Clone)]
pub struct Params {
    /// A built-in world (`arena`, `obstacles`, `maze`, `warehouse`, `empty`) or a map_server YAML / course .map.
    pub world: String,
    /// Waypoints in the world's frame (see [`parse_route`]).
    pub route: Vec<[f64; 2]>,
    /// Times round the route.
    pub loops: u32,
    pub seed: u64,
    pub particles: usize,
    /// Stand still this long first (the odometry learns the gyro's bias).
    pub settle_s: f64,
    pub max_sim_s: f64,
    pub schedule: PathBuf,
    pub robot: PathBuf,
    /// Simulator settings, `key=value` as in `[params.driver_read]`.
    pub sim_settings: Vec<String>,
    /// The map as PREFIX.yaml + PREFIX.pgm, a picture PREFIX.png, the error PREFIX-error.png.
    pub map_out: PathBuf,
}

impl Params {
    /// Waypoints in the path sent: the route, `loops` times.
    pub fn waypoints(&self) -> usize {
        self.route.len() * self.loops as usize
    }
}

/// What `mbot sim slam --json` prints (keys in the order printed).
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub beams: f64,
    pub collisions: u64,
    pub final_err_xy: f64,
    pub finished: bool,
    #[serde(flatten)]
    pub files: MapFiles,
    #[serde(flatten)]
    pub errors: AxisErrors,
    pub mean_update_ms: f64,
    pub odometry_rmse_xy: Option<f64>,
    pub p99_update_ms: f64,
    pub particles: usize,
    pub realtime_factor: f64,
    pub scans: u64,
    pub seed: u64,
    pub sim_time_s: f64,
    pub world: String,
}

/// The default route: a loop through the free middle of the arena and obstacles worlds.
pub const DEFAULT_ROUTE: [[f64; 2]; 6] = [
    [1.2, 0.0],
    [1.2, 1.0],
    [-1.2, 1.0],
    [-1.2, -1.5],
    [0.0, -1.5],
    [0.0, 0.0],
];

/// Waypoints written `x,y` (empty words skipped); none at all is the [`DEFAULT_ROUTE`].
pub fn parse_route(words: &[String]) -> Result<Vec<[f64; 2]>> {
    if words.is_empty() {
        return Ok(DEFAULT_ROUTE.to_vec());
    }
    let number = |w: &str, v: &str, axis: &str| -> Result<f64> {
        match v.trim().parse() {
            Ok(v) => Ok(v),
            Err(_) => invalid!("waypoint '{w}': {axis}"),
        }
    };
    words
        .iter()
        .filter(|w| !w.is_empty())
        .map(|w| {
            let Some((x, y)) = w.split_once(',') else {
                invalid!("waypoint '{w}' is not x,y");
            };
            Ok([number(w, x, "x")?, number(w, y, "y")?])
        })
        .collect()
}

/// The simulator's start pose as the schedule (and the settings) give it; the origin if none.
fn start_pose(driver: &toml::Table) -> [f64; 3] {
    match driver.get("start_pose").and_then(|v| v.as_array()) {
        Some(a) if a.len() == 3 => {
            let f = |i: usize| a[i].as_float().or(a[i].as_integer().map(|v| v as f64));
            [f(0), f(1), f(2)].map(|v| v.unwrap_or(0.0))
        }
        _ => [0.0; 3],
    }
}

fn scenario(params: &Params) -> Result<Scenario> {
    let mut scenario = Scenario::load(&params.schedule, &params.robot, params.seed)?;
    scenario.set_param("driver_read", "world", params.world.clone())?;
    scenario.apply_settings("driver_read", &params.sim_settings)?;
    let start = start_pose(&scenario.schedule.params_of("driver_read"));
    scenario.set_param("slam", "start_pose", harness::pose_value(&start))?;
    let mut slam_params = scenario.schedule.params_of("slam");
    insert_path(
        &mut slam_params,
        &["slam".into(), "filter".into(), "particles".into()],
        (params.particles as i64).into(),
    )?;
    scenario.schedule.params.insert("slam".into(), slam_params);
    Ok(scenario)
}

/// Beams of `scan` the filter scores with its default selection.
fn scored_beams(scan: &LidarScan, sensor: &SensorConfig) -> usize {
    scan.beams()
        .filter(|&(r, _, _)| {
            let r = f64::from(r);
            r >= sensor.min_range_m && r <= sensor.max_range_m
        })
        .count()
}

/// What the drive gathered.
struct Driven {
    tracks: PoseTracks,
    grid: Option<Grid>,
    beams: usize,
    scans_seen: usize,
    end: RunEnd,
}

fn drive(scenario: &Scenario, params: &Params, waypoints: usize) -> Result<Driven> {
    let (bus, mut lockstep) = scenario.start()?;
    let mut tracks = PoseTracks::new(&bus)?;
    let scans_sub = bus.subscriber(topics::SCAN)?;
    let maps = bus.subscriber(topics::MAP)?;
    let mut inbox = MapInbox::new();
    let watch = RunWatch::new(&bus)?;
    let paths = bus.publisher(topics::PATH)?;

    let wall = Instant::now();
    harness::settle(&mut lockstep, params.settle_s)?;
    harness::send_path(&paths, waypoints, params.route.iter().copied().cycle())?;
    let (mut beams, mut scans_seen) = (0usize, 0usize);
    let sensor = SensorConfig::default();
    let end = harness::run_until_rest(lockstep, watch, params.max_sim_s, wall, || {
        tracks.receive()?;
        while let Some(s) = scans_sub.receive()? {
            beams += scored_beams(&s, &sensor);
            scans_seen += 1;
        }
        inbox.drain(&maps)?;
        Ok(())
    })?;
    Ok(Driven {
        tracks,
        grid: inbox.map().cloned(),
        beams,
        scans_seen,
        end,
    })
}

pub fn run(params: &Params) -> Result<Report> {
    let waypoints = params.waypoints();
    if waypoints == 0 || waypoints > MAX_PATH_POSES {
        invalid!("{waypoints} waypoints: a path carries 1 to {MAX_PATH_POSES}");
    }
    let scenario = scenario(params)?;
    let run = drive(&scenario, params, waypoints)?;
    report(params, run)
}

fn report(params: &Params, run: Driven) -> Result<Report> {
    let slam = run
        .end
        .totals
        .iter()
        .find(|t| t.name() == "slam")
        .context("the schedule has no slam executor")?;
    let updates = slam.total_ticks;
    let (ours, truth, odometry) = (
        &run.tracks.estimate,
        &run.tracks.truth,
        &run.tracks.odometry,
    );
    // One clock (the simulator's) and one frame (SLAM starts at the true start pose).
    let stats = compare(ours, truth).context("SLAM published no pose")?;
    let odo_truth = truth.aligned_to(truth.t_s[0], [0.0; 3]);
    let odometry_stats = odo_truth.as_ref().and_then(|t| compare(odometry, t));
    let slam_errors = errors_over_time(ours, truth, f64::INFINITY);
    let odometry_errors = odo_truth
        .as_ref()
        .map(|t| errors_over_time(odometry, t, f64::INFINITY))
        .unwrap_or_default();
    let grid = run.grid.context("SLAM published no map")?;
    let (truth_xy, ours_xy) = (truth.xy(), ours.xy());
    let (yaml, png) = pictures::save_map(
        &grid,
        &params.map_out,
        &[
            (&truth_xy, pictures::TRUTH_RGB),
            (&ours_xy, pictures::ESTIMATE_RGB),
        ],
    )?;
    let error_png = pictures::error_picture_path(&params.map_out);
    pictures::save_error_plot(
        &error_png,
        &[
            ErrorTrack::new("SLAM", &slam_errors, pictures::ESTIMATE_RGB),
            ErrorTrack::new("odometry", &odometry_errors, pictures::ODOMETRY_RGB),
        ],
        &[],
    )?;
    Ok(Report {
        beams: run.beams as f64 / run.scans_seen.max(1) as f64,
        collisions: run.end.collisions,
        final_err_xy: stats.final_xy_m,
        finished: run.end.finished,
        files: MapFiles::new(&yaml, &png, &[&error_png]),
        errors: AxisErrors::from(&stats),
        mean_update_ms: slam.run_total_ns as f64 / updates.max(1) as f64 * 1e-6,
        odometry_rmse_xy: odometry_stats.map(|s| s.rmse_xy_m),
        p99_update_ms: slam.run_p99_ns as f64 * 1e-6,
        particles: params.particles,
        realtime_factor: run.end.sim_s / run.end.wall_s.max(1e-9),
        scans: updates,
        seed: params.seed,
        sim_time_s: run.end.sim_s,
        world: params.world.clone(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn routes_parse_as_x_comma_y_and_default_when_absent() {
        assert_eq!(parse_route(&[]).unwrap(), DEFAULT_ROUTE.to_vec());
        let words = ["1,2".to_string(), String::new(), " -0.5 , 3".into()];
        assert_eq!(parse_route(&words).unwrap(), vec![[1.0, 2.0], [-0.5, 3.0]]);
        assert!(parse_route(&["1;2".into()]).is_err());
        assert!(parse_route(&["1,y".into()]).is_err());
    }

    #[test]
    fn the_start_pose_reads_integers_and_floats() {
        let t: toml::Table = toml::from_str("start_pose = [1, 2.5, 0]").unwrap();
        assert_eq!(start_pose(&t), [1.0, 2.5, 0.0]);
        assert_eq!(start_pose(&toml::Table::new()), [0.0; 3]);
    }
}
