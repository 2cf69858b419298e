//! The control chain's sections of the robot config: the wheel PID (`[wheel_pid]`, Table II),
//! the velocity controller (`[velocity]`, Table III) and the waypoint motion controller
//! (`[motion]`). Every default is the seed report's value; the actors read them with
//! `RobotConfig::section`, so a bad value names the file, line and key.

use mbot_runtime::config::check::{non_negative, positive};
use mbot_runtime::config::{Invalid, RobotSection, Validate};
use mbot_runtime::duration::{positive_ns_from_s, saturating_ns_from_s};
use serde::Deserialize;

/// Table II.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WheelPidConfig {
    pub kp: f64,
    pub ki: f64,
    pub kd: f64,
    pub integrator_limit: f64,
    /// Low-pass time constant on the measured wheel speed. Table II's 0.5 s makes the wheel
    /// loop lag its own wheels by half a second; 0.1 s keeps the encoder noise out and
    /// tracks set points 1.5 times better on the simulator (see `mbot sim drive-square`).
    pub measured_filter_tau_s: f64,
    /// Low-pass time constant on the controller's output (Table II: 0.5 s; see above).
    pub output_filter_tau_s: f64,
}

impl Default for WheelPidConfig {
    fn default() -> Self {
        Self {
            kp: 2.0,
            ki: 0.05,
            kd: 0.05,
            integrator_limit: 1.0,
            measured_filter_tau_s: 0.1,
            output_filter_tau_s: 0.1,
        }
    }
}

/// Table III.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VelocityConfig {
    /// Proportional gain on the turn-rate error (measured by odometry), on top of the command.
    pub turn_kp: f64,
    /// Proportional gain on the forward-speed error; Table III leaves it at 0.
    pub fwd_kp: f64,
    /// Low-pass time constant on the forward command (bypassed when the command drops).
    pub fwd_filter_tau_s: f64,
}

impl Default for VelocityConfig {
    fn default() -> Self {
        Self {
            turn_kp: 0.7,
            fwd_kp: 0.0,
            fwd_filter_tau_s: 0.5,
        }
    }
}

/// The waypoint motion controller (the seed's section II-F, eqs. 8-12).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotionConfig {
    pub max_speed_mps: f64,
    pub max_turn_radps: f64,
    /// Heading gain k_w of eq. 12 (also used by the turn-in-place state).
    pub k_w: f64,
    /// Distance at which the speed command saturates (eq. 10).
    pub saturation_distance_m: f64,
    /// Trapezoidal ramp: the speed command rises at most this fast.
    pub max_accel_mps2: f64,
    /// STRAIGHT ends when |x - x_T| and |y - y_T| are both within this.
    pub arrive_radius_m: f64,
    /// The same for the path's last waypoint, where the robot should stop on the spot: the
    /// seed stopped within 0.10 m of its goal and ended its square about 0.15 m off.
    pub final_arrive_radius_m: f64,
    /// Slowest STRAIGHT speed, so the distance law does not crawl near the target forever.
    pub min_speed_mps: f64,
    /// TURN ends when the heading error is within this.
    pub turn_tolerance_rad: f64,
    /// A teleoperation command (`mbot drive`) is obeyed for this long after it arrived; with
    /// none newer, the robot stops (the deadman).
    pub teleop_timeout_s: f64,
    /// Which controller follows paths: the regulated pure pursuit (`"follower"`) or the
    /// seed's TURN/STRAIGHT machine (`"waypoints"`).
    pub controller: PathController,
    /// The follower's own settings (`[motion.follower]`); it shares the limits above.
    pub follower: FollowerConfig,
}

/// The controllers that can follow a path.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PathController {
    /// [`super::follower::PathFollower`].
    #[default]
    Follower,
    /// [`super::motion::MotionController`], the seed's section II-F.
    Waypoints,
}

impl PathController {
    pub fn as_str(self) -> &'static str {
        match self {
            PathController::Follower => "follower",
            PathController::Waypoints => "waypoints",
        }
    }
}

/// The regulated pure pursuit (`[motion.follower]`). Nav2's defaults are for robots of half
/// a metre at 0.5 m/s; these are scaled to the MBot's 0.2 m and 0.25 m/s.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FollowerConfig {
    /// The carrot is this many seconds of the current speed ahead on the path...
    pub lookahead_time_s: f64,
    /// ...but no nearer than this (standing, turning)...
    pub min_lookahead_m: f64,
    /// ...and no farther.
    pub max_lookahead_m: f64,
    /// Arcs tighter than this radius are driven slower, in proportion.
    pub regulated_min_radius_m: f64,
    /// Within this distance of an obstacle the speed falls in proportion to it.
    pub slow_within_m: f64,
    /// The regulations slow the robot no further than this.
    pub min_regulated_speed_mps: f64,
    /// Turn on the spot when the carrot lies further off the heading than this...
    pub rotate_to_path_rad: f64,
    /// ...until it lies within this.
    pub aligned_rad: f64,
    /// Slowest turn on the spot, so the last degrees do not take forever.
    pub min_turn_radps: f64,
    pub max_angular_accel_radps2: f64,
    /// How far ahead on the path the robot's nearest point is looked for.
    pub search_window_m: f64,
}

