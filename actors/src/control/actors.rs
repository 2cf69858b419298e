//! Thin actor wrappers of the controllers: read topics, call, publish.

use super::config::{MotionConfig, PathController};
use super::follower::PathFollower;
use super::motion::MotionController;
use super::teleop::{Select, Teleop};
use super::velocity::VelocityController;
use super::wheel::{WheelController, WheelMode};
use crate::command::CommandInbox;
use crate::odometry::{compose_delta, OdometryHistory};
use mbot_runtime::actor::{Actor, ActorError, BuildContext, TickContext};
use mbot_runtime::config::{Invalid, Validate};
use mbot_runtime::duration::positive_ns_from_s;
use mbot_runtime::msg::{CommandKind, MotorPwm, Path, Pose2D, TeleopTwist, Twist, WheelSpeeds};
use mbot_runtime::{topics, Publisher, Subscriber};
use serde::Deserialize;

/// The step the controllers are discretized for: the executor's period.
fn period_s(ctx: &TickContext) -> f64 {
    if ctx.period_ns > 0 {
        ctx.period_ns as f64 * 1e-9
    } else {
        0.02
    }
}

fn no_params(ctx: &BuildContext) -> Result<(), ActorError> {
    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Empty {}
    impl Validate for Empty {
        fn validate(&self) -> Result<(), Invalid> {
            Ok(())
        }
    }
    ctx.params::<Empty>().map(|_| ())
}

/// Nominal step for building filters; the actors assume the schedule's 50 Hz chain.
const NOMINAL_DT_S: f64 = 0.02;

/// The controller `[motion] controller` picks (boxed once at build: each holds a whole
/// path).
enum PathDriver {
    Follower(Box<PathFollower>),
    Waypoints(Box<MotionController>),
}

impl PathDriver {
    fn new(m: &MotionConfig) -> Self {
        match m.controller {
            PathController::Follower => Self::Follower(Box::new(PathFollower::new(m))),
            PathController::Waypoints => Self::Waypoints(Box::new(MotionController::new(m))),
        }
    }

    fn set_path(&mut self, path: &Path, pose: [f64; 3]) {
        match self {
            Self::Follower(f) => f.set_path(
                path.waypoints(),
                path.clearances_m(),
                pose,
                path.final_heading_rad(),
            ),
            Self::Waypoints(c) => c.set_path(path.waypoints(), pose),
        }
    }

    fn stop(&mut self) {
        match self {
            Self::Follower(f) => f.stop(),
            Self::Waypoints(c) => c.stop(),
        }
    }

    fn resume(&mut self, pose: [f64; 3]) {
        match self {
            Self::Follower(f) => f.resume(pose),
            Self::Waypoints(c) => c.resume(pose),
        }
    }

    fn update(&mut self, pose: [f64; 3], dt_s: f64) -> (f64, f64) {
        match self {
            // No map reaches the control chain: the path says how narrow its way is.
            Self::Follower(f) => f.update(pose, f64::INFINITY, dt_s),
            Self::Waypoints(c) => c.update(pose, dt_s),
        }
    }
}

struct MotionControl {
    controller: PathDriver,
    teleop: Teleop,
    commands: CommandInbox,
    teleop_in: Subscriber<TeleopTwist>,
    paths: Subscriber<Path>,
    poses: Subscriber<Pose2D>,
    odometry_in: Subscriber<Pose2D>,
    history: OdometryHistory,
    estimate: Option<Pose2D>,
    odometry: Option<[f64; 3]>,
    /// When the last stop command came: a path planned before it (still in flight then) is
    /// not driven.
    stopped_ns: u64,
    out: Publisher<Twist>,
}

impl MotionControl {
    /// The best pose now: the latest estimate (SLAM, or odometry itself) carried forward by
    /// the odometry since the time it was computed at, so a slow estimate is not stale.
    fn pose(&self) -> Option<[f64; 3]> {
        let estimate = self.estimate?;
        let at_estimate = [estimate.x_m, estimate.y_m, estimate.theta_rad];
        match (self.odometry, self.history.at(estimate.utime_ref_ns)) {
            (Some(now), Some(then)) => Some(compose_delta(
                at_estimate,
                [then.x_m, then.y_m, then.theta_rad],
                now,
            )),
            _ => Some(at_estimate),
        }
    }
}

