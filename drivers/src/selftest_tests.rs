use super::*;
use crate::bbb::SteppedClock;
use crate::hardware::{Encoders, Imu, ImuReading, Lidar, MotorPwm, SimControl};
use mbot_runtime::msg::LidarScan;
use mbot_runtime::RobotConfig;
use std::cell::Cell;

const TICKS_PER_S_AT_FULL_DUTY: f64 = 2000.0;
const METERS_PER_TICK: f64 = 1e-4;
const WHEELBASE_M: f64 = 0.16;

/// Two wheels whose motors turn `motor[i] * duty` and whose encoders count
/// `encoder[i] *` the turn; a gyro that reads `gyro` times the true yaw rate.
struct Rig {
    motor: [f64; 2],
    encoder: [f64; 2],
    gyro: f64,
    duty: (f32, f32),
    turned: [f64; 2],
    last_ns: u64,
    duties: Vec<(f32, f32)>,
}

fn rig(motor: [f64; 2], encoder: [f64; 2], gyro: f64) -> Rig {
    Rig {
        motor,
        encoder,
        gyro,
        duty: (0.0, 0.0),
        turned: [0.0; 2],
        last_ns: 0,
        duties: Vec::new(),
    }
}

impl Rig {
    fn rates(&self) -> [f64; 2] {
        let d = [f64::from(self.duty.0), f64::from(self.duty.1)];
        [0, 1].map(|i| self.motor[i] * d[i] * TICKS_PER_S_AT_FULL_DUTY)
    }
}

impl MotorPwm for Rig {
    fn set_duty(&mut self, left: f32, right: f32) -> Result<(), DriverError> {
        self.duty = (left, right);
        self.duties.push((left, right));
        Ok(())
    }
}

impl Encoders for Rig {
    fn read_ticks(&mut self) -> Result<(i64, i64), DriverError> {
        let t = [0, 1].map(|i| (self.encoder[i] * self.turned[i]).round() as i64);
        Ok((t[0], t[1]))
    }
}

impl Imu for Rig {
    fn read_imu(&mut self) -> Result<ImuReading, DriverError> {
        let [l, r] = self.rates();
        let yaw_rate = (r - l) * METERS_PER_TICK / WHEELBASE_M;
        Ok(ImuReading {
            gyro_radps: [0.0, 0.0, (self.gyro * yaw_rate) as f32],
            accel_mps2: [0.0, 0.0, 9.8],
            yaw_rad: 0.0,
        })
    }
}

impl Lidar for Rig {
    fn read_scan(&mut self, _out: &mut LidarScan) -> Result<bool, DriverError> {
        Ok(false)
    }
}

impl Hardware for Rig {
    fn open(_: &RobotConfig, _: &toml::Table, _: u64) -> Result<Self, DriverError> {
        unreachable!("built by the tests")
    }

    fn emergency_stopper(&self) -> Box<dyn Fn() + Send + Sync> {
        Box::new(|| {})
    }

    fn simulator(&mut self) -> Option<&mut dyn SimControl> {
        Some(self)
    }
}

/// The rig's wheels turn with the test's clock.
impl SimControl for Rig {
    fn advance_to(&mut self, now_ns: u64) -> Result<(), DriverError> {
        let dt = (now_ns - self.last_ns) as f64 * 1e-9;
        let rates = self.rates();
        for (t, r) in self.turned.iter_mut().zip(rates) {
            *t += r * dt;
        }
        self.last_ns = now_ns;
        Ok(())
    }

    fn ground_truth(&self) -> [f64; 3] {
        [0.0; 3]
    }

    fn collisions(&self) -> u64 {
        0
    }

    fn teleport(&mut self, _pose: [f64; 3]) -> Result<(), DriverError> {
        Err(DriverError::new("rig", "the rig stands on its blocks"))
    }
}

fn plan() -> MotionPlan {
    MotionPlan::for_deadband(0.2)
}

fn wheels(rig: &mut Rig) -> (WheelRun, WheelRun) {
    let clock = SteppedClock::new(rig.last_ns);
    let never = || false;
    let mut test = SelfTest::new(rig, &clock, &never);
    let left = test.run_wheel(Wheel::Left, &plan()).unwrap();
    let right = test.run_wheel(Wheel::Right, &plan()).unwrap();
    (left, right)
}

#[test]
fn the_plan_is_the_deadband_plus_a_tenth_and_the_spin_stays_within_its_limits() {
    let p = MotionPlan::for_deadband(0.2);
    assert!((p.duty - 0.3).abs() < 1e-6);
    assert_eq!((p.step_ns, p.spin_ns), (500_000_000, 1_000_000_000));
    let p = MotionPlan::for_deadband(0.5);
    assert!((p.duty - 0.6).abs() < 1e-6);
    assert!((p.spin_duty - SPIN_MAX_DUTY).abs() < 1e-6, "{p:?}");
}

