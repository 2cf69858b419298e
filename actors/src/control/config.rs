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
        Ok(())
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
