//! `mbot slam --log FILE`: a recorded run replayed through the real SLAM actor in lockstep,
//! scored against the motion-capture ground truth beside the course's own SLAM_POSE.

use super::outputs::{error_picture_path, save_error_plot, ErrorTrack};
use anyhow::{bail, Context};
use clap::Args;
use mbot_actors::evaluation::{
    compare_within, errors_over_time, estimate_clock_offset, ErrorStats, Trajectory,
};
use mbot_actors::mapping::{wire, Grid};
use mbot_drivers::lcm_log::{resolve_log_path, LogSource, Message};
use mbot_runtime::executor::lockstep::Lockstep;
use mbot_runtime::safety::MotorSafety;
use mbot_runtime::{topics, Schedule};
use serde_json::json;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Debug, Args)]
pub struct SlamArgs {
    /// An LCM log with LIDAR, ODOMETRY and TRUE_POSE (a leading $MBOT_DATA/ is expanded).
    #[arg(long)]
    pub log: PathBuf,
    #[arg(long, default_value_t = 1000)]
    pub particles: usize,
    /// Write the map as PREFIX.yaml + PREFIX.pgm, a picture as PREFIX.png, and the error
    /// over time as PREFIX-error.png.
    #[arg(long, default_value = "slam-map")]
    pub map_out: PathBuf,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// When each beam was taken: `auto` (spread when the recorded times span under 1% of
    /// the scan period), `recorded`, or `spread` over the scan period before the stamp.
    #[arg(long, default_value = "auto")]
    pub scan_times: String,
    /// SLAM settings, `key=value` as in `[params.slam.slam]` (e.g. `filter.sensor.sigma_m=0.05`).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub settings: Vec<String>,
    #[arg(long)]
    pub json: bool,
}

/// The longest TRUE_POSE gap an estimate is scored across. The 2017 logs' motion capture
/// arrives in bursts every ~80 ms, with stalls of up to 0.76 s in which the robot turned.
const MAX_TRUTH_GAP_S: f64 = 0.15;

/// Puts `estimate` on the truth's clock (the offset that best matches turn rates) and scores it.
fn score(estimate: &Trajectory, truth: &Trajectory) -> anyhow::Result<(f64, ErrorStats)> {
    let offset = estimate_clock_offset(estimate, truth, 1.0, 0.005)
        .context("too little overlap with TRUE_POSE")?;
    let truth = truth.shifted(offset);
    let stats =
        compare_within(estimate, &truth, MAX_TRUTH_GAP_S).context("no overlap with TRUE_POSE")?;
    Ok((offset, stats))
}

/// The log's own odometry put on the truth's clock and moved onto the truth where both
/// begin, then its error over time on the truth's clock; None when too short to align.
fn odometry_errors(odometry: &Trajectory, truth: &Trajectory) -> Option<Vec<[f64; 3]>> {
    let offset = estimate_clock_offset(odometry, truth, 1.0, 0.005)?;
    let truth = truth.shifted(offset);
    let start = truth.t_s.first()?.max(*odometry.t_s.first()?);
    let aligned = odometry.aligned_to(start, truth.at(start)?)?;
    let rows = errors_over_time(&aligned, &truth, MAX_TRUTH_GAP_S);
    Some(rows.iter().map(|r| [r[0] - offset, r[1], r[2]]).collect())
}

/// `estimate`'s error over time against `truth` shifted onto its clock by `offset_s`, put
/// back on the truth's clock so that every estimate shares one time axis.
fn errors_on_truth_clock(
    estimate: &Trajectory,
    truth: &Trajectory,
    offset_s: f64,
) -> Vec<[f64; 3]> {
    errors_over_time(estimate, &truth.shifted(offset_s), MAX_TRUTH_GAP_S)
        .into_iter()
        .map(|r| [r[0] - offset_s, r[1], r[2]])
        .collect()
}