pub fn build_motion_control(ctx: &mut BuildContext) -> Result<Box<dyn Actor>, ActorError> {
    no_params(ctx)?;
    let m: MotionConfig = ctx.robot.section()?;
    let m = &m;
    Ok(Box::new(MotionControl {
        controller: PathDriver::new(m),
        teleop: Teleop::new(m.teleop_timeout_ns(), m.max_speed_mps, m.max_turn_radps),
        commands: CommandInbox::new(ctx.bus, ctx.actor)?,
        teleop_in: ctx.bus.subscriber(topics::TELEOP)?,
        paths: ctx.bus.subscriber(topics::PATH)?,
        poses: ctx.bus.subscriber(topics::POSE)?,
        odometry_in: ctx.bus.subscriber(topics::ODOMETRY)?,
        history: OdometryHistory::new(),
        estimate: None,
        odometry: None,
        stopped_ns: 0,
        out: ctx.bus.publisher(topics::CMD_VEL)?,
    }))
}

impl Actor for MotionControl {
    fn name(&self) -> &str {
        "motion_control"
    }

    fn tick(&mut self, ctx: &TickContext) -> Result<(), ActorError> {
        let now = ctx.now_ns();
        self.commands.take(now, |kind| match kind {
            CommandKind::Stop => {
                self.controller.stop();
                self.teleop.stop(now);
                self.stopped_ns = now;
                true
            }
            _ => false,
        })?;
        while let Some(t) = self.teleop_in.receive()? {
            self.teleop
                .receive(f64::from(t.v_mps), f64::from(t.w_radps), t.session, now);
        }
        if let Some(pose) = self.history.receive(&self.odometry_in)? {
            self.odometry = Some(pose);
        }
        if let Some(p) = self.poses.latest()? {
            self.estimate = Some(*p);
        }
        let pose = self.pose();
        if let Some(pose) = pose {
            if let Some(path) = self.paths.latest()? {
                if path.stamp_ns >= self.stopped_ns {
                    self.controller.set_path(&path, pose);
                }
            }
        }
        let (v, w) = match (self.teleop.select(now), pose) {
            (Select::Teleop { v_mps, w_radps }, _) => (v_mps, w_radps),
            (Select::Released, Some(pose)) => {
                self.controller.resume(pose);
                self.controller.update(pose, period_s(ctx))
            }
            (Select::Follow, Some(pose)) => self.controller.update(pose, period_s(ctx)),
            // Teleoperation ended before any pose: stop at once rather than on the velocity
            // controller's own timeout.
            (Select::Released, None) => (0.0, 0.0),
            (Select::Follow, None) => return Ok(()),
        };
        self.out.publish(&Twist {
            stamp_ns: now,
            v_mps: v as f32,
            w_radps: w as f32,
        })?;
        Ok(())
    }
}

struct VelocityControl {
    controller: VelocityController,
    timeout_ns: u64,
    commands: Subscriber<Twist>,
    measured: Subscriber<WheelSpeeds>,
    wheelbase_m: f64,
    last_command: Option<Twist>,
    last_measured: (f64, f64),
    out: Publisher<WheelSpeeds>,
}

pub fn build_velocity_control(ctx: &mut BuildContext) -> Result<Box<dyn Actor>, ActorError> {
    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Params {
        /// A command older than this is a stop.
        #[serde(default = "default_timeout_s")]
        command_timeout_s: f64,
    }
    fn default_timeout_s() -> f64 {
        0.5
    }
    impl Validate for Params {
        fn validate(&self) -> Result<(), Invalid> {
            positive_ns_from_s("command_timeout_s", self.command_timeout_s).map(drop)
        }
    }
    let p: Params = ctx.params()?;
    let wheelbase_m = ctx.robot.geometry.wheelbase_m;
    Ok(Box::new(VelocityControl {
        controller: VelocityController::new(&ctx.robot.section()?, wheelbase_m, NOMINAL_DT_S),
        timeout_ns: positive_ns_from_s("command_timeout_s", p.command_timeout_s)
            .map_err(|e| ctx.refused(e))?,
        commands: ctx.bus.subscriber(topics::CMD_VEL)?,
        measured: ctx.bus.subscriber(topics::WHEEL_SPEEDS)?,
        wheelbase_m,
        last_command: None,
        last_measured: (0.0, 0.0),
        out: ctx.bus.publisher(topics::WHEEL_SPEED_CMD)?,
    }))
}

