//! A recorded run replayed through the real SLAM actor in lockstep, scored against the
//! motion-capture ground truth beside the course's own SLAM_POSE.

use crate::clock_fit::{estimate_clock_fit, ClockFit};
use crate::error::{invalid, Context, Result};
use crate::evaluation::{compare_within, errors_over_time, AxisErrors, ErrorStats, Trajectory};
use crate::harness::{insert_path, parse_setting, receive_poses};
use crate::pictures::{self, ErrorTrack, MapFiles};
use crate::slam_graph::{smooth, ClosureSummary, GraphTrack};
use mbot_actors::localization::SensorConfig;
use mbot_actors::mapping::MapInbox;
use mbot_drivers::lcm_log::{resolve_log_path, LogSource, Message};
use mbot_maps::Grid;
use mbot_runtime::executor::lockstep::Lockstep;
use mbot_runtime::safety::MotorSafety;
use mbot_runtime::{topics, Schedule};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Debug, Clone)]
pub struct Params {
    /// An LCM log with LIDAR, ODOMETRY and TRUE_POSE (a leading $MBOT_DATA/ is expanded).
    pub log: PathBuf,
    pub particles: usize,
    /// The map as PREFIX.yaml + PREFIX.pgm, a picture PREFIX.png, the error PREFIX-error.png.
    pub map_out: PathBuf,
    pub seed: u64,
    /// When each beam was taken: `auto`, `recorded` or `spread`.
    pub scan_times: String,
    /// SLAM settings, `key=value` as in `[params.slam.slam]`.
    pub settings: Vec<String>,
    /// Relations to score the trajectory by (Kuemmerle et al. 2009: `t1 t2 dx dy dz roll
    /// pitch yaw` a line).
    pub relations: Option<PathBuf>,
    /// Where the trajectory goes (TUM format); default PREFIX.tum beside the map.
    pub trajectory_out: Option<PathBuf>,
}

/// What `mbot slam --json` prints (keys in the order printed), and what the text says beside.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub beams: f64,
    /// The offset and rate that put the truth on our clock (`rate * t + offset`); None when
    /// not scored.
    pub clock_offset_s: Option<f64>,
    pub clock_rate: Option<f64>,
    pub course_clock_offset_s: Option<f64>,
    pub course_rmse_theta: Option<f64>,
    pub course_rmse_x: Option<f64>,
    pub course_rmse_y: Option<f64>,
    pub course_scored_poses: Option<usize>,
    pub log: String,
    #[serde(flatten)]
    pub files: MapFiles,
    /// Against TRUE_POSE; absent when not scored.
    #[serde(flatten)]
    pub errors: Option<AxisErrors>,
    pub format: &'static str,
    pub mean_update_ms: f64,
    pub p99_update_ms: f64,
    pub particles: usize,
    pub realtime_factor: f64,
    pub scans: u64,
    /// Why there is no score (no TRUE_POSE, or no clock alignment fitted).
    pub score_missing: Option<String>,
    pub scored_poses: usize,
    /// One pose a scan, TUM format, on the log's clock (seconds since its first event).
    pub trajectory: String,
    /// The course's SLAM_POSE scored as ours is, if the log has it.
    #[serde(skip)]
    pub course: Option<ErrorStats>,
}

/// The longest TRUE_POSE gap an estimate is scored across. The 2017 logs' motion capture
/// arrives in bursts every ~80 ms, with stalls of up to 0.76 s in which the robot turned.
pub const MAX_TRUTH_GAP_S: f64 = 0.15;

/// How far a robot's clock may run fast or slow against the truth's and still be fitted.
pub const MAX_CLOCK_RATE_ERROR: f64 = 0.15;

/// The rate and offset, fitted together, that put the truth on `estimate`'s clock.
fn fit_clock(estimate: &Trajectory, truth: &Trajectory) -> Option<ClockFit> {
    estimate_clock_fit(estimate, truth, 1.0, 0.005, MAX_CLOCK_RATE_ERROR)
}

