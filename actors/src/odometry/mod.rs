//! Wheel odometry: the seed's eqs. 4-6 with the heading taken at the arc's midpoint.

use mbot_runtime::actor::{Actor, ActorError, BuildContext, TickContext};
use mbot_runtime::msg::{EncoderTicks, Pose2D};
use mbot_runtime::{topics, Publisher, Subscriber};
use serde::Deserialize;

/// Integrates wheel travel into a pose.
#[derive(Debug, Clone, PartialEq)]
pub struct Odometry {
    pub meters_per_tick: f64,
    pub wheelbase_m: f64,
    pub x_m: f64,
    pub y_m: f64,
    pub theta_rad: f64,
}

impl Odometry {
    pub fn new(meters_per_tick: f64, wheelbase_m: f64) -> Self {
        Self {
            meters_per_tick,
            wheelbase_m,
            x_m: 0.0,
            y_m: 0.0,
            theta_rad: 0.0,
        }
    }

    /// Applies one encoder reading; returns the heading change.
    pub fn update(&mut self, left_delta: i32, right_delta: i32) -> f64 {
        let sl = f64::from(left_delta) * self.meters_per_tick;
        let sr = f64::from(right_delta) * self.meters_per_tick;
        let ds = 0.5 * (sl + sr);
        // Counter-clockwise positive: the right wheel travelling further turns left.
        let dtheta = (sr - sl) / self.wheelbase_m;
        let mid = self.theta_rad + 0.5 * dtheta;
        self.x_m += ds * mid.cos();
        self.y_m += ds * mid.sin();
        self.theta_rad = wrap(self.theta_rad + dtheta);
        dtheta
    }
}

fn wrap(a: f64) -> f64 {
    (a + core::f64::consts::PI).rem_euclid(2.0 * core::f64::consts::PI) - core::f64::consts::PI
}

struct OdometryActor {
    odometry: Odometry,
    encoders: Subscriber<EncoderTicks>,
    odometry_out: Publisher<Pose2D>,
    pose_out: Option<Publisher<Pose2D>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Params {
    /// Also publish the pose as the robot's best estimate (when nothing better runs).
    #[serde(default = "yes")]
    publish_pose: bool,
}

fn yes() -> bool {
    true
}

pub fn build(ctx: &mut BuildContext) -> Result<Box<dyn Actor>, ActorError> {
    let p: Params = ctx.params()?;
    let g = &ctx.robot.geometry;
    Ok(Box::new(OdometryActor {
        odometry: Odometry::new(g.meters_per_tick(), g.wheelbase_m),
        encoders: ctx.bus.subscriber(topics::ENCODERS)?,
        odometry_out: ctx.bus.publisher(topics::ODOMETRY)?,
        pose_out: if p.publish_pose {
            Some(ctx.bus.publisher(topics::POSE)?)
        } else {
            None
        },
    }))
}

impl Actor for OdometryActor {
    fn name(&self) -> &str {
        "odometry"
    }

    fn tick(&mut self, _ctx: &TickContext) -> Result<(), ActorError> {
        let mut stamp = None;
        while let Some(e) = self.encoders.receive()? {
            self.odometry.update(e.left_delta, e.right_delta);
            stamp = Some(e.stamp_ns);
        }
        let Some(stamp_ns) = stamp else { return Ok(()) };
        let o = &self.odometry;
        let pose = Pose2D {
            stamp_ns,
            x_m: o.x_m,
            y_m: o.y_m,
            theta_rad: o.theta_rad,
            utime_ref_ns: stamp_ns,
        };
        self.odometry_out.publish(&pose)?;
        if let Some(out) = &self.pose_out {
            out.publish(&pose)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn straight_travel_moves_along_the_heading() {
        let mut o = Odometry::new(0.001, 0.16);
        for _ in 0..10 {
            o.update(100, 100);
        }
        assert!((o.x_m - 1.0).abs() < 1e-12);
        assert_eq!(o.y_m, 0.0);
        assert_eq!(o.theta_rad, 0.0);
    }

    #[test]
    fn opposite_wheels_turn_in_place_counter_clockwise() {
        let mut o = Odometry::new(0.001, 0.16);
        // dtheta = 2 s / b: each wheel travelling pi b / 4 makes a quarter turn.
        let quarter = (core::f64::consts::PI * 0.16 / 4.0 / 0.001) as i32;
        let dtheta = o.update(-quarter, quarter);
        assert!(
            (dtheta - core::f64::consts::FRAC_PI_2).abs() < 0.01,
            "{dtheta}"
        );
        assert!(o.x_m.abs() < 1e-12 && o.y_m.abs() < 1e-12);
    }

    #[test]
    fn an_arc_uses_the_midpoint_heading() {
        let mut o = Odometry::new(0.001, 0.2);
        o.update(900, 1100);
        // ds = 1.0, dtheta = 1.0: x = cos(0.5), y = sin(0.5).
        assert!((o.x_m - 0.5f64.cos()).abs() < 1e-12);
        assert!((o.y_m - 0.5f64.sin()).abs() < 1e-12);
        assert!((o.theta_rad - 1.0).abs() < 1e-12);
    }
}
