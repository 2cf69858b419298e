//! The two motors: a PWM channel each for the speed ([`super::pwm`]), two GPIO lines
//! each for the direction, and the DRV8848s' shared standby line.
//!
//! # Design
//!
//! - **Open.** The direction lines are requested low (coast) and standby low; both PWM
//!   channels are set up at zero duty; standby is raised last, so nothing moves before
//!   everything is ready, and a failure halfway leaves the bridges asleep.
//! - **A command.** Duty is clamped to [-1, 1] (NaN is 0), multiplied by the motor's
//!   polarity; its sign picks the direction (forward A=1 B=0, reverse A=0 B=1, zero
//!   coasts with both 0) and its size the `duty_cycle` in ns. When the direction changes,
//!   the line going low is written first, so the bridge passes through coast, never brake.
//!   Lines are only written when the direction changes.
//! - **Stopping.** [`MotorDriver::stop`] zeroes the duty and coasts; dropping the driver
//!   also lowers standby and disables the channels. The [`MotorStopper`] works from any
//!   thread: it holds the `duty_cycle` paths and its own handle on the standby line, writes
//!   0 and lowers standby, and sets a flag that holds every later command at 0 until
//!   [`MotorDriver::resume`]. Standby low is what makes the stop certain: a duty write of
//!   the driver's own thread racing the stopper's cannot run a sleeping bridge.

use super::config::{BbbMotorConfig, BbbMotorsConfig};
use super::error::BbbError;
use super::gpio::{LineOpener, OutputLine};
use super::layout::{find_pwm_chip, SysRoot};
use super::pwm::{release_foreign, PwmChannel};
use super::sysfs;
use super::time::Clock;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

/// Which way the bridge drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    Forward,
    Reverse,
    Coast,
}

/// Clamps a command to [-1, 1]; NaN is 0.
pub fn clamp_duty(duty: f32) -> f32 {
    if duty.is_nan() {
        0.0
    } else {
        duty.clamp(-1.0, 1.0)
    }
}

/// One motor: a PWM channel and its two direction lines.
pub struct Motor {
    pwm: PwmChannel,
    in_a: Box<dyn OutputLine>,
    in_b: Box<dyn OutputLine>,
    polarity: f32,
    direction: Option<Direction>,
}

impl Motor {
    fn open(
        config: &BbbMotorConfig,
        chip: &Path,
        side: &str,
        motors: &BbbMotorsConfig,
        lines: &mut dyn LineOpener,
        clock: &dyn Clock,
    ) -> Result<Self, BbbError> {
        let in_a = lines.open(&config.in_a, &format!("{side} motor in_a"), false)?;
        let in_b = lines.open(&config.in_b, &format!("{side} motor in_b"), false)?;
        let pwm = PwmChannel::open(
            chip,
            config.channel,
            motors.pwm_period_ns,
            motors.export_timeout_ms,
            clock,
        )?;
        Ok(Self {
            pwm,
            in_a,
            in_b,
            polarity: if config.polarity < 0 { -1.0 } else { 1.0 },
            direction: Some(Direction::Coast),
        })
    }

    pub fn pwm(&self) -> &PwmChannel {
        &self.pwm
    }

    /// Drives at `duty` in [-1, 1] (clamped; NaN stops), after the motor's polarity.
    pub fn set(&mut self, duty: f32) -> Result<(), BbbError> {
        let d = clamp_duty(duty) * self.polarity;
        let direction = if d > 0.0 {
            Direction::Forward
        } else if d < 0.0 {
            Direction::Reverse
        } else {
            Direction::Coast
        };
        self.set_direction(direction)?;
        let duty_ns = (f64::from(d.abs()) * f64::from(self.pwm.period_ns())).round() as u32;
        self.pwm.set_duty_ns(duty_ns)
    }