/// Puts the truth on `estimate`'s clock (the rate and offset that best match turn rates)
/// and scores it.
fn score(estimate: &Trajectory, truth: &Trajectory) -> Result<(ClockFit, ErrorStats)> {
    let fit = fit_clock(estimate, truth).context(
        "no clock alignment with TRUE_POSE fits (too little overlap within 1 s and 15% of rate)",
    )?;
    let stats = compare_within(estimate, &fit.apply(truth), MAX_TRUTH_GAP_S)
        .context("no overlap with TRUE_POSE")?;
    Ok((fit, stats))
}

/// The log's own odometry put on the truth's clock and moved onto the truth where both
/// begin, then its error over time on the truth's clock; None when too short to align.
fn odometry_errors(odometry: &Trajectory, truth: &Trajectory) -> Option<Vec<[f64; 3]>> {
    let fit = fit_clock(odometry, truth)?;
    let truth = fit.apply(truth);
    let start = truth.t_s.first()?.max(*odometry.t_s.first()?);
    let aligned = odometry.aligned_to(start, truth.at(start)?)?;
    let rows = errors_over_time(&aligned, &truth, MAX_TRUTH_GAP_S);
    Some(rows.iter().map(|r| [fit.unmap(r[0]), r[1], r[2]]).collect())
}

/// `estimate`'s error over time against `truth` put on its clock by `fit`, put back on the
/// truth's clock so that every estimate shares one time axis.
fn errors_on_truth_clock(
    estimate: &Trajectory,
    truth: &Trajectory,
    fit: ClockFit,
) -> Vec<[f64; 3]> {
    errors_over_time(estimate, &fit.apply(truth), MAX_TRUTH_GAP_S)
        .into_iter()
        .map(|r| [fit.unmap(r[0]), r[1], r[2]])
        .collect()
}

/// The log's poses: ground truth, the course's SLAM and the odometry, on their own clocks
/// (seconds since the log's first event, so all start near zero).
struct LogPoses {
    truth: Trajectory,
    course: Trajectory,
    odometry: Trajectory,
}

fn read_poses(source: &LogSource) -> LogPoses {
    let mut out = LogPoses {
        truth: Trajectory::default(),
        course: Trajectory::default(),
        odometry: Trajectory::default(),
    };
    for m in source.iter() {
        if let Message::Pose(p) = m.message {
            let t = (m.message.utime() - source.first_utime_us()) as f64 * 1e-6;
            let pose = [f64::from(p.x), f64::from(p.y), f64::from(p.theta)];
            match m.channel {
                "TRUE_POSE" => out.truth.push(t, pose),
                "SLAM_POSE" => out.course.push(t, pose),
                "ODOMETRY" => out.odometry.push(t, pose),
                _ => {}
            }
        }
    }
    out
}

/// A log replay's schedule: the log's `driver` actor (with `driver_params`) at 200 Hz and
/// SLAM on every scan from `start`, publishing its map every `map_every` scans, with the
/// `settings` laid over SLAM's parameters.
pub(crate) fn log_schedule<'a>(
    driver: &str,
    driver_params: toml::Table,
    (start, map_every, particles): ([f64; 3], u64, usize),
    settings: impl IntoIterator<Item = &'a String>,
    registry: &mbot_runtime::ActorRegistry,
) -> Result<Schedule> {
    let text = format!(
        "name = \"slam-{driver}\"\n\
         [[executor]]\nname = \"{driver}\"\ntrigger = {{ fixed_rate = {{ rate_hz = 200.0 }} }}\nactors = [\"{driver}\"]\n\
         [[executor]]\nname = \"slam\"\ntrigger = {{ on_message = {{ topic = \"scan\" }} }}\nactors = [\"slam\"]\n\
         [[executor]]\nname = \"slam_backend\"\ntrigger = {{ on_message = {{ topic = \"slam_node\" }} }}\nactors = [\"slam_backend\"]\n\
         [params.slam]\nstart_pose = [{}, {}, {}]\nmap_every_scans = {map_every}\n\
         [params.slam.slam.filter]\nparticles = {particles}\n",
        start[0], start[1], start[2],
    );
    let mut schedule = Schedule::parse(Path::new("slam --log"), &text, registry)?;
    schedule.params.insert(driver.into(), driver_params);
    apply_settings(&mut schedule.params, settings)?;
    Ok(schedule)
}

