//! Odometry's section of the robot config, `[odometry]`.

use mbot_runtime::config::check::non_negative;
use mbot_runtime::config::{Invalid, RobotSection, Validate};
use serde::Deserialize;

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

impl Validate for OdometryConfig {
    fn validate(&self) -> Result<(), Invalid> {
        non_negative("gyro_threshold_radps", self.gyro_threshold_radps)
    }
}

impl RobotSection for OdometryConfig {
    const NAME: &'static str = "odometry";
}
