//! Drive a square with the motion stack (control schedule, simulator) and measure how far
//! off it ends, how far it strays from the square, and how well the wheels follow.

use crate::error::{invalid, Context, Result};
use crate::evaluation::{errors_over_time, Trajectory};
use crate::harness::{self, RunEnd, RunWatch, Scenario};
use crate::pictures::{self, ErrorTrack};
use mbot_actors::control::{MotionConfig, PathController};
use mbot_runtime::geometry::{distance_to_polyline, relative_to};
use mbot_runtime::msg::MAX_PATH_POSES;
use mbot_runtime::{topics, Subscriber};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Wheel control: closed loop (PID on the feedforward) or open loop (calibration only).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WheelMode {
    Closed,
    Open,
}

impl WheelMode {
    /// As the wheel controller's `mode` parameter names it.
    pub fn as_str(self) -> &'static str {
        match self {
            WheelMode::Closed => "closed",
            WheelMode::Open => "open",
        }
    }
}

#[derive(Debug, Clone)]
pub struct Params {
    pub loops: u32,
    pub side_m: f64,
    pub mode: WheelMode,
    /// The path controller (`[motion] controller`); None keeps the robot config's.
    pub controller: Option<PathController>,
    pub seed: u64,
    /// Stand still this long before driving.
    pub settle_s: f64,
    /// Give up after this much simulated time.
    pub max_sim_s: f64,
    pub schedule: PathBuf,
    pub robot: PathBuf,
    /// Simulator settings, `key=value` as in `[params.driver_read]`.
    pub sim_settings: Vec<String>,
    /// The picture of the run; its error over time goes beside it, in NAME-error.png.
    pub plot: PathBuf,
}

/// What `mbot sim drive-square --json` prints (keys in the order printed).
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub collisions: u64,
    pub final_error_m: f64,
    pub finished: bool,
    pub loops: u32,
    pub max_cross_track_m: f64,
    /// The same on the straights only: farther than [`CORNER_ZONE_M`] from every corner.
    pub max_cross_track_straight_m: f64,
    /// How far the robot passed from a corner, at the worst of its passes.
    pub max_corner_offset_m: f64,
    pub controller: String,
    pub mode: String,
    pub odometry_final_error_m: f64,
    pub pictures: Vec<String>,
    pub plot: String,
    pub seed: u64,
    pub side_m: f64,
    pub sim_time_s: f64,
    pub wall_time_s: f64,
    pub wheel_speed_rmse_mps: f64,
}

/// Within this distance of a corner the robot is rounding it, not on a straight.
pub const CORNER_ZONE_M: f64 = 0.25;

/// The reference square's corners, counter-clockwise from the start, ending where it began.
pub fn square(side_m: f64) -> [[f64; 2]; 5] {
    [
        [0.0, 0.0],
        [side_m, 0.0],
        [side_m, side_m],
        [0.0, side_m],
        [0.0, 0.0],
    ]
}

/// How well the wheels follow their set points while driving: sums of squared errors.
#[derive(Default)]
struct SpeedError {
    sum_sq: f64,
    n: u64,
}

impl SpeedError {
    fn rmse_mps(&self) -> f64 {
        if self.n > 0 {
            (self.sum_sq / self.n as f64).sqrt()
        } else {
            0.0
        }
    }
}

/// What the run gathered, on the simulator's clock, in the start's frame.
struct Driven {
    truth: Trajectory,
    odometry: Trajectory,
    speed: SpeedError,
    end: RunEnd,
}