/// The LCM replay's schedule, starting where the ground truth starts (as the course did).
fn schedule(
    params: &Params,
    log: &Path,
    start: [f64; 3],
    registry: &mbot_runtime::ActorRegistry,
) -> Result<Schedule> {
    let driver = toml::Table::from_iter([
        ("log".to_string(), log.display().to_string().into()),
        ("scan_times".to_string(), params.scan_times.clone().into()),
    ]);
    log_schedule(
        "lcm_log",
        driver,
        (start, 1, params.particles),
        &params.settings,
        registry,
    )
}

/// The SLAM actor's own parameters a `--set` may name; `closure.` keys are the back end's
/// (`[params.slam_backend]`), and any other key is SLAM's (`[params.slam.slam]`:
/// `filter.`, `mapper.`, `nodes.`, ...).
const ACTOR_KEYS: [&str; 2] = ["start_pose", "map_every_scans"];

/// `--set KEY=VALUE` settings put into the SLAM actors' parameters.
pub(crate) fn apply_settings<'a>(
    params: &mut std::collections::BTreeMap<String, toml::Table>,
    settings: impl IntoIterator<Item = &'a String>,
) -> Result<()> {
    for s in settings {
        let (mut key, value) = parse_setting(s)?;
        let actor = if key[0] == "closure" {
            "slam_backend"
        } else {
            if !ACTOR_KEYS.contains(&key[0].as_str()) {
                key.insert(0, "slam".into());
            }
            "slam"
        };
        insert_path(params.entry(actor.into()).or_default(), &key, value)?;
    }
    Ok(())
}

/// What SLAM did on a replay.
pub(crate) struct Replayed {
    /// SLAM's poses, carried onto the back end's last graph when it ran.
    pub ours: Trajectory,
    /// SLAM's poses as it published them, each what it knew at its scan.
    pub published: Trajectory,
    pub closure: Option<ClosureSummary>,
    pub grid: Option<Grid>,
    pub scans: u64,
    pub mean_update_ms: f64,
    pub worst_p99_ns: u64,
    pub wall_s: f64,
    /// The stamp of the first odometry the log's driver published: its clock's start.
    pub first_odometry_ns: Option<u64>,
}

fn replay(params: &Params, log: &Path, start: [f64; 3], duration_ns: u64) -> Result<Replayed> {
    let registry = crate::registry(mbot_drivers::DriverKind::Sim);
    let schedule = schedule(params, log, start, &registry)?;
    replay_schedule(&schedule, &registry, params.seed, duration_ns)
}

