//! `BbbRobot` opened over a fake board with the default config: a 5.10 kernel's sysfs tree
//! for the PWM channels and encoder counters (found by device, not configured), recording
//! GPIO lines, a register-map MPU-9250 and a scripted RPLidar, used through the
//! `Hardware` traits as the driver actors use it. Each kernel's own facts are held by
//! `bbb_kernels.rs`.

use mbot_drivers::bbb::fake::{
    BoardTree, FakeClock, FakeI2c, FakeLidarPort, FakeLines, Kernel, TempTree,
};
use mbot_drivers::bbb::mpu9250::{reg, RawSample};
use mbot_drivers::bbb::rplidar::protocol::Node;
use mbot_drivers::bbb::{BbbConfig, BbbDevices, BbbRobot};
use mbot_drivers::{DriverKind, Encoders, Hardware, Imu, Lidar, MotorPwm};
use mbot_runtime::msg::LidarScan;
use mbot_runtime::{ActorRegistry, RobotConfig};
use std::sync::Arc;

struct Board {
    tree: BoardTree,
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

/// A 5.10 board with every default: the devices are found, not configured.
fn board() -> Board {
    let tree = BoardTree::new(Kernel::K510);
    // eQEP0 (left) just below the wrap, eQEP1 (right) at 100.
    tree.set_count(0, 4_294_967_290);
    tree.set_count(1, 100);
    let mut config = BbbConfig::default();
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
        clock: FakeClock::for_board(1_000_000),
    }
}

fn open(b: &Board, lines: &mut FakeLines) -> Result<BbbRobot, mbot_drivers::DriverError> {
    let devices = BbbDevices {
        imu: Box::new(b.i2c.clone()),
        lidar: Some(Box::new(b.port.clone())),
        clock: Arc::new(b.clock.clone()),
    };
    BbbRobot::with_devices(&b.config, &b.tree.root(), devices, lines)
}

fn pwm(b: &Board, channel: u32, file: &str) -> String {
    std::fs::read_to_string(b.tree.ehrpwm1_file(channel, file))
        .unwrap()
        .trim()
        .to_string()
}

fn duty(b: &Board, channel: u32) -> String {
    pwm(b, channel, "duty_cycle")
}

#[test]
fn the_robot_drives_counts_senses_and_scans_through_the_hardware_traits() {
    let b = board();
    let mut lines = FakeLines::default();
    let mut robot = open(&b, &mut lines).unwrap();
    assert_eq!(pwm(&b, 0, "period"), "40000");
    assert_eq!(pwm(&b, 1, "enable"), "1");
    let enable = std::fs::read_to_string(b.tree.eqep_dir(0).join("enable")).unwrap();
    assert_eq!(enable.trim(), "1");
    assert_eq!(lines.line("motor standby").level(), Some(true));

    robot.set_duty(0.5, 0.25).unwrap();
    assert_eq!((duty(&b, 0), duty(&b, 1)), ("20000".into(), "10000".into()));
    assert_eq!(lines.line("left motor in_a").level(), Some(true));
    assert_eq!(
        lines.line("right motor in_b").level(),
        Some(true),
        "polarity -1"
    );

    b.tree.set_count(0, 6);
    b.tree.set_count(1, 90);
    // Left wrapped up by 12 with sign -1 (the course firmware's ENCODER_DIR_LEFT): 12
    // ticks back; right counted down 10 with sign +1.
    assert_eq!(robot.read_ticks().unwrap(), (-12, -10));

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
    assert_eq!(pwm(&b, 0, "enable"), "0");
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
    b.i2c.set_reg(reg::WHO_AM_I, 0x12);
    let mut lines = FakeLines::default();
    let Err(e) = open(&b, &mut lines) else {
        panic!("opened with an unknown chip");
    };
    assert_eq!(
        e.to_string(),
        "imu: /dev/i2c-2: device 0x68: WHO_AM_I (register 0x75) reads 0x12, which is none of \
         0x71 MPU-9250, 0x73 MPU-9255, 0x70 MPU-6500"
    );
    // The motors had been opened: dropping them put the bridges to sleep.
    assert_eq!(
        lines.line("motor standby").history(),
        vec![false, true, false]
    );
    assert_eq!(pwm(&b, 0, "enable"), "0");
    assert!(
        b.port.written().is_empty(),
        "the LIDAR was touched before the IMU was up"
    );

    let mut b = board();
    // An override is a path on the board, looked up under the root like every other.
    let counter7 = "/sys/bus/counter/devices/counter7/count0/count";
    b.config.encoders.right.path = Some(counter7.into());
    let missing = b.tree.tree.path(&counter7[1..]);
    let Err(e) = open(&b, &mut FakeLines::default()) else {
        panic!("opened without the right encoder");
    };
    let text = e.to_string();
    assert!(
        text.starts_with(&format!(
            "encoders: {}: cannot open to read",
            missing.display()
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
    let bus = tree.path("i2c-2");
    let text = format!("name = \"m\"\n[bbb.imu]\nbus = \"{}\"\n", bus.display());
    let robot = RobotConfig::parse(std::path::Path::new("m.toml"), &text).unwrap();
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
    assert_eq!(
        BbbConfig::from_robot(&robot).unwrap(),
        Some(BbbConfig::default())
    );
    assert_eq!(robot.name, "mbot-bbb");
}