    fn set_direction(&mut self, direction: Direction) -> Result<(), BbbError> {
        if self.direction == Some(direction) {
            return Ok(());
        }
        self.direction = None;
        match direction {
            Direction::Forward => {
                self.in_b.set(false)?;
                self.in_a.set(true)?;
            }
            Direction::Reverse => {
                self.in_a.set(false)?;
                self.in_b.set(true)?;
            }
            Direction::Coast => {
                self.in_a.set(false)?;
                self.in_b.set(false)?;
            }
        }
        self.direction = Some(direction);
        Ok(())
    }

    /// Zero duty, coasting.
    pub fn stop(&mut self) -> Result<(), BbbError> {
        let duty = self.pwm.set_duty_ns(0);
        self.set_direction(Direction::Coast).and(duty)
    }

    fn invalidate(&mut self) {
        self.pwm.invalidate();
        self.direction = None;
    }
}

/// Both motors and the standby line: the platform's [`crate::MotorPwm`].
pub struct MotorDriver {
    left: Motor,
    right: Motor,
    standby: Box<dyn OutputLine>,
    halted: Arc<AtomicBool>,
    stopper_standby: Arc<Mutex<Box<dyn OutputLine>>>,
}

/// The PWM chip folder of a motor: its `pwmchip` under `root`, else its device's chip.
pub fn pwm_chip(config: &BbbMotorConfig, root: &SysRoot) -> Result<PathBuf, BbbError> {
    match &config.pwmchip {
        Some(dir) => Ok(root.path(dir)),
        None => find_pwm_chip(root, &config.pwm_device),
    }
}

impl MotorDriver {
    /// Opens both motors stopped, then takes the bridges out of standby.
    pub fn open(
        config: &BbbMotorsConfig,
        root: &SysRoot,
        lines: &mut dyn LineOpener,
        clock: &dyn Clock,
    ) -> Result<Self, BbbError> {
        let mut standby = lines.open(&config.standby, "motor standby", false)?;
        let stopper_standby = Arc::new(Mutex::new(standby.duplicate()?));
        let left_chip = pwm_chip(&config.left, root)?;
        let right_chip = pwm_chip(&config.right, root)?;
        // Both channels share ehrpwm1's period: neither can be set up while the other
        // holds a foreign one.
        for (chip, motor) in [(&left_chip, &config.left), (&right_chip, &config.right)] {
            let (period, timeout) = (config.pwm_period_ns, config.export_timeout_ms);
            if release_foreign(chip, motor.channel, period, timeout, clock)? {
                tracing::info!(
                    "unexported PWM channel {} of {}: it was left at another period",
                    motor.channel,
                    chip.display()
                );
            }
        }
        let left = Motor::open(&config.left, &left_chip, "left", config, lines, clock)?;
        let right = Motor::open(&config.right, &right_chip, "right", config, lines, clock)?;
        standby.set(true)?;
        Ok(Self {
            left,
            right,
            standby,
            halted: Arc::new(AtomicBool::new(false)),
            stopper_standby,
        })
    }

    pub fn left(&self) -> &Motor {
        &self.left
    }

    pub fn right(&self) -> &Motor {
        &self.right
    }

    /// Drives both motors; held at zero while the stopper's flag is up.
    pub fn set_duty(&mut self, left: f32, right: f32) -> Result<(), BbbError> {
        if self.halted.load(Ordering::SeqCst) {
            return self.stop();
        }
        let l = self.left.set(left);
        let r = self.right.set(right);
        l.and(r)
    }

    /// Zero duty on both, coasting (standby stays as it is).
    pub fn stop(&mut self) -> Result<(), BbbError> {
        let l = self.left.stop();
        let r = self.right.stop();
        l.and(r)
    }

    /// Lets commands through again after the stopper ran: standby up, nothing cached.
    pub fn resume(&mut self) -> Result<(), BbbError> {
        self.halted.store(false, Ordering::SeqCst);
        self.left.invalidate();
        self.right.invalidate();
        self.standby.set(true)
    }