/// Runs `schedule` (a log's driver and SLAM) in lockstep for the log's `duration_ns` and
/// half a second more, on topics of its own; collects SLAM's poses, its last map and timing.
pub(crate) fn replay_schedule(
    schedule: &Schedule,
    registry: &mbot_runtime::ActorRegistry,
    seed: u64,
    duration_ns: u64,
) -> Result<Replayed> {
    let robot =
        mbot_runtime::RobotConfig::with_name(&format!("slam-{}-{seed}", std::process::id()));
    let (bus, mut lockstep) =
        Lockstep::start_local(schedule, &robot, registry, MotorSafety::new(), seed)?;
    let poses = bus.subscriber(topics::POSE)?;
    let maps = bus.subscriber(topics::MAP)?;
    let mut inbox = MapInbox::new();
    let stats = bus.subscriber(topics::EXECUTOR_STATS)?;
    let odometry = bus.subscriber(topics::ODOMETRY)?;
    let mut graph = GraphTrack::new(bus.subscriber(topics::SLAM_GRAPH)?);
    let end_ns = duration_ns + 500_000_000;
    let wall = Instant::now();
    let mut ours = Trajectory::default();
    let mut worst_p99_ns = 0u64;
    let mut first_odometry_ns = None;
    while lockstep.clock().now_ns() < end_ns {
        lockstep.step()?;
        receive_poses(&poses, &mut ours)?;
        graph.receive()?;
        if first_odometry_ns.is_none() {
            first_odometry_ns = odometry.receive()?.map(|p| p.stamp_ns);
        }
        inbox.drain(&maps)?;
        while let Some(s) = stats.receive()? {
            if s.name() == "slam" && s.window_ticks > 0 {
                worst_p99_ns = worst_p99_ns.max(s.run_p99_ns);
            }
        }
    }
    let wall_s = wall.elapsed().as_secs_f64();
    let totals = lockstep.stop();
    let slam = totals
        .iter()
        .find(|t| t.name() == "slam")
        .context("no slam executor")?;
    Ok(Replayed {
        ours: smooth(&ours, &graph.nodes),
        published: ours,
        closure: graph.summary,
        grid: inbox.map().cloned(),
        scans: slam.total_ticks,
        mean_update_ms: slam.run_total_ns as f64 / slam.total_ticks.max(1) as f64 * 1e-6,
        worst_p99_ns: worst_p99_ns.max(slam.run_p99_ns),
        wall_s,
        first_odometry_ns,
    })
}

pub fn run(params: &Params) -> Result<Report> {
    if params.relations.is_some() {
        invalid!("--relations: scoring by relations is for CARMEN logs (their times are the relations' times); an LCM log is scored against its TRUE_POSE");
    }
    let path = resolve_log_path(&params.log);
    let source = LogSource::open(&path).with_context(|| format!("reading {}", path.display()))?;
    let log = read_poses(&source);
    // Where the truth starts, as the course did; without truth, where the odometry does.
    let start = log
        .truth
        .poses
        .first()
        .or(log.odometry.poses.first())
        .copied()
        .unwrap_or_default();
    let run = replay(params, &path, start, source.duration_ns())?;
    let trajectory = params
        .trajectory_out
        .clone()
        .unwrap_or_else(|| params.map_out.with_extension("tum"));
    crate::relations::write_tum(&trajectory, &run.ours)?;
    // Our poses are stamped by the replay's clock (time since the log's start); the truth's by
    // motion capture. The turn-rate fit finds the offset for each estimate alike. A failed
    // score leaves the map and trajectory written, and says why.
    let (scored, score_missing) = if log.truth.len() < 2 {
        (
            None,
            Some("the log has no TRUE_POSE to score against".to_string()),
        )
    } else {
        match score(&run.ours, &log.truth) {
            Ok(s) => (Some(s), None),
            Err(e) => (None, Some(e.to_string())),
        }
    };
    let course = match (&scored, log.course.len() > 1) {
        (Some(_), true) => score(&log.course, &log.truth).ok(),
        _ => None,
    };
    let (yaml, png, error_png) =
        save_pictures(params, &log, &run, scored.as_ref(), course.as_ref())?;
    let course_stats = course.as_ref().map(|(_, s)| *s);
    let others: Vec<&Path> = error_png.iter().map(PathBuf::as_path).collect();
    Ok(Report {
        beams: mean_scored_beams(&source),
        clock_offset_s: scored.as_ref().map(|(f, _)| f.offset_s),
        clock_rate: scored.as_ref().map(|(f, _)| f.rate),
        course_clock_offset_s: course.as_ref().map(|(f, _)| f.offset_s),
        course_rmse_theta: course_stats.map(|s| s.rmse_theta_rad),
        course_rmse_x: course_stats.map(|s| s.rmse_x_m),
        course_rmse_y: course_stats.map(|s| s.rmse_y_m),
        course_scored_poses: course_stats.map(|s| s.samples),
        log: path.display().to_string(),
        files: MapFiles::new(&yaml, &png, &others),
        errors: scored.as_ref().map(|(_, s)| AxisErrors::from(s)),
        format: "lcm",
        mean_update_ms: run.mean_update_ms,
        p99_update_ms: run.worst_p99_ns as f64 * 1e-6,
        particles: params.particles,
        realtime_factor: source.duration_ns() as f64 * 1e-9 / run.wall_s.max(1e-9),
        scans: run.scans,
        score_missing,
        scored_poses: scored.as_ref().map_or(0, |(_, s)| s.samples),
        trajectory: trajectory.display().to_string(),
        course: course_stats,
    })
}