impl Default for FollowerConfig {
    fn default() -> Self {
        Self {
            lookahead_time_s: 1.0,
            min_lookahead_m: 0.15,
            max_lookahead_m: 0.5,
            regulated_min_radius_m: 0.25,
            slow_within_m: 0.15,
            min_regulated_speed_mps: 0.1,
            rotate_to_path_rad: 0.8,
            aligned_rad: 0.3,
            min_turn_radps: 0.3,
            max_angular_accel_radps2: 3.2,
            search_window_m: 1.0,
        }
    }
}

impl Validate for FollowerConfig {
    fn validate(&self) -> Result<(), Invalid> {
        for (key, v) in [
            ("lookahead_time_s", self.lookahead_time_s),
            ("min_lookahead_m", self.min_lookahead_m),
            ("max_lookahead_m", self.max_lookahead_m),
            ("regulated_min_radius_m", self.regulated_min_radius_m),
            ("rotate_to_path_rad", self.rotate_to_path_rad),
            ("aligned_rad", self.aligned_rad),
            ("max_angular_accel_radps2", self.max_angular_accel_radps2),
            ("search_window_m", self.search_window_m),
        ] {
            positive(key, v)?;
        }
        for (key, v) in [
            ("slow_within_m", self.slow_within_m),
            ("min_regulated_speed_mps", self.min_regulated_speed_mps),
            ("min_turn_radps", self.min_turn_radps),
        ] {
            non_negative(key, v)?;
        }
        let ordered = [
            ("min_lookahead_m", "max_lookahead_m"),
            ("aligned_rad", "rotate_to_path_rad"),
        ];
        let values = [
            (self.min_lookahead_m, self.max_lookahead_m),
            (self.aligned_rad, self.rotate_to_path_rad),
        ];
        for ((low_key, high_key), (low, high)) in ordered.into_iter().zip(values) {
            if low > high {
                let message = format!("must not exceed {high_key} ({high}), got {low}");
                return Err(Invalid::new(low_key, message));
            }
        }
        Ok(())
    }
}

impl Default for MotionConfig {
    fn default() -> Self {
        Self {
            max_speed_mps: 0.25,
            max_turn_radps: core::f64::consts::FRAC_PI_2,
            k_w: 2.0,
            saturation_distance_m: 1.0,
            max_accel_mps2: 0.5,
            arrive_radius_m: 0.10,
            final_arrive_radius_m: 0.02,
            min_speed_mps: 0.03,
            turn_tolerance_rad: 0.05,
            teleop_timeout_s: 0.5,
            controller: PathController::default(),
            follower: FollowerConfig::default(),
        }
    }
}

impl Validate for WheelPidConfig {
    fn validate(&self) -> Result<(), Invalid> {
        for (key, v) in [
            ("kp", self.kp),
            ("ki", self.ki),
            ("kd", self.kd),
            ("integrator_limit", self.integrator_limit),
            ("measured_filter_tau_s", self.measured_filter_tau_s),
            ("output_filter_tau_s", self.output_filter_tau_s),
        ] {
            non_negative(key, v)?;
        }
        Ok(())
    }
}

impl Validate for VelocityConfig {
    fn validate(&self) -> Result<(), Invalid> {
        non_negative("turn_kp", self.turn_kp)?;
        non_negative("fwd_kp", self.fwd_kp)?;
        non_negative("fwd_filter_tau_s", self.fwd_filter_tau_s)
    }
}

impl MotionConfig {
    /// The teleop deadman, as validated.
    pub fn teleop_timeout_ns(&self) -> u64 {
        saturating_ns_from_s(self.teleop_timeout_s)
    }
}

impl Validate for MotionConfig {
    fn validate(&self) -> Result<(), Invalid> {
        for (key, v) in [
            ("max_speed_mps", self.max_speed_mps),
            ("max_turn_radps", self.max_turn_radps),
            ("k_w", self.k_w),
            ("saturation_distance_m", self.saturation_distance_m),
            ("max_accel_mps2", self.max_accel_mps2),
            ("arrive_radius_m", self.arrive_radius_m),
            ("final_arrive_radius_m", self.final_arrive_radius_m),
            ("turn_tolerance_rad", self.turn_tolerance_rad),
        ] {
            positive(key, v)?;
        }
        positive_ns_from_s("teleop_timeout_s", self.teleop_timeout_s)?;
        non_negative("min_speed_mps", self.min_speed_mps)?;
        if self.min_speed_mps > self.max_speed_mps {
            let message = format!(
                "must not exceed max_speed_mps ({}), got {}",
                self.max_speed_mps, self.min_speed_mps
            );
            return Err(Invalid::new("min_speed_mps", message));
        }
        self.follower.validate().map_err(|e| e.within("follower"))
    }
}

impl RobotSection for WheelPidConfig {
    const NAME: &'static str = "wheel_pid";
}

impl RobotSection for VelocityConfig {
    const NAME: &'static str = "velocity";
}

impl RobotSection for MotionConfig {
    const NAME: &'static str = "motion";
}