pub fn run(params: &Params) -> Result<Report> {
    if !(params.side_m > 0.0 && params.side_m.is_finite()) || params.loops == 0 {
        invalid!("--side must be positive and --loops at least 1");
    }
    let corners = square(params.side_m);
    let waypoints = (params.loops as usize) * 4;
    if waypoints > MAX_PATH_POSES {
        invalid!(
            "{} loops need {waypoints} waypoints; a path carries at most {MAX_PATH_POSES}",
            params.loops
        );
    }
    let mut scenario = Scenario::load(&params.schedule, &params.robot, params.seed)?;
    scenario.set_param("wheel_control", "mode", params.mode.as_str())?;
    if let Some(c) = params.controller {
        scenario.set_robot("motion", "controller", c.as_str());
    }
    let controller = scenario.robot.section::<MotionConfig>()?.controller;
    scenario.apply_settings("driver_read", &params.sim_settings)?;
    let run = drive(&scenario, params, &corners, waypoints)?;
    report(params, controller, &corners, run)
}

fn drive(
    scenario: &Scenario,
    params: &Params,
    corners: &[[f64; 2]; 5],
    waypoints: usize,
) -> Result<Driven> {
    let (bus, mut lockstep) = scenario.start()?;
    let truth_sub = bus.subscriber(topics::TRUE_POSE)?;
    let odometry_sub = bus.subscriber(topics::ODOMETRY)?;
    let setpoints = bus.subscriber(topics::WHEEL_SPEED_CMD)?;
    let measured = bus.subscriber(topics::WHEEL_SPEEDS)?;
    let watch = RunWatch::new(&bus)?;
    let paths = bus.publisher(topics::PATH)?;

    let wall = Instant::now();
    harness::settle(&mut lockstep, params.settle_s)?;
    let start = truth_sub
        .latest()?
        .map(|p| [p.x_m, p.y_m, p.theta_rad])
        .context("the simulator published no ground truth")?;
    // Corners in the robot's start frame, then into the world.
    let (c, s) = (start[2].cos(), start[2].sin());
    let world_corners = (0..waypoints).map(|i| {
        let [cx, cy] = corners[1 + i % 4];
        [start[0] + c * cx - s * cy, start[1] + s * cx + c * cy]
    });
    harness::send_path(&paths, waypoints, world_corners)?;

    let (mut truth, mut odometry) = (Trajectory::default(), Trajectory::default());
    let mut speed = SpeedError::default();
    let end = harness::run_until_rest(lockstep, watch, params.max_sim_s, wall, || {
        while let Some(p) = truth_sub.receive()? {
            let pose = relative_to(start, [p.x_m, p.y_m, p.theta_rad]);
            truth.push(p.stamp_ns as f64 * 1e-9, pose);
        }
        harness::receive_poses(&odometry_sub, &mut odometry)?;
        add_speed_error(&setpoints, &measured, &mut speed)
    })?;
    Ok(Driven {
        truth,
        odometry,
        speed,
        end,
    })
}

/// Adds the wheels' latest error against their set points, while they are set to move.
fn add_speed_error(
    setpoints: &Subscriber<mbot_runtime::msg::WheelSpeeds>,
    measured: &Subscriber<mbot_runtime::msg::WheelSpeeds>,
    speed: &mut SpeedError,
) -> Result<()> {
    if let (Some(sp), Some(m)) = (setpoints.latest()?, measured.latest()?) {
        if sp.left_mps != 0.0 || sp.right_mps != 0.0 {
            speed.sum_sq += f64::from(sp.left_mps - m.left_mps).powi(2)
                + f64::from(sp.right_mps - m.right_mps).powi(2);
            speed.n += 2;
        }
    }
    Ok(())
}

/// The worst of the robot's passes by a corner: each run of poses within the corner zone
/// is one pass, and its nearest pose says how far off the corner it went.
fn max_corner_offset_m(points: &[[f64; 3]], corners: &[[f64; 2]]) -> f64 {
    let mut worst: f64 = 0.0;
    for c in corners {
        let mut pass = f64::INFINITY;
        for p in points {
            let d = (p[0] - c[0]).hypot(p[1] - c[1]);
            if d <= CORNER_ZONE_M {
                pass = pass.min(d);
            } else if pass.is_finite() {
                worst = worst.max(pass);
                pass = f64::INFINITY;
            }
        }
        if pass.is_finite() {
            worst = worst.max(pass);
        }
    }
    worst
}

