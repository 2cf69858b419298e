//! A CARMEN log (the public laser benchmarks) through the real SLAM actor in lockstep, with
//! no ground truth: the map and the laser's trajectory written always, and scored by the
//! benchmark's relations when they are given.
//!
//! The map SLAM works on is sized from the log's odometry (its extent and a margin) before
//! the run; it is never published on the wire (which carries at most
//! [`mbot_runtime::msg::MAX_GRID_CELLS`]). The map written is drawn afterwards from every
//! scan at SLAM's pose for it, with the same mapper settings.

use crate::error::{invalid, Context, Result};
use crate::evaluation::Trajectory;
use crate::harness::parse_setting;
use crate::pictures::{self, MapFiles};
use crate::relations::{self, RelationErrors};
use crate::slam_graph::ClosureSummary;
use crate::slam_log::{log_schedule, replay_schedule, Params};
use mbot_actors::mapping::{Mapper, MapperConfig, TimedPose};
use mbot_actors::slam::SlamConfig;
use mbot_drivers::carmen::{fill_scan, CarmenLog};
use mbot_drivers::lcm_log::resolve_log_path;
use mbot_runtime::msg::LidarScan;
use mbot_runtime::Schedule;
use serde::Serialize;
use std::path::Path;

/// Room around the odometry's extent for what the laser sees past it and for drift.
pub const MARGIN_M: f64 = 20.0;

/// What `mbot slam --log FILE.clf --json` prints (keys in the order printed).
#[derive(Debug, Clone, Serialize)]
pub struct CarmenReport {
    /// What the loop-closing back end did (absent when `nodes.enabled` is off).
    pub closure: Option<ClosureSummary>,
    pub format: &'static str,
    pub log: String,
    #[serde(flatten)]
    pub files: MapFiles,
    pub mean_update_ms: f64,
    pub odometry_relations: Option<RelationErrors>,
    pub p99_update_ms: f64,
    pub particles: usize,
    /// The relations of the poses as published, each what SLAM knew at its scan (before
    /// later loop closures moved it): what a planner on the robot worked with.
    pub published_relations: Option<RelationErrors>,
    /// This process's peak resident memory (VmHWM) at the end: one log a process.
    pub peak_rss_mb: Option<f64>,
    pub realtime_factor: f64,
    pub relations: Option<RelationErrors>,
    pub scans: u64,
    pub scans_in_log: usize,
    pub scans_out_of_order: usize,
    /// Why there is no score (no relations given, or none matched).
    pub score_missing: Option<String>,
    pub trajectory: String,
}

/// The SLAM settings a CARMEN log starts from, before the user's `--set`: a laser that sees
/// across a building (the course's 12 m is one arena), the map's extent from the odometry,
/// the refinement on and a looser action model.
fn defaults(log: &CarmenLog, resolution_m: f64) -> Vec<String> {
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for s in &log.scans {
        for k in 0..2 {
            lo[k] = lo[k].min(s.laser_pose[k]);
            hi[k] = hi[k].max(s.laser_pose[k]);
        }
    }
    let cells = |k: usize| ((hi[k] - lo[k] + 2.0 * MARGIN_M) / resolution_m).ceil() as usize;
    vec![
        format!("mapper.width_cells={}", cells(0)),
        format!("mapper.height_cells={}", cells(1)),
        format!(
            "mapper.origin_m=[{}, {}]",
            lo[0] - MARGIN_M,
            lo[1] - MARGIN_M
        ),
        "mapper.max_range_m=40.0".into(),
        "mapper.max_range_clear_m=20.0".into(),
        "filter.sensor.max_range_m=40.0".into(),
        "field_every_scans=5".into(),
        // Each estimate refined against the map before it is mapped, and an action model
        // looser than the course's 0.01 (an MBot's on an arena floor; Freiburg 079's
        // odometry is off by 30 degrees on average). Over seeds 1-3: 0.02 held FR079 at
        // 0.036 m on each and gave ACES the best median of 0.01, 0.02 and 0.05.
        "refine.enabled=true".into(),
        "filter.action.k1=0.02".into(),
        "filter.action.k2=0.02".into(),
        // The loop-closing back end: a building is loops the front end alone drifts around.
        "nodes.enabled=true".into(),
        // Not redrawn live: the replay redraws its map from the graph's trajectory at the
        // end, and the live redraw changed neither log's figure (`bench slam --seeds 3 --set
        // redraw.enabled=true`: ACES 0.0476 m, FR079 0.0386 m) while it raised the mean
        // update from 9.6 to 11.4 ms on ACES and from 6.9 to 9.0 ms on FR079.
        "redraw.enabled=false".into(),
        // The map is sized from the odometry's extent with a 20 m margin and stays so: the
        // few 40 m beams that reach past it are clipped, as the benchmark's figures were
        // measured (grown, the ACES excerpt's error went from 0.041 to 0.051 m).
        "growth.enabled=false".into(),
    ]
}

/// The resolution a `--set mapper.resolution_m=...` asks for, else the mapper's default.
fn resolution(settings: &[String]) -> Result<f64> {
    let mut r = MapperConfig::default().resolution_m;
    for s in settings {
        let (key, value) = parse_setting(s)?;
        if key == ["mapper", "resolution_m"] {
            r = value
                .as_float()
                .or(value.as_integer().map(|i| i as f64))
                .context("mapper.resolution_m: not a number")?;
        }
    }
    Ok(r)
}

