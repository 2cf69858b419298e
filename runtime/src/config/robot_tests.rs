//! The robot config: defaults, refusals with file, line and key, and kept sections.

use super::*;

#[test]
fn defaults_are_the_seed_reports() {
    let c: RobotConfig = toml::from_str("name = \"m\"").unwrap();
    assert_eq!(c.geometry.wheelbase_m, 0.1584);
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
    // A motor map that would run silently wrong; the other crates' sections are checked
    // by their owners when read (see `section.rs`).
    let text = "[motors.left]\nslope_fwd = nan\nintercept_fwd = 0.1\nslope_rev = 1.0\nintercept_rev = -0.1\n";
    std::fs::write(&path, format!("name = \"m\"\n{text}")).unwrap();
    let err = RobotConfig::load(&path).unwrap_err();
    assert_eq!(
        (err.key(), err.line()),
        (Some("motors.left.slope_fwd"), Some(3)),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_platform_section_is_kept_as_written_with_its_source() {
    let path = Path::new("robot.toml");
    let text = "name = \"m\"\n[bbb.imu]\ndlpf = 20\n";
    let c = RobotConfig::parse(path, text).unwrap();
    assert_eq!(c.sections["bbb"]["imu"]["dlpf"].as_integer(), Some(20));
    let source = c.source.as_ref().unwrap();
    assert_eq!((source.path.as_path(), &*source.text), (path, text));
    let c = RobotConfig::parse(path, "name = \"m\"").unwrap();
    assert!(c.sections.is_empty());
}