    /// Whether the stopper holds the motors.
    pub fn is_halted(&self) -> bool {
        self.halted.load(Ordering::SeqCst)
    }

    /// The handle the motor-safety hook calls from any thread.
    pub fn stopper(&self) -> MotorStopper {
        MotorStopper {
            duty_paths: [
                self.left.pwm.duty_path().to_path_buf(),
                self.right.pwm.duty_path().to_path_buf(),
            ],
            standby: self.stopper_standby.clone(),
            halted: self.halted.clone(),
        }
    }
}

impl Drop for MotorDriver {
    fn drop(&mut self) {
        let stopped = self.stop();
        let standby = self.standby.set(false);
        if let Err(e) = stopped.and(standby) {
            tracing::error!("stopping the motors: {e}");
        }
    }
}

/// Zeroes the motors from any thread: duty files to 0, standby low, commands held at 0.
pub struct MotorStopper {
    duty_paths: [PathBuf; 2],
    standby: Arc<Mutex<Box<dyn OutputLine>>>,
    halted: Arc<AtomicBool>,
}

impl MotorStopper {
    /// Does every step even when one fails; returns the first failure.
    pub fn stop(&self) -> Result<(), BbbError> {
        self.halted.store(true, Ordering::SeqCst);
        let mut first = None;
        for path in &self.duty_paths {
            if let Err(e) = sysfs::write_bytes(path, b"0") {
                first.get_or_insert(e);
            }
        }
        // A poisoned lock only means another stop panicked: the line is still ours.
        let mut standby = self.standby.lock().unwrap_or_else(|p| p.into_inner());
        if let Err(e) = standby.set(false) {
            first.get_or_insert(e);
        }
        first.map_or(Ok(()), Err)
    }
}

#[cfg(test)]
mod tests {
    use super::super::fake::{FakeClock, FakeLines, TempTree};
    use super::*;
    use std::path::Path;

    use super::super::fake::{pwm_board as board, pwm_board_file as channel_file};

    fn duty(tree: &TempTree, channel: u32) -> String {
        tree.read(&channel_file(&format!("pwm-4:{channel}"), "duty_cycle"))
    }

    #[test]
    fn duty_sign_picks_the_direction_lines_and_polarity_flips_it() {
        let (tree, config) = board();
        let mut lines = FakeLines::default();
        let mut m =
            MotorDriver::open(&config, &SysRoot::real(), &mut lines, &FakeClock::new(0)).unwrap();
        let level = |role: &str| lines.line(role).level();
        assert_eq!(lines.line("motor standby").history(), vec![false, true]);
        m.set_duty(0.5, 0.5).unwrap();
        assert_eq!(
            (duty(&tree, 0), duty(&tree, 1)),
            ("20000".into(), "20000".into())
        );
        assert_eq!(
            (level("left motor in_a"), level("left motor in_b")),
            (Some(true), Some(false))
        );
        // The right motor's polarity is -1: forward for the robot is reverse for it.
        assert_eq!(
            (level("right motor in_a"), level("right motor in_b")),
            (Some(false), Some(true))
        );
        m.set_duty(-0.25, 0.0).unwrap();
        assert_eq!(
            (duty(&tree, 0), duty(&tree, 1)),
            ("10000".into(), "0".into())
        );
        assert_eq!(
            (level("left motor in_a"), level("left motor in_b")),
            (Some(false), Some(true))
        );
        assert_eq!(
            (level("right motor in_a"), level("right motor in_b")),
            (Some(false), Some(false))
        );
    }

