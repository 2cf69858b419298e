//! Hand-built worlds for the actor tests: rooms as grids, scans cast in them, maps sent on
//! the wire, so each test states its whole input.

use mbot_runtime::msg::Pose2D;

/// A pose message with its reference time at its stamp.
pub fn pose(stamp_ns: u64, x_m: f64, y_m: f64, theta_rad: f64) -> Pose2D {
    Pose2D {
        stamp_ns,
        x_m,
        y_m,
        theta_rad,
        utime_ref_ns: stamp_ns,
    }
}
