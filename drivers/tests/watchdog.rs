//! The motor watchdog and the safety hook, against a recording fake of the hardware.

use mbot_drivers::actors::{build_driver_read, build_driver_write};
use mbot_drivers::{DriverError, Encoders, Hardware, Imu, ImuReading, Lidar, MotorPwm};
use mbot_runtime::executor::lockstep::Lockstep;
use mbot_runtime::msg::{read_name, LidarScan, MotorPwm as PwmMsg, RuntimeEventKind};
use mbot_runtime::safety::MotorSafety;
use mbot_runtime::{topics, ActorRegistry, RobotConfig, Schedule};
use std::cell::RefCell;
use std::path::Path;

thread_local! {
    /// Every duty the driver wrote, in order (lockstep runs on this thread).
    static WRITTEN: RefCell<Vec<(f32, f32)>> = const { RefCell::new(Vec::new()) };
}

struct Recorder;

impl MotorPwm for Recorder {
    fn set_duty(&mut self, left: f32, right: f32) -> Result<(), DriverError> {
        WRITTEN.with(|w| w.borrow_mut().push((left, right)));
        Ok(())
    }
}
impl Encoders for Recorder {
    fn read_ticks(&mut self) -> Result<(i64, i64), DriverError> {
        Ok((0, 0))
    }
}
impl Imu for Recorder {
    fn read_imu(&mut self) -> Result<ImuReading, DriverError> {
        Ok(ImuReading::default())
    }
}
impl Lidar for Recorder {
    fn read_scan(&mut self, _: &mut LidarScan) -> Result<bool, DriverError> {
        Ok(false)
    }
}
impl Hardware for Recorder {
    fn open(_: &RobotConfig, _: &toml::Table, _: u64) -> Result<Self, DriverError> {
        Ok(Recorder)
    }
    fn emergency_stopper(&self) -> Box<dyn Fn() + Send + Sync> {
        Box::new(|| {})
    }
}

const SCHEDULE: &str = r#"
name = "watchdog"
[[executor]]
name = "control"
trigger = { fixed_rate = { rate_hz = 50.0 } }
actors = ["driver_read", "driver_write"]
[params.driver_write]
watchdog_periods = 5
"#;

/// Runs the driver for `ticks` ticks, publishing a command before the ticks in `commanded`.
fn run(
    tag: &str,
    ticks: u64,
    commanded: impl Fn(u64) -> bool,
    safety: &MotorSafety,
    engage_at: Option<u64>,
) -> Vec<(f32, f32)> {
    run_with(tag, ticks, commanded, safety, engage_at, (0.5, -0.25)).0
}

/// [`run`] with the commanded `duty`; also the details of each `actor_failed` event.
fn run_with(
    tag: &str,
    ticks: u64,
    commanded: impl Fn(u64) -> bool,
    safety: &MotorSafety,
    engage_at: Option<u64>,
    duty: (f32, f32),
) -> (Vec<(f32, f32)>, Vec<String>) {
    WRITTEN.with(|w| w.borrow_mut().clear());
    let mut registry = ActorRegistry::default();
    registry.register("driver_read", build_driver_read::<Recorder>);
    registry.register("driver_write", build_driver_write::<Recorder>);
    let schedule = Schedule::parse(Path::new("watchdog.toml"), SCHEDULE, &registry).unwrap();
    let robot = RobotConfig::with_name(&format!("wd{}-{tag}", std::process::id()));
    let (bus, mut lockstep) =
        Lockstep::start_local(&schedule, &robot, &registry, safety.clone(), 1).unwrap();
    let commands = bus.publisher(topics::MOTOR_PWM).unwrap();
    let events = bus.subscriber(topics::EVENTS).unwrap();
    let mut failures = Vec::new();
    for tick in 0..ticks {
        if commanded(tick) {
            commands
                .publish(&PwmMsg {
                    stamp_ns: 0,
                    left_duty: duty.0,
                    right_duty: duty.1,
                })
                .unwrap();
        }
        if engage_at == Some(tick) {
            safety.engage();
        }
        lockstep.step().unwrap();
        while let Some(e) = events.receive().unwrap() {
            if RuntimeEventKind::from_wire(e.kind) == Some(RuntimeEventKind::ActorFailed) {
                failures.push(read_name(&e.detail).to_string());
            }
        }
    }
    lockstep.stop();
    (WRITTEN.with(|w| w.borrow().clone()), failures)
}

#[test]
fn the_watchdog_zeroes_the_motors_five_periods_after_the_last_command() {
    let written = run("once", 12, |t| t == 0, &MotorSafety::new(), None);
    // Ticks 0-4 still carry the command, tick 5 (five periods without one) is zero; the
    // last entry is the stop() of driver_write.
    assert_eq!(&written[..5], &[(0.5, -0.25); 5]);
    assert!(written[5..].iter().all(|&d| d == (0.0, 0.0)), "{written:?}");
    assert_eq!(written.len(), 13);
}

#[test]
fn a_steady_stream_of_commands_keeps_the_motors_running() {
    let written = run("steady", 12, |_| true, &MotorSafety::new(), None);
    assert!(
        written[..12].iter().all(|&d| d == (0.5, -0.25)),
        "{written:?}"
    );
    assert_eq!(
        written[12],
        (0.0, 0.0),
        "stopping the driver stops the motors"
    );
}

#[test]
fn an_engaged_safety_hook_holds_the_motors_at_zero_until_released() {
    let safety = MotorSafety::new();
    let written = run("safety", 8, |_| true, &safety, Some(3));
    assert_eq!(&written[..3], &[(0.5, -0.25); 3]);
    assert!(written[3..].iter().all(|&d| d == (0.0, 0.0)), "{written:?}");
}

#[test]
fn a_motor_command_that_is_not_a_number_stops_the_motors_and_fails_the_actor() {
    for (tag, duty) in [("nan", (f32::NAN, 0.2)), ("inf", (0.2, f32::NEG_INFINITY))] {
        let (written, failures) = run_with(tag, 4, |t| t == 1, &MotorSafety::new(), None, duty);
        // Tick 0 had no command; from tick 1 the bad one is refused, every tick, at zero.
        assert!(
            written.iter().all(|&d| d == (0.0, 0.0)),
            "{tag}: {written:?}"
        );
        assert!(written.iter().all(|d| d.0.is_finite() && d.1.is_finite()));
        assert!(
            failures
                .first()
                .is_some_and(|f| f.contains("is not a number")),
            "{tag}: {failures:?}"
        );
    }
}
