//! # The motion self-test of a first power-up
//!
//! Wrong signs make the first closed-loop command wind both wheel PIDs up to full duty, so
//! before anything drives the robot, each motor is run on its own (wheels off the ground),
//! forward then back, and its encoder is read ([`SelfTest::run_wheel`]). An encoder that
//! counts against the command means its sign or the motor's polarity is wrong, and nothing
//! on the robot can tell which: whoever watched the wheel says which way it turned, and
//! [`fix_for`] names the one key to flip.
//!
//! A wheel whose motor and encoder are both flipped counts with the command while turning
//! backwards; [`SelfTest::run_spin`] (wheels on the floor) catches that: the gyro's yaw
//! sign must agree with the turn the encoders saw.
//!
//! The test ticks at 50 Hz on a [`Clock`] (the monotonic one on the robot, a stepped one
//! on the simulator), and the motors are zeroed after every segment, on every error and
//! when the stop callback says so (Ctrl-C), and when the test is dropped.

use crate::bbb::Clock;
use crate::hardware::{DriverError, Hardware};

/// A wheel, as the robot config's tables name it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wheel {
    Left,
    Right,
}

impl Wheel {
    pub fn name(self) -> &'static str {
        match self {
            Wheel::Left => "left",
            Wheel::Right => "right",
        }
    }
}

/// Which way a wheel was seen to turn while commanded forward.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Turned {
    Forward,
    Reverse,
}

impl std::str::FromStr for Turned {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "fwd" | "forward" | "f" => Ok(Turned::Forward),
            "rev" | "reverse" | "r" => Ok(Turned::Reverse),
            other => Err(format!("'{other}' is no direction (fwd or rev)")),
        }
    }
}

/// How the test drives.
#[derive(Debug, Clone, PartialEq)]
pub struct MotionPlan {
    /// Duty of the wheel steps: the deadband plus 0.1.
    pub duty: f32,
    /// Length of each forward and reverse segment.
    pub step_ns: u64,
    /// Standing still between segments, so the next starts from rest.
    pub rest_ns: u64,
    pub tick_ns: u64,
    /// Fewer ticks than this in a segment is no motion.
    pub min_ticks: i64,
    /// Duty of the spin (at most 0.3: the wheels are on the floor).
    pub spin_duty: f32,
    /// Length of the spin (at most 1 s).
    pub spin_ns: u64,
    /// Less yaw than this, by gyro or by encoders, is no turn.
    pub min_yaw_rad: f64,
}

/// The most duty and time the spin may use, with the robot on the floor.
pub const SPIN_MAX_DUTY: f32 = 0.3;
pub const SPIN_MAX_NS: u64 = 1_000_000_000;

impl MotionPlan {
    /// The plan for a motor whose deadband is `deadband` of duty (the config's largest
    /// calibration intercept); 0.2 for a motor no one has calibrated gives 0.3.
    pub fn for_deadband(deadband: f64) -> Self {
        let duty = (deadband.abs() + 0.1).min(1.0) as f32;
        Self {
            duty,
            step_ns: 500_000_000,
            rest_ns: 300_000_000,
            tick_ns: 20_000_000,
            min_ticks: 20,
            spin_duty: duty.min(SPIN_MAX_DUTY),
            spin_ns: SPIN_MAX_NS,
            min_yaw_rad: 0.1,
        }
    }
}

/// One wheel's run: the ticks counted while commanded forward, then back.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WheelRun {
    pub wheel: Wheel,
    pub forward_ticks: i64,
    pub reverse_ticks: i64,
}

/// What a wheel's run says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WheelVerdict {
    /// Counts up forward and down in reverse.
    Agrees,
    /// Counts down forward and up in reverse: a sign or a polarity is wrong.
    CountsAgainst,
    /// Counted (almost) nothing either way.
    Silent,
    /// Counted one way only, or the same way both times.
    OneWay,
}

