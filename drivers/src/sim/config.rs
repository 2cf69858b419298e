//! The simulator's settings: the `[params.driver_read]` table of a schedule.
//!
//! ```toml
//! [params.driver_read]
//! world = "obstacles"                 # built in, or a map_server .yaml or a course .map
//! start_pose = [0.0, 0.0, 0.0]        # x m, y m, theta rad
//! lidar = { rate_hz = 8.0, beams = 360, range_noise_m = 0.0 }
//! gyro = { bias_radps = 0.0 }
//! bumps = { times_s = [5.0, 12.5] }
//! ```
//!
//! Every field has a default; unknown keys are refused with an error naming the key.

use mbot_runtime::config::WheelCalibration;
use mbot_runtime::config::{Invalid, Validate};
use mbot_runtime::msg::MAX_SCAN_BEAMS;
use serde::Deserialize;

/// Everything the simulator can be told.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    /// A built-in world (`arena`, `obstacles`, `maze`, `warehouse`, `empty`) or a path to a map_server
    /// `.yaml` or a course `.map` file, relative to the working directory. Default `arena`.
    pub world: String,
    /// Where the robot starts: [x m, y m, theta rad]. Default the origin, facing +x.
    pub start_pose: [f64; 3],
    /// Radius of the robot's disc for collisions with the world. Default 0.1 m.
    pub robot_radius_m: f64,
    pub lidar: LidarConfig,
    pub motors: SimMotors,
    pub physics: PhysicsConfig,
    pub gyro: GyroConfig,
    pub bumps: BumpConfig,
    pub mismatch: MismatchConfig,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            world: "arena".into(),
            start_pose: [0.0; 3],
            robot_radius_m: 0.1,
            lidar: LidarConfig::default(),
            motors: SimMotors::default(),
            physics: PhysicsConfig::default(),
            gyro: GyroConfig::default(),
            bumps: BumpConfig::default(),
            mismatch: MismatchConfig::default(),
        }
    }
}

/// A spinning 2D LIDAR at the robot's centre, beams counter-clockwise from straight ahead.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LidarConfig {
    /// Default true.
    pub enabled: bool,
    /// Revolutions per second (1 to 100). Default 8.
    pub rate_hz: f64,
    /// Beams per revolution (1 to 2048). Default 360.
    pub beams: u32,
    /// No return beyond this (range 0). Default 12 m.
    pub max_range_m: f64,
    /// No return nearer than this (range 0), as a real LIDAR is blind close up. Default 0.15 m.
    pub min_range_m: f64,
    /// Standard deviation of Gaussian range noise. Default 0.01 m.
    pub range_noise_m: f64,
    /// Probability that a beam returns nothing (range 0). Default 0.01.
    pub dropout_probability: f64,
}

impl Default for LidarConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            rate_hz: 8.0,
            beams: 360,
            max_range_m: 12.0,
            min_range_m: 0.15,
            range_noise_m: 0.01,
            dropout_probability: 0.01,
        }
    }
}

/// The simulated ("true") motors, in the same form as the robot config's calibration: the
/// duty that drives a wheel at speed v is `slope * v + intercept` (the seed report's eq. 3),
/// so a duty between the two intercepts does not move the wheel.
///
/// The default is the third robot of the seed report's Table I (left `1.06783 v + 0.03394`,
/// right `1.07096 v + 0.01308`), while the robot config defaults to the first robot's row:
/// similar slopes, so the open-loop stack drives sensibly, but smaller deadbands and a
/// different left/right mismatch, so a calibration run has something to recover.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimMotors {
    pub left: WheelCalibration,
    pub right: WheelCalibration,
}

impl Default for SimMotors {
    fn default() -> Self {
        Self {
            left: WheelCalibration::symmetric(1.06783, 0.03394),
            right: WheelCalibration::symmetric(1.07096, 0.01308),
        }
    }
}

/// Wheel and body dynamics (see the module docs of `physics`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PhysicsConfig {
    /// Physics steps per second (1000 to 100000). Default 1000.
    pub rate_hz: f64,
    /// Time constant of a wheel spinning freely (off the ground, or slipping). Default 0.03 s.
    pub wheel_tau_s: f64,
    /// Time constant of the robot's speed driving straight with gripping wheels; more than
    /// `wheel_tau_s` (the body adds its mass). Default 0.1 s.
    pub body_tau_s: f64,
    /// Yaw inertia over (mass * (wheelbase / 2)^2): 0.8 for a 0.1 m disc. Default 0.8.
    pub yaw_inertia_ratio: f64,
    /// The most ground acceleration a wheel's traction gives (friction coefficient times g).
    /// A wheel asked for more slips. Default 8 m/s^2.
    pub traction_limit_mps2: f64,
}

impl Default for PhysicsConfig {
    fn default() -> Self {
        Self {
            rate_hz: 1000.0,
            wheel_tau_s: 0.03,
            body_tau_s: 0.1,
            yaw_inertia_ratio: 0.8,
            traction_limit_mps2: 8.0,
        }
    }
}

