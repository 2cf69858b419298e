use super::super::fake::{FakeClock, FakeI2c};
use super::*;

fn config() -> BbbImuConfig {
    BbbImuConfig {
        bias_samples: 20,
        ..BbbImuConfig::default()
    }
}

fn still(gyro: [i16; 3]) -> RawSample {
    RawSample {
        accel: [0, 0, 8192],
        temp: 0,
        gyro,
    }
}

#[test]
fn open_checks_the_chip_and_writes_the_configuration() {
    let i2c = FakeI2c::mpu9250();
    let clock = FakeClock::new(0);
    let config = BbbImuConfig {
        gyro_range_dps: 1000,
        accel_range_g: 8,
        dlpf_hz: 41,
        sample_rate_divider: 9,
        ..config()
    };
    Mpu9250::open(Box::new(i2c.clone()), &config, Arc::new(clock.clone())).unwrap();
    assert_eq!(
        i2c.writes(),
        vec![
            (reg::PWR_MGMT_1, 0x80),
            (reg::PWR_MGMT_1, 0x01),
            (reg::PWR_MGMT_2, 0x00),
            (reg::SMPLRT_DIV, 9),
            (reg::CONFIG, 3),
            (reg::GYRO_CONFIG, 2 << 3),
            (reg::ACCEL_CONFIG, 2 << 3),
            (reg::ACCEL_CONFIG2, 3),
        ]
    );
    // Reset and settle waits, then 19 sample periods of 10 ms between 20 samples.
    assert_eq!(clock.now_ns(), 200_000_000 + 19 * 10_000_000);
    assert_eq!(i2c.burst_reads(), 20);
}

/// librobotcontrol's mpu.c (its issue #75): boards carry an MPU-9255 (0x73) or a 6500
/// die (0x70) as often as a 9250 (0x71), with the same gyro and accelerometer registers.
#[test]
fn the_9250_9255_and_6500_are_taken_and_named() {
    for (who, name) in [(0x71, "MPU-9250"), (0x73, "MPU-9255"), (0x70, "MPU-6500")] {
        let i2c = FakeI2c::answering(who);
        let imu = Mpu9250::open(Box::new(i2c), &config(), Arc::new(FakeClock::new(0)))
            .unwrap_or_else(|e| panic!("{who:#04x}: {e}"));
        assert_eq!(imu.chip(), name);
    }
}

#[test]
fn a_wrong_who_am_i_is_refused_saying_what_it_read() {
    let i2c = FakeI2c::answering(0x68);
    let Err(e) = Mpu9250::open(
        Box::new(i2c.clone()),
        &config(),
        Arc::new(FakeClock::new(0)),
    ) else {
        panic!("opened an MPU-6050");
    };
    assert_eq!(
        e.to_string(),
        "/dev/i2c-2: device 0x68: WHO_AM_I (register 0x75) reads 0x68, which is none of \
         0x71 MPU-9250, 0x73 MPU-9255, 0x70 MPU-6500"
    );
    assert!(i2c.writes().is_empty(), "wrote to an unknown chip");
}

#[test]
fn an_io_error_is_passed_on_with_the_bus() {
    let i2c = FakeI2c::mpu9250();
    i2c.fail_from_now();
    let Err(e) = Mpu9250::open(Box::new(i2c), &config(), Arc::new(FakeClock::new(0))) else {
        panic!("opened a chip that does not answer");
    };
    assert!(
        e.to_string()
            .starts_with("/fake/i2c: reading 1 bytes from register 0x75"),
        "{e}"
    );
}

