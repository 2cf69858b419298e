//! The demo schedule in lockstep is a pure function of its seed: the same seed gives the same
//! topic streams bit for bit, another seed gives other streams.

use mbot_drivers::DriverKind;
use mbot_runtime::executor::lockstep::Lockstep;
use mbot_runtime::msg::Message;
use mbot_runtime::safety::MotorSafety;
use mbot_runtime::{topics, ActorRegistry, RobotConfig, Schedule, Subscriber};
use std::path::Path;

fn registry() -> ActorRegistry {
    let mut r = ActorRegistry::default();
    mbot_actors::register(&mut r);
    mbot_drivers::register(&mut r, DriverKind::Sim);
    r
}

/// FNV-1a over the bytes of every sample, in order.
#[derive(Default)]
struct StreamHash {
    hash: u64,
    samples: u64,
}

impl StreamHash {
    fn add<T: Message>(&mut self, sub: &Subscriber<T>) {
        while let Some(sample) = sub.receive().unwrap() {
            // SAFETY: `Message` types have no padding, so every byte is initialized.
            let bytes = unsafe {
                std::slice::from_raw_parts((&*sample as *const T).cast::<u8>(), size_of::<T>())
            };
            self.hash = bytes
                .iter()
                .fold(self.hash ^ 0xcbf2_9ce4_8422_2325, |h, &b| {
                    (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
                });
            self.samples += 1;
        }
    }
}

/// Runs the demo schedule for 20 simulated seconds; returns per-topic (hash, samples).
fn run_demo(seed: u64, tag: &str) -> Vec<(u64, u64)> {
    let registry = registry();
    let schedule = Schedule::load(Path::new("schedules/demo.toml"), &registry).unwrap();
    let robot_file = RobotConfig::load(Path::new("configs/robots/sim.toml")).unwrap();
    let robot = RobotConfig {
        name: format!("det{}-{tag}", std::process::id()),
        ..robot_file
    };
    let (bus, mut lockstep) =
        Lockstep::start_local(&schedule, &robot, &registry, MotorSafety::new(), seed).unwrap();
    let encoders = bus.subscriber(topics::ENCODERS).unwrap();
    let imu = bus.subscriber(topics::IMU).unwrap();
    let odometry = bus.subscriber(topics::ODOMETRY).unwrap();
    let pwm = bus.subscriber(topics::MOTOR_PWM).unwrap();
    let truth = bus.subscriber(topics::TRUE_POSE).unwrap();
    let mut hashes: Vec<StreamHash> = (0..5).map(|_| StreamHash::default()).collect();
    while lockstep
        .next_deadline_ns()
        .is_some_and(|t| t <= 20_000_000_000)
    {
        lockstep.step().unwrap();
        hashes[0].add(&encoders);
        hashes[1].add(&imu);
        hashes[2].add(&odometry);
        hashes[3].add(&pwm);
        hashes[4].add(&truth);
    }
    let totals = lockstep.stop();
    assert_eq!(totals[0].total_ticks, 1000, "20 s at 50 Hz");
    hashes.iter().map(|h| (h.hash, h.samples)).collect()
}

#[test]
fn lockstep_same_seed_gives_identical_topic_streams() {
    let a = run_demo(7, "a");
    let b = run_demo(7, "b");
    assert_eq!(a, b);
    // Every stream carried a sample per control tick.
    assert!(a.iter().all(|&(_, n)| n == 1000), "{a:?}");
}

#[test]
fn lockstep_other_seed_gives_other_sensor_noise() {
    let a = run_demo(7, "c");
    let b = run_demo(8, "d");
    // The gyro noise is seeded: the IMU stream differs.
    assert_ne!(a[1].0, b[1].0);
}
