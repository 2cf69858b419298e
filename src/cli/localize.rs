//! `mbot localize --log FILE --map FILE`: global localization on a recorded run, knowing
//! nothing of the start pose, scored against the log's motion-capture ground truth.
//! Without `--log`, `mbot localize` asks a running daemon's localizer to start over (see
//! [`super::command`]).
//!
//! The log's LIDAR and ODOMETRY are replayed in time order through the global localizer
//! (no lockstep schedule is needed: nothing else runs). The estimate when the localizer
//! first declares convergence is compared with TRUE_POSE at the scan's first beam. Both are
//! put on the logger's clock by their events' timestamps: TRUE_POSE's own stamps are on the
//! motion-capture clock, but the logger received it within one motion-capture burst
//! (~80 ms), and it shares the map's frame in the course's logs.

use super::localize_pictures::LocalizationTrack;
use anyhow::{bail, Context};
use clap::{Args, ValueEnum};
use mbot_actors::evaluation::Trajectory;
use mbot_actors::localization::{
    GlobalConfig, GlobalError, GlobalLocalizer, GlobalMethod, GlobalReport,
};
use mbot_actors::mapping::{course_map, map_server, Grid};
use mbot_drivers::lcm_log::{
    fill_scan_timed, resolve_log_path, scan_period_and_span_ns, LogSource, Message,
};
use mbot_runtime::config::Validate;
use mbot_runtime::geometry::relative_to;
use mbot_runtime::geometry::wrap_angle;
use mbot_runtime::msg::LidarScan;
use serde_json::json;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum MethodArg {
    /// The seed's: a grid over the bounding rectangle, four headings, plain MCL.
    Seed,
    /// Stratified over the free space, with tempering, KLD, injection and relocalization.
    FreeSpace,
}

#[derive(Debug, Args)]
pub struct LocalizeArgs {
    /// An LCM log with LIDAR and ODOMETRY (and TRUE_POSE to score against); a leading
    /// $MBOT_DATA/ is expanded. Without it, the running daemon's localizer starts over.
    #[arg(long, requires = "map")]
    pub log: Option<PathBuf>,
    /// The map: a map_server YAML (.yaml, .yml) with its image, or a course `.map` grid.
    #[arg(long, requires = "log")]
    pub map: Option<PathBuf>,
    /// Without --log: the robot whose localizer starts over (default: the only robot with a
    /// running daemon).
    #[arg(long = "robot-name", visible_alias = "robot", conflicts_with = "log")]
    pub robot_name: Option<String>,
    /// Without --log: give up when the robot has not answered within this long.
    #[arg(long, default_value_t = 3.0, conflicts_with = "log")]
    pub timeout_s: f64,
    /// Reach the robot through its bridge (without --log).
    #[command(flatten)]
    pub zenoh: super::attach::ZenohArgs,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    #[arg(long, value_enum, default_value_t = MethodArg::FreeSpace)]
    pub method: MethodArg,
    /// Global localization settings as TOML (the keys of `GlobalConfig`); --method wins.
    #[arg(long, requires = "log")]
    pub config: Option<PathBuf>,
    /// When each beam was taken: `auto` (spread over the scan period when the recorded
    /// times span under 1% of it), `recorded`, or `spread`.
    #[arg(long, default_value = "auto")]
    pub scan_times: String,
    #[arg(long, requires = "log")]
    pub json: bool,
    /// Write the localizer's state at every scan, beside TRUE_POSE, as CSV.
    #[arg(long, requires = "log")]
    pub trace: Option<PathBuf>,
    /// Write the map with the true path and the estimate as PREFIX.png, and the error over
    /// time (where the log has TRUE_POSE) as PREFIX-error.png.
    #[arg(long, default_value = "localize")]
    pub picture_out: PathBuf,
}

