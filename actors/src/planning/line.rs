//! The straight-line planner actor (`line_planner`): from the current pose to the goal in
//! evenly spaced waypoints, ignoring the map. It runs on demand, when someone asks for a
//! plan.

use mbot_runtime::actor::{Actor, ActorError, BuildContext, TickContext};
use mbot_runtime::config::check::positive;
use mbot_runtime::config::{Invalid, Validate};
use mbot_runtime::msg::{Path, Pose2D, MAX_PATH_POSES};
use mbot_runtime::{topics, Publisher, Subscriber};
use serde::Deserialize;

/// Waypoints from `from` to `to` at most `spacing_m` apart, ending on `to`.
pub fn straight_line(from: [f64; 2], to: [f64; 2], spacing_m: f64, out: &mut [[f32; 3]]) -> usize {
    let (dx, dy) = (to[0] - from[0], to[1] - from[1]);
    let heading = dy.atan2(dx);
    let steps = ((dx.hypot(dy) / spacing_m).ceil() as usize).clamp(1, out.len());
    for (i, slot) in out.iter_mut().take(steps).enumerate() {
        let f = (i + 1) as f64 / steps as f64;
        *slot = [
            (from[0] + f * dx) as f32,
            (from[1] + f * dy) as f32,
            heading as f32,
        ];
    }
    steps
}

struct LinePlanner {
    spacing_m: f64,
    goals: Subscriber<Pose2D>,
    poses: Subscriber<Pose2D>,
    goal: Option<Pose2D>,
    pose: Option<Pose2D>,
    out: Publisher<Path>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Params {
    #[serde(default = "default_spacing")]
    spacing_m: f64,
}

impl Validate for Params {
    fn validate(&self) -> Result<(), Invalid> {
        positive("spacing_m", self.spacing_m)
    }
}

fn default_spacing() -> f64 {
    0.25
}

pub fn build_line_planner(ctx: &mut BuildContext) -> Result<Box<dyn Actor>, ActorError> {
    let p: Params = ctx.params()?;
    Ok(Box::new(LinePlanner {
        spacing_m: p.spacing_m,
        goals: ctx.bus.subscriber(topics::GOAL)?,
        poses: ctx.bus.subscriber(topics::POSE)?,
        goal: None,
        pose: None,
        out: ctx.bus.publisher(topics::PATH)?,
    }))
}

impl Actor for LinePlanner {
    fn name(&self) -> &str {
        "line_planner"
    }

    fn tick(&mut self, ctx: &TickContext) -> Result<(), ActorError> {
        if let Some(g) = self.goals.latest()? {
            self.goal = Some(*g);
        }
        if let Some(p) = self.poses.latest()? {
            self.pose = Some(*p);
        }
        let (Some(goal), Some(pose)) = (self.goal, self.pose) else {
            return Ok(());
        };
        let spacing = self.spacing_m;
        let now = ctx.now_ns();
        self.out.publish_with(|path| {
            path.stamp_ns = now;
            path.flags = 0;
            let n = straight_line(
                [pose.x_m, pose.y_m],
                [goal.x_m, goal.y_m],
                spacing,
                &mut path.poses[..MAX_PATH_POSES],
            );
            path.pose_count = n as u32;
            // A straight line knows no map.
            path.clearance_m.fill(f32::INFINITY);
        })?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_line_ends_on_the_goal_with_even_spacing() {
        let mut out = [[0f32; 3]; 16];
        let n = straight_line([0.0, 0.0], [1.0, 0.0], 0.25, &mut out);
        assert_eq!(n, 4);
        assert_eq!(out[0], [0.25, 0.0, 0.0]);
        assert_eq!(out[3], [1.0, 0.0, 0.0]);
        // Capped at the buffer.
        assert_eq!(straight_line([0.0, 0.0], [100.0, 0.0], 0.25, &mut out), 16);
    }
}
