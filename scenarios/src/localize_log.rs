//! Global localization on a recorded run, knowing nothing of the start pose, scored against
//! the log's motion-capture ground truth.
//!
//! The log's LIDAR and ODOMETRY are replayed in time order through the global localizer
//! (no lockstep schedule is needed: nothing else runs). The estimate when the localizer
//! first declares convergence is compared with TRUE_POSE at the scan's first beam. Both are
//! put on the logger's clock by their events' timestamps: TRUE_POSE's own stamps are on the
//! motion-capture clock, but the logger received it within one motion-capture burst
//! (~80 ms), and it shares the map's frame in the course's logs.

use crate::error::{invalid, Context, Result, ScenarioError};
use crate::evaluation::Trajectory;
use crate::localization_track::LocalizationTrack;
use crate::pictures::CONVERGED_RGB;
use crate::scoring::pose_error;
use mbot_actors::localization::{
    GlobalConfig, GlobalError, GlobalLocalizer, GlobalMethod, GlobalReport,
};
use mbot_drivers::lcm_log::{
    fill_scan_timed, resolve_log_path, scan_period_and_span_ns, LogSource, Message,
};
use mbot_maps::{course_map, map_server, Grid};
use mbot_runtime::config::{ConfigError, Validate};
use mbot_runtime::geometry::relative_to;
use mbot_runtime::msg::LidarScan;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The header of the `trace` CSV: one row per scan.
const TRACE_HEADER: &str = "t_s,converged,rivals,particles,spread_m,spread_rad,mean_log_likelihood,wall_crossing_fraction,x_m,y_m,theta_rad,true_x_m,true_y_m,true_theta_rad\n";

#[derive(Debug, Clone)]
pub struct Params {
    /// An LCM log with LIDAR and ODOMETRY (and TRUE_POSE to score against); a leading
    /// $MBOT_DATA/ is expanded.
    pub log: PathBuf,
    /// A map_server YAML (.yaml, .yml) with its image, or a course `.map` grid.
    pub map: PathBuf,
    pub seed: u64,
    pub method: GlobalMethod,
    /// Global localization settings as TOML (the keys of `GlobalConfig`); `method` wins.
    pub config: Option<PathBuf>,
    /// When each beam was taken: `auto`, `recorded` or `spread`.
    pub scan_times: String,
    /// Write the localizer's state at every scan, beside TRUE_POSE, as CSV.
    pub trace: Option<PathBuf>,
    /// The map with the true path and the estimate as PREFIX.png, and the error over time
    /// (where the log has TRUE_POSE) as PREFIX-error.png.
    pub picture_out: PathBuf,
}

/// What `mbot localize --log --json` prints (keys in the order printed), and what the text
/// says beside.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub converged: bool,
    pub cycled: bool,
    pub error_m: Option<f64>,
    pub error_theta: Option<f64>,
    pub final_converged: bool,
    pub final_error_m: Option<f64>,
    pub final_error_theta: Option<f64>,
    pub final_particles: usize,
    pub free_area_m2: f64,
    pub initial_particles: usize,
    pub log: String,
    pub map: String,
    pub max_wall_crossing_fraction_converged: Option<f64>,
    pub method: String,
    pub pictures: Vec<String>,
    pub relocalizations: u32,
    pub scans: usize,
    pub scans_to_converge: Option<usize>,
    pub seed: u64,
    pub standing: bool,
    pub theta: f64,
    pub time_s: Option<f64>,
    pub wall_crossing_fraction: Option<f64>,
    pub wall_s: f64,
    pub x: f64,
    pub y: f64,
    /// The last estimate's spread (m, rad), for the text when it did not converge.
    #[serde(skip)]
    pub last_spread: (f64, f64),
}

/// Reads a map by its extension: map_server YAML, else the course's `.map` grid.
pub fn load_map(path: &Path) -> Result<Grid> {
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
    grid.map_err(|e| ScenarioError::Invalid(format!("reading the map: {e}")))
}

fn load_config(params: &Params) -> Result<GlobalConfig> {
    let mut config = match &params.config {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading {}", path.display()))?;
            let config: GlobalConfig = mbot_runtime::config::parse_toml(path, &text)
                .with_context(|| "the localizer config".to_string())?;
            config
                .validate()
                .map_err(|e| ConfigError::invalid_at(path, &text, "", e))?;
            config
        }
        None => GlobalConfig::default(),
    };
    config.method = params.method;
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