/// Reads a map by its extension: map_server YAML, else the course's `.map` grid.
pub fn load_map(path: &Path) -> anyhow::Result<Grid> {
    let yaml = matches!(
        path.extension().and_then(|e| e.to_str()),
        Some("yaml" | "yml")
    );
    let grid = if yaml {
        map_server::load(path)
    } else {
        course_map::load(path)
    };
    // The error names the file; its source would repeat the reason.
    grid.map_err(|e| anyhow::anyhow!("reading the map: {e}"))
}

fn load_config(args: &LocalizeArgs) -> anyhow::Result<GlobalConfig> {
    let mut config = match &args.config {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading {}", path.display()))?;
            let config: GlobalConfig =
                toml::from_str(&text).with_context(|| format!("{}", path.display()))?;
            config
                .validate()
                .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
            config
        }
        None => GlobalConfig::default(),
    };
    config.method = match args.method {
        MethodArg::Seed => GlobalMethod::Seed,
        MethodArg::FreeSpace => GlobalMethod::FreeSpace,
    };
    Ok(config)
}

/// A scan, the logger time it arrived (s since the log's start) and its beams' span (ns).
struct TimedScan {
    scan: Box<LidarScan>,
    arrived_s: f64,
    span_ns: u64,
}

/// What the log holds, on the logger's clock (s since the log's first event).
struct LogTracks {
    scans: Vec<TimedScan>,
    odometry: Trajectory,
    truth: Trajectory,
}

fn read_tracks(source: &LogSource, scan_times: &str) -> anyhow::Result<LogTracks> {
    let spread_ns = match scan_times {
        "recorded" => None,
        "spread" | "auto" => match scan_period_and_span_ns(source) {
            Some((period, span)) if scan_times == "spread" || span * 100 < period => Some(period),
            _ => None,
        },
        other => bail!("--scan-times: '{other}' is not auto, recorded or spread"),
    };
    let mut t = LogTracks {
        scans: Vec::new(),
        odometry: Trajectory::default(),
        truth: Trajectory::default(),
    };
    for m in source.iter() {
        let s = m.offset_ns as f64 * 1e-9;
        match (m.channel, m.message) {
            ("LIDAR", Message::Lidar(view)) => {
                let mut scan = LidarScan::boxed_empty();
                fill_scan_timed(&view, m.offset_ns, spread_ns, &mut scan);
                let span_ns = scan.beams().map(|(_, _, dt)| u64::from(dt)).max();
                t.scans.push(TimedScan {
                    scan,
                    arrived_s: s,
                    span_ns: span_ns.unwrap_or(0),
                });
            }
            ("ODOMETRY", Message::Pose(p)) => {
                t.odometry.push(s, [p.x.into(), p.y.into(), p.theta.into()])
            }
            ("TRUE_POSE", Message::Pose(p)) => {
                t.truth.push(s, [p.x.into(), p.y.into(), p.theta.into()])
            }
            _ => {}
        }
    }
    Ok(t)
}

/// The pose at `t_s`, held at the ends outside the track.
fn at_or_end(track: &Trajectory, t_s: f64) -> Option<[f64; 3]> {
    let (first, last) = track.span_s()?;
    track.at(t_s.clamp(first, last))
}

/// Position and heading error of `estimate` against the truth at `t_s`, if there is one.
fn error_at(truth: &Trajectory, t_s: f64, estimate: [f64; 3]) -> Option<(f64, f64)> {
    let p = truth.at(t_s)?;
    Some((
        (estimate[0] - p[0]).hypot(estimate[1] - p[1]),
        wrap_angle(estimate[2] - p[2]).abs(),
    ))
}

/// The first convergence: when, where, and at which pose time.
struct Convergence {
    arrived_s: f64,
    pose_time_s: f64,
    scans: usize,
    report: GlobalReport,
}

