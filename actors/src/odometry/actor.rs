//! The odometry actor: encoders (and the IMU) in, the pose and the wheel speeds out.

use super::OdometryConfig;
use super::{Heading, HeadingFusion, Odometry};
use mbot_runtime::actor::{Actor, ActorError, BuildContext, TickContext};
use mbot_runtime::config::{Invalid, Validate};
use mbot_runtime::msg::{EncoderTicks, ImuSample, Pose2D, WheelSpeeds};
use mbot_runtime::{topics, Publisher, Subscriber};
use serde::Deserialize;

struct OdometryActor {
    odometry: Odometry,
    heading: HeadingFusion,
    encoders: Subscriber<EncoderTicks>,
    imu: Subscriber<ImuSample>,
    yaw_rad: Option<f64>,
    odometry_out: Publisher<Pose2D>,
    pose_out: Option<Publisher<Pose2D>>,
    speeds_out: Publisher<WheelSpeeds>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Params {
    /// Also publish the pose as the robot's best estimate (when nothing better runs).
    #[serde(default = "yes")]
    publish_pose: bool,
    /// Where heading changes come from: `wheels`, `gyrodometry` (Algorithm 1, the robot
    /// config's threshold) or `gyro` (bias-corrected gyro; the default).
    #[serde(default = "gyro")]
    heading: Heading,
}

impl Validate for Params {
    fn validate(&self) -> Result<(), Invalid> {
        Ok(())
    }
}

fn yes() -> bool {
    true
}

fn gyro() -> Heading {
    Heading::Gyro
}

pub fn build_odometry(ctx: &mut BuildContext) -> Result<Box<dyn Actor>, ActorError> {
    let p: Params = ctx.params()?;
    let g = &ctx.robot.geometry;
    Ok(Box::new(OdometryActor {
        odometry: Odometry::new(g.meters_per_tick(), g.wheelbase_m),
        heading: HeadingFusion::new(
            p.heading,
            ctx.robot.section::<OdometryConfig>()?.gyro_threshold_radps,
        ),
        encoders: ctx.bus.subscriber(topics::ENCODERS)?,
        imu: ctx.bus.subscriber(topics::IMU)?,
        yaw_rad: None,
        odometry_out: ctx.bus.publisher(topics::ODOMETRY)?,
        pose_out: if p.publish_pose {
            Some(ctx.bus.publisher(topics::POSE)?)
        } else {
            None
        },
        speeds_out: ctx.bus.publisher(topics::WHEEL_SPEEDS)?,
    }))
}

impl Actor for OdometryActor {
    fn name(&self) -> &str {
        "odometry"
    }

    fn tick(&mut self, _ctx: &TickContext) -> Result<(), ActorError> {
        if let Some(imu) = self.imu.latest()? {
            self.yaw_rad = Some(f64::from(imu.yaw_rad));
        }
        let mut last = None;
        while let Some(e) = self.encoders.receive()? {
            let (_, dtheta_odo) = self.odometry.arc(e.left_delta, e.right_delta);
            let still = e.left_delta == 0 && e.right_delta == 0;
            let dtheta =
                self.heading
                    .dtheta(e.stamp_ns as f64 * 1e-9, dtheta_odo, self.yaw_rad, still);
            self.odometry
                .update_with_heading(e.left_delta, e.right_delta, Some(dtheta));
            last = Some(*e);
        }
        let Some(e) = last else { return Ok(()) };
        let o = &self.odometry;
        let pose = Pose2D {
            stamp_ns: e.stamp_ns,
            x_m: o.x_m,
            y_m: o.y_m,
            theta_rad: o.theta_rad,
            utime_ref_ns: e.stamp_ns,
        };
        self.odometry_out.publish(&pose)?;
        if let Some(out) = &self.pose_out {
            out.publish(&pose)?;
        }
        if e.dt_ns > 0 {
            let per_s = o.meters_per_tick / (e.dt_ns as f64 * 1e-9);
            self.speeds_out.publish(&WheelSpeeds {
                stamp_ns: e.stamp_ns,
                left_mps: (f64::from(e.left_delta) * per_s) as f32,
                right_mps: (f64::from(e.right_delta) * per_s) as f32,
            })?;
        }
        Ok(())
    }
}