/// The scan period to spread each scan's beams over, if they are.
fn spread_ns(source: &LogSource, scan_times: &str) -> Result<Option<u64>> {
    Ok(match scan_times {
        "recorded" => None,
        "spread" | "auto" => match scan_period_and_span_ns(source) {
            Some((period, span)) if scan_times == "spread" || span * 100 < period => Some(period),
            _ => None,
        },
        other => invalid!("--scan-times: '{other}' is not auto, recorded or spread"),
    })
}

fn read_tracks(source: &LogSource, scan_times: &str) -> Result<LogTracks> {
    let spread_ns = spread_ns(source, scan_times)?;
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
    Some(pose_error(estimate, truth.at(t_s)?))
}

/// The first convergence: when, where, and at which pose time.
struct Convergence {
    arrived_s: f64,
    pose_time_s: f64,
    scans: usize,
    report: GlobalReport,
}

/// What the replay through the localizer gave.
struct Replayed {
    first: Option<Convergence>,
    last: Option<(f64, GlobalReport)>,
    /// Distance (m) and turn (rad) the odometry says the robot moved.
    moved: (f64, f64),
    /// The largest fraction of beams through walls while converged: how well the map fits.
    max_crossing_converged: Option<f64>,
    track: LocalizationTrack,
    trace: Option<String>,
}

