//! Commands and estimates of the robot's motion.

use super::{assert_no_padding, describe_fmt, Message};
use iceoryx2::prelude::ZeroCopySend;

/// Most poses a path carries.
pub const MAX_PATH_POSES: usize = 256;

/// Motor duty cycles in [-1, 1]; positive drives the wheel forward.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("mbot::MotorPwm")]
pub struct MotorPwm {
    pub stamp_ns: u64,
    pub left_duty: f32,
    pub right_duty: f32,
}
assert_no_padding!(MotorPwm, 16);

/// Wheel ground speeds (measured, or set points).
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("mbot::WheelSpeeds")]
pub struct WheelSpeeds {
    pub stamp_ns: u64,
    pub left_mps: f32,
    pub right_mps: f32,
}
assert_no_padding!(WheelSpeeds, 16);

/// A robot-frame velocity command.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("mbot::Twist")]
pub struct Twist {
    pub stamp_ns: u64,
    pub v_mps: f32,
    pub w_radps: f32,
}
assert_no_padding!(Twist, 16);

/// An operator's velocity command (`mbot drive`), obeyed only while fresh. `session` names
/// the drive it belongs to (the sender picks it), so a stop can end one drive without
/// refusing the next.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("mbot::TeleopTwist")]
pub struct TeleopTwist {
    pub stamp_ns: u64,
    pub v_mps: f32,
    pub w_radps: f32,
    pub session: u32,
    pub _reserved: u32,
}
assert_no_padding!(TeleopTwist, 24);

/// A pose in the plane. `utime_ref_ns` names the time of the odometry pose an estimate was
/// computed at, so a consumer can combine a slower estimate with odometry since then.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("mbot::Pose2D")]
pub struct Pose2D {
    pub stamp_ns: u64,
    pub x_m: f64,
    pub y_m: f64,
    pub theta_rad: f64,
    pub utime_ref_ns: u64,
}
assert_no_padding!(Pose2D, 40);

impl Pose2D {
    /// The pose `[x, y, theta]` at `stamp_ns`, computed from the odometry of `utime_ref_ns`.
    pub fn at(stamp_ns: u64, [x_m, y_m, theta_rad]: [f64; 3], utime_ref_ns: u64) -> Self {
        Self {
            stamp_ns,
            x_m,
            y_m,
            theta_rad,
            utime_ref_ns,
        }
    }
}

/// Waypoints for the motion controller.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("mbot::Path")]
pub struct Path {
    pub stamp_ns: u64,
    pub pose_count: u32,
    /// [`Path::FINAL_HEADING`]: the last waypoint's theta is the heading to end on; without
    /// it, the path ends on a place only. No other bit is used.
    pub flags: u32,
    /// x, y, theta of each waypoint.
    pub poses: [[f32; 3]; MAX_PATH_POSES],
    /// How close the way to each waypoint (from the one before, or from where the robot
    /// was for the first) comes to an obstacle the planner knows, m; infinite where it
    /// knows none. The follower slows where the way is narrow.
    pub clearance_m: [f32; MAX_PATH_POSES],
}
assert_no_padding!(Path, 16 + 16 * MAX_PATH_POSES);

impl Path {
    /// The flag of a path that ends on a heading.
    pub const FINAL_HEADING: u32 = 1;

    pub fn waypoints(&self) -> &[[f32; 3]] {
        &self.poses[..(self.pose_count as usize).min(MAX_PATH_POSES)]
    }

    /// The clearance of the way to each waypoint, as many as [`Path::waypoints`].
    pub fn clearances_m(&self) -> &[f32] {
        &self.clearance_m[..(self.pose_count as usize).min(MAX_PATH_POSES)]
    }

    /// The heading to end on, if the path carries one.
    pub fn final_heading_rad(&self) -> Option<f64> {
        let last = self.waypoints().last()?;
        (self.flags & Self::FINAL_HEADING != 0).then_some(f64::from(last[2]))
    }
}

unsafe impl Message for MotorPwm {
    fn describe(&self, out: &mut String) {
        describe_fmt(
            out,
            format_args!(
                "t={} left_duty={:.4} right_duty={:.4}",
                self.stamp_ns, self.left_duty, self.right_duty
            ),
        );
    }
    fn stamp_ns(&self) -> u64 {
        self.stamp_ns
    }
}

unsafe impl Message for WheelSpeeds {
    fn describe(&self, out: &mut String) {
        describe_fmt(
            out,
            format_args!(
                "t={} left_mps={:.4} right_mps={:.4}",
                self.stamp_ns, self.left_mps, self.right_mps
            ),
        );
    }
    fn stamp_ns(&self) -> u64 {
        self.stamp_ns
    }
}

unsafe impl Message for Twist {
    fn describe(&self, out: &mut String) {
        describe_fmt(
            out,
            format_args!(
                "t={} v_mps={:.4} w_radps={:.4}",
                self.stamp_ns, self.v_mps, self.w_radps
            ),
        );
    }
    fn stamp_ns(&self) -> u64 {
        self.stamp_ns
    }
}

unsafe impl Message for TeleopTwist {
    fn describe(&self, out: &mut String) {
        describe_fmt(
            out,
            format_args!(
                "t={} v_mps={:.4} w_radps={:.4} session={}",
                self.stamp_ns, self.v_mps, self.w_radps, self.session
            ),
        );
    }
    fn stamp_ns(&self) -> u64 {
        self.stamp_ns
    }
}

unsafe impl Message for Pose2D {
    fn describe(&self, out: &mut String) {
        describe_fmt(
            out,
            format_args!(
                "t={} x_m={:.4} y_m={:.4} theta_rad={:.4}",
                self.stamp_ns, self.x_m, self.y_m, self.theta_rad
            ),
        );
    }
    fn stamp_ns(&self) -> u64 {
        self.stamp_ns
    }
}

unsafe impl Message for Path {
    fn describe(&self, out: &mut String) {
        describe_fmt(
            out,
            format_args!("t={} poses={}", self.stamp_ns, self.pose_count),
        );
        for [x, y, th] in self.waypoints().iter().take(8) {
            describe_fmt(out, format_args!(" ({x:.2},{y:.2},{th:.2})"));
        }
        if self.pose_count > 8 {
            out.push_str(" ...");
        }
    }
    fn stamp_ns(&self) -> u64 {
        self.stamp_ns
    }
}
