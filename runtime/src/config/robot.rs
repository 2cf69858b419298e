//! The robot config (`configs/robots/*.toml`): geometry, motor calibration and gains.
//! Every default is the seed report's value (wheelbase, Tables I-III).

use super::check::{finite, positive};
use super::{load_toml, parse_toml, ConfigError, Invalid, Validate};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// What the stack needs to know of one robot. The runtime reads what several crates share
/// (name, geometry, motor calibration); every other section is kept as written and read by
/// the crate that owns its type, with [`RobotConfig::section`].
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(from = "RobotFile")]
pub struct RobotConfig {
    /// Names the robot's topics: `mbot/<name>/<topic>`.
    pub name: String,
    pub geometry: GeometryConfig,
    pub motors: MotorCalibration,
    /// The other sections, by name, as written.
    pub sections: BTreeMap<String, toml::Table>,
    /// The file and text the config was read from, for errors in the sections that other
    /// crates read later (None for a config made in code).
    pub source: Option<ConfigSource>,
}

/// A robot config file: its sections' names are the file format's, their types belong to
/// the crates that use them (the wheel and motion controllers and odometry in
/// `mbot-actors`, the board in `mbot-drivers`, the bridge in `mbot-bridge`).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RobotFile {
    name: String,
    #[serde(default)]
    geometry: GeometryConfig,
    #[serde(default)]
    motors: MotorCalibration,
    wheel_pid: Option<toml::Table>,
    velocity: Option<toml::Table>,
    odometry: Option<toml::Table>,
    motion: Option<toml::Table>,
    bbb: Option<toml::Table>,
    bridge: Option<toml::Table>,
}

impl From<RobotFile> for RobotConfig {
    fn from(f: RobotFile) -> Self {
        let sections = [
            ("wheel_pid", f.wheel_pid),
            ("velocity", f.velocity),
            ("odometry", f.odometry),
            ("motion", f.motion),
            ("bbb", f.bbb),
            ("bridge", f.bridge),
        ]
        .into_iter()
        .filter_map(|(name, table)| Some((name.to_string(), table?)))
        .collect();
        Self {
            name: f.name,
            geometry: f.geometry,
            motors: f.motors,
            sections,
            source: None,
        }
    }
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
            sections: BTreeMap::new(),
            source: None,
        }
    }

    fn validate(&self, path: &Path, text: &str) -> Result<(), ConfigError> {
        let located = |table: &str, e: Invalid| ConfigError::invalid_at(path, text, table, e);
        if let Err(e) = crate::bus::validate_name(&self.name) {
            return Err(located("", Invalid::new("name", e.to_string())));
        }
        let sections: [(&str, &dyn Validate); 2] =
            [("geometry", &self.geometry), ("motors", &self.motors)];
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

#[cfg(test)]
#[path = "robot_tests.rs"]
mod tests;