impl WheelRun {
    pub fn verdict(&self, min_ticks: i64) -> WheelVerdict {
        let (f, r) = (self.forward_ticks, self.reverse_ticks);
        if f >= min_ticks && r <= -min_ticks {
            WheelVerdict::Agrees
        } else if f <= -min_ticks && r >= min_ticks {
            WheelVerdict::CountsAgainst
        } else if f.abs() < min_ticks && r.abs() < min_ticks {
            WheelVerdict::Silent
        } else {
            WheelVerdict::OneWay
        }
    }
}

/// The one key that fixes a wheel that counts against its command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fix {
    /// The wheel turned forward: its encoder counts backwards.
    EncoderSign(Wheel),
    /// The wheel turned backwards: its motor is wired (or mounted) mirrored.
    MotorPolarity(Wheel),
}

impl Fix {
    /// The robot config's table holding the key, e.g. `bbb.encoders.left`.
    pub fn table(self) -> String {
        match self {
            Fix::EncoderSign(w) => format!("bbb.encoders.{}", w.name()),
            Fix::MotorPolarity(w) => format!("bbb.motors.{}", w.name()),
        }
    }

    pub fn key(self) -> &'static str {
        match self {
            Fix::EncoderSign(_) => "sign",
            Fix::MotorPolarity(_) => "polarity",
        }
    }
}

/// The fix for `wheel`, which counted against a forward command while turning `turned`.
pub fn fix_for(wheel: Wheel, turned: Turned) -> Fix {
    match turned {
        Turned::Forward => Fix::EncoderSign(wheel),
        Turned::Reverse => Fix::MotorPolarity(wheel),
    }
}

/// The spin: left wheel back, right forward (counter-clockwise, positive yaw).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpinRun {
    pub left_ticks: i64,
    pub right_ticks: i64,
    /// The yaw the encoders' difference says, from the robot config's geometry.
    pub encoder_yaw_rad: f64,
    /// The gyro's z rate integrated over the spin.
    pub gyro_yaw_rad: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SpinVerdict {
    /// Both saw the same turn.
    Agrees,
    /// They turned opposite ways: a wheel's motor and encoder both flipped on each side,
    /// or the IMU mounted upside down.
    Disagrees,
    /// The encoders saw a turn the gyro did not: one wheel's motor and encoder are both
    /// flipped (the robot drove straight), or the wheels slipped.
    GyroStill,
    /// The encoders saw no turn.
    EncodersStill,
}

