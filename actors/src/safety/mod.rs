//! A geofence: when the robot leaves its allowed area, the motors are stopped.

use mbot_runtime::actor::{Actor, ActorError, BuildContext, TickContext};
use mbot_runtime::config::{Invalid, Validate};
use mbot_runtime::msg::Pose2D;
use mbot_runtime::safety::MotorSafety;
use mbot_runtime::{topics, Subscriber};
use serde::Deserialize;

/// An axis-aligned box the robot must stay in.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Fence {
    pub min_x_m: f64,
    pub max_x_m: f64,
    pub min_y_m: f64,
    pub max_y_m: f64,
}

impl Fence {
    pub fn contains(&self, x_m: f64, y_m: f64) -> bool {
        (self.min_x_m..=self.max_x_m).contains(&x_m) && (self.min_y_m..=self.max_y_m).contains(&y_m)
    }
}

impl Validate for Fence {
    fn validate(&self) -> Result<(), Invalid> {
        for (key, min, max) in [
            ("max_x_m", self.min_x_m, self.max_x_m),
            ("max_y_m", self.min_y_m, self.max_y_m),
        ] {
            if min.is_nan() || max.is_nan() || min >= max {
                let message = format!("must be above its min ({min}), got {max}");
                return Err(Invalid::new(key, message));
            }
        }
        Ok(())
    }
}

struct Geofence {
    fence: Fence,
    poses: Subscriber<Pose2D>,
    safety: MotorSafety,
    tripped: bool,
}

pub fn build_geofence(ctx: &mut BuildContext) -> Result<Box<dyn Actor>, ActorError> {
    let fence: Fence = ctx.params()?;
    Ok(Box::new(Geofence {
        fence,
        poses: ctx.bus.subscriber(topics::POSE)?,
        safety: ctx.safety.clone(),
        tripped: false,
    }))
}

impl Actor for Geofence {
    fn name(&self) -> &str {
        "geofence"
    }

    fn tick(&mut self, _ctx: &TickContext) -> Result<(), ActorError> {
        let Some(pose) = self.poses.latest()? else {
            return Ok(());
        };
        if !self.tripped && !self.fence.contains(pose.x_m, pose.y_m) {
            self.tripped = true;
            self.safety.engage();
            return Err(ActorError::Failed(format!(
                "robot left the geofence at ({:.2}, {:.2})",
                pose.x_m, pose.y_m
            )));
        }
        Ok(())
    }
}

#[cfg(test)]
mod actor_tests;
#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fence_includes_its_border() {
        let f = Fence {
            min_x_m: -1.0,
            max_x_m: 1.0,
            min_y_m: -2.0,
            max_y_m: 2.0,
        };
        assert!(f.contains(0.0, 0.0) && f.contains(1.0, 2.0));
        assert!(!f.contains(1.01, 0.0) && !f.contains(0.0, -2.5));
    }
}