/// The z gyro: true yaw rate plus a constant bias plus white noise, sampled every physics
/// step; the IMU's yaw integrates it, so the bias shows as drift.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GyroConfig {
    /// Default 0.002 rad/s.
    pub bias_radps: f64,
    /// Standard deviation of each sample. Default 0.005 rad/s.
    pub noise_radps: f64,
}

impl Default for GyroConfig {
    fn default() -> Self {
        Self {
            bias_radps: 0.002,
            noise_radps: 0.005,
        }
    }
}

/// How the real robot differs from what its robot config says, which wheel odometry cannot
/// know: no robot is built to its drawing. The defaults are of a carefully measured robot
/// (Borenstein's UMBmark finds wheel-diameter ratios of 1.002-1.005 and track errors of about
/// 1% on such robots); set every scale to 1 for a robot exactly as configured.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MismatchConfig {
    /// True track width over the configured wheelbase. Default 1.01.
    pub wheelbase_scale: f64,
    /// True wheel diameter over the configured one, per wheel. Defaults 1.0015 and 0.9985.
    pub left_wheel_scale: f64,
    pub right_wheel_scale: f64,
}

impl Default for MismatchConfig {
    fn default() -> Self {
        Self {
            wheelbase_scale: 1.01,
            left_wheel_scale: 1.0015,
            right_wheel_scale: 0.9985,
        }
    }
}

/// Sudden heading kicks, as when a wheel rolls over a cable (the gyrodometry experiment):
/// the body turns by `kick_rad` (random sign) over `duration_s`; the gyro sees it, the
/// encoders do not.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BumpConfig {
    /// Mean rate of random bumps (a Poisson process). Default 0 (none).
    pub rate_hz: f64,
    /// Bumps at these times, in seconds since the simulation started. Default none.
    pub times_s: Vec<f64>,
    /// Heading change of one bump. Default 0.05 rad.
    pub kick_rad: f64,
    /// How long one bump takes. Default 0.05 s.
    pub duration_s: f64,
}

impl Default for BumpConfig {
    fn default() -> Self {
        Self {
            rate_hz: 0.0,
            times_s: Vec::new(),
            kick_rad: 0.05,
            duration_s: 0.05,
        }
    }
}

impl SimConfig {
    /// Reads and checks the settings table.
    pub fn from_settings(settings: &toml::Table) -> Result<Self, Invalid> {
        let config = Self::deserialize(toml::Value::Table(settings.clone())).map_err(|e| {
            let message = e.message().to_string();
            // toml's own text ends with "in `lidar.beams`" when the error is inside a table.
            let shown = e.to_string();
            let path = shown
                .lines()
                .filter_map(|l| l.trim().strip_prefix("in `")?.strip_suffix('`'))
                .next()
                .map(str::to_string);
            let field = message
                .strip_prefix("unknown field `")
                .and_then(|r| r.split('`').next())
                .map(str::to_string);
            let key = match (path, field) {
                (Some(p), Some(f)) => format!("{p}.{f}"),
                (Some(p), None) => p,
                (None, Some(f)) => f,
                (None, None) => "?".into(),
            };
            Invalid { key, message }
        })?;
        config.validate()?;
        Ok(config)
    }
}

