//! The calibration sweep actor: holds each duty of the sweep for a settle and a measure
//! window, spinning in place (left wheel forward while the right goes back, then the other
//! way), so the robot stays where it is while both wheels see both directions under load.

use super::calibration::sweep_duties;
use mbot_runtime::actor::{Actor, ActorError, BuildContext, TickContext};
use mbot_runtime::config::check::positive;
use mbot_runtime::config::{Invalid, Validate};
use mbot_runtime::msg::MotorPwm;
use mbot_runtime::{topics, Publisher};
use serde::Deserialize;

/// Where a sweep is at a given time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepStep {
    pub index: usize,
    pub left_duty: f64,
    pub right_duty: f64,
    /// True in the second half of the step, once the wheel speed has settled.
    pub measuring: bool,
}

/// The sweep's timetable.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepPlan {
    pub duties: Vec<f64>,
    pub settle_s: f64,
    pub measure_s: f64,
}

impl SweepPlan {
    pub fn step_s(&self) -> f64 {
        self.settle_s + self.measure_s
    }

    pub fn duration_s(&self) -> f64 {
        self.step_s() * self.duties.len() as f64
    }

    /// The step at `t_s` since the start, or None when the sweep is over.
    pub fn at(&self, t_s: f64) -> Option<SweepStep> {
        let index = (t_s / self.step_s()).floor() as usize;
        let duty = *self.duties.get(index)?;
        let into = t_s - index as f64 * self.step_s();
        Some(SweepStep {
            index,
            left_duty: duty,
            right_duty: -duty,
            measuring: into >= self.settle_s,
        })
    }
}

struct PwmSweep {
    plan: SweepPlan,
    start_ns: Option<u64>,
    out: Publisher<MotorPwm>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Params {
    #[serde(default = "default_step")]
    duty_step: f64,
    #[serde(default = "default_window")]
    settle_s: f64,
    #[serde(default = "default_window")]
    measure_s: f64,
}

impl Validate for Params {
    fn validate(&self) -> Result<(), Invalid> {
        if !(self.duty_step > 0.0 && self.duty_step <= 1.0) {
            let message = format!("must be in (0, 1], got {}", self.duty_step);
            return Err(Invalid::new("duty_step", message));
        }
        positive("settle_s", self.settle_s)?;
        positive("measure_s", self.measure_s)
    }
}

fn default_step() -> f64 {
    0.05
}

fn default_window() -> f64 {
    1.0
}

pub fn build_pwm_sweep(ctx: &mut BuildContext) -> Result<Box<dyn Actor>, ActorError> {
    let p: Params = ctx.params()?;
    let plan = SweepPlan {
        duties: sweep_duties(p.duty_step),
        settle_s: p.settle_s,
        measure_s: p.measure_s,
    };
    Ok(Box::new(PwmSweep {
        plan,
        start_ns: None,
        out: ctx.bus.publisher(topics::MOTOR_PWM)?,
    }))
}

impl Actor for PwmSweep {
    fn name(&self) -> &str {
        "pwm_sweep"
    }

    fn tick(&mut self, ctx: &TickContext) -> Result<(), ActorError> {
        let now = ctx.now_ns();
        let start = *self.start_ns.get_or_insert(now);
        let (l, r) = self
            .plan
            .at((now - start) as f64 * 1e-9)
            .map_or((0.0, 0.0), |s| (s.left_duty, s.right_duty));
        self.out.publish(&MotorPwm {
            stamp_ns: now,
            left_duty: l as f32,
            right_duty: r as f32,
        })?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_step_settles_then_measures_and_the_wheels_spin_in_place() {
        let plan = SweepPlan {
            duties: sweep_duties(0.5),
            settle_s: 1.0,
            measure_s: 1.0,
        };
        assert_eq!(plan.duration_s(), 10.0);
        let s = plan.at(0.5).unwrap();
        assert_eq!(
            (s.index, s.left_duty, s.right_duty, s.measuring),
            (0, -1.0, 1.0, false)
        );
        let s = plan.at(3.5).unwrap();
        assert_eq!((s.index, s.left_duty, s.measuring), (1, -0.5, true));
        assert!(plan.at(10.0).is_none());
    }
}
