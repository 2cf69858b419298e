//! The driver actors: thin wrappers that move hardware readings onto topics and back.

use crate::hardware::Hardware;
use mbot_runtime::actor::{Actor, ActorError, BuildContext, TickContext};
use mbot_runtime::msg::{
    write_name, EncoderTicks, ImuSample, MotorPwm, Pose2D, RuntimeEvent, RuntimeEventKind,
};
use mbot_runtime::safety::MotorSafety;
use mbot_runtime::{topics, Publisher, Subscriber};
use serde::Deserialize;

use mbot_runtime::config::{Invalid, Validate};
use std::cell::RefCell;
use std::rc::Rc;

type Shared<H> = Rc<RefCell<H>>;

/// The executor's hardware handle. `driver_read` opens it with its parameters (the driver's
/// settings); `driver_write` must come after it in the same executor.
fn hardware<H: Hardware>(
    ctx: &mut BuildContext,
    settings: Option<&toml::Table>,
) -> Result<Shared<H>, ActorError> {
    let (robot, seed, safety, actor) = (ctx.robot, ctx.seed_for("hardware"), ctx.safety, ctx.actor);
    ctx.resources.get_or_try_insert("hardware", || {
        let Some(settings) = settings else {
            return Err(ActorError::Params {
                actor: actor.to_string(),
                reason:
                    "driver_read must come before it in the same executor (it opens the hardware)"
                        .into(),
            });
        };
        let hw = H::open(robot, settings, seed).map_err(|e| ActorError::Hardware(e.to_string()))?;
        let stop = hw.emergency_stopper();
        safety.register_stopper(stop);
        Ok(Rc::new(RefCell::new(hw)))
    })
}

fn hw_err(e: impl std::fmt::Display) -> ActorError {
    ActorError::Hardware(e.to_string())
}

/// Reads every device once per tick and publishes what it read.
pub struct DriverRead<H: Hardware> {
    hw: Shared<H>,
    encoders: Publisher<EncoderTicks>,
    imu: Publisher<ImuSample>,
    scan: Publisher<mbot_runtime::msg::LidarScan>,
    truth: Publisher<Pose2D>,
    events: Publisher<RuntimeEvent>,
    teleports: Subscriber<Pose2D>,
    last: Option<(i64, i64, u64)>,
    collisions: u64,
}

pub fn build_driver_read<H: Hardware>(
    ctx: &mut BuildContext,
) -> Result<Box<dyn Actor>, ActorError> {
    // The parameters are the hardware's settings, checked by `Hardware::open`.
    let settings = ctx.params.clone();
    Ok(Box::new(DriverRead::<H> {
        hw: hardware(ctx, Some(&settings))?,
        encoders: ctx.bus.publisher(topics::ENCODERS)?,
        imu: ctx.bus.publisher(topics::IMU)?,
        scan: ctx.bus.publisher(topics::SCAN)?,
        truth: ctx.bus.publisher(topics::TRUE_POSE)?,
        events: ctx.bus.publisher(topics::EVENTS)?,
        teleports: ctx.bus.subscriber(topics::SIM_TELEPORT)?,
        last: None,
        collisions: 0,
    }))
}

impl<H: Hardware> Actor for DriverRead<H> {
    fn name(&self) -> &str {
        "driver_read"
    }