pub fn run(args: &LocalizeArgs) -> anyhow::Result<()> {
    let (Some(log), Some(map)) = (&args.log, &args.map) else {
        return super::command::localize(&super::command::TargetArgs {
            robot_name: args.robot_name.clone(),
            timeout_s: args.timeout_s,
            zenoh: args.zenoh.clone(),
        });
    };
    let config = load_config(args)?;
    let map_path = resolve_log_path(map);
    let grid = load_map(&map_path)?;
    let path = resolve_log_path(log);
    let source = LogSource::open(&path).with_context(|| format!("reading {}", path.display()))?;
    let tracks = read_tracks(&source, &args.scan_times)?;
    if tracks.scans.is_empty() {
        bail!("{}: no LIDAR scans to localize with", path.display());
    }
    if tracks.odometry.is_empty() {
        bail!("{}: no ODOMETRY to move the particles with", path.display());
    }
    let method = config.method;
    let mut loc = GlobalLocalizer::new(config, &grid, args.seed).map_err(|e| match e {
        GlobalError::NoFreeSpace { .. } => anyhow::anyhow!("{}: {e}", map_path.display()),
        e => e.into(),
    })?;
    let initial = loc.initial_particles();

    let wall = Instant::now();
    let mut last_odometry: Option<[f64; 3]> = None;
    let mut first: Option<Convergence> = None;
    let mut last: Option<(f64, GlobalReport)> = None;
    let mut moved = (0.0f64, 0.0f64);
    // The largest fraction of beams through walls while converged: how well the map fits.
    let mut max_crossing_converged: Option<f64> = None;
    let mut track = LocalizationTrack {
        truth: tracks.truth.clone(),
        ..LocalizationTrack::default()
    };
    let mut trace = args.trace.as_ref().map(|_| {
        String::from(
            "t_s,converged,rivals,particles,spread_m,spread_rad,mean_log_likelihood,wall_crossing_fraction,x_m,y_m,theta_rad,true_x_m,true_y_m,true_theta_rad\n",
        )
    });
    for (i, s) in tracks.scans.iter().enumerate() {
        let t0 = s.scan.stamp_ns as f64 * 1e-9;
        let t1 = t0 + s.span_ns as f64 * 1e-9;
        let odo_start = at_or_end(&tracks.odometry, t0).context("odometry")?;
        let odo_end = at_or_end(&tracks.odometry, t1).context("odometry")?;
        if let Some(before) = last_odometry.replace(odo_start) {
            loc.predict(before, odo_start);
            let d = relative_to(before, odo_start);
            moved = (moved.0 + d[0].hypot(d[1]), moved.1 + d[2].abs());
        }
        let report = loc.update(&s.scan, relative_to(odo_start, odo_end));
        let error = error_at(&tracks.truth, t0, report.estimate);
        if let Some((m, rad)) = error {
            track.search_errors.push([t0, m, rad]);
        }
        if report.converged {
            track.estimate.push(t0, report.estimate);
            if let Some((m, rad)) = error {
                track.estimate_errors.push([t0, m, rad]);
            }
        }
        if report.converged && first.is_none() {
            track.marks.push((t0, super::outputs::CONVERGED_RGB));
            first = Some(Convergence {
                arrived_s: s.arrived_s,
                pose_time_s: t0,
                scans: i + 1,
                report,
            });
        }
        if report.converged {
            max_crossing_converged = Some(
                max_crossing_converged.map_or(report.wall_crossing_fraction, |m: f64| {
                    m.max(report.wall_crossing_fraction)
                }),
            );
        }
        if let Some(out) = trace.as_mut() {
            let truth = tracks.truth.at(t0);
            let [x, y, theta] = report.estimate;
            let [tx, ty, tt] = truth.map_or([f64::NAN; 3], |p| p);
            out.push_str(&format!(
                "{t0:.3},{},{},{},{:.4},{:.4},{:.4},{:.4},{x:.4},{y:.4},{theta:.4},{tx:.4},{ty:.4},{tt:.4}\n",
                u8::from(report.converged),
                report.rivals,
                report.particles,
                report.spread.0,
                report.spread.1,
                report.mean_log_likelihood,
                report.wall_crossing_fraction,
            ));
        }
        last = Some((t0, report));
    }
    if let (Some(path), Some(csv)) = (&args.trace, &trace) {
        mbot_actors::mapping::files::write_atomically(path, csv.as_bytes())
            .with_context(|| format!("trace {}", path.display()))?;
    }
    let wall_s = wall.elapsed().as_secs_f64();
    let (last_t, last_report) = last.context("no scan was scored")?;
    let pictures: Vec<String> = track
        .save(&grid, &args.picture_out)?
        .iter()
        .map(|p| p.display().to_string())
        .collect();

    let (estimate, pose_time_s) = match &first {
        Some(c) => (c.report.estimate, c.pose_time_s),
        None => (last_report.estimate, last_t),
    };
    let error = error_at(&tracks.truth, pose_time_s, estimate);
    let final_error = error_at(&tracks.truth, last_t, last_report.estimate);
    let standing = moved.0 < 0.01 && moved.1 < 0.01;
    let method_name = match method {
        GlobalMethod::Seed => "seed",
        GlobalMethod::FreeSpace => "free-space",
    };
    if args.json {
        println!(
            "{}",
            json!({
                "converged": first.is_some(),
                "time_s": first.as_ref().map(|c| c.arrived_s),
                "x": estimate[0],
                "y": estimate[1],
                "theta": estimate[2],
                "error_m": error.map(|e| e.0),
                "error_theta": error.map(|e| e.1),
                "scans_to_converge": first.as_ref().map(|c| c.scans),
                "scans": tracks.scans.len(),
                "cycled": false,
                "standing": standing,
                "method": method_name,
                "seed": args.seed,
                "free_area_m2": loc.free_area_m2(),
                "initial_particles": initial,
                "final_particles": last_report.particles,
                "final_converged": last_report.converged,
                "final_error_m": final_error.map(|e| e.0),
                "final_error_theta": final_error.map(|e| e.1),
                "relocalizations": loc.relocalizations(),
                "wall_crossing_fraction": first.as_ref().map(|c| c.report.wall_crossing_fraction),
                "max_wall_crossing_fraction_converged": max_crossing_converged,
                "wall_s": wall_s,
                "log": path.display().to_string(),
                "map": map_path.display().to_string(),
                "pictures": pictures,
            })
        );
        return Ok(());
    }
    println!(
        "{}: {} scans{}; map {}: {:.2} m^2 free, {initial} particles ({method_name})",
        path.display(),
        tracks.scans.len(),
        if standing {
            ", the robot stands still"
        } else {
            ""
        },
        map_path.display(),
        loc.free_area_m2(),
    );
    match &first {
        Some(c) => println!(
            "converged after {} scans, {:.2} s into the log, at ({:.3}, {:.3}, {:.3})",
            c.scans, c.arrived_s, estimate[0], estimate[1], estimate[2]
        ),
        None => println!(
            "did not converge; last estimate ({:.3}, {:.3}, {:.3}), spread {:.3} m {:.3} rad",
            estimate[0], estimate[1], estimate[2], last_report.spread.0, last_report.spread.1
        ),
    }
    match error {
        Some((m, rad)) => println!("error against TRUE_POSE: {m:.3} m, {rad:.3} rad"),
        None => println!("no TRUE_POSE at that time to score against"),
    }
    if let Some((m, rad)) = final_error {
        println!(
            "at the last scan: {}, {} particles, error {m:.3} m, {rad:.3} rad; {} relocalizations",
            if last_report.converged {
                "converged"
            } else {
                "not converged"
            },
            last_report.particles,
            loc.relocalizations()
        );
    }
    println!(
        "pictures: {} (blue truth, red estimate; grey the particles' mean, green when it converged)",
        pictures.join(", ")
    );
    println!("{wall_s:.2} s of computing");
    Ok(())
}