/// The map with our path (and the truth, aligned, when scored), and, when scored, every
/// estimate's error over time; returns the map's YAML, its picture and the error picture.
fn save_pictures(
    params: &Params,
    log: &LogPoses,
    run: &Replayed,
    ours: Option<&(ClockFit, ErrorStats)>,
    course: Option<&(ClockFit, ErrorStats)>,
) -> Result<(PathBuf, PathBuf, Option<PathBuf>)> {
    let grid = run.grid.as_ref().context("SLAM published no map")?;
    let ours_xy = run.ours.xy();
    let truth_xy = ours.map(|(fit, _)| fit.apply(&log.truth).xy());
    let mut paths: Vec<(&[[f64; 2]], [u8; 3])> = Vec::new();
    if let Some(t) = &truth_xy {
        paths.push((t, pictures::TRUTH_RGB));
    }
    paths.push((&ours_xy, pictures::ESTIMATE_RGB));
    let (yaml, png) = pictures::save_map(grid, &params.map_out, &paths)?;
    let Some((our_fit, _)) = ours else {
        return Ok((yaml, png, None));
    };
    let slam_errors = errors_on_truth_clock(&run.ours, &log.truth, *our_fit);
    let course_errors = course
        .map(|(fit, _)| errors_on_truth_clock(&log.course, &log.truth, *fit))
        .unwrap_or_default();
    let odometry_errors = odometry_errors(&log.odometry, &log.truth).unwrap_or_default();
    let error_png = pictures::error_picture_path(&params.map_out);
    let track = |name, rows, rgb| ErrorTrack { name, rows, rgb };
    pictures::save_error_plot(
        &error_png,
        &[
            track("odometry", &odometry_errors, pictures::ODOMETRY_RGB),
            track("course SLAM", &course_errors, pictures::COURSE_RGB),
            track("SLAM", &slam_errors, pictures::ESTIMATE_RGB),
        ],
        &[],
    )?;
    Ok((yaml, png, Some(error_png)))
}

/// Beams per scan the filter scores with its default selection (every beam with a range
/// in [0.1, 12] m), averaged over the log's scans.
fn mean_scored_beams(source: &LogSource) -> f64 {
    let sensor = SensorConfig::default();
    let (mut beams, mut scans) = (0usize, 0usize);
    for m in source.iter() {
        if let Message::Lidar(view) = m.message {
            let r = |i| f64::from(view.range(i));
            beams += (0..view.len())
                .filter(|&i| r(i) >= sensor.min_range_m && r(i) <= sensor.max_range_m)
                .count();
            scans += 1;
        }
    }
    beams as f64 / scans.max(1) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_reach_the_actors_own_parameters_and_slams() {
        let mut params = std::collections::BTreeMap::new();
        let settings = [
            "start_pose=[1.0, 2.0, 0.5]".to_string(),
            "map_every_scans=0".to_string(),
            "filter.particles=42".to_string(),
            "closure.min_score=0.7".to_string(),
        ];
        apply_settings(&mut params, &settings).unwrap();
        let t = &params["slam"];
        assert_eq!(t["map_every_scans"].as_integer(), Some(0));
        assert_eq!(
            params["slam_backend"]["closure"]["min_score"].as_float(),
            Some(0.7)
        );
        assert_eq!(t["start_pose"].as_array().unwrap().len(), 3);
        assert_eq!(t["slam"]["filter"]["particles"].as_integer(), Some(42));
    }
}
