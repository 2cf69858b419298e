//! The robot config (`configs/robots/*.toml`): geometry, motor calibration and gains.
//! Every default is the seed report's value (wheelbase, Tables I-III).

use super::{find_key_line, load_toml, parse_toml, BridgeConfig, ConfigError};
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
        let invalid = |table: &str, key: &str, message: String| ConfigError::Invalid {
            path: path.to_path_buf(),
            line: find_key_line(text, table, key),
            key: if table.is_empty() {
                key.to_string()
            } else {
                format!("{table}.{key}")
            },
            message,
        };
        if let Err(e) = crate::bus::validate_name(&self.name) {
            return Err(invalid("", "name", e.to_string()));
        }
        let g = &self.geometry;
        for (key, v) in [
            ("wheelbase_m", g.wheelbase_m),
            ("wheel_diameter_m", g.wheel_diameter_m),
            ("gear_ratio", g.gear_ratio),
            ("encoder_counts_per_rev", g.encoder_counts_per_rev),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(invalid(
                    "geometry",
                    key,
                    format!("must be a positive number, got {v}"),
                ));
            }
        }
        let p = &self.wheel_pid;
        for (key, v) in [
            ("measured_filter_tau_s", p.measured_filter_tau_s),
            ("output_filter_tau_s", p.output_filter_tau_s),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                let message = format!("must be 0 or more seconds, got {v}");
                return Err(invalid("wheel_pid", key, message));
            }
        }
        if !(p.integrator_limit.is_finite() && p.integrator_limit >= 0.0) {
            return Err(invalid(
                "wheel_pid",
                "integrator_limit",
                "must not be negative".into(),
            ));
        }
        let m = &self.motion;
        for (key, v) in [
            ("max_speed_mps", m.max_speed_mps),
            ("max_turn_radps", m.max_turn_radps),
            ("teleop_timeout_s", m.teleop_timeout_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                let message = format!("must be a positive number, got {v}");
                return Err(invalid("motion", key, message));
            }
        }
        if let Err(e) = self.bridge.validate() {
            return Err(invalid("bridge", e.key, e.message));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_seed_reports() {
        let c: RobotConfig = toml::from_str("name = \"m\"").unwrap();
        assert_eq!(c.geometry.wheelbase_m, 0.1584);
        assert_eq!(c.wheel_pid.kp, 2.0);
        assert_eq!(c.velocity.turn_kp, 0.7);
        assert_eq!(c.odometry.gyro_threshold_radps, 0.105);
        assert!((c.motors.left.duty_for(0.5) - (1.02867 * 0.5 + 0.09117)).abs() < 1e-12);
        assert!((c.motors.left.duty_for(-0.5) + (1.02867 * 0.5 + 0.09117)).abs() < 1e-12);
        assert_eq!(c.motors.right.duty_for(0.0), 0.0);
        // 0.084 m wheel, 78:1, 20 counts: about 0.169 mm per count.
        assert!((c.geometry.meters_per_tick() - 1.6918e-4).abs() < 1e-7);
    }

    #[test]
    fn bad_values_name_file_line_and_key() {
        let dir = std::env::temp_dir().join(format!("mbot-robot-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("bad.toml");
        std::fs::write(&path, "name = \"m\"\n[geometry]\nwheelbase_m = -1.0\n").unwrap();
        let err = RobotConfig::load(&path).unwrap_err();
        assert_eq!(err.key(), Some("geometry.wheelbase_m"));
        assert_eq!(err.line(), Some(3));
        std::fs::write(&path, "name = \"m\"\n[geometry]\nwheel_base_m = 0.15\n").unwrap();
        let err = RobotConfig::load(&path).unwrap_err();
        assert_eq!(err.key(), Some("wheel_base_m"));
        assert_eq!(err.line(), Some(3));
        std::fs::write(&path, "name = \"m\"\n[motion]\nteleop_timeout_s = 0.0\n").unwrap();
        let err = RobotConfig::load(&path).unwrap_err();
        assert_eq!(err.key(), Some("motion.teleop_timeout_s"));
        assert_eq!(err.line(), Some(3));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_platform_section_is_kept_as_written_with_its_source() {
        let path = Path::new("robot.toml");
        let text = "name = \"m\"\n[bbb.imu]\ndlpf = 20\n";
        let c = RobotConfig::parse(path, text).unwrap();
        assert_eq!(
            c.bbb.as_ref().unwrap()["imu"]["dlpf"].as_integer(),
            Some(20)
        );
        let source = c.source.as_ref().unwrap();
        assert_eq!((source.path.as_path(), &*source.text), (path, text));
        let c = RobotConfig::parse(path, "name = \"m\"").unwrap();
        assert_eq!(c.bbb, None);
    }
}
