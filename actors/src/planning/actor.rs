//! The `astar_planner` actor: plans from the latest pose to each new goal on the latest
//! map, and publishes the path's corners for the motion controller. It runs when a goal
//! arrives (an on-message executor on `goal`), never inside the control chain.

use super::{Planner, PlannerConfig};
use crate::mapping::wire;
use mbot_runtime::actor::{Actor, ActorError, BuildContext, TickContext};
use mbot_runtime::msg::{OccupancyGrid, Path, Pose2D, MAX_PATH_POSES};
use mbot_runtime::{topics, Publisher, Subscriber};

struct AstarPlanner {
    planner: Planner,
    has_map: bool,
    maps: Subscriber<OccupancyGrid>,
    poses: Subscriber<Pose2D>,
    goals: Subscriber<Pose2D>,
    pose: Option<Pose2D>,
    out: Publisher<Path>,
}

pub fn build_astar_planner(ctx: &mut BuildContext) -> Result<Box<dyn Actor>, ActorError> {
    let config: PlannerConfig = ctx.params()?;
    let planner = Planner::new(config).map_err(|e| ActorError::Params {
        actor: ctx.actor.into(),
        reason: e.to_string(),
    })?;
    Ok(Box::new(AstarPlanner {
        planner,
        has_map: false,
        maps: ctx.bus.subscriber(topics::MAP)?,
        poses: ctx.bus.subscriber(topics::POSE)?,
        goals: ctx.bus.subscriber(topics::GOAL)?,
        pose: None,
        out: ctx.bus.publisher(topics::PATH)?,
    }))
}

impl Actor for AstarPlanner {
    fn name(&self) -> &str {
        "astar_planner"
    }

    fn tick(&mut self, ctx: &TickContext) -> Result<(), ActorError> {
        if let Some(m) = self.maps.latest()? {
            let grid = wire::from_wire(&m).map_err(|e| ActorError::Failed(e.to_string()))?;
            self.planner.set_map(&grid);
            self.has_map = true;
        }
        if let Some(p) = self.poses.latest()? {
            self.pose = Some(*p);
        }
        let Some(goal) = self.goals.latest()? else {
            return Ok(());
        };
        let (Some(pose), true) = (self.pose, self.has_map) else {
            tracing::warn!("planner: a goal before a map and a pose; ignored");
            return Ok(());
        };
        let now = ctx.now_ns();
        // Plan from the nearest cell the robot may stand in: the map may have closed in on
        // the robot's own (walls mapped a cell thicker than they are).
        let at = [pose.x_m, pose.y_m];
        let start = self
            .planner
            .nearest_traversable(at, crate::exploration::explorer::START_SEARCH_M)
            .unwrap_or(at);
        let planned = self.planner.plan(start, [goal.x_m, goal.y_m]);
        let corners: &[[f64; 2]] = match &planned {
            Ok(path) => path,
            Err(e) => {
                tracing::warn!(error = %e, x = goal.x_m, y = goal.y_m, "planner: no path; stopping");
                &[]
            }
        };
        // The first corner is where the robot is (or next to it).
        let waypoints = corners.get(1..).unwrap_or(&[]);
        let n = waypoints.len().min(MAX_PATH_POSES);
        self.out.publish_with(|p: &mut Path| {
            p.stamp_ns = now;
            p._reserved = 0;
            p.pose_count = n as u32;
            for (slot, w) in p.poses.iter_mut().zip(&waypoints[..n]) {
                *slot = [w[0] as f32, w[1] as f32, 0.0];
            }
        })?;
        Ok(())
    }
}
