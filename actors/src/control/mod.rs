//! Robot-frame velocity to wheel speeds (the seed's eq. 7), then wheel speeds to duty with the
//! open-loop inverse motor map (eq. 3).

use mbot_runtime::actor::{Actor, ActorError, BuildContext, TickContext};
use mbot_runtime::config::MotorCalibration;
use mbot_runtime::msg::{MotorPwm, Twist, WheelSpeeds};
use mbot_runtime::{topics, Publisher, Subscriber};
use serde::Deserialize;

/// Left and right wheel ground speeds for a forward speed `v` and turn rate `w`.
pub fn wheel_speeds(v_mps: f64, w_radps: f64, wheelbase_m: f64) -> (f64, f64) {
    (
        v_mps - w_radps * wheelbase_m / 2.0,
        v_mps + w_radps * wheelbase_m / 2.0,
    )
}

/// Duty cycles for wheel speeds, clamped to [-1, 1].
pub fn open_loop_duty(cal: &MotorCalibration, left_mps: f64, right_mps: f64) -> (f64, f64) {
    (
        cal.left.duty_for(left_mps).clamp(-1.0, 1.0),
        cal.right.duty_for(right_mps).clamp(-1.0, 1.0),
    )
}

struct DiffDrive {
    wheelbase_m: f64,
    motors: MotorCalibration,
    timeout_ns: u64,
    commands: Subscriber<Twist>,
    last: Option<Twist>,
    setpoints: Publisher<WheelSpeeds>,
    pwm: Publisher<MotorPwm>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Params {
    /// A command older than this is treated as a stop.
    #[serde(default = "default_timeout_s")]
    command_timeout_s: f64,
}

fn default_timeout_s() -> f64 {
    0.5
}

pub fn build_diff_drive(ctx: &mut BuildContext) -> Result<Box<dyn Actor>, ActorError> {
    let p: Params = ctx.params()?;
    Ok(Box::new(DiffDrive {
        wheelbase_m: ctx.robot.geometry.wheelbase_m,
        motors: ctx.robot.motors.clone(),
        timeout_ns: (p.command_timeout_s * 1e9) as u64,
        commands: ctx.bus.subscriber(topics::CMD_VEL)?,
        last: None,
        setpoints: ctx.bus.publisher(topics::WHEEL_SPEED_CMD)?,
        pwm: ctx.bus.publisher(topics::MOTOR_PWM)?,
    }))
}

impl Actor for DiffDrive {
    fn name(&self) -> &str {
        "diff_drive"
    }

    fn tick(&mut self, ctx: &TickContext) -> Result<(), ActorError> {
        if let Some(cmd) = self.commands.latest()? {
            self.last = Some(*cmd);
        }
        let now = ctx.now_ns();
        let (v, w) = match self.last {
            Some(c) if now.saturating_sub(c.stamp_ns) <= self.timeout_ns => {
                (f64::from(c.v_mps), f64::from(c.w_radps))
            }
            _ => (0.0, 0.0),
        };
        let (l, r) = wheel_speeds(v, w, self.wheelbase_m);
        let (dl, dr) = open_loop_duty(&self.motors, l, r);
        self.setpoints.publish(&WheelSpeeds {
            stamp_ns: now,
            left_mps: l as f32,
            right_mps: r as f32,
        })?;
        self.pwm.publish(&MotorPwm {
            stamp_ns: now,
            left_duty: dl as f32,
            right_duty: dr as f32,
        })?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn turning_left_speeds_up_the_right_wheel() {
        let (l, r) = wheel_speeds(0.2, 1.0, 0.16);
        assert!((l - 0.12).abs() < 1e-12 && (r - 0.28).abs() < 1e-12);
    }

    #[test]
    fn zero_speed_commands_zero_duty_and_large_speed_saturates() {
        let cal = MotorCalibration::default();
        assert_eq!(open_loop_duty(&cal, 0.0, 0.0), (0.0, 0.0));
        let (l, r) = open_loop_duty(&cal, 5.0, -5.0);
        assert_eq!((l, r), (1.0, -1.0));
        let (l, _) = open_loop_duty(&cal, 0.3, 0.0);
        assert!((l - (1.02867 * 0.3 + 0.09117)).abs() < 1e-12);
    }
}