pub fn run(args: &SlamArgs) -> anyhow::Result<()> {
    let path = resolve_log_path(&args.log);
    let source = LogSource::open(&path).with_context(|| format!("reading {}", path.display()))?;
    // Ground truth and the course's SLAM, on their own clocks, from the log itself.
    let (mut truth, mut course, mut odometry) = (
        Trajectory::default(),
        Trajectory::default(),
        Trajectory::default(),
    );
    for m in source.iter() {
        if let Message::Pose(p) = m.message {
            // Seconds since the log's first event, so all clocks start near zero.
            let t = (m.message.utime() - source.first_utime_us()) as f64 * 1e-6;
            let pose = [f64::from(p.x), f64::from(p.y), f64::from(p.theta)];
            match m.channel {
                "TRUE_POSE" => truth.push(t, pose),
                "SLAM_POSE" => course.push(t, pose),
                "ODOMETRY" => odometry.push(t, pose),
                _ => {}
            }
        }
    }
    if truth.len() < 2 {
        bail!("{}: no TRUE_POSE to score against", path.display());
    }
    // Start where the ground truth starts, as the course did.
    let start = truth.poses[0];

    let registry = super::registry(mbot_drivers::DriverKind::Sim);
    let robot =
        mbot_runtime::RobotConfig::with_name(&format!("slam-{}-{}", std::process::id(), args.seed));
    let text = format!(
        "name = \"slam-lcm-log\"\n\
         [[executor]]\nname = \"lcm_log\"\ntrigger = {{ fixed_rate = {{ rate_hz = 200.0 }} }}\nactors = [\"lcm_log\"]\n\
         [[executor]]\nname = \"slam\"\ntrigger = {{ on_message = {{ topic = \"scan\" }} }}\nactors = [\"slam\"]\n\
         [params.lcm_log]\nlog = {}\nscan_times = {}\n\
         [params.slam]\nstart_pose = [{}, {}, {}]\nmap_every_scans = 1\n\
         [params.slam.slam.filter]\nparticles = {}\n",
        toml::Value::String(path.display().to_string()),
        toml::Value::String(args.scan_times.clone()),
        start[0],
        start[1],
        start[2],
        args.particles
    );
    let mut schedule = Schedule::parse(Path::new("slam --log"), &text, &registry)?;
    let slam_params = schedule.params.entry("slam".into()).or_default();
    for s in &args.settings {
        let (mut key, value) = super::scenario::parse_setting(s)?;
        key.insert(0, "slam".into());
        super::scenario::insert_path(slam_params, &key, value)?;
    }
    let (bus, mut lockstep) =
        Lockstep::start_local(&schedule, &robot, &registry, MotorSafety::new(), args.seed)?;
    let poses = bus.subscriber(topics::POSE)?;
    let maps = bus.subscriber(topics::MAP)?;
    let stats = bus.subscriber(topics::EXECUTOR_STATS)?;

    let duration_ns = source.duration_ns() + 500_000_000;
    let wall = Instant::now();
    let mut ours = Trajectory::default();
    let mut grid: Option<Grid> = None;
    let mut worst_p99_ns = 0u64;
    while lockstep.clock().now_ns() < duration_ns {
        lockstep.step()?;
        while let Some(p) = poses.receive()? {
            ours.push(p.stamp_ns as f64 * 1e-9, [p.x_m, p.y_m, p.theta_rad]);
        }
        if let Some(m) = maps.latest()? {
            grid = Some(wire::from_wire(&m)?);
        }
        while let Some(s) = stats.receive()? {
            if s.name() == "slam" && s.window_ticks > 0 {
                worst_p99_ns = worst_p99_ns.max(s.run_p99_ns);
            }
        }
    }
    let wall_s = wall.elapsed().as_secs_f64();
    let totals = lockstep.stop();
    let slam_totals = totals
        .iter()
        .find(|t| t.name() == "slam")
        .context("no slam executor")?;
    let scans = slam_totals.total_ticks;
    let mean_update_ms = slam_totals.run_total_ns as f64 / scans.max(1) as f64 * 1e-6;
    let worst_p99_ns = worst_p99_ns.max(slam_totals.run_p99_ns);

    // Our poses are stamped by the replay's clock (time since the log's start); the truth's by
    // motion capture. The turn-rate fit finds the offset for each estimate alike.
    let (our_offset, our_stats) = score(&ours, &truth)?;
    let our_max = our_stats.max_axis;
    let course_score = if course.len() > 1 {
        Some(score(&course, &truth)?)
    } else {
        None
    };

    let grid = grid.context("SLAM published no map")?;
    let truth_aligned = truth.shifted(our_offset);
    let (truth_xy, ours_xy) = (truth_aligned.xy(), ours.xy());
    let (yaml, png) = super::outputs::save_map(
        &grid,
        &args.map_out,
        &[
            (&truth_xy, super::outputs::TRUTH_RGB),
            (&ours_xy, super::outputs::ESTIMATE_RGB),
        ],
    )?;

    let slam_errors = errors_on_truth_clock(&ours, &truth, our_offset);
    let course_errors = course_score
        .as_ref()
        .map(|(offset, _)| errors_on_truth_clock(&course, &truth, *offset))
        .unwrap_or_default();
    let odometry_errors = odometry_errors(&odometry, &truth).unwrap_or_default();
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
                name: "course SLAM",
                rows: &course_errors,
                rgb: super::outputs::COURSE_RGB,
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

    let realtime_factor = source.duration_ns() as f64 * 1e-9 / wall_s.max(1e-9);
    let beams = mean_scored_beams(&source);
    let (course_rmse, course_offset) = match &course_score {
        Some((o, s)) => (
            [Some(s.rmse_x_m), Some(s.rmse_y_m), Some(s.rmse_theta_rad)],
            Some(*o),
        ),
        None => ([None; 3], None),
    };
    if args.json {
        println!(
            "{}",
            json!({
                "log": path.display().to_string(),
                "scans": scans,
                "scored_poses": our_stats.samples,
                "course_scored_poses": course_score.as_ref().map(|(_, s)| s.samples),
                "particles": args.particles,
                "beams": beams,
                "rmse_x": our_stats.rmse_x_m,
                "rmse_y": our_stats.rmse_y_m,
                "rmse_theta": our_stats.rmse_theta_rad,
                "max_err_x": our_max[0],
                "max_err_y": our_max[1],
                "max_err_theta": our_max[2],
                "course_rmse_x": course_rmse[0],
                "course_rmse_y": course_rmse[1],
                "course_rmse_theta": course_rmse[2],
                "mean_update_ms": mean_update_ms,
                "p99_update_ms": worst_p99_ns as f64 * 1e-6,
                "realtime_factor": realtime_factor,
                "clock_offset_s": our_offset,
                "course_clock_offset_s": course_offset,
                "map": yaml.display().to_string(),
                "picture": png.display().to_string(),
                "pictures": pictures,
            })
        );
    } else {
        println!(
            "{}: {scans} scans, {} particles, {beams:.0} beams scored a scan",
            path.display(),
            args.particles
        );
        println!(
            "{:<10} {:>8} {:>8} {:>10} {:>9} {:>9} {:>10}",
            "", "rmse_x_m", "rmse_y_m", "rmse_th_rd", "max_x_m", "max_y_m", "max_th_rd"
        );
        println!(
            "{:<10} {:>8.4} {:>8.4} {:>10.4} {:>9.4} {:>9.4} {:>10.4}",
            "ours",
            our_stats.rmse_x_m,
            our_stats.rmse_y_m,
            our_stats.rmse_theta_rad,
            our_max[0],
            our_max[1],
            our_max[2]
        );
        if let Some((_, s)) = &course_score {
            let m = s.max_axis;
            println!(
                "{:<10} {:>8.4} {:>8.4} {:>10.4} {:>9.4} {:>9.4} {:>10.4}",
                "course", s.rmse_x_m, s.rmse_y_m, s.rmse_theta_rad, m[0], m[1], m[2]
            );
        }
        println!(
            "scored at {} poses (ours) where TRUE_POSE has no gap over {MAX_TRUTH_GAP_S} s",
            our_stats.samples
        );
        println!("update: mean {mean_update_ms:.3} ms, worst window p99 {:.3} ms; {realtime_factor:.0}x real time", worst_p99_ns as f64 * 1e-6);
        println!(
            "map: {} (+ .pgm), picture: {} (blue truth, red SLAM)",
            yaml.display(),
            pictures[0]
        );
        println!(
            "error over time: {} (red SLAM, purple the course's SLAM_POSE, orange the log's odometry)",
            pictures[1]
        );
    }
    Ok(())
}

/// Beams per scan the filter scores with its default selection (every beam with a range
/// in [0.1, 12] m), averaged over the log's scans.
fn mean_scored_beams(source: &LogSource) -> f64 {
    let sensor = mbot_actors::localization::SensorConfig::default();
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
