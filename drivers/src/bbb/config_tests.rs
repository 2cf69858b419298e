use super::*;

#[test]
fn defaults_are_the_boards_and_pass_validation() {
    let c = BbbConfig::default();
    c.validate().unwrap();
    assert_eq!(c.motors.pwm_period_ns, 40_000);
    assert_eq!(c.motors.standby, GpioLineConfig::new("/dev/gpiochip0", 20));
    assert_eq!(c.motors.left.in_a, GpioLineConfig::new("/dev/gpiochip2", 0));
    assert_eq!(
        c.motors.right.in_b,
        GpioLineConfig::new("/dev/gpiochip0", 10)
    );
    assert_eq!((c.motors.left.polarity, c.motors.right.polarity), (1, -1));
    assert_eq!(c.motors.left.pwm_device, "48302200.pwm");
    assert_eq!(c.encoders.left.modulus, 4_294_967_296);
    assert_eq!(c.encoders.left.eqep, "48300180.eqep");
    assert_eq!(c.encoders.right.eqep, "48302180.eqep");
    assert_eq!((c.encoders.left.path.as_ref(), c.imu.force), (None, false));
    assert_eq!(c.imu.bus, PathBuf::from("/dev/i2c-2"));
    assert_eq!(c.imu.address, 0x68);
    assert_eq!(c.lidar.port, PathBuf::from("/dev/ttyUSB0"));
    assert_eq!(c.lidar.baud, 115_200);
}

#[test]
fn a_partial_section_keeps_the_other_defaults_and_whole_tables_are_required() {
    let c: BbbConfig = toml::from_str("[imu]\ngyro_range_dps = 2000\n").unwrap();
    assert_eq!(c.imu.gyro_range_dps, 2000);
    assert_eq!(c.imu.accel_range_g, 4);
    assert_eq!(c.motors, BbbMotorsConfig::default());
    let e = toml::from_str::<BbbConfig>("[motors.left]\nchannel = 1\n").unwrap_err();
    assert!(e.message().contains("missing field"), "{e}");
}

/// The course firmware (Aaatresh/team-2-3-mobilebot, common/mb_defs.h):
/// `#define ENCODER_DIR_LEFT -1`, `#define ENCODER_DIR_RIGHT 1`, applied in
/// mobilebot.c as `left = ENCODER_DIR_LEFT * rc_encoder_read(LEFT_MOTOR)`, with the
/// left motor on channel 1 (eQEP0) and the right on 2 (eQEP1).
#[test]
fn encoder_signs_are_the_course_firmwares() {
    let c = BbbEncodersConfig::default();
    assert_eq!((c.left.sign, c.right.sign), (-1, 1));
    assert_eq!(
        (c.left.eqep.as_str(), c.right.eqep.as_str()),
        (EQEP[0], EQEP[1])
    );
}

#[test]
fn the_section_is_read_from_the_robot_config_with_file_line_and_key() {
    let path = std::path::Path::new("robots/r.toml");
    let robot = |text: &str| RobotConfig::parse(path, text).unwrap();
    let c = robot("name = \"m\"\n");
    assert_eq!(BbbConfig::from_robot(&c).unwrap(), None);
    let c = robot("name = \"m\"\n[bbb]\n");
    assert_eq!(
        BbbConfig::from_robot(&c).unwrap(),
        Some(BbbConfig::default())
    );
    let c = robot("name = \"m\"\n[bbb.imu]\ndlpf_hz = 30\n");
    let err = BbbConfig::from_robot(&c).unwrap_err();
    assert_eq!((err.key(), err.line()), (Some("bbb.imu.dlpf_hz"), Some(3)));
    assert!(err.to_string().starts_with("robots/r.toml:3: "), "{err}");
    let c = robot("name = \"m\"\n\n[bbb.imu]\ndlpf = 20\n");
    let err = BbbConfig::from_robot(&c).unwrap_err();
    assert_eq!((err.key(), err.line()), (Some("dlpf"), Some(4)));
    // A config made in code has no file: the error still names the key.
    let mut c = RobotConfig::with_name("m");
    c.sections.insert(
        "bbb".into(),
        toml::from_str("[imu]\ngyro_range_dps = 3\n").unwrap(),
    );
    let err = BbbConfig::from_robot(&c).unwrap_err();
    assert_eq!(err.key(), Some("bbb.imu.gyro_range_dps"));
}

#[test]
fn bad_values_name_their_key() {
    let mut c = BbbConfig::default();
    c.motors.right.polarity = 2;
    let e = c.validate().unwrap_err();
    assert_eq!(e.key, "motors.right.polarity");
    assert!(e.to_string().contains("got 2"), "{e}");
    let mut c = BbbConfig::default();
    c.imu.gyro_range_dps = 300;
    assert_eq!(c.validate().unwrap_err().key, "imu.gyro_range_dps");
    let mut c = BbbConfig::default();
    c.lidar.baud = 9600;
    assert_eq!(c.validate().unwrap_err().key, "lidar.baud");
    let mut c = BbbConfig::default();
    c.motors.right.channel = 0;
    assert_eq!(c.validate().unwrap_err().key, "motors.right.channel");
    let mut c = BbbConfig::default();
    c.encoders.left.modulus = 1;
    assert_eq!(c.validate().unwrap_err().key, "encoders.left.modulus");
}
