//! The control chain's and odometry's sections of the robot config are read by this crate:
//! the seed report's defaults, and refusals with the file, line and key (a NaN gain or a
//! negative acceleration limit would otherwise run silently wrong).

use mbot_actors::control::{MotionConfig, VelocityConfig, WheelPidConfig};
use mbot_actors::odometry::OdometryConfig;
use mbot_runtime::RobotConfig;
use std::path::Path;

fn robot(text: &str) -> RobotConfig {
    RobotConfig::parse(Path::new("robot.toml"), &format!("name = \"m\"\n{text}")).unwrap()
}

#[test]
fn the_defaults_are_the_seed_reports_tables_ii_and_iii() {
    let r = robot("");
    assert_eq!(r.section::<WheelPidConfig>().unwrap().kp, 2.0);
    assert_eq!(r.section::<VelocityConfig>().unwrap().turn_kp, 0.7);
    assert_eq!(r.section::<MotionConfig>().unwrap().max_speed_mps, 0.25);
    let odometry = r.section::<OdometryConfig>().unwrap();
    assert_eq!(odometry.gyro_threshold_radps, 0.105);
}

/// A section read from a robot config, its refusal as text.
type Read = fn(&RobotConfig) -> Option<String>;

#[test]
fn nan_gains_and_a_negative_acceleration_are_refused_with_file_line_and_key() {
    let cases: [(&str, Read, &str, usize); 5] = [
        (
            "[wheel_pid]\nkp = nan\n",
            |r| r.section::<WheelPidConfig>().err().map(|e| e.to_string()),
            "wheel_pid.kp",
            3,
        ),
        (
            "[motion]\nk_w = nan\n",
            |r| r.section::<MotionConfig>().err().map(|e| e.to_string()),
            "motion.k_w",
            3,
        ),
        (
            "[motion]\n\nmax_accel_mps2 = -0.5\n",
            |r| r.section::<MotionConfig>().err().map(|e| e.to_string()),
            "motion.max_accel_mps2",
            4,
        ),
        (
            "[velocity]\nturn_kp = nan\n",
            |r| r.section::<VelocityConfig>().err().map(|e| e.to_string()),
            "velocity.turn_kp",
            3,
        ),
        (
            "[odometry]\ngyro_threshold_radps = nan\n",
            |r| r.section::<OdometryConfig>().err().map(|e| e.to_string()),
            "odometry.gyro_threshold_radps",
            3,
        ),
    ];
    for (text, read, key, line) in cases {
        let e = read(&robot(text)).unwrap_or_else(|| panic!("{text} was accepted"));
        assert!(
            e.starts_with(&format!("robot.toml:{line}: key '{key}'")),
            "{e}"
        );
    }
}

#[test]
fn a_misspelt_key_in_a_section_is_refused_with_its_line() {
    let e = robot("[motion]\nmax_speed_mps = 0.2\nmax_sped_mps = 0.3\n")
        .section::<MotionConfig>()
        .unwrap_err();
    assert_eq!((e.line(), e.key()), (Some(4), Some("max_sped_mps")));
}
