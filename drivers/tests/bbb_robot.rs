//! `BbbRobot` opened over a fake board: a temporary sysfs tree for the PWM channels and
//! encoder counters, recording GPIO lines, a register-map MPU-9250 and a scripted
//! RPLidar, used through the `Hardware` traits as the driver actors use it.

use mbot_drivers::bbb::fake::{FakeClock, FakeI2c, FakeLidarPort, FakeLines, TempTree};
use mbot_drivers::bbb::mpu9250::{reg, RawSample};
use mbot_drivers::bbb::rplidar::protocol::Node;
use mbot_drivers::bbb::{BbbConfig, BbbDevices, BbbRobot};
use mbot_drivers::{DriverKind, Encoders, Hardware, Imu, Lidar, MotorPwm};
use mbot_runtime::msg::LidarScan;
use mbot_runtime::{ActorRegistry, RobotConfig};
use std::sync::Arc;

const CHIP: &str = "ocp/48302000.epwmss/48302200.pwm/pwm/pwmchip4";

struct Board {
    tree: TempTree,
    config: BbbConfig,
    i2c: FakeI2c,
    port: FakeLidarPort,
    clock: FakeClock,
}

fn revolution(nodes: usize, mm: u16) -> Vec<u8> {
    (0..nodes)
        .flat_map(|i| {
            Node {
                quality: 63,
                start: i == 0,
                angle_q6: (i * 360 * 64 / nodes) as u16,
                distance_q2: mm * 4,
            }
            .to_bytes()
        })
        .collect()
}

fn board() -> Board {
    let tree = TempTree::new("robot");
    let chip = tree.pwm_chip("ocp/48302000.epwmss/48302200.pwm/pwm", 4, 2);
    tree.pwm_channel(&chip, "pwm-4:0");
    tree.pwm_channel(&chip, "pwm-4:1");
    tree.write("counter/counter0/count0/count", "4294967290\n");
    tree.write("counter/counter0/count0/enable", "0\n");
    tree.write("counter/counter1/count0/count", "100\n");
    let mut config = BbbConfig::default();
    config.motors.left.pwmchip = tree.path("ocp/48302000.epwmss/48302200.pwm/pwm");
    config.motors.right.pwmchip = tree.path(CHIP);
    config.encoders.left.path = tree.path("counter/counter0/count0/count");
    config.encoders.right.path = tree.path("counter/counter1/count0/count");
    config.imu.bias_samples = 10;
    let i2c = FakeI2c::mpu9250();
    for _ in 0..10 {
        let still = RawSample {
            accel: [0, 0, 8192],
            temp: 0,
            gyro: [3, -2, 40],
        };
        i2c.push_sample(still.to_bytes());
    }
    let mut scan = revolution(180, 1500);
    scan.extend(revolution(180, 2500));
    let port = FakeLidarPort::new(scan);
    port.set_max_read(300);
    Board {
        tree,
        config,
        i2c,
        port,
        clock: FakeClock::new(1_000_000),
    }
}

fn open(b: &Board, lines: &mut FakeLines) -> Result<BbbRobot, mbot_drivers::DriverError> {
    let devices = BbbDevices {
        imu: Box::new(b.i2c.clone()),
        lidar: Some(Box::new(b.port.clone())),
        clock: Arc::new(b.clock.clone()),
    };
    BbbRobot::with_devices(&b.config, devices, lines)
}

fn duty(b: &Board, channel: u32) -> String {
    b.tree.read(&format!("{CHIP}/pwm-4:{channel}/duty_cycle"))
}

#[test]
fn the_robot_drives_counts_senses_and_scans_through_the_hardware_traits() {
    let b = board();
    let mut lines = FakeLines::default();
    let mut robot = open(&b, &mut lines).unwrap();
    assert_eq!(b.tree.read(&format!("{CHIP}/pwm-4:0/period")), "40000");
    assert_eq!(b.tree.read(&format!("{CHIP}/pwm-4:1/enable")), "1");
    assert_eq!(b.tree.read("counter/counter0/count0/enable"), "1");
    assert_eq!(lines.line("motor standby").level(), Some(true));

    robot.set_duty(0.5, 0.25).unwrap();
    assert_eq!((duty(&b, 0), duty(&b, 1)), ("20000".into(), "10000".into()));
    assert_eq!(lines.line("left motor in_a").level(), Some(true));
    assert_eq!(
        lines.line("right motor in_b").level(),
        Some(true),
        "polarity -1"
    );

    b.tree.write("counter/counter0/count0/count", "6\n");
    b.tree.write("counter/counter1/count0/count", "90\n");
    // Left wrapped forward by 12; right counted down 10 with sign -1.
    assert_eq!(robot.read_ticks().unwrap(), (12, 10));

    b.i2c.push_sample(
        RawSample {
            accel: [0, 0, 8192],
            temp: 0,
            gyro: [3, -2, 40 + 6554],
        }
        .to_bytes(),
    );
    b.clock.advance(20_000_000);
    let imu = robot.read_imu().unwrap();
    // 6554 LSB at 500 deg/s full scale is 100 deg/s; 1 g on z.
    assert!(
        (imu.gyro_radps[2] - 100f32.to_radians()).abs() < 1e-3,
        "{imu:?}"
    );
    assert!((imu.accel_mps2[2] - 9.80665).abs() < 1e-4, "{imu:?}");
    assert!(imu.yaw_rad > 0.0);

    let mut scan = LidarScan::boxed_empty();
    let mut got = Vec::new();
    for _ in 0..10 {
        b.clock.advance(20_000_000);
        if robot.read_scan(&mut scan).unwrap() {
            got.push((scan.beam_count, scan.range_m[0]));
        }
    }
    // The second revolution has no start after it yet: only the first is finished.
    assert_eq!(got, vec![(180, 1.5)]);
    assert_eq!(robot.lidar_stats().map(|s| s.revolutions), Some(1));

    let stop = robot.emergency_stopper();
    std::thread::spawn(stop).join().unwrap();
    assert_eq!((duty(&b, 0), duty(&b, 1)), ("0".into(), "0".into()));
    assert_eq!(lines.line("motor standby").level(), Some(false));
    robot.set_duty(0.5, 0.25).unwrap();
    assert_eq!(
        (duty(&b, 0), duty(&b, 1)),
        ("0".into(), "0".into()),
        "held at 0"
    );
    robot.resume();
    robot.set_duty(0.5, 0.25).unwrap();
    assert_eq!((duty(&b, 0), duty(&b, 1)), ("20000".into(), "10000".into()));

    drop(robot);
    assert_eq!((duty(&b, 0), duty(&b, 1)), ("0".into(), "0".into()));
    assert_eq!(lines.line("motor standby").level(), Some(false));
    assert_eq!(b.tree.read(&format!("{CHIP}/pwm-4:0/enable")), "0");
    let written = b.port.written();
    assert_eq!(
        &written[written.len() - 2..],
        [0xA5, 0x25],
        "the LIDAR was stopped"
    );
}

