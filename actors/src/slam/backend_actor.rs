//! The back end's actor: on its own executor (below the front end's priority, woken by each
//! node), it feeds every node to the [`LoopCloser`] and publishes the graph after each
//! batch of nodes. The front end takes it at its next node; in lockstep that is the node
//! after the one that closed the loop, so a run stays a pure function of its seed.

use super::closure::{ClosureConfig, LoopCloser};
use mbot_runtime::actor::{Actor, ActorError, BuildContext, TickContext};
use mbot_runtime::config::{Invalid, Validate};
use mbot_runtime::msg::{GraphNode, SlamGraph, SlamNode, MAX_GRAPH_NODES};
use mbot_runtime::{topics, Publisher, Subscriber};
use serde::Deserialize;

struct BackendActor {
    closer: LoopCloser,
    nodes_in: Subscriber<SlamNode>,
    graph_out: Publisher<SlamGraph>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Params {
    #[serde(default)]
    closure: ClosureConfig,
}

impl Validate for Params {
    fn validate(&self) -> Result<(), Invalid> {
        self.closure.validate().map_err(|e| e.within("closure"))
    }
}

pub fn build_slam_backend(ctx: &mut BuildContext) -> Result<Box<dyn Actor>, ActorError> {
    let p: Params = ctx.params()?;
    Ok(Box::new(BackendActor {
        closer: LoopCloser::new(p.closure),
        nodes_in: ctx.bus.subscriber(topics::SLAM_NODE)?,
        graph_out: ctx.bus.publisher(topics::SLAM_GRAPH)?,
    }))
}

impl Actor for BackendActor {
    fn name(&self) -> &str {
        "slam_backend"
    }

    fn tick(&mut self, _ctx: &TickContext) -> Result<(), ActorError> {
        let mut stamp_ns = None;
        while let Some(node) = self.nodes_in.receive()? {
            if self.closer.nodes() >= MAX_GRAPH_NODES {
                return Err(ActorError::Failed(format!(
                    "the pose graph is full ({MAX_GRAPH_NODES} nodes)"
                )));
            }
            stamp_ns = Some(node.stamp_ns);
            let optimized = self.closer.add_node(
                node.stamp_ns,
                node.index,
                node.pose,
                node.delta,
                node.points(),
            );
            if let (true, Some(c)) = (optimized, self.closer.closures().last()) {
                tracing::debug!(
                    from = c.from,
                    to = c.to,
                    score = c.score,
                    jump_m = c.jump_m,
                    "loop closed"
                );
            }
        }
        // The graph after every batch of nodes, optimized or not: a reader sees the nodes
        // (and the front end takes a correction only from a new optimization).
        let Some(stamp_ns) = stamp_ns else {
            return Ok(());
        };
        let closer = &self.closer;
        let (residual, rejected) = closer.closure_fit();
        self.graph_out.publish_with(|out| {
            out.stamp_ns = stamp_ns;
            out.optimizations = closer.optimizations();
            out.closure_count = closer.closures().len() as u32;
            out.last_score = closer.closures().last().map_or(0.0, |c| c.score as f32);
            out.closure_residual = residual as f32;
            out.rejected_closures = rejected as u32;
            out.lost_nodes = closer.lost_nodes() as u32;
            let mut n = 0;
            for (slot, (stamp_ns, p)) in out.nodes.iter_mut().zip(closer.optimized_nodes()) {
                *slot = GraphNode {
                    stamp_ns,
                    x_m: p[0] as f32,
                    y_m: p[1] as f32,
                    theta_rad: p[2] as f32,
                    _reserved: 0,
                };
                n += 1;
            }
            out.node_count = n;
        })?;
        Ok(())
    }
}
