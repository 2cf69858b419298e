//! The BeagleBone Blue driver on each kernel the board ships with, from the default config
//! alone: a 4.19-ti tree (the course images) and a 5.10-ti tree, each with its real
//! nesting, `device` links and boot-time values (`fake::kernel` names the sources), GPIO
//! chips that answer as that kernel's `gpio_ioctl` does, and an MPU-9255 (WHO_AM_I 0x73)
//! where the course's boards had a 9250. On each, the robot opens, a second of 50 Hz
//! control ticks runs through the `Hardware` traits, and `check` names what it found.

use mbot_drivers::bbb::fake::{BoardTree, FakeChips, FakeClock, FakeI2c, FakeI2cBuses, Kernel};
use mbot_drivers::bbb::gpio::Abi;
use mbot_drivers::bbb::i2c::I2cOpener;
use mbot_drivers::bbb::mpu9250::RawSample;
use mbot_drivers::bbb::{check, BbbConfig, BbbDevices, BbbRobot, CdevLines, Layout};
use mbot_drivers::{Encoders, Imu, MotorPwm};
use std::path::Path;
use std::sync::Arc;

struct Rig {
    board: BoardTree,
    chips: FakeChips,
    i2c: FakeI2c,
    clock: FakeClock,
    config: BbbConfig,
}

fn rig(kernel: Kernel) -> Rig {
    let i2c = FakeI2c::mpu9255();
    let mut config = BbbConfig::default();
    config.imu.bias_samples = 10;
    config.lidar.enabled = false;
    for _ in 0..10 {
        let still = RawSample {
            accel: [0, 0, 8192],
            temp: 0,
            gyro: [0, 0, 12],
        };
        i2c.push_sample(still.to_bytes());
    }
    Rig {
        board: BoardTree::new(kernel),
        chips: FakeChips::new(kernel),
        i2c,
        clock: FakeClock::for_board(0),
        config,
    }
}

fn open(r: &Rig) -> Result<BbbRobot, mbot_drivers::DriverError> {
    let mut buses = FakeI2cBuses {
        root: r.board.root(),
        chip: r.i2c.clone(),
    };
    let imu = &r.config.imu;
    let imu = buses
        .open(&imu.bus, imu.address, imu.force)
        .map_err(|e| mbot_drivers::DriverError::new("imu", e))?;
    let devices = BbbDevices {
        imu,
        lidar: None,
        clock: Arc::new(r.clock.clone()),
    };
    let mut lines = CdevLines::new(r.chips.clone());
    BbbRobot::with_devices(&r.config, &r.board.root(), devices, &mut lines)
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .trim()
        .to_string()
}

/// A second of the control chain's driver work at 50 Hz: a duty out, both encoders and
/// the IMU in, with the wheels turning as the duty says (left counts down going forward).
fn drive_one_second(r: &Rig, robot: &mut BbbRobot) -> (i64, i64) {
    let mut ticks = (0, 0);
    let (mut left, mut right) = (0i64, 0i64);
    for _ in 0..50 {
        robot.set_duty(0.4, 0.4).unwrap();
        left -= 8;
        right += 8;
        r.board.set_count(0, left.rem_euclid(1 << 32));
        r.board.set_count(1, right);
        r.i2c.push_sample(
            RawSample {
                accel: [0, 0, 8192],
                temp: 0,
                gyro: [0, 0, 12],
            }
            .to_bytes(),
        );
        r.clock.advance(20_000_000);
        ticks = robot.read_ticks().unwrap();
        robot.read_imu().unwrap();
    }
    ticks
}

#[test]
fn on_4_19_the_gpio_is_v1_the_eqep_a_platform_device_and_a_foreign_channel_freed() {
    let r = rig(Kernel::K419);
    let mut robot = open(&r).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(robot.layout(), Layout::Eqep419);
    // librobotcontrol's gpio.c speaks v1 only, and 4.19's gpio_ioctl answers the v2
    // numbers with EINVAL: every line was requested through v1 after v2 was refused.
    let granted = r.chips.granted();
    assert_eq!(granted.len(), 5, "{granted:?}");
    assert!(
        granted.iter().all(|(_, _, abi)| *abi == Abi::V1),
        "{granted:?}"
    );
    assert!(r.chips.v2_refused() >= 5);
    // ehrpwm1 channel 1 had been left at 20 ms: it was unexported before the 25 kHz
    // period was set (the two channels share the period register), then exported again.
    let events = r.board.pwm_events();
    assert_eq!(
        events,
        [
            "unexport pwmchip2 1",
            "export pwmchip2 0",
            "export pwmchip2 1"
        ],
        "{events:?}"
    );
    assert_eq!(read(&r.board.ehrpwm1_file(1, "period")), "40000");
    // librobotcontrol's encoder_eqep.c: the platform device's `enabled`, then `position`.
    assert_eq!(read(&r.board.eqep_dir(0).join("enabled")), "1");
    assert_eq!(robot.imu().chip(), "MPU-9255");

    // Forward: with the course firmware's signs both wheels count up.
    assert_eq!(drive_one_second(&r, &mut robot), (400, 400));
    assert_eq!(read(&r.board.ehrpwm1_file(0, "duty_cycle")), "16000");
    // Motor 2 is mirrored (librobotcontrol's polarity -1): its reverse line is high.
    assert_eq!(r.chips.line("/dev/gpiochip0", 10).level(), Some(true));
    drop(robot);
    assert_eq!(
        r.chips.line("/dev/gpiochip0", 20).level(),
        Some(false),
        "standby"
    );
}

