//! The robot config (`configs/robots/*.toml`): geometry, motor calibration and gains.
//! Every default is the seed report's value (wheelbase, Tables I-III).

use super::check::{finite, non_negative, positive};
use super::{
    find_key_line, load_toml, locate_key, parse_toml, BridgeConfig, ConfigError, Invalid, Validate,
};
use serde::Deserialize;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Everything the stack needs to know of one robot.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    /// Names the robot's topics: `mbot/<name>/<topic>`.
    pub name: String,
    #[serde(default)]
    pub geometry: GeometryConfig,
    #[serde(default)]
    pub motors: MotorCalibration,
    #[serde(default)]
    pub wheel_pid: WheelPidConfig,
    #[serde(default)]
    pub velocity: VelocityConfig,
    #[serde(default)]
    pub odometry: OdometryConfig,
    #[serde(default)]
    pub motion: MotionConfig,
    /// The BeagleBone Blue's devices, kept as written: the board's driver owns the
    /// section's type and reads it with [`RobotConfig::section`] (absent on other platforms).
    #[serde(default)]
    pub bbb: Option<toml::Table>,
    /// How `mbot bridge` reaches the network.
    #[serde(default)]
    pub bridge: BridgeConfig,
    /// The file and text the config was read from, for errors in sections that other
    /// crates read later (None for a config made in code).
    #[serde(skip)]
    pub source: Option<ConfigSource>,
}

/// Where a config came from: its path and its text.
#[derive(Clone, PartialEq)]
pub struct ConfigSource {
    pub path: PathBuf,
    pub text: Arc<str>,
}

impl std::fmt::Debug for ConfigSource {
    // The path says which file; the text would drown every debug print of the config.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "ConfigSource({})", self.path.display())
    }
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GeometryConfig {
    pub wheelbase_m: f64,
    pub wheel_diameter_m: f64,
    pub gear_ratio: f64,
    /// Encoder counts per motor-shaft revolution.
    pub encoder_counts_per_rev: f64,
}

impl Default for GeometryConfig {
    fn default() -> Self {
        Self {
            wheelbase_m: 0.1584,
            wheel_diameter_m: 0.084,
            gear_ratio: 78.0,
            encoder_counts_per_rev: 20.0,
        }
    }
}

impl GeometryConfig {
    /// Wheel travel per encoder count.
    pub fn meters_per_tick(&self) -> f64 {
        core::f64::consts::PI * self.wheel_diameter_m
            / (self.gear_ratio * self.encoder_counts_per_rev)
    }
}

/// The inverse motor map of the seed's eq. 3: duty = slope * v + intercept, per direction.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WheelCalibration {
    pub slope_fwd: f64,
    pub intercept_fwd: f64,
    pub slope_rev: f64,
    pub intercept_rev: f64,
}

impl WheelCalibration {
    /// Symmetric about the speed axis, as the seed's calibration curves are.
    pub const fn symmetric(slope: f64, intercept: f64) -> Self {
        Self {
            slope_fwd: slope,
            intercept_fwd: intercept,
            slope_rev: slope,
            intercept_rev: -intercept,
        }
    }

    /// The duty that drives the wheel at `v_mps` (0 for 0: the deadband is never commanded).
    pub fn duty_for(&self, v_mps: f64) -> f64 {
        if v_mps > 0.0 {
            self.slope_fwd * v_mps + self.intercept_fwd
        } else if v_mps < 0.0 {
            self.slope_rev * v_mps + self.intercept_rev
        } else {
            0.0
        }
    }
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotorCalibration {
    pub left: WheelCalibration,
    pub right: WheelCalibration,
}

impl Default for MotorCalibration {
    /// Table I, first robot.
    fn default() -> Self {
        Self {
            left: WheelCalibration::symmetric(1.02867, 0.09117),
            right: WheelCalibration::symmetric(1.1124, 0.08181),
        }
    }
}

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

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OdometryConfig {
    /// Gyrodometry switches to the gyro when the turn rates differ by more than this.
    pub gyro_threshold_radps: f64,
}

impl Default for OdometryConfig {
    fn default() -> Self {
        Self {
            gyro_threshold_radps: 0.105,
        }
    }
}

impl RobotConfig {
    /// Loads and checks a robot config.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let (mut config, text): (RobotConfig, String) = load_toml(path)?;
        config.validate(path, &text)?;
        config.source = Some(ConfigSource {
            path: path.to_path_buf(),
            text: text.into(),
        });
        Ok(config)
    }

