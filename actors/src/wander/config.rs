//! The wanderer's settings (`[params.wander]`), all defaulted, checked before it starts.

use mbot_runtime::config::check::{non_negative, positive};
use mbot_runtime::config::{Invalid, Validate};
use serde::Deserialize;

/// `[params.wander]`. Every field has a default.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WanderConfig {
    /// Drive only while every return within the cone is farther than this. Default 0.25 m:
    /// a 0.5 m corridor's walls are 0.35 m away at 45 degrees from its axis.
    pub clearance_m: f64,
    /// Half-angle of the cone ahead that must be clear. Default 45 degrees.
    pub cone_half_angle_rad: f64,
    /// Returns shorter than this are not measurements (the LIDAR is blind nearer). 0.15 m.
    pub min_range_m: f64,
    /// The lane the robot's disc sweeps when driving straight must be clear for
    /// `lane_ahead_m` (default 0.5 m); its half-width is the robot's radius plus a margin
    /// (0.1 m + 0.05 m). The cone alone would let a wall just outside it graze the robot's
    /// side.
    pub lane_ahead_m: f64,
    /// A drive starts only where the lane is free this far (m; default 0.4): a drive that
    /// would stop a few centimetres on shows nothing new.
    pub start_lane_ahead_m: f64,
    pub robot_radius_m: f64,
    pub side_margin_m: f64,
    /// Fewer returns than this in the cone: cannot judge, do not drive. Default 5.
    pub min_returns: usize,
    pub speed_mps: f64,
    pub turn_radps: f64,
    /// Highest turn rate while turning toward a clear heading after a spin (rad/s).
    /// Default 0.5.
    pub search_turn_radps: f64,
    /// Turn rate per radian still to go toward that heading (1/s). Default 2.
    pub search_gain_per_s: f64,
    /// While driving, it turns toward the heading within this of straight ahead along
    /// which the lane is free the farthest (rad; default 0.35, 0 drives dead straight), at
    /// `search_gain_per_s` per radian, at most `steer_radps` (default 0.3): down a corridor
    /// it lines up with the walls instead of drifting into one and stopping.
    pub steer_window_rad: f64,
    pub steer_radps: f64,
    /// Lanes free beyond this count as free this far when steering (m; default 3).
    pub steer_far_m: f64,
    /// Spin durations are drawn uniformly from this range (s). Default [2, 6].
    pub spin_s: [f64; 2],
    /// Drive durations are drawn uniformly from this range (s). Default [2, 8].
    pub drive_s: [f64; 2],
    /// A scan older than this stops the robot (s). Default 0.5.
    pub scan_timeout_s: f64,
}

impl Default for WanderConfig {
    fn default() -> Self {
        Self {
            clearance_m: 0.2,
            cone_half_angle_rad: std::f64::consts::FRAC_PI_4,
            min_range_m: 0.15,
            lane_ahead_m: 0.2,
            start_lane_ahead_m: 0.4,
            robot_radius_m: 0.1,
            side_margin_m: 0.05,
            min_returns: 5,
            speed_mps: 0.15,
            turn_radps: 1.0,
            search_turn_radps: 0.5,
            search_gain_per_s: 2.0,
            steer_window_rad: 0.35,
            steer_radps: 0.3,
            steer_far_m: 3.0,
            spin_s: [2.0, 6.0],
            drive_s: [2.0, 8.0],
            scan_timeout_s: 0.5,
        }
    }
}

impl Validate for WanderConfig {
    fn validate(&self) -> Result<(), Invalid> {
        for (key, v) in [
            ("clearance_m", self.clearance_m),
            ("cone_half_angle_rad", self.cone_half_angle_rad),
            ("lane_ahead_m", self.lane_ahead_m),
            ("turn_radps", self.turn_radps),
            ("search_turn_radps", self.search_turn_radps),
            ("search_gain_per_s", self.search_gain_per_s),
            ("steer_far_m", self.steer_far_m),
            ("scan_timeout_s", self.scan_timeout_s),
        ] {
            positive(key, v)?;
        }
        for (key, v) in [
            ("speed_mps", self.speed_mps),
            ("steer_window_rad", self.steer_window_rad),
            ("steer_radps", self.steer_radps),
        ] {
            non_negative(key, v)?;
        }
        if self.start_lane_ahead_m.is_nan() || self.start_lane_ahead_m < self.lane_ahead_m {
            let message = format!(
                "must be at least lane_ahead_m ({}), got {}",
                self.lane_ahead_m, self.start_lane_ahead_m
            );
            return Err(Invalid::new("start_lane_ahead_m", message));
        }
        for (key, [min, max]) in [("spin_s", self.spin_s), ("drive_s", self.drive_s)] {
            non_negative(key, min)?;
            if !(max >= min && max.is_finite()) {
                let message = format!("must be [min, max] with min <= max, got [{min}, {max}]");
                return Err(Invalid::new(key, message));
            }
        }
        Ok(())
    }
}