#[test]
fn a_wheel_that_counts_with_its_command_agrees_and_each_runs_alone() {
    let mut r = rig([1.0, 1.0], [1.0, 1.0], 1.0);
    let (left, right) = wheels(&mut r);
    // 0.3 duty at 2000 ticks/s for 0.5 s: 300 ticks each way.
    assert_eq!((left.forward_ticks, left.reverse_ticks), (300, -300));
    assert_eq!(left.verdict(plan().min_ticks), WheelVerdict::Agrees);
    assert_eq!(right.verdict(plan().min_ticks), WheelVerdict::Agrees);
    assert!(
        r.duties.iter().all(|(l, r)| *l == 0.0 || *r == 0.0),
        "both wheels driven at once"
    );
    assert_eq!(r.duties.last(), Some(&(0.0, 0.0)));
}

#[test]
fn a_flipped_encoder_and_a_flipped_motor_both_count_against_and_the_observer_tells_which() {
    // Left: the encoder counts backwards. Right: the motor turns backwards.
    let mut r = rig([1.0, -1.0], [-1.0, 1.0], 1.0);
    let (left, right) = wheels(&mut r);
    assert_eq!(left.verdict(20), WheelVerdict::CountsAgainst);
    assert_eq!(right.verdict(20), WheelVerdict::CountsAgainst);
    // The left wheel was seen turning forward: its encoder is wrong.
    let fix = fix_for(Wheel::Left, Turned::Forward);
    assert_eq!(
        (fix.table().as_str(), fix.key()),
        ("bbb.encoders.left", "sign")
    );
    let fix = fix_for(Wheel::Right, Turned::Reverse);
    assert_eq!(
        (fix.table().as_str(), fix.key()),
        ("bbb.motors.right", "polarity")
    );
}

#[test]
fn a_silent_encoder_and_a_one_way_count_are_told_apart() {
    let mut r = rig([0.0, 1.0], [1.0, 0.02], 1.0);
    let (left, right) = wheels(&mut r);
    assert_eq!(left.verdict(20), WheelVerdict::Silent);
    assert_eq!(right.verdict(20), WheelVerdict::Silent, "{right:?}");
    let one_way = WheelRun {
        wheel: Wheel::Left,
        forward_ticks: 300,
        reverse_ticks: 4,
    };
    assert_eq!(one_way.verdict(20), WheelVerdict::OneWay);
}

fn spin(r: &mut Rig) -> SpinRun {
    let clock = SteppedClock::new(r.last_ns);
    let never = || false;
    let mut test = SelfTest::new(r, &clock, &never);
    test.run_spin(&plan(), METERS_PER_TICK, WHEELBASE_M)
        .unwrap()
}

#[test]
fn the_spin_checks_the_gyros_yaw_against_the_encoders_turn() {
    let mut r = rig([1.0, 1.0], [1.0, 1.0], 1.0);
    let s = spin(&mut r);
    // 0.3 duty, 1 s: each wheel 600 ticks, 0.06 m, 0.75 rad of yaw.
    assert_eq!((s.left_ticks, s.right_ticks), (-600, 600));
    assert!((s.encoder_yaw_rad - 0.75).abs() < 1e-9, "{s:?}");
    assert!((s.gyro_yaw_rad - 0.75).abs() < 1e-3, "{s:?}");
    assert_eq!(s.verdict(0.1), SpinVerdict::Agrees);
    assert!(r
        .duties
        .iter()
        .all(|(l, r)| l.abs() <= SPIN_MAX_DUTY && r.abs() <= SPIN_MAX_DUTY));

    // Both wheels' motor and encoder flipped: each wheel's own run agrees, the spin does not.
    let mut r = rig([-1.0, -1.0], [-1.0, -1.0], 1.0);
    let (left, _) = wheels(&mut r);
    assert_eq!(left.verdict(20), WheelVerdict::Agrees);
    assert_eq!(spin(&mut r).verdict(0.1), SpinVerdict::Disagrees);
    // One wheel flipped twice: the robot drives straight while the encoders say it turned.
    let mut r = rig([1.0, -1.0], [1.0, -1.0], 1.0);
    assert_eq!(spin(&mut r).verdict(0.1), SpinVerdict::GyroStill);
    let mut r = rig([0.0, 0.0], [1.0, 1.0], 1.0);
    assert_eq!(spin(&mut r).verdict(0.1), SpinVerdict::EncodersStill);
}

#[test]
fn a_stop_request_ends_the_test_at_once_with_the_motors_zeroed() {
    let mut r = rig([1.0, 1.0], [1.0, 1.0], 1.0);
    let clock = SteppedClock::new(0);
    let calls = Cell::new(0);
    let stop = || {
        calls.set(calls.get() + 1);
        calls.get() > 5
    };
    {
        let mut test = SelfTest::new(&mut r, &clock, &stop);
        let e = test.run_wheel(Wheel::Left, &plan()).unwrap_err();
        assert!(matches!(e, SelfTestError::Interrupted), "{e}");
    }
    assert_eq!(r.duties.iter().filter(|(l, _)| *l != 0.0).count(), 5);
    assert_eq!(r.duties.last(), Some(&(0.0, 0.0)));
    assert_eq!(clock.now_ns(), 100_000_000, "stopped within the tick");
}
