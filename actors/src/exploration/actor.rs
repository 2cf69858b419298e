//! The `explorer` actor: the state machine on the latest map and pose, at a low fixed rate.
//! `mbot explore stop` (and `mbot stop`) pause it: the path is dropped, the robot stands,
//! and the state machine waits where it was until `mbot explore start`.

use super::{Explorer, ExplorerConfig, Request};
use crate::command::CommandInbox;
use crate::mapping::MapInbox;
use mbot_runtime::actor::{Actor, ActorError, BuildContext, TickContext};
use mbot_runtime::msg::{
    CommandKind, ExplorationStatus, MapTile, Path, Pose2D, SlamHealth, MAX_PATH_POSES,
};
use mbot_runtime::{topics, Publisher, Subscriber};

struct ExplorerActor {
    explorer: Explorer,
    commands: CommandInbox,
    /// When exploration was paused, while it is.
    paused_since_ns: Option<u64>,
    maps: Subscriber<MapTile>,
    inbox: MapInbox,
    /// The map changed since the explorer last took it.
    map_changed: bool,
    poses: Subscriber<Pose2D>,
    paths: Subscriber<Path>,
    health: Subscriber<SlamHealth>,
    pose: Option<[f64; 3]>,
    path: Vec<[f64; 2]>,
    goal_out: Publisher<Pose2D>,
    path_out: Publisher<Path>,
    status_out: Publisher<ExplorationStatus>,
}

pub fn build_explorer(ctx: &mut BuildContext) -> Result<Box<dyn Actor>, ActorError> {
    let config: ExplorerConfig = ctx.params()?;
    let explorer = Explorer::new(config).map_err(|e| ActorError::Params {
        actor: ctx.actor.into(),
        reason: e.to_string(),
    })?;
    Ok(Box::new(ExplorerActor {
        explorer,
        commands: CommandInbox::new(ctx.bus, ctx.actor)?,
        paused_since_ns: None,
        maps: ctx.bus.subscriber(topics::MAP)?,
        inbox: MapInbox::new(),
        map_changed: false,
        poses: ctx.bus.subscriber(topics::POSE)?,
        paths: ctx.bus.subscriber(topics::PATH)?,
        health: ctx.bus.subscriber(topics::SLAM_HEALTH)?,
        pose: None,
        path: Vec::with_capacity(MAX_PATH_POSES),
        goal_out: ctx.bus.publisher(topics::GOAL)?,
        path_out: ctx.bus.publisher(topics::PATH)?,
        status_out: ctx.bus.publisher(topics::EXPLORATION)?,
    }))
}

impl Actor for ExplorerActor {
    fn name(&self) -> &str {
        "explorer"
    }

    fn tick(&mut self, ctx: &TickContext) -> Result<(), ActorError> {
        let now = ctx.now_ns();
        self.map_changed |= self
            .inbox
            .drain(&self.maps)
            .map_err(|e| ActorError::Failed(e.to_string()))?;
        if self.map_changed {
            // Only a whole map: frontiers at tiles not yet received would be false ones.
            if let Some(map) = self.inbox.map() {
                self.explorer.set_map(map.clone());
                self.map_changed = false;
            }
        }
        if let Some(p) = self.poses.latest()? {
            self.pose = Some([p.x_m, p.y_m, p.theta_rad]);
        }
        if let Some(h) = self.health.latest()? {
            self.explorer.set_map_trusted(h.map_trusted != 0);
        }
        if let Some(p) = self.paths.latest()? {
            self.path.clear();
            self.path.extend(
                p.waypoints()
                    .iter()
                    .map(|w| [f64::from(w[0]), f64::from(w[1])]),
            );
        }
        let (mut pause, mut resume) = (false, false);
        self.commands.take(now, |kind| match kind {
            CommandKind::Stop | CommandKind::ExploreStop => {
                pause = true;
                resume = false;
                true
            }
            CommandKind::ExploreStart => {
                resume = true;
                pause = false;
                true
            }
            CommandKind::Localize => false,
        })?;
        let request = match (pause, resume, self.paused_since_ns) {
            (true, _, None) => {
                self.paused_since_ns = Some(now);
                Request::Stop
            }
            (_, true, Some(since)) => {
                self.paused_since_ns = None;
                self.explorer.resume(now.saturating_sub(since))
            }
            (_, _, Some(_)) => Request::Nothing,
            (_, _, None) => self.explorer.step(now, self.pose, &self.path),
        };
        match request {
            Request::Nothing => {}
            Request::Goal([x, y]) => {
                self.path.clear();
                self.goal_out.publish(&Pose2D {
                    stamp_ns: now,
                    x_m: x,
                    y_m: y,
                    // A place only: any heading will do.
                    theta_rad: f64::NAN,
                    utime_ref_ns: now,
                })?;
            }
            Request::Stop => {
                self.path.clear();
                self.path_out.publish_with(|p: &mut Path| {
                    p.stamp_ns = now;
                    p.pose_count = 0;
                    p.flags = 0;
                    p.clearance_m.fill(f32::INFINITY);
                })?;
            }
        }
        let goal = self.explorer.goal().unwrap_or([f64::NAN; 2]);
        let counts = self.explorer.frontier_counts();
        self.status_out.publish(&ExplorationStatus {
            stamp_ns: now,
            state: self.explorer.state() as u32,
            frontiers: self.explorer.frontier_count() as u32,
            reachable_frontiers: counts.reachable as u32,
            too_small_frontiers: counts.too_small as u32,
            inside_clearance_frontiers: counts.inside_clearance as u32,
            unreachable_frontiers: counts.unreachable as u32,
            seen_from_there_frontiers: counts.seen_from_there as u32,
            timed_out_frontiers: counts.timed_out as u32,
            targets: self.explorer.targets_chosen() as u32,
            target_x_m: goal[0] as f32,
            target_y_m: goal[1] as f32,
            paused: u32::from(self.paused_since_ns.is_some()),
        })?;
        Ok(())
    }
}