fn report(
    params: &Params,
    controller: PathController,
    corners: &[[f64; 2]; 5],
    run: Driven,
) -> Result<Report> {
    let Driven {
        truth, odometry, ..
    } = &run;
    let end_truth = *truth.poses.last().context("no ground truth")?;
    let end_odometry = *odometry.poses.last().context("no odometry")?;
    // Off the reference square, over time (a distance: no heading).
    let cross_track: Vec<[f64; 3]> = truth
        .t_s
        .iter()
        .zip(&truth.poses)
        .map(|(&t, p)| [t, distance_to_polyline([p[0], p[1]], corners), f64::NAN])
        .collect();
    let max_cross_track_m = cross_track.iter().map(|r| r[1]).fold(0.0, f64::max);
    let on_straights = truth.poses.iter().zip(&cross_track).filter(|(p, _)| {
        corners
            .iter()
            .all(|c| (p[0] - c[0]).hypot(p[1] - c[1]) > CORNER_ZONE_M)
    });
    let max_cross_track_straight_m = on_straights.map(|(_, r)| r[1]).fold(0.0, f64::max);

    plot(&params.plot, corners, &truth.poses, &odometry.poses)?;
    // Odometry and truth share the start frame and the simulator's clock.
    let odometry_errors = errors_over_time(odometry, truth, f64::INFINITY);
    let error_png = pictures::error_picture_path(&params.plot);
    pictures::save_error_plot(
        &error_png,
        &[
            ErrorTrack::new("cross-track", &cross_track, pictures::REFERENCE_RGB),
            ErrorTrack::new("odometry", &odometry_errors, pictures::ODOMETRY_RGB),
        ],
        &[],
    )?;
    Ok(Report {
        collisions: run.end.collisions,
        final_error_m: end_truth[0].hypot(end_truth[1]),
        finished: run.end.finished,
        loops: params.loops,
        max_cross_track_m,
        max_cross_track_straight_m,
        max_corner_offset_m: max_corner_offset_m(&truth.poses, &corners[1..]),
        controller: controller.as_str().to_string(),
        mode: params.mode.as_str().to_string(),
        odometry_final_error_m: (end_odometry[0] - end_truth[0])
            .hypot(end_odometry[1] - end_truth[1]),
        pictures: [&params.plot, &error_png]
            .iter()
            .map(|p| p.display().to_string())
            .collect(),
        plot: params.plot.display().to_string(),
        seed: params.seed,
        side_m: params.side_m,
        sim_time_s: run.end.sim_s,
        wall_time_s: run.end.wall_s,
        wheel_speed_rmse_mps: run.speed.rmse_mps(),
    })
}

fn plot(
    path: &Path,
    corners: &[[f64; 2]],
    truth: &[[f64; 3]],
    odometry: &[[f64; 3]],
) -> Result<()> {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_square_closes_where_it_began() {
        let s = square(2.0);
        assert_eq!(s[0], s[4]);
        assert_eq!(s[2], [2.0, 2.0]);
        let e = SpeedError { sum_sq: 0.08, n: 2 };
        assert!((e.rmse_mps() - 0.2).abs() < 1e-12);
        assert_eq!(SpeedError::default().rmse_mps(), 0.0);
    }

    #[test]
    fn each_pass_by_a_corner_counts_and_the_worst_is_reported() {
        let corner = [[1.0, 0.0]];
        // Two passes: 0.02 m off, then 0.07 m off, with a stretch away between.
        let track = [
            [0.8, 0.02, 0.0],
            [1.0, 0.02, 0.0],
            [1.0, 0.5, 0.0],
            [1.07, 0.0, 0.0],
            [1.2, 0.0, 0.0],
        ];
        assert!((max_corner_offset_m(&track, &corner) - 0.07).abs() < 1e-12);
        assert_eq!(max_corner_offset_m(&track[2..3], &corner), 0.0);
    }
}