#[test]
fn on_5_10_the_counters_are_found_by_name_and_a_zero_ceiling_is_written() {
    let mut r = rig(Kernel::K510);
    // inv_mpu6050 holds the IMU on this tree (the next test): share it.
    r.config.imu.force = true;
    let mut robot = open(&r).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(robot.layout(), Layout::Counter510);
    let granted = r.chips.granted();
    assert!(
        granted.iter().all(|(_, _, abi)| *abi == Abi::V2),
        "{granted:?}"
    );
    assert_eq!(r.chips.v2_refused(), 0);
    // eQEP0 is counter2 on this tree: found by its device, not by its number.
    let left = r.board.eqep_dir(0);
    assert!(
        left.ends_with("48300180.counter/counter2/count0"),
        "{}",
        left.display()
    );
    // Mainline ti-eqep leaves QPOSMAX at 0: the count would stay 0 until it is written.
    assert_eq!(read(&left.join("ceiling")), "4294967295");
    assert_eq!(read(&left.join("enable")), "1");
    assert_eq!(read(&r.board.eqep_dir(1).join("ceiling")), "4294967295");
    let events = r.board.pwm_events();
    assert_eq!(events[0], "unexport pwmchip4 1", "{events:?}");

    assert_eq!(drive_one_second(&r, &mut robot), (400, 400));
    assert_eq!(read(&r.board.ehrpwm1_file(1, "duty_cycle")), "16000");
}

#[test]
fn on_5_10_the_kernels_imu_driver_is_named_and_force_takes_the_chip() {
    let mut r = rig(Kernel::K510);
    let Err(e) = open(&r) else {
        panic!("addressed a chip inv_mpu6050 holds");
    };
    let text = e.to_string();
    assert!(
        text.contains(
            "cannot address device 0x68 (ioctl I2C_SLAVE): the kernel's inv-mpu6050-i2c \
             driver holds 2-0068"
        ),
        "{text}"
    );
    assert!(text.contains("bbb.imu.force = true"), "{text}");
    r.config.imu.force = true;
    let robot = open(&r).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(robot.imu().chip(), "MPU-9255");
}

#[test]
fn the_check_names_each_kernels_layout_and_where_each_device_was_found() {
    for (kernel, layout, pwmchip, counter) in [
        (Kernel::K419, "4.19", "pwmchip2", "48300180.eqep/position"),
        (Kernel::K510, "5.10+", "pwmchip4", "counter2/count0/count"),
    ] {
        let r = rig(kernel);
        let mut config = r.config.clone();
        config.imu.force = true;
        let mut buses = FakeI2cBuses {
            root: r.board.root(),
            chip: r.i2c.clone(),
        };
        let report = check(&config, &r.board.root(), &mut r.chips.clone(), &mut buses);
        assert_eq!(report.layout.name(), layout);
        assert!(report.kernel.is_some());
        let failed: Vec<_> = report
            .devices
            .iter()
            .filter(|d| d.result.is_err())
            .collect();
        assert!(failed.is_empty(), "{kernel:?}: {failed:#?}");
        assert_eq!(report.devices.len(), 11);
        let left = &report.devices[0];
        assert_eq!(left.device, "left motor PWM");
        assert!(
            left.result.as_ref().unwrap().starts_with(pwmchip),
            "{left:?}"
        );
        let encoder = &report.devices[7];
        assert!(encoder.path.ends_with(counter), "{encoder:?}");
        let imu = report.devices[9].result.as_ref().unwrap();
        assert_eq!(imu, "MPU-9255 (WHO_AM_I 0x73) at 0x68 on /dev/i2c-2");
        // The check changed nothing: no channel exported, no line requested.
        assert!(!r.board.pwm_events().iter().any(|e| e.starts_with("export")));
        assert!(r.chips.granted().is_empty());
    }
}

#[test]
fn a_held_gpio_line_fails_the_check_as_it_fails_the_driver() {
    for kernel in [Kernel::K419, Kernel::K510] {
        let r = rig(kernel);
        r.chips.hold("/dev/gpiochip0", 20, "sysfs");
        let mut buses = FakeI2cBuses {
            root: r.board.root(),
            chip: r.i2c.clone(),
        };
        let report = check(&r.config, &r.board.root(), &mut r.chips.clone(), &mut buses);
        let standby = &report.devices[2];
        assert_eq!(standby.device, "motor standby line");
        let why = standby.result.as_ref().unwrap_err();
        assert!(
            why.ends_with("line 20 of gpiochip0 [44e07000.gpio] is held by 'sysfs'"),
            "{why}"
        );

        let mut r = r;
        r.config.imu.force = true;
        let Err(e) = open(&r) else {
            panic!("{kernel:?}: the driver took a held line");
        };
        let text = e.to_string();
        assert!(
            text.contains("line 20 (motor standby) is held by 'sysfs'"),
            "{text}"
        );
    }
}
