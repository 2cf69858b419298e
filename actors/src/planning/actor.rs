//! The `astar_planner` actor: plans from the latest pose to each new goal on the latest
//! map, and publishes the path's corners for the motion controller. It runs on an executor
//! of its own, never inside the control chain: at a fixed rate it takes the map's tiles as
//! they come (a map goes out tile by tile, and a queue left undrained would drop some), and
//! plans only when a goal arrives.

use super::{Planner, PlannerConfig};
use crate::mapping::MapInbox;
use mbot_runtime::actor::{Actor, ActorError, BuildContext, TickContext};
use mbot_runtime::msg::{MapTile, Path, Pose2D, MAX_PATH_POSES};
use mbot_runtime::{topics, Publisher, Subscriber};

struct AstarPlanner {
    planner: Planner,
    /// The map changed since the planner last took it.
    map_changed: bool,
    inbox: MapInbox,
    maps: Subscriber<MapTile>,
    poses: Subscriber<Pose2D>,
    goals: Subscriber<Pose2D>,
    pose: Option<Pose2D>,
    /// The last plan's corners after the robot's own, kept between plans.
    corners: Vec<[f64; 2]>,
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
        map_changed: false,
        inbox: MapInbox::new(),
        maps: ctx.bus.subscriber(topics::MAP)?,
        poses: ctx.bus.subscriber(topics::POSE)?,
        goals: ctx.bus.subscriber(topics::GOAL)?,
        pose: None,
        corners: Vec::with_capacity(MAX_PATH_POSES),
        out: ctx.bus.publisher(topics::PATH)?,
    }))
}

impl Actor for AstarPlanner {
    fn name(&self) -> &str {
        "astar_planner"
    }

    fn tick(&mut self, ctx: &TickContext) -> Result<(), ActorError> {
        let changed = self
            .inbox
            .drain(&self.maps)
            .map_err(|e| ActorError::Failed(e.to_string()))?;
        self.map_changed |= changed;
        if let Some(p) = self.poses.latest()? {
            self.pose = Some(*p);
        }
        let Some(goal) = self.goals.latest()? else {
            return Ok(());
        };
        let (Some(pose), Some(map)) = (self.pose, self.inbox.map()) else {
            tracing::warn!("planner: a goal before a whole map and a pose; ignored");
            return Ok(());
        };
        // The planner's cost map is rebuilt only for a goal on a map that changed.
        if std::mem::take(&mut self.map_changed) {
            self.planner.set_map(map);
        }
        let now = ctx.now_ns();
        // Plan from the nearest cell the robot may stand in: the map may have closed in on
        // the robot's own (walls mapped a cell thicker than they are).
        let at = [pose.x_m, pose.y_m];
        let start = self
            .planner
            .nearest_traversable(at, crate::exploration::explorer::START_SEARCH_M)
            .unwrap_or(at);
        self.corners.clear();
        match self.planner.plan(start, [goal.x_m, goal.y_m]) {
            // The first corner is where the robot is (or next to it).
            Ok(path) => self
                .corners
                .extend(path.iter().skip(1).take(MAX_PATH_POSES)),
            Err(e) => {
                tracing::warn!(error = %e, x = goal.x_m, y = goal.y_m, "planner: no path; stopping");
            }
        }
        let waypoints = &self.corners;
        let n = waypoints.len();
        let planner = &self.planner;
        // The goal's heading, if it has one, is the last waypoint's.
        let heading = goal.theta_rad.is_finite() && n > 0;
        self.out.publish_with(|p: &mut Path| {
            p.stamp_ns = now;
            p.flags = if heading { Path::FINAL_HEADING } else { 0 };
            p.pose_count = n as u32;
            let mut from = start;
            let slots = p.poses.iter_mut().zip(p.clearance_m.iter_mut());
            for ((slot, clear), w) in slots.zip(waypoints) {
                *slot = [w[0] as f32, w[1] as f32, 0.0];
                *clear = planner.segment_clearance_m(from, *w) as f32;
                from = *w;
            }
            if heading {
                p.poses[n - 1][2] = goal.theta_rad as f32;
            }
        })?;
        Ok(())
    }
}