impl Actor for VelocityControl {
    fn name(&self) -> &str {
        "velocity_control"
    }

    fn tick(&mut self, ctx: &TickContext) -> Result<(), ActorError> {
        if let Some(c) = self.commands.latest()? {
            self.last_command = Some(*c);
        }
        if let Some(m) = self.measured.latest()? {
            self.last_measured = (f64::from(m.left_mps), f64::from(m.right_mps));
        }
        let now = ctx.now_ns();
        let (v, w) = match self.last_command {
            Some(c) if now.saturating_sub(c.stamp_ns) <= self.timeout_ns => {
                (f64::from(c.v_mps), f64::from(c.w_radps))
            }
            _ => (0.0, 0.0),
        };
        let (ml, mr) = self.last_measured;
        let (mv, mw) = (0.5 * (ml + mr), (mr - ml) / self.wheelbase_m);
        let (l, r) = if v == 0.0 && w == 0.0 {
            self.controller.reset();
            (0.0, 0.0)
        } else {
            self.controller.update(v, w, mv, mw)
        };
        self.out.publish(&WheelSpeeds {
            stamp_ns: now,
            left_mps: l as f32,
            right_mps: r as f32,
        })?;
        Ok(())
    }
}

struct WheelControl {
    controller: WheelController,
    setpoints: Subscriber<WheelSpeeds>,
    measured: Subscriber<WheelSpeeds>,
    setpoint: (f64, f64),
    last_measured: (f64, f64),
    out: Publisher<MotorPwm>,
}

pub fn build_wheel_control(ctx: &mut BuildContext) -> Result<Box<dyn Actor>, ActorError> {
    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Params {
        #[serde(default = "closed")]
        mode: WheelMode,
    }
    fn closed() -> WheelMode {
        WheelMode::Closed
    }
    impl Validate for Params {
        fn validate(&self) -> Result<(), Invalid> {
            Ok(())
        }
    }
    let p: Params = ctx.params()?;
    let r = ctx.robot;
    Ok(Box::new(WheelControl {
        controller: WheelController::new(p.mode, &r.motors, &r.section()?, NOMINAL_DT_S),
        setpoints: ctx.bus.subscriber(topics::WHEEL_SPEED_CMD)?,
        measured: ctx.bus.subscriber(topics::WHEEL_SPEEDS)?,
        setpoint: (0.0, 0.0),
        last_measured: (0.0, 0.0),
        out: ctx.bus.publisher(topics::MOTOR_PWM)?,
    }))
}

impl Actor for WheelControl {
    fn name(&self) -> &str {
        "wheel_control"
    }

    fn tick(&mut self, ctx: &TickContext) -> Result<(), ActorError> {
        if let Some(s) = self.setpoints.latest()? {
            self.setpoint = (f64::from(s.left_mps), f64::from(s.right_mps));
        }
        if let Some(m) = self.measured.latest()? {
            self.last_measured = (f64::from(m.left_mps), f64::from(m.right_mps));
        }
        let (l, r) = self
            .controller
            .update(self.setpoint, self.last_measured, period_s(ctx));
        let now = ctx.now_ns();
        self.out.publish(&MotorPwm {
            stamp_ns: now,
            left_duty: l as f32,
            right_duty: r as f32,
        })?;
        Ok(())
    }

    fn start(&mut self, _ctx: &TickContext) -> Result<(), ActorError> {
        self.controller.reset();
        Ok(())
    }
}