    /// Parses and checks robot config text (as if read from `path`): a config kept elsewhere,
    /// such as the one a recording carries.
    pub fn parse(path: &Path, text: &str) -> Result<Self, ConfigError> {
        let mut config: RobotConfig = parse_toml(path, text)?;
        config.validate(path, text)?;
        config.source = Some(ConfigSource {
            path: path.to_path_buf(),
            text: text.into(),
        });
        Ok(config)
    }

    /// A config with every default, for tests and the simulator.
    pub fn with_name(name: &str) -> Self {
        Self {
            name: name.to_string(),
            geometry: GeometryConfig::default(),
            motors: MotorCalibration::default(),
            wheel_pid: WheelPidConfig::default(),
            velocity: VelocityConfig::default(),
            odometry: OdometryConfig::default(),
            motion: MotionConfig::default(),
            bbb: None,
            bridge: BridgeConfig::default(),
            source: None,
        }
    }

    fn validate(&self, path: &Path, text: &str) -> Result<(), ConfigError> {
        let located = |table: &str, e: Invalid| {
            let (key, line) = if table.is_empty() {
                (e.key.clone(), find_key_line(text, "", &e.key))
            } else {
                let line = locate_key(text, table, &e.key).unwrap_or(1);
                (format!("{table}.{}", e.key), line)
            };
            ConfigError::Invalid {
                path: path.to_path_buf(),
                line,
                key,
                message: e.message,
            }
        };
        if let Err(e) = crate::bus::validate_name(&self.name) {
            return Err(located("", Invalid::new("name", e.to_string())));
        }
        let sections: [(&str, &dyn Validate); 7] = [
            ("geometry", &self.geometry),
            ("motors", &self.motors),
            ("wheel_pid", &self.wheel_pid),
            ("velocity", &self.velocity),
            ("odometry", &self.odometry),
            ("motion", &self.motion),
            ("bridge", &self.bridge),
        ];
        for (table, section) in sections {
            section.validate().map_err(|e| located(table, e))?;
        }
        Ok(())
    }
}

impl Validate for GeometryConfig {
    fn validate(&self) -> Result<(), Invalid> {
        positive("wheelbase_m", self.wheelbase_m)?;
        positive("wheel_diameter_m", self.wheel_diameter_m)?;
        positive("gear_ratio", self.gear_ratio)?;
        positive("encoder_counts_per_rev", self.encoder_counts_per_rev)
    }
}

impl Validate for WheelCalibration {
    fn validate(&self) -> Result<(), Invalid> {
        // A slope of 0 or less would turn more speed into less duty: the wheel loop would
        // run away. Intercepts are the deadband, of either sign.
        positive("slope_fwd", self.slope_fwd)?;
        positive("slope_rev", self.slope_rev)?;
        finite("intercept_fwd", self.intercept_fwd)?;
        finite("intercept_rev", self.intercept_rev)
    }
}

impl Validate for MotorCalibration {
    fn validate(&self) -> Result<(), Invalid> {
        self.left.validate().map_err(|e| e.within("left"))?;
        self.right.validate().map_err(|e| e.within("right"))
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
            ("teleop_timeout_s", self.teleop_timeout_s),
        ] {
            positive(key, v)?;
        }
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

impl Validate for OdometryConfig {
    fn validate(&self) -> Result<(), Invalid> {
        non_negative("gyro_threshold_radps", self.gyro_threshold_radps)
    }
}

#[cfg(test)]
#[path = "robot_tests.rs"]
mod tests;