fn schedule(
    params: &Params,
    log_path: &Path,
    log: &CarmenLog,
    registry: &mbot_runtime::ActorRegistry,
) -> Result<(Schedule, SlamConfig)> {
    let driver = toml::Table::from_iter([(
        "log".to_string(),
        toml::Value::from(log_path.display().to_string()),
    )]);
    let settings = defaults(log, resolution(&params.settings)?);
    let start = (log.scans[0].laser_pose, 0, params.particles);
    let schedule = log_schedule(
        "carmen_log",
        driver,
        start,
        settings.iter().chain(&params.settings),
        registry,
    )?;
    let slam_params = &schedule.params["slam"];
    let slam: SlamConfig = slam_params
        .get("slam")
        .cloned()
        .context("no SLAM settings")?
        .try_into()
        .context("SLAM settings")?;
    Ok((schedule, slam))
}

/// Every scan drawn at SLAM's pose for it (scans SLAM has no pose for are left out).
fn draw_map(log: &CarmenLog, ours: &Trajectory, config: &MapperConfig) -> Result<mbot_maps::Grid> {
    let mut mapper = Mapper::new(config.clone())?;
    let mut grid = mapper.new_grid();
    let mut scan = LidarScan::boxed_empty();
    let mut k = 0;
    for s in &log.scans {
        while k < ours.len() && ours.t_s[k] < s.timestamp_s - relations::MATCH_S {
            k += 1;
        }
        let Some(&p) = ours.poses.get(k) else { break };
        if (ours.t_s[k] - s.timestamp_s).abs() > relations::MATCH_S {
            continue;
        }
        fill_scan(s, 0, &mut scan);
        let at = TimedPose::new(0, p[0], p[1], p[2]);
        mapper.integrate(&mut grid, &scan, at, at);
    }
    Ok(grid)
}

pub fn run(params: &Params) -> Result<CarmenReport> {
    let path = resolve_log_path(&params.log);
    let log = CarmenLog::open(&path).context("reading the CARMEN log")?;
    let relations = params
        .relations
        .as_deref()
        .map(relations::read_relations)
        .transpose()?;
    let registry = crate::registry(mbot_drivers::DriverKind::Sim);
    let (schedule, slam) = schedule(params, &path, &log, &registry)?;
    let duration_ns = mbot_runtime::duration::saturating_ns_from_s(log.duration_s());
    let run = replay_schedule(&schedule, &registry, params.seed, duration_ns)?;
    let epoch_ns = run
        .first_odometry_ns
        .context("the log's driver published nothing")?;
    // Back on the log's clock, where its relations are.
    let first_s = log.scans[0].timestamp_s;
    let on_log_clock = |track: &Trajectory| {
        let mut out = Trajectory::default();
        for (t, p) in track.t_s.iter().zip(&track.poses) {
            out.push(first_s + (t - epoch_ns as f64 * 1e-9), *p);
        }
        out
    };
    let ours = on_log_clock(&run.ours);
    let mut odometry = Trajectory::default();
    for s in &log.scans {
        odometry.push(s.timestamp_s, s.laser_pose);
    }
    let trajectory = params
        .trajectory_out
        .clone()
        .unwrap_or_else(|| params.map_out.with_extension("tum"));
    relations::write_tum(&trajectory, &ours)?;
    let grid = draw_map(&log, &ours, &slam.mapper)?;
    let (yaml, png) = pictures::save_map(
        &grid,
        &params.map_out,
        &[
            (&odometry.xy(), pictures::ODOMETRY_RGB),
            (&ours.xy(), pictures::ESTIMATE_RGB),
        ],
    )?;
    let scored = relations.as_ref().map(|r| relations::score(&ours, r));
    let score_missing = match (&relations, scored) {
        (None, _) => Some("no --relations given".to_string()),
        (Some(_), Some(None)) => {
            Some("no relation's times match two of the trajectory's poses".to_string())
        }
        _ => None,
    };
    if ours.is_empty() {
        invalid!("{}: SLAM gave no pose", path.display());
    }
    Ok(CarmenReport {
        closure: run.closure,
        format: "carmen",
        log: path.display().to_string(),
        files: MapFiles::new(&yaml, &png, &[]),
        mean_update_ms: run.mean_update_ms,
        odometry_relations: relations
            .as_ref()
            .and_then(|r| relations::score(&odometry, r)),
        p99_update_ms: run.worst_p99_ns as f64 * 1e-6,
        particles: params.particles,
        published_relations: relations
            .as_ref()
            .and_then(|r| relations::score(&on_log_clock(&run.published), r)),
        peak_rss_mb: mbot_runtime::rt::resident_memory_bytes().map(|(_, peak)| peak as f64 / 1e6),
        realtime_factor: log.duration_s() / run.wall_s.max(1e-9),
        relations: scored.flatten(),
        scans: run.scans,
        scans_in_log: log.scans.len(),
        scans_out_of_order: log.scans_out_of_order,
        score_missing,
        trajectory: trajectory.display().to_string(),
    })
}

/// Whether `path` (with `$MBOT_DATA/` expanded) is a CARMEN log, from its first bytes.
pub fn is_carmen(path: &Path) -> bool {
    use std::io::Read;
    let mut head = [0u8; 4096];
    let n = std::fs::File::open(resolve_log_path(path))
        .and_then(|mut f| f.read(&mut head))
        .unwrap_or(0);
    mbot_drivers::carmen::looks_like_carmen(&head[..n])
}
