//! Wheel odometry (the seed's eqs. 4-6, heading taken at the arc's midpoint) and
//! gyrodometry (Algorithm 1).

use mbot_runtime::actor::{Actor, ActorError, BuildContext, TickContext};
use mbot_runtime::msg::{EncoderTicks, ImuSample, Pose2D, WheelSpeeds};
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

    /// Applies one encoder reading (eqs. 4-6); returns the heading change used.
    pub fn update(&mut self, left_delta: i32, right_delta: i32) -> f64 {
        self.update_with_heading(left_delta, right_delta, None)
    }

    /// Like [`Odometry::update`], but with the heading change taken from `dtheta_rad` when
    /// given (gyrodometry decides when).
    pub fn update_with_heading(
        &mut self,
        left_delta: i32,
        right_delta: i32,
        dtheta_rad: Option<f64>,
    ) -> f64 {
        let (ds, dtheta_odo) = self.arc(left_delta, right_delta);
        let dtheta = dtheta_rad.unwrap_or(dtheta_odo);
        let mid = self.theta_rad + 0.5 * dtheta;
        self.x_m += ds * mid.cos();
        self.y_m += ds * mid.sin();
        self.theta_rad = wrap(self.theta_rad + dtheta);
        dtheta
    }

    /// Travel and heading change of one reading (eq. 4). Counter-clockwise positive: the
    /// right wheel travelling further turns left.
    pub fn arc(&self, left_delta: i32, right_delta: i32) -> (f64, f64) {
        let sl = f64::from(left_delta) * self.meters_per_tick;
        let sr = f64::from(right_delta) * self.meters_per_tick;
        (0.5 * (sl + sr), (sr - sl) / self.wheelbase_m)
    }
}

/// Gyrodometry (Algorithm 1, after Borenstein): trust the gyro's heading change over the
/// wheels' only when the two disagree by more than a threshold, as when a bump or slip
/// throws the wheels off.
#[derive(Debug, Clone, PartialEq)]
pub struct Gyrodometry {
    pub threshold_rad: f64,
    last_yaw_rad: Option<f64>,
    /// Steps where the gyro was used.
    pub gyro_steps: u64,
}

impl Gyrodometry {
    pub fn new(threshold_rad: f64) -> Self {
        Self {
            threshold_rad,
            last_yaw_rad: None,
            gyro_steps: 0,
        }
    }

    /// The heading change to use for a step, given the odometry's and the gyro's new yaw.
    pub fn choose(&mut self, dtheta_odo: f64, yaw_rad: f64) -> f64 {
        let Some(last) = self.last_yaw_rad.replace(yaw_rad) else {
            return dtheta_odo;
        };
        let dtheta_gyro = wrap(yaw_rad - last);
        if (dtheta_gyro - dtheta_odo).abs() > self.threshold_rad {
            self.gyro_steps += 1;
            dtheta_gyro
        } else {
            dtheta_odo
        }
    }
}

pub fn wrap(a: f64) -> f64 {
    (a + core::f64::consts::PI).rem_euclid(2.0 * core::f64::consts::PI) - core::f64::consts::PI
}

struct OdometryActor {
    odometry: Odometry,
    gyro: Option<Gyrodometry>,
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
    /// Fuse the gyro (Algorithm 1) with the robot config's threshold.
    #[serde(default = "yes")]
    gyrodometry: bool,
}

fn yes() -> bool {
    true
}

pub fn build(ctx: &mut BuildContext) -> Result<Box<dyn Actor>, ActorError> {
    let p: Params = ctx.params()?;
    let g = &ctx.robot.geometry;
    Ok(Box::new(OdometryActor {
        odometry: Odometry::new(g.meters_per_tick(), g.wheelbase_m),
        gyro: p
            .gyrodometry
            .then(|| Gyrodometry::new(ctx.robot.odometry.gyro_threshold_rad)),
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
            let dtheta = match (&mut self.gyro, self.yaw_rad) {
                (Some(g), Some(yaw)) => Some(g.choose(dtheta_odo, yaw)),
                _ => None,
            };
            self.odometry
                .update_with_heading(e.left_delta, e.right_delta, dtheta);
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
    fn gyrodometry_takes_the_gyro_only_beyond_the_threshold() {
        let mut g = Gyrodometry::new(0.105);
        assert_eq!(g.choose(0.01, 0.0), 0.01, "no previous yaw: odometry");
        // The gyro agrees within the threshold: odometry.
        assert_eq!(g.choose(0.01, 0.05), 0.01);
        // A bump: the wheels say 0.2 rad, the gyro 0.02 rad.
        assert!((g.choose(0.2, 0.07) - 0.02).abs() < 1e-12);
        assert_eq!(g.gyro_steps, 1);
        // Across the +-pi seam the gyro's change is wrapped.
        let mut g = Gyrodometry::new(0.105);
        g.choose(0.0, 3.1);
        assert!((g.choose(0.5, -3.1) - (2.0 * core::f64::consts::PI - 6.2)).abs() < 1e-9);
    }

    #[test]
    fn a_gyro_heading_override_bends_the_path() {
        let mut o = Odometry::new(0.001, 0.2);
        o.update_with_heading(1000, 1000, Some(1.0));
        assert!((o.x_m - 0.5f64.cos()).abs() < 1e-12 && (o.theta_rad - 1.0).abs() < 1e-12);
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