#[test]
fn a_failing_device_stops_what_was_already_opened_and_names_itself() {
    let b = board();
    b.i2c.set_reg(reg::WHO_AM_I, 0x73);
    let mut lines = FakeLines::default();
    let Err(e) = open(&b, &mut lines) else {
        panic!("opened with an MPU-9255");
    };
    assert_eq!(
        e.to_string(),
        "imu: /dev/i2c-2: device 0x68: WHO_AM_I (register 0x75) reads 0x73, not the MPU-9250's 0x71"
    );
    // The motors had been opened: dropping them put the bridges to sleep.
    assert_eq!(
        lines.line("motor standby").history(),
        vec![false, true, false]
    );
    assert_eq!(b.tree.read(&format!("{CHIP}/pwm-4:0/enable")), "0");
    assert!(
        b.port.written().is_empty(),
        "the LIDAR was touched before the IMU was up"
    );

    let mut b = board();
    b.config.encoders.right.path = b.tree.path("counter/counter7/count0/count");
    let Err(e) = open(&b, &mut FakeLines::default()) else {
        panic!("opened without the right encoder");
    };
    let text = e.to_string();
    assert!(
        text.starts_with(&format!(
            "encoders: {}: cannot open to read",
            b.config.encoders.right.path.display()
        )),
        "{text}"
    );

    let mut b = board();
    b.config.motors.left.polarity = 0;
    let Err(e) = open(&b, &mut FakeLines::default()) else {
        panic!("opened with polarity 0");
    };
    assert_eq!(
        e.to_string(),
        "config: robot config: key 'bbb.motors.left.polarity': must be 1 or -1, got 0"
    );
}

#[test]
fn hardware_open_needs_a_bbb_section_and_names_the_devices_it_cannot_open() {
    let robot = RobotConfig::with_name("m");
    let Err(e) = BbbRobot::open(&robot, &toml::Table::new(), 1) else {
        panic!("opened without a [bbb] section");
    };
    assert!(
        e.to_string()
            .starts_with("bbb: robot config 'm' has no [bbb] section"),
        "{e}"
    );

    let tree = TempTree::new("robot-open");
    let mut config = BbbConfig::default();
    config.imu.bus = tree.path("i2c-2");
    let robot = RobotConfig {
        bbb: Some(config),
        ..RobotConfig::with_name("m")
    };
    let settings: toml::Table = toml::from_str("world = \"maze\"").unwrap();
    let Err(e) = BbbRobot::open(&robot, &settings, 1) else {
        panic!("opened a bus that is not there");
    };
    let text = e.to_string();
    assert!(
        text.starts_with(&format!(
            "imu: {}: cannot open the I2C bus: ",
            tree.path("i2c-2").display()
        )),
        "{text}"
    );
}

#[test]
fn the_bbb_driver_kind_registers_both_driver_actors() {
    assert_eq!("bbb".parse::<DriverKind>(), Ok(DriverKind::Bbb));
    let e = "pi".parse::<DriverKind>().unwrap_err();
    assert!(e.contains("available: sim, bbb"), "{e}");
    let mut registry = ActorRegistry::default();
    mbot_drivers::register(&mut registry, DriverKind::Bbb);
    assert!(registry.get("driver_read").is_some());
    assert!(registry.get("driver_write").is_some());
}

#[test]
fn the_example_robot_config_spells_out_the_defaults() {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/robots/mbot-bbb.toml");
    let robot = RobotConfig::load(&path).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(robot.bbb, Some(BbbConfig::default()));
    assert_eq!(robot.name, "mbot-bbb");
}