    fn tick(&mut self, ctx: &TickContext) -> Result<(), ActorError> {
        let now = ctx.now_ns();
        let mut hw = self.hw.borrow_mut();
        let teleport = self.teleports.latest()?;
        if let Some(sim) = hw.simulator() {
            sim.advance_to(now).map_err(hw_err)?;
            if let Some(p) = teleport {
                // Refused (not free): the robot stays, and `true_pose` says so; nothing on
                // this loop logs.
                let _ = sim.teleport([p.x_m, p.y_m, p.theta_rad]);
            }
        }
        let (left, right) = hw.read_ticks().map_err(hw_err)?;
        let (pl, pr, pt) = self.last.unwrap_or((left, right, now));
        self.last = Some((left, right, now));
        self.encoders.publish(&EncoderTicks {
            stamp_ns: now,
            left_ticks: left,
            right_ticks: right,
            left_delta: (left - pl) as i32,
            right_delta: (right - pr) as i32,
            dt_ns: now - pt,
        })?;
        let imu = hw.read_imu().map_err(hw_err)?;
        self.imu.publish(&ImuSample {
            stamp_ns: now,
            gyro_radps: imu.gyro_radps,
            accel_mps2: imu.accel_mps2,
            yaw_rad: imu.yaw_rad,
            _reserved: 0,
        })?;
        let mut scan_error = None;
        self.scan.publish_when(|scan| match hw.read_scan(scan) {
            Ok(ready) => ready,
            Err(e) => {
                scan_error = Some(e);
                false
            }
        })?;
        if let Some(e) = scan_error {
            return Err(hw_err(e));
        }
        let Some(sim) = hw.simulator() else {
            return Ok(());
        };
        let ([x, y, theta], collisions) = (sim.ground_truth(), sim.collisions());
        if collisions > self.collisions {
            self.collisions = collisions;
            self.events.publish_with(|e| {
                e.stamp_ns = now;
                e.kind = RuntimeEventKind::Collision as u32;
                e._reserved = 0;
                write_name(&mut e.executor, "");
                write_name(&mut e.actor, "driver_read");
                write_name(&mut e.detail, "the robot touched the world");
            })?;
        }
        self.truth.publish(&Pose2D {
            stamp_ns: now,
            x_m: x,
            y_m: y,
            theta_rad: theta,
            utime_ref_ns: now,
        })?;
        Ok(())
    }
}

/// Applies the latest PWM command. The watchdog zeroes the motors when no command arrived for
/// `watchdog_periods` ticks; the safety hook holds them at zero while engaged.
pub struct DriverWrite<H: Hardware> {
    hw: Shared<H>,
    commands: Subscriber<MotorPwm>,
    safety: MotorSafety,
    watchdog_periods: u64,
    last_command: Option<(u64, f32, f32)>,
    was_engaged: bool,
}

pub fn build_driver_write<H: Hardware>(
    ctx: &mut BuildContext,
) -> Result<Box<dyn Actor>, ActorError> {
    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Params {
        #[serde(default = "default_watchdog")]
        watchdog_periods: u64,
    }
    fn default_watchdog() -> u64 {
        5
    }
    impl Validate for Params {
        fn validate(&self) -> Result<(), Invalid> {
            if self.watchdog_periods == 0 {
                let message = "must be at least 1: with 0 the motors could never move";
                return Err(Invalid::new("watchdog_periods", message));
            }
            Ok(())
        }
    }
    let p: Params = ctx.params()?;
    Ok(Box::new(DriverWrite::<H> {
        hw: hardware(ctx, None)?,
        commands: ctx.bus.subscriber(topics::MOTOR_PWM)?,
        safety: ctx.safety.clone(),
        watchdog_periods: p.watchdog_periods,
        last_command: None,
        was_engaged: false,
    }))
}

impl<H: Hardware> Actor for DriverWrite<H> {
    fn name(&self) -> &str {
        "driver_write"
    }

    fn tick(&mut self, ctx: &TickContext) -> Result<(), ActorError> {
        if let Some(cmd) = self.commands.latest()? {
            self.last_command = Some((ctx.tick, cmd.left_duty, cmd.right_duty));
        }
        let engaged = self.safety.is_engaged();
        let mut hw = self.hw.borrow_mut();
        if self.was_engaged && !engaged {
            hw.resume();
        }
        self.was_engaged = engaged;
        let (left, right) = match self.last_command {
            _ if engaged => (0.0, 0.0),
            Some((tick, l, r)) if ctx.tick - tick < self.watchdog_periods => (l, r),
            _ => (0.0, 0.0),
        };
        // The last line of defence: a duty that is not a number never reaches the motors
        // (clamping NaN leaves NaN). They stop, and the failure goes to the executor.
        if !(left.is_finite() && right.is_finite()) {
            hw.set_duty(0.0, 0.0).map_err(hw_err)?;
            return Err(ActorError::Failed(format!(
                "motor command ({left}, {right}) is not a number: the motors are stopped"
            )));
        }
        hw.set_duty(left.clamp(-1.0, 1.0), right.clamp(-1.0, 1.0))
            .map_err(hw_err)
    }

    fn stop(&mut self, _ctx: &TickContext) -> Result<(), ActorError> {
        self.last_command = None;
        self.hw.borrow_mut().set_duty(0.0, 0.0).map_err(hw_err)
    }
}