#[test]
fn readings_are_scaled_to_si_units_with_the_bias_removed() {
    let i2c = FakeI2c::mpu9250();
    for _ in 0..20 {
        i2c.push_sample(still([100, -50, 20]).to_bytes());
    }
    let clock = FakeClock::new(0);
    let config = config(); // 500 deg/s, 4 g
    let mut imu = Mpu9250::open(Box::new(i2c.clone()), &config, Arc::new(clock.clone())).unwrap();
    let lsb = (500.0f64 / 32768.0).to_radians();
    let bias = imu.bias_radps();
    assert!((f64::from(bias[0]) - 100.0 * lsb).abs() < 1e-7, "{bias:?}");
    assert!((f64::from(bias[2]) - 20.0 * lsb).abs() < 1e-7, "{bias:?}");
    i2c.push_sample(
        RawSample {
            accel: [8192, -4096, 8192],
            temp: 0,
            gyro: [100 + 655, -50, 20],
        }
        .to_bytes(),
    );
    clock.advance(20_000_000);
    let r = imu.read().unwrap();
    assert!((r.accel_mps2[0] - 9.80665).abs() < 1e-4, "{r:?}");
    assert!((r.accel_mps2[1] + 4.903325).abs() < 1e-4, "{r:?}");
    // 655 LSB at 500 deg/s full scale is 9.99 deg/s.
    assert!(
        (f64::from(r.gyro_radps[0]) - 655.0 * lsb).abs() < 1e-6,
        "{r:?}"
    );
    assert!(
        r.gyro_radps[1].abs() < 1e-6 && r.gyro_radps[2].abs() < 1e-6,
        "{r:?}"
    );
    assert_eq!(r.yaw_rad, 0.0);
}

#[test]
fn yaw_integrates_the_corrected_z_rate_over_each_readings_dt() {
    let i2c = FakeI2c::mpu9250();
    for _ in 0..20 {
        i2c.push_sample(still([0, 0, -30]).to_bytes());
    }
    let clock = FakeClock::new(5_000);
    let mut imu = Mpu9250::open(Box::new(i2c.clone()), &config(), Arc::new(clock.clone())).unwrap();
    // +1000 LSB on z over the bias: 15.26 deg/s.
    let rate = 1000.0 * (500.0f64 / 32768.0).to_radians();
    i2c.push_sample(still([0, 0, 970]).to_bytes());
    clock.advance(20_000_000);
    let r = imu.read().unwrap();
    // The first step averages the still rate (0) and the new one.
    assert!(
        (f64::from(r.yaw_rad) - 0.5 * rate * 0.02).abs() < 1e-6,
        "{r:?}"
    );
    clock.advance(30_000_000);
    let r = imu.read().unwrap();
    assert!(
        (f64::from(r.yaw_rad) - rate * (0.01 + 0.03)).abs() < 1e-6,
        "{r:?}"
    );
    i2c.push_sample(still([0, 0, -30]).to_bytes());
    clock.advance(10_000_000);
    let r = imu.read().unwrap();
    assert!(
        (f64::from(r.yaw_rad) - rate * (0.04 + 0.005)).abs() < 1e-6,
        "{r:?}"
    );
}

#[test]
fn a_robot_that_moves_during_the_bias_is_refused() {
    let i2c = FakeI2c::mpu9250();
    for i in 0..20 {
        // z swings by 200 LSB (3 deg/s at 500 deg/s full scale).
        i2c.push_sample(still([0, 0, if i == 7 { 200 } else { 0 }]).to_bytes());
    }
    let Err(e) = Mpu9250::open(Box::new(i2c), &config(), Arc::new(FakeClock::new(0))) else {
        panic!("measured a bias in motion");
    };
    let text = e.to_string();
    assert!(text.contains("the gyro's z axis spread 3.05 deg/s over 20 samples (at most 2 allowed): the robot moved"), "{text}");
}

#[test]
fn an_impossible_range_is_refused_before_touching_the_chip() {
    let i2c = FakeI2c::mpu9250();
    let config = BbbImuConfig {
        gyro_range_dps: 300,
        ..config()
    };
    let Err(e) = Mpu9250::open(Box::new(i2c.clone()), &config, Arc::new(FakeClock::new(0))) else {
        panic!("opened with a 300 deg/s range");
    };
    assert!(
        e.to_string().contains("no gyro full scale of 300 deg/s"),
        "{e}"
    );
    assert!(i2c.writes().is_empty());
}

#[test]
fn samples_are_big_endian() {
    let mut b = [0u8; 14];
    b[0] = 0x12;
    b[1] = 0x34;
    b[12] = 0xFF;
    b[13] = 0xFE;
    let s = RawSample::parse(&b);
    assert_eq!(s.accel[0], 0x1234);
    assert_eq!(s.gyro[2], -2);
    assert_eq!(s.to_bytes(), b);
}