    #[test]
    fn duty_is_clamped_and_nan_is_zero() {
        let (tree, config) = board();
        let mut lines = FakeLines::default();
        let mut m =
            MotorDriver::open(&config, &SysRoot::real(), &mut lines, &FakeClock::new(0)).unwrap();
        m.set_duty(3.0, f32::NAN).unwrap();
        assert_eq!(
            (duty(&tree, 0), duty(&tree, 1)),
            ("40000".into(), "0".into())
        );
        assert_eq!(lines.line("right motor in_a").level(), Some(false));
        assert_eq!(lines.line("right motor in_b").level(), Some(false));
        m.set_duty(f32::NEG_INFINITY, 0.001).unwrap();
        assert_eq!(
            (duty(&tree, 0), duty(&tree, 1)),
            ("40000".into(), "40".into())
        );
        assert_eq!(lines.line("left motor in_b").level(), Some(true));
        assert_eq!(clamp_duty(-7.0), -1.0);
        assert_eq!(clamp_duty(f32::NAN), 0.0);
    }

    #[test]
    fn stop_zeroes_and_coasts_and_drop_puts_the_bridges_to_sleep() {
        let (tree, config) = board();
        let mut lines = FakeLines::default();
        let mut m =
            MotorDriver::open(&config, &SysRoot::real(), &mut lines, &FakeClock::new(0)).unwrap();
        m.set_duty(0.7, -0.7).unwrap();
        m.stop().unwrap();
        assert_eq!((duty(&tree, 0), duty(&tree, 1)), ("0".into(), "0".into()));
        for role in [
            "left motor in_a",
            "left motor in_b",
            "right motor in_a",
            "right motor in_b",
        ] {
            assert_eq!(lines.line(role).level(), Some(false), "{role}");
        }
        assert_eq!(lines.line("motor standby").level(), Some(true));
        m.set_duty(0.7, -0.7).unwrap();
        drop(m);
        assert_eq!((duty(&tree, 0), duty(&tree, 1)), ("0".into(), "0".into()));
        assert_eq!(lines.line("motor standby").level(), Some(false));
        assert_eq!(tree.read(&channel_file("pwm-4:0", "enable")), "0");
        assert_eq!(tree.read(&channel_file("pwm-4:1", "enable")), "0");
    }

    #[test]
    fn the_emergency_stopper_zeroes_the_motors_from_another_thread_until_resumed() {
        let (tree, config) = board();
        let mut lines = FakeLines::default();
        let mut m =
            MotorDriver::open(&config, &SysRoot::real(), &mut lines, &FakeClock::new(0)).unwrap();
        m.set_duty(0.8, -0.8).unwrap();
        assert_eq!(
            (duty(&tree, 0), duty(&tree, 1)),
            ("32000".into(), "32000".into())
        );
        let stopper = m.stopper();
        std::thread::spawn(move || stopper.stop())
            .join()
            .unwrap()
            .unwrap();
        assert_eq!((duty(&tree, 0), duty(&tree, 1)), ("0".into(), "0".into()));
        assert_eq!(lines.line("motor standby").level(), Some(false));
        assert!(m.is_halted());
        m.set_duty(0.5, 0.5).unwrap();
        assert_eq!((duty(&tree, 0), duty(&tree, 1)), ("0".into(), "0".into()));
        m.resume().unwrap();
        assert_eq!(lines.line("motor standby").level(), Some(true));
        // The same command as before the stop is written again: nothing stale is cached.
        m.set_duty(0.8, -0.8).unwrap();
        assert_eq!(
            (duty(&tree, 0), duty(&tree, 1)),
            ("32000".into(), "32000".into())
        );
    }

    #[test]
    fn a_missing_gpio_chip_fails_the_open_naming_it() {
        let (_tree, config) = board();
        let mut lines = FakeLines::with_missing_chip(Path::new("/dev/gpiochip1"));
        let Err(e) = MotorDriver::open(&config, &SysRoot::real(), &mut lines, &FakeClock::new(0))
        else {
            panic!("opened without the right motor's in_a chip");
        };
        assert!(
            e.to_string().starts_with(
                "/dev/gpiochip1: cannot open the GPIO chip (for line 16, right motor in_a): "
            ),
            "{e}"
        );
    }
}