fn trace_row(out: &mut String, t0: f64, report: &GlobalReport, truth: Option<[f64; 3]>) {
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

impl Replayed {
    /// Takes in the localizer's report on scan `i` (whose first beam is at `t0`).
    fn record(&mut self, tracks: &LogTracks, i: usize, t0: f64, report: GlobalReport) {
        let error = error_at(&tracks.truth, t0, report.estimate);
        if let Some((m, rad)) = error {
            self.track.search_errors.push([t0, m, rad]);
        }
        if report.converged {
            self.track.estimate.push(t0, report.estimate);
            if let Some((m, rad)) = error {
                self.track.estimate_errors.push([t0, m, rad]);
            }
            if self.first.is_none() {
                self.track.marks.push((t0, CONVERGED_RGB));
                self.first = Some(Convergence {
                    arrived_s: tracks.scans[i].arrived_s,
                    pose_time_s: t0,
                    scans: i + 1,
                    report,
                });
            }
            let crossing = report.wall_crossing_fraction;
            self.max_crossing_converged = Some(
                self.max_crossing_converged
                    .map_or(crossing, |m: f64| m.max(crossing)),
            );
        }
        if let Some(out) = self.trace.as_mut() {
            trace_row(out, t0, &report, tracks.truth.at(t0));
        }
        self.last = Some((t0, report));
    }
}

fn replay(params: &Params, tracks: &LogTracks, loc: &mut GlobalLocalizer) -> Result<Replayed> {
    let mut out = Replayed {
        first: None,
        last: None,
        moved: (0.0, 0.0),
        max_crossing_converged: None,
        track: LocalizationTrack {
            truth: tracks.truth.clone(),
            ..LocalizationTrack::default()
        },
        trace: params.trace.as_ref().map(|_| String::from(TRACE_HEADER)),
    };
    let mut last_odometry: Option<[f64; 3]> = None;
    for (i, s) in tracks.scans.iter().enumerate() {
        let t0 = s.scan.stamp_ns as f64 * 1e-9;
        let t1 = t0 + s.span_ns as f64 * 1e-9;
        let odo_start = at_or_end(&tracks.odometry, t0).context("odometry")?;
        let odo_end = at_or_end(&tracks.odometry, t1).context("odometry")?;
        if let Some(before) = last_odometry.replace(odo_start) {
            loc.predict(before, odo_start);
            let d = relative_to(before, odo_start);
            out.moved = (out.moved.0 + d[0].hypot(d[1]), out.moved.1 + d[2].abs());
        }
        let report = loc.update(&s.scan, relative_to(odo_start, odo_end));
        out.record(tracks, i, t0, report);
    }
    Ok(out)
}

/// What a run starts from: the localizer on its map, and the log's tracks.
struct Inputs {
    grid: Grid,
    map_path: PathBuf,
    log_path: PathBuf,
    tracks: LogTracks,
}

fn inputs(params: &Params) -> Result<Inputs> {
    let map_path = resolve_log_path(&params.map);
    let grid = load_map(&map_path)?;
    let log_path = resolve_log_path(&params.log);
    let source =
        LogSource::open(&log_path).with_context(|| format!("reading {}", log_path.display()))?;
    let tracks = read_tracks(&source, &params.scan_times)?;
    if tracks.scans.is_empty() {
        invalid!("{}: no LIDAR scans to localize with", log_path.display());
    }
    if tracks.odometry.is_empty() {
        invalid!(
            "{}: no ODOMETRY to move the particles with",
            log_path.display()
        );
    }
    Ok(Inputs {
        grid,
        map_path,
        log_path,
        tracks,
    })
}

pub fn run(params: &Params) -> Result<Report> {
    let config = load_config(params)?;
    let input = inputs(params)?;
    let method = config.method;
    let mut loc = GlobalLocalizer::new(config, &input.grid, params.seed).map_err(|e| match e {
        GlobalError::NoFreeSpace { .. } => {
            ScenarioError::Invalid(format!("{}: {e}", input.map_path.display()))
        }
        e => ScenarioError::Failed {
            what: "starting the localizer".into(),
            source: Box::new(e),
        },
    })?;
    let wall = Instant::now();
    let replayed = replay(params, &input.tracks, &mut loc)?;
    if let (Some(path), Some(csv)) = (&params.trace, &replayed.trace) {
        mbot_maps::files::write_atomically(path, csv.as_bytes())
            .with_context(|| format!("trace {}", path.display()))?;
    }
    let wall_s = wall.elapsed().as_secs_f64();
    let pictures = replayed.track.save(&input.grid, &params.picture_out)?;
    report(params, &input, &loc, method, replayed, pictures, wall_s)
}

fn report(
    params: &Params,
    input: &Inputs,
    loc: &GlobalLocalizer,
    method: GlobalMethod,
    replayed: Replayed,
    pictures: Vec<PathBuf>,
    wall_s: f64,
) -> Result<Report> {
    let (last_t, last_report) = replayed.last.context("no scan was scored")?;
    let first = &replayed.first;
    let (estimate, pose_time_s) = match first {
        Some(c) => (c.report.estimate, c.pose_time_s),
        None => (last_report.estimate, last_t),
    };
    let truth = &input.tracks.truth;
    let error = error_at(truth, pose_time_s, estimate);
    let final_error = error_at(truth, last_t, last_report.estimate);
    Ok(Report {
        converged: first.is_some(),
        cycled: false,
        error_m: error.map(|e| e.0),
        error_theta: error.map(|e| e.1),
        final_converged: last_report.converged,
        final_error_m: final_error.map(|e| e.0),
        final_error_theta: final_error.map(|e| e.1),
        final_particles: last_report.particles,
        free_area_m2: loc.free_area_m2(),
        initial_particles: loc.initial_particles(),
        log: input.log_path.display().to_string(),
        map: input.map_path.display().to_string(),
        max_wall_crossing_fraction_converged: replayed.max_crossing_converged,
        method: match method {
            GlobalMethod::Seed => "seed",
            GlobalMethod::FreeSpace => "free-space",
        }
        .to_string(),
        pictures: pictures.iter().map(|p| p.display().to_string()).collect(),
        relocalizations: loc.relocalizations(),
        scans: input.tracks.scans.len(),
        scans_to_converge: first.as_ref().map(|c| c.scans),
        seed: params.seed,
        standing: replayed.moved.0 < 0.01 && replayed.moved.1 < 0.01,
        theta: estimate[2],
        time_s: first.as_ref().map(|c| c.arrived_s),
        wall_crossing_fraction: first.as_ref().map(|c| c.report.wall_crossing_fraction),
        wall_s,
        x: estimate[0],
        y: estimate[1],
        last_spread: last_report.spread,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn poses_outside_a_track_are_held_at_its_ends() {
        let mut t = Trajectory::default();
        t.push(1.0, [1.0, 0.0, 0.0]);
        t.push(2.0, [3.0, 0.0, 0.0]);
        assert_eq!(at_or_end(&t, 0.0), Some([1.0, 0.0, 0.0]));
        assert_eq!(at_or_end(&t, 1.5), Some([2.0, 0.0, 0.0]));
        assert_eq!(at_or_end(&t, 9.0), Some([3.0, 0.0, 0.0]));
        assert_eq!(at_or_end(&Trajectory::default(), 1.0), None);
        let (m, rad) = error_at(&t, 1.5, [2.0, 4.0, 0.5]).unwrap();
        assert_eq!((m, rad), (4.0, 0.5));
        assert!(error_at(&t, 5.0, [0.0; 3]).is_none());
    }
}
