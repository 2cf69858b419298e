//! A tick of `BbbRobot` (a duty write, both encoders, the IMU, the LIDAR) allocates
//! nothing: buffers are made at open, sysfs paths become C strings on the stack. The fake
//! devices are fed between the counted stretches, so only the driver's own work counts.

use mbot_drivers::bbb::fake::{BoardTree, FakeClock, FakeI2c, FakeLidarPort, FakeLines, Kernel};
use mbot_drivers::bbb::mpu9250::RawSample;
use mbot_drivers::bbb::rplidar::protocol::Node;
use mbot_drivers::bbb::{BbbConfig, BbbDevices, BbbRobot};
use mbot_drivers::{Encoders, Imu, Lidar, MotorPwm};
use mbot_runtime::msg::LidarScan;
use mbot_testkit::{count_allocations, CountingAlloc};
use std::sync::Arc;

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

#[test]
fn a_tick_of_the_bbb_robot_allocates_nothing() {
    // The 5.10 board: counters through the counter subsystem, found at open.
    let board = BoardTree::new(Kernel::K510);
    let mut config = BbbConfig::default();
    config.imu.bias_samples = 10;
    let i2c = FakeI2c::mpu9250();
    let port = FakeLidarPort::new(Vec::new());
    port.set_max_read(4096);
    let clock = FakeClock::for_board(0);
    let devices = BbbDevices {
        imu: Box::new(i2c.clone()),
        lidar: Some(Box::new(port.clone())),
        clock: Arc::new(clock.clone()),
    };
    let mut robot =
        BbbRobot::with_devices(&config, &board.root(), devices, &mut FakeLines::default()).unwrap();
    let mut scan = LidarScan::boxed_empty();
    // 2000 nodes a second, 360 a revolution: 40 nodes a 20 ms tick.
    let mut node = 0usize;
    let (mut allocations, mut scans) = (0, 0);
    for tick in 0..300u64 {
        board.set_count(0, tick as i64 * 37);
        board.set_count(1, 4_294_967_295 - tick as i64 * 41);
        i2c.push_sample(
            RawSample {
                accel: [10, -20, 8192],
                temp: 300,
                gyro: [1, 2, (tick % 50) as i16],
            }
            .to_bytes(),
        );
        let mut bytes = Vec::new();
        for _ in 0..40 {
            let i = node % 360;
            let n = Node {
                quality: 30,
                start: i == 0,
                angle_q6: (i * 64) as u16,
                distance_q2: 4000,
            };
            bytes.extend_from_slice(&n.to_bytes());
            node += 1;
        }
        port.send(&bytes);
        clock.advance(20_000_000);
        let duty = 0.1 + tick as f32 * 0.002;
        let (result, counts) = count_allocations(|| -> Result<bool, mbot_drivers::DriverError> {
            robot.set_duty(duty, duty * 0.5)?;
            robot.read_ticks()?;
            robot.read_imu()?;
            robot.read_scan(&mut scan)
        });
        scans += u32::from(result.unwrap());
        allocations += counts.other;
    }
    assert_eq!(allocations, 0, "the driver allocated on its tick path");
    assert!(scans >= 30, "{scans} scans");
    assert_eq!(scan.beam_count, 360);
}