impl Validate for SimConfig {
    /// Checks every value's range.
    fn validate(&self) -> Result<(), Invalid> {
        fn bad(key: &str, message: String) -> Result<(), Invalid> {
            Err(Invalid::new(key, message))
        }
        fn check(key: &str, v: f64, ok: bool, what: &str) -> Result<(), Invalid> {
            if v.is_finite() && ok {
                Ok(())
            } else {
                bad(key, format!("must be {what}, got {v}"))
            }
        }
        if self.world.is_empty() {
            return bad("world", "must name a world".into());
        }
        let m = &self.mismatch;
        for (key, v) in [
            ("mismatch.wheelbase_scale", m.wheelbase_scale),
            ("mismatch.left_wheel_scale", m.left_wheel_scale),
            ("mismatch.right_wheel_scale", m.right_wheel_scale),
        ] {
            check(key, v, (0.5..=2.0).contains(&v), "between 0.5 and 2")?;
        }
        for (i, v) in self.start_pose.iter().enumerate() {
            check(&format!("start_pose[{i}]"), *v, true, "finite")?;
        }
        let r = self.robot_radius_m;
        check("robot_radius_m", r, (0.0..=1.0).contains(&r), "in [0, 1] m")?;

        let l = &self.lidar;
        check(
            "lidar.rate_hz",
            l.rate_hz,
            (1.0..=100.0).contains(&l.rate_hz),
            "in [1, 100] Hz",
        )?;
        if !(1..=MAX_SCAN_BEAMS as u32).contains(&l.beams) {
            return bad(
                "lidar.beams",
                format!("must be in 1..={MAX_SCAN_BEAMS}, got {}", l.beams),
            );
        }
        check(
            "lidar.max_range_m",
            l.max_range_m,
            l.max_range_m > 0.0,
            "positive",
        )?;
        check(
            "lidar.min_range_m",
            l.min_range_m,
            l.min_range_m >= 0.0 && l.min_range_m < l.max_range_m,
            "in [0, max_range_m)",
        )?;
        check(
            "lidar.range_noise_m",
            l.range_noise_m,
            l.range_noise_m >= 0.0,
            "not negative",
        )?;
        let p = l.dropout_probability;
        check(
            "lidar.dropout_probability",
            p,
            (0.0..=1.0).contains(&p),
            "in [0, 1]",
        )?;

        for (side, cal) in [("left", &self.motors.left), ("right", &self.motors.right)] {
            for (name, v, ok) in [
                ("slope_fwd", cal.slope_fwd, cal.slope_fwd > 0.0),
                ("slope_rev", cal.slope_rev, cal.slope_rev > 0.0),
                (
                    "intercept_fwd",
                    cal.intercept_fwd,
                    (0.0..1.0).contains(&cal.intercept_fwd),
                ),
                (
                    "intercept_rev",
                    cal.intercept_rev,
                    (-1.0..=0.0).contains(&cal.intercept_rev),
                ),
            ] {
                let what = if name.starts_with("slope") {
                    "positive (duty per m/s)"
                } else if name.ends_with("fwd") {
                    "in [0, 1) (the forward deadband edge)"
                } else {
                    "in (-1, 0] (the reverse deadband edge)"
                };
                check(&format!("motors.{side}.{name}"), v, ok, what)?;
            }
        }

        let ph = &self.physics;
        check(
            "physics.rate_hz",
            ph.rate_hz,
            (1000.0..=100_000.0).contains(&ph.rate_hz),
            "in [1000, 100000] Hz",
        )?;
        check(
            "physics.wheel_tau_s",
            ph.wheel_tau_s,
            ph.wheel_tau_s >= 2.0 / ph.rate_hz,
            "at least two physics steps (2 / physics.rate_hz)",
        )?;
        check(
            "physics.body_tau_s",
            ph.body_tau_s,
            ph.body_tau_s > ph.wheel_tau_s,
            "more than physics.wheel_tau_s",
        )?;
        check(
            "physics.yaw_inertia_ratio",
            ph.yaw_inertia_ratio,
            ph.yaw_inertia_ratio > 0.0,
            "positive",
        )?;
        check(
            "physics.traction_limit_mps2",
            ph.traction_limit_mps2,
            ph.traction_limit_mps2 > 0.0,
            "positive",
        )?;

        let g = &self.gyro;
        check("gyro.bias_radps", g.bias_radps, true, "finite")?;
        check(
            "gyro.noise_radps",
            g.noise_radps,
            g.noise_radps >= 0.0,
            "not negative",
        )?;

        let b = &self.bumps;
        check("bumps.rate_hz", b.rate_hz, b.rate_hz >= 0.0, "not negative")?;
        check("bumps.kick_rad", b.kick_rad, true, "finite")?;
        check(
            "bumps.duration_s",
            b.duration_s,
            b.duration_s > 0.0,
            "positive",
        )?;
        for (i, t) in b.times_s.iter().enumerate() {
            check(
                &format!("bumps.times_s[{i}]"),
                *t,
                *t >= 0.0,
                "not negative",
            )?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings(text: &str) -> Result<SimConfig, Invalid> {
        SimConfig::from_settings(&toml::from_str(text).unwrap())
    }

    #[test]
    fn every_field_has_a_default() {
        assert_eq!(settings("").unwrap(), SimConfig::default());
        let c = settings("world = \"maze\"\nlidar = { beams = 180 }").unwrap();
        assert_eq!((c.world.as_str(), c.lidar.beams), ("maze", 180));
        assert_eq!(c.lidar.rate_hz, 8.0);
    }

    #[test]
    fn unknown_and_bad_settings_name_their_key() {
        let e = settings("wrld = \"maze\"").unwrap_err();
        assert_eq!(e.key, "wrld");
        let e = settings("[lidar]\nbeam = 3").unwrap_err();
        assert_eq!(e.key, "lidar.beam");
        let e = settings("[motors.left]\nslope = 3").unwrap_err();
        assert_eq!(e.key, "motors.left.slope");
        let e = settings("[lidar]\nbeams = \"many\"").unwrap_err();
        assert_eq!(e.key, "lidar.beams");
        let e = settings("[lidar]\nbeams = 0").unwrap_err();
        assert_eq!(e.key, "lidar.beams");
        let e = settings("[physics]\nbody_tau_s = 0.01").unwrap_err();
        assert_eq!(e.key, "physics.body_tau_s");
        let e = settings("bumps = { times_s = [1.0, -2.0] }").unwrap_err();
        assert_eq!(e.key, "bumps.times_s[1]");
        assert!(e.to_string().starts_with("key 'bumps.times_s[1]'"), "{e}");
    }
}
