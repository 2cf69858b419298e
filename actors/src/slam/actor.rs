//! The SLAM actor: woken by every scan (an on-message executor), it localizes and maps, and
//! publishes the pose (with the odometry time it was computed at), the map's changed tiles
//! at a lower rate and a subset of the particles.

use super::health::BackendState;
use super::{Slam, SlamConfig};
use crate::mapping::{MapOutbox, TileBudget};
use crate::odometry::OdometryHistory;
use mbot_runtime::actor::{Actor, ActorError, BuildContext, TickContext};
use mbot_runtime::config::check::finite;
use mbot_runtime::config::{Invalid, Validate};
use mbot_runtime::msg::{LidarScan, MapTile, Particles, Pose2D, SlamGraph, SlamHealth, SlamNode};
use mbot_runtime::{topics, Publisher, Subscriber};
use serde::Deserialize;

struct SlamActor {
    slam: Slam,
    scans: Subscriber<LidarScan>,
    odometry_in: Subscriber<Pose2D>,
    history: OdometryHistory,
    pose_out: Publisher<Pose2D>,
    map_out: Publisher<MapTile>,
    map_tiles: MapOutbox,
    particles_out: Publisher<Particles>,
    nodes_out: Publisher<SlamNode>,
    graph_in: Subscriber<SlamGraph>,
    /// The back end's optimizations already taken, and what it said last.
    optimizations_seen: u64,
    backend: BackendState,
    health_out: Publisher<SlamHealth>,
    map_every: u64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Params {
    /// Where the robot starts, in the map's frame.
    #[serde(default)]
    start_pose: [f64; 3],
    /// Publish the map every this many scans; 0: never (a replay that draws its map from
    /// the trajectory afterwards).
    #[serde(default = "five")]
    map_every_scans: u64,
    /// How many of the map's tiles a publication sends.
    #[serde(default)]
    map_tiles: TileBudget,
    #[serde(default)]
    slam: SlamConfig,
}

impl Validate for Params {
    fn validate(&self) -> Result<(), Invalid> {
        for (i, v) in self.start_pose.iter().enumerate() {
            finite(&format!("start_pose[{i}]"), *v)?;
        }
        self.map_tiles
            .check()
            .map_err(|reason| Invalid::new("map_tiles", reason))?;
        self.slam.validate().map_err(|e| e.within("slam"))
    }
}

fn five() -> u64 {
    5
}

pub fn build_slam(ctx: &mut BuildContext) -> Result<Box<dyn Actor>, ActorError> {
    let p: Params = ctx.params()?;
    let slam =
        Slam::new(p.slam, p.start_pose, ctx.seed_for("slam")).map_err(|e| ActorError::Params {
            actor: ctx.actor.into(),
            reason: e.to_string(),
        })?;
    let anchor_m = slam.anchor_m();
    Ok(Box::new(SlamActor {
        slam,
        scans: ctx.bus.subscriber(topics::SCAN)?,
        odometry_in: ctx.bus.subscriber(topics::ODOMETRY)?,
        history: OdometryHistory::new(),
        pose_out: ctx.bus.publisher(topics::POSE)?,
        map_out: ctx.bus.publisher(topics::MAP)?,
        map_tiles: MapOutbox::new(anchor_m, p.map_tiles),
        particles_out: ctx.bus.publisher(topics::PARTICLES)?,
        nodes_out: ctx.bus.publisher(topics::SLAM_NODE)?,
        graph_in: ctx.bus.subscriber(topics::SLAM_GRAPH)?,
        optimizations_seen: 0,
        backend: BackendState::default(),
        health_out: ctx.bus.publisher(topics::SLAM_HEALTH)?,
        map_every: p.map_every_scans,
    }))
}

impl Actor for SlamActor {
    fn name(&self) -> &str {
        "slam"
    }

    fn tick(&mut self, _ctx: &TickContext) -> Result<(), ActorError> {
        self.history.receive(&self.odometry_in)?;
        // Only the newest scan: SLAM that falls behind skips scans rather than lag further.
        let Some(scan) = self.scans.latest()? else {
            return Ok(());
        };
        let Some((start, end)) = self.history.over_scan(&scan) else {
            return Ok(());
        };
        if let Some(graph) = self.graph_in.latest()? {
            // What the back end says, from every graph (a node lost shows before the next
            // optimization); its poses only from a new optimization.
            self.backend = BackendState {
                closures: graph.closure_count,
                rejected_closures: graph.rejected_closures,
                closure_residual: graph.closure_residual,
                lost_nodes: graph.lost_nodes,
            };
            if graph.optimizations > self.optimizations_seen {
                self.optimizations_seen = graph.optimizations;
                self.slam.take_graph(
                    graph
                        .nodes()
                        .iter()
                        .map(|n| (n.stamp_ns, [n.x_m, n.y_m, n.theta_rad].map(f64::from))),
                );
            }
        }
        let step = self.slam.process(&scan, start, end);
        let pose = Pose2D::at(scan.stamp_ns, step.pose, start.stamp_ns);
        self.pose_out.publish(&pose)?;
        let health = self.slam.health();
        let reasons = health.reasons(&self.backend);
        self.health_out.publish(&SlamHealth {
            stamp_ns: scan.stamp_ns,
            match_score: health.smoothed() as f32,
            closure_residual: self.backend.closure_residual,
            closures: self.backend.closures,
            rejected_closures: self.backend.rejected_closures,
            corrections: self.slam.nodes().corrections() as u32,
            map_trusted: u32::from(reasons == 0),
            reasons,
            _reserved: 0,
        })?;
        if let Some(node) = step.node {
            let points = self.slam.nodes().points();
            self.nodes_out.publish_with(|out| {
                out.stamp_ns = scan.stamp_ns;
                out.index = node.index;
                out.pose = node.pose;
                out.delta = node.delta;
                out.point_count = points.len() as u32;
                out._reserved = 0;
                out.points[..points.len()].copy_from_slice(points);
            })?;
        }
        let filter = self.slam.filter();
        self.particles_out
            .publish_with(|out| filter.write_particles(scan.stamp_ns, out))?;
        let due = match self.map_every {
            0 => false,
            1 => true,
            n => self.slam.scans() % n == 1,
        };
        if due {
            self.map_tiles
                .publish(self.slam.grid(), scan.stamp_ns, &self.map_out)
                .map_err(|e| ActorError::Failed(e.to_string()))?;
        }
        Ok(())
    }
}