impl SpinRun {
    pub fn verdict(&self, min_yaw_rad: f64) -> SpinVerdict {
        if self.encoder_yaw_rad.abs() < min_yaw_rad {
            SpinVerdict::EncodersStill
        } else if self.gyro_yaw_rad.abs() < min_yaw_rad {
            SpinVerdict::GyroStill
        } else if self.gyro_yaw_rad.signum() == self.encoder_yaw_rad.signum() {
            SpinVerdict::Agrees
        } else {
            SpinVerdict::Disagrees
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum SelfTestError {
    #[error(transparent)]
    Driver(#[from] DriverError),
    #[error("stopped before the test ended (the motors are zeroed)")]
    Interrupted,
}

/// The robot under test: its hardware, the clock the test ticks on, and when to stop.
pub struct SelfTest<'a, H: Hardware> {
    hw: &'a mut H,
    clock: &'a dyn Clock,
    stop: &'a dyn Fn() -> bool,
}

impl<'a, H: Hardware> SelfTest<'a, H> {
    pub fn new(hw: &'a mut H, clock: &'a dyn Clock, stop: &'a dyn Fn() -> bool) -> Self {
        Self { hw, clock, stop }
    }

    /// Drives `wheel` forward, rests, drives it back, rests.
    pub fn run_wheel(
        &mut self,
        wheel: Wheel,
        plan: &MotionPlan,
    ) -> Result<WheelRun, SelfTestError> {
        let duty = |d: f32| match wheel {
            Wheel::Left => (d, 0.0),
            Wheel::Right => (0.0, d),
        };
        let pick = |(l, r): (i64, i64)| if wheel == Wheel::Left { l } else { r };
        let forward = self.segment(duty(plan.duty), plan.step_ns, plan.tick_ns)?;
        self.segment((0.0, 0.0), plan.rest_ns, plan.tick_ns)?;
        let reverse = self.segment(duty(-plan.duty), plan.step_ns, plan.tick_ns)?;
        self.segment((0.0, 0.0), plan.rest_ns, plan.tick_ns)?;
        Ok(WheelRun {
            wheel,
            forward_ticks: pick(forward.ticks),
            reverse_ticks: pick(reverse.ticks),
        })
    }

    /// Spins counter-clockwise in place, within [`SPIN_MAX_DUTY`] and [`SPIN_MAX_NS`].
    pub fn run_spin(
        &mut self,
        plan: &MotionPlan,
        meters_per_tick: f64,
        wheelbase_m: f64,
    ) -> Result<SpinRun, SelfTestError> {
        let d = plan.spin_duty.clamp(0.0, SPIN_MAX_DUTY);
        let spin = self.segment((-d, d), plan.spin_ns.min(SPIN_MAX_NS), plan.tick_ns)?;
        let rest = self.segment((0.0, 0.0), plan.rest_ns, plan.tick_ns)?;
        let (l, r) = (spin.ticks.0 + rest.ticks.0, spin.ticks.1 + rest.ticks.1);
        Ok(SpinRun {
            left_ticks: l,
            right_ticks: r,
            encoder_yaw_rad: (r - l) as f64 * meters_per_tick / wheelbase_m,
            gyro_yaw_rad: spin.gyro_yaw_rad + rest.gyro_yaw_rad,
        })
    }

    /// Holds `(left, right)` for `ns`, then zeroes the motors (also on an error).
    fn segment(
        &mut self,
        duty: (f32, f32),
        ns: u64,
        tick_ns: u64,
    ) -> Result<Segment, SelfTestError> {
        let result = self.hold(duty, ns, tick_ns);
        let zeroed = self.hw.set_duty(0.0, 0.0);
        let segment = result?;
        zeroed?;
        Ok(segment)
    }

    /// A simulated robot runs on the test's clock; a real one moves by itself.
    fn advance_to(&mut self, now_ns: u64) -> Result<(), DriverError> {
        match self.hw.simulator() {
            Some(sim) => sim.advance_to(now_ns),
            None => Ok(()),
        }
    }

    fn hold(&mut self, duty: (f32, f32), ns: u64, tick_ns: u64) -> Result<Segment, SelfTestError> {
        let start_ns = self.clock.now_ns();
        self.advance_to(start_ns)?;
        let first = self.hw.read_ticks()?;
        let mut gyro_yaw_rad = 0.0;
        let mut last_ns = start_ns;
        while self.clock.now_ns() - start_ns < ns {
            if (self.stop)() {
                return Err(SelfTestError::Interrupted);
            }
            self.hw.set_duty(duty.0, duty.1)?;
            self.clock.sleep_ns(tick_ns);
            let now_ns = self.clock.now_ns();
            self.advance_to(now_ns)?;
            let imu = self.hw.read_imu()?;
            gyro_yaw_rad += f64::from(imu.gyro_radps[2]) * (now_ns - last_ns) as f64 * 1e-9;
            last_ns = now_ns;
        }
        let last = self.hw.read_ticks()?;
        Ok(Segment {
            ticks: (last.0 - first.0, last.1 - first.1),
            gyro_yaw_rad,
        })
    }
}

impl<H: Hardware> Drop for SelfTest<'_, H> {
    fn drop(&mut self) {
        let _ = self.hw.set_duty(0.0, 0.0);
    }
}

struct Segment {
    ticks: (i64, i64),
    gyro_yaw_rad: f64,
}

#[cfg(test)]
#[path = "selftest_tests.rs"]
mod tests;
