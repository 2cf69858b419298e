//! Loop closure: SLAM's back end, a pose graph over the nodes the front end leaves behind
//! ([`super::nodes`]).
//!
//! Consecutive nodes are joined by the front end's motion between them. Every
//! `search_every_nodes`-th node is matched against a submap of older nodes: those around the
//! node nearest its estimate, among the nodes at least `min_travel_m` of path behind it
//! (nearer ones are the front end's own map). A match above `min_score` within the search
//! window ([`matcher`]) joins the two by a robust edge, and the graph is optimized
//! ([`mbot_graph`]). A wrong match is held in check five times: it must be the best over
//! the window and score high; it must stand out from itself moved a little (a corridor
//! does not); it may move its node no farther than drift explains; its edge has a Cauchy
//! kernel; and a closure the optimized graph still disagrees with is switched off.
//!
//! The front end takes the newest node's optimized pose as its correction, so its particles
//! follow the map's frame.

pub mod matcher;
#[cfg(test)]
mod tests;

use matcher::{Match, Matcher, Window};
use mbot_graph::{Edge, OptimizeConfig, PoseGraph};
use mbot_runtime::config::check::positive;
use mbot_runtime::config::{Invalid, Validate};
use mbot_runtime::geometry::{compose, relative_to};
use serde::Deserialize;

/// The back end's settings (`[params.slam_backend]`).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ClosureConfig {
    /// Match every this many nodes against the older map.
    pub search_every_nodes: u32,
    /// A node closes loops only with nodes at least this far behind it along the path.
    pub min_travel_m: f64,
    /// Candidates are the nodes whose estimate lies within this of the new node's.
    pub search_radius_m: f64,
    /// The submap: this many nodes either side of the nearest candidate.
    pub submap_half_nodes: u32,
    pub window_m: f64,
    pub window_rad: f64,
    pub min_score: f64,
    /// A match must stand out from itself moved this far (m) ...
    pub distinct_shift_m: f64,
    /// ... by scoring at least this much less there (a ratio of its own score).
    pub max_shifted_ratio: f64,
    pub resolution_m: f64,
    /// The spread of each submap point's hit probability.
    pub sigma_m: f64,
    pub levels: u32,
    /// Standard deviations of the front end's motion between nodes (m, rad) and of a
    /// closure (m, rad).
    pub odometry_sigma_m: f64,
    pub odometry_sigma_rad: f64,
    pub closure_sigma_m: f64,
    pub closure_sigma_rad: f64,
    /// The Cauchy kernel's scale on closures, in standard deviations (at least: a closure
    /// that moves its node far gets a scale that covers the move).
    pub robust_scale: f64,
    /// A match may move its node from its estimate by at most this (m) plus
    /// `max_drift_per_m` of the path since the old node; the search window is no wider.
    pub max_jump_m: f64,
    pub max_drift_per_m: f64,
}

impl Default for ClosureConfig {
    fn default() -> Self {
        Self {
            search_every_nodes: 2,
            min_travel_m: 10.0,
            search_radius_m: 3.0,
            submap_half_nodes: 10,
            window_m: 1.5,
            window_rad: 0.35,
            min_score: 0.55,
            distinct_shift_m: 0.3,
            max_shifted_ratio: 0.85,
            resolution_m: 0.05,
            sigma_m: 0.07,
            levels: 5,
            odometry_sigma_m: 0.005,
            odometry_sigma_rad: 0.002,
            closure_sigma_m: 0.05,
            closure_sigma_rad: 0.01,
            robust_scale: 3.0,
            max_jump_m: 0.3,
            max_drift_per_m: 0.03,
        }
    }
}

impl Validate for ClosureConfig {
    fn validate(&self) -> Result<(), Invalid> {
        for (key, v) in [
            ("search_radius_m", self.search_radius_m),
            ("window_m", self.window_m),
            ("window_rad", self.window_rad),
            ("resolution_m", self.resolution_m),
            ("sigma_m", self.sigma_m),
            ("odometry_sigma_m", self.odometry_sigma_m),
            ("odometry_sigma_rad", self.odometry_sigma_rad),
            ("closure_sigma_m", self.closure_sigma_m),
            ("closure_sigma_rad", self.closure_sigma_rad),
            ("robust_scale", self.robust_scale),
            ("distinct_shift_m", self.distinct_shift_m),
            ("max_shifted_ratio", self.max_shifted_ratio),
            ("max_jump_m", self.max_jump_m),
            ("max_drift_per_m", self.max_drift_per_m),
        ] {
            positive(key, v)?;
        }
        mbot_runtime::config::check::non_negative("min_travel_m", self.min_travel_m)?;
        for (key, v) in [
            ("min_score", self.min_score),
            ("max_shifted_ratio", self.max_shifted_ratio),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return Err(Invalid::new(key, format!("{v} is not in 0..=1")));
            }
        }
        // The window and the grid bound the search's memory and time.
        for (key, v, most) in [
            ("window_m", self.window_m, 20.0),
            ("window_rad", self.window_rad, std::f64::consts::PI),
            ("search_radius_m", self.search_radius_m, 100.0),
        ] {
            if v > most {
                return Err(Invalid::new(
                    key,
                    format!("{v} is above the limit of {most}"),
                ));
            }
        }
        if self.resolution_m < 0.01 {
            return Err(Invalid::new("resolution_m", "below the limit of 0.01 m"));
        }
        for (key, v, lo, hi) in [
            ("search_every_nodes", self.search_every_nodes, 1, 1000),
            ("submap_half_nodes", self.submap_half_nodes, 1, 1000),
            ("levels", self.levels, 0, 8),
        ] {
            if !(lo..=hi).contains(&v) {
                return Err(Invalid::new(key, format!("{v} is not in {lo}..={hi}")));
            }
        }
        Ok(())
    }
}

impl ClosureConfig {
    /// The farthest a match may move its node, `since_m` of path after the old node: how
    /// far the front end can have drifted since.
    fn jump_limit_m(&self, since_m: f64) -> f64 {
        self.max_jump_m + self.max_drift_per_m * since_m
    }
}

/// An edge's information from its standard deviations in x and y (m) and heading (rad).
fn information(sigma_m: f64, sigma_rad: f64) -> [f64; 3] {
    let xy = (sigma_m * sigma_m).recip();
    [xy, xy, (sigma_rad * sigma_rad).recip()]
}

/// One node as the front end gave it.
#[derive(Debug, Clone)]
struct Node {
    stamp_ns: u64,
    /// Scan end points in the node's frame (m).
    points: Vec<[f32; 2]>,
    /// Path length from the first node (m).
    travel_m: f64,
}

/// A closure the back end accepted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Closure {
    pub from: usize,
    pub to: usize,
    pub score: f64,
    /// How far the match moved the node from the front end's estimate (m).
    pub jump_m: f64,
    /// Its edge in the graph.
    pub edge: usize,
}

/// The pose graph, its nodes' scans and the matcher.
pub struct LoopCloser {
    config: ClosureConfig,
    graph: PoseGraph,
    nodes: Vec<Node>,
    matcher: Matcher,
    closures: Vec<Closure>,
    submap: Vec<[f32; 2]>,
    optimizations: u64,
    /// The front end's index of each node.
    indices: Vec<u64>,
    lost_nodes: u64,
}

impl LoopCloser {
    pub fn new(config: ClosureConfig) -> Self {
        Self {
            matcher: Matcher::new(config.resolution_m, config.sigma_m, config.levels as usize),
            config,
            graph: PoseGraph::new(),
            nodes: Vec::new(),
            closures: Vec::new(),
            submap: Vec::new(),
            optimizations: 0,
            indices: Vec::new(),
            lost_nodes: 0,
        }
    }

    /// Adds node `index` (the front end's `pose` for it, its `delta` from the previous
    /// node and its scan `points` in its own frame), searches for a closure, and optimizes
    /// on one. Returns whether the graph was optimized. A node out of turn (one was lost)
    /// is joined to the newest node by the front end's motion all the same, and counted.
    pub fn add_node(
        &mut self,
        stamp_ns: u64,
        index: u64,
        pose: [f64; 3],
        delta: [f64; 3],
        points: &[[f32; 2]],
    ) -> bool {
        let c = self.config;
        if let Some(last) = self.indices.last() {
            self.lost_nodes += index.saturating_sub(last + 1);
        }
        let (estimate, travel_m) = match self.nodes.last() {
            None => (pose, 0.0),
            Some(last) => (
                compose(
                    *self.graph.poses().last().expect("a node per graph node"),
                    delta,
                ),
                last.travel_m + delta[0].hypot(delta[1]),
            ),
        };
        let node = self.graph.add_node(estimate);
        if node > 0 {
            let edge = Edge {
                from: node - 1,
                to: node,
                measurement: delta,
                information: information(c.odometry_sigma_m, c.odometry_sigma_rad),
                robust_scale: None,
            };
            self.graph.add_edge(edge).expect("consecutive nodes exist");
        }
        self.indices.push(index);
        self.nodes.push(Node {
            stamp_ns,
            points: points.to_vec(),
            travel_m,
        });
        if !(node as u64).is_multiple_of(u64::from(c.search_every_nodes)) {
            return false;
        }
        let Some((from, m)) = self.search(node) else {
            return false;
        };
        // How far the match moves the node from its estimate, against how far the front end
        // can have drifted since the old node: a larger jump is a wrong match.
        let here = self.graph.poses()[node];
        let jump_m = (m.pose[0] - here[0]).hypot(m.pose[1] - here[1]);
        let since_m = travel_m - self.nodes[from].travel_m;
        if jump_m > c.jump_limit_m(since_m) {
            return false;
        }
        let edge = Edge {
            from,
            to: node,
            measurement: relative_to(self.graph.poses()[from], m.pose),
            information: information(c.closure_sigma_m, c.closure_sigma_rad),
            // The kernel's scale covers the jump, so a closure pulls with most of its weight
            // at its first residual (the drift it corrects) and loses it only if the graph
            // still disagrees once optimized.
            robust_scale: Some(c.robust_scale.max(2.0 * jump_m / c.closure_sigma_m)),
        };
        let edge_index = self.graph.add_edge(edge).expect("both nodes exist");
        self.closures.push(Closure {
            from,
            to: node,
            score: m.score,
            jump_m,
            edge: edge_index,
        });
        if self.graph.optimize(&OptimizeConfig::default()).is_err() {
            return false;
        }
        // A closure the optimized graph still disagrees with (the kernel weighs it below
        // half) is switched off, and the graph optimized again without its pull.
        if self.prune() > 0 && self.graph.optimize(&OptimizeConfig::default()).is_err() {
            return false;
        }
        self.optimizations += 1;
        true
    }

    /// Switches off every active closure whose chi-square exceeds its kernel's scale
    /// squared (the kernel weighs it below half); returns how many.
    fn prune(&mut self) -> usize {
        let mut pruned = 0;
        for c in &self.closures {
            let edge = self.graph.edges()[c.edge];
            let scale = edge.robust_scale.unwrap_or(self.config.robust_scale);
            if self.graph.is_active(c.edge) && edge.chi2(self.graph.poses()) > scale * scale {
                self.graph.set_active(c.edge, false);
                pruned += 1;
            }
        }
        pruned
    }

    /// The front end's correction: the newest node's index and optimized pose.
    pub fn newest(&self) -> Option<(u64, [f64; 3])> {
        Some((*self.indices.last()?, *self.graph.poses().last()?))
    }

    /// The active closures' mean chi-square per degree of freedom at the current poses, and
    /// how many closures were switched off (the graph disagreed with them).
    pub fn closure_fit(&self) -> (f64, usize) {
        let edges = self.graph.edges();
        let chi2: Vec<f64> = self
            .closures
            .iter()
            .filter(|c| self.graph.is_active(c.edge))
            .map(|c| edges[c.edge].chi2(self.graph.poses()))
            .collect();
        let rejected = self.closures.len() - chi2.len();
        let mean = if chi2.is_empty() {
            0.0
        } else {
            chi2.iter().sum::<f64>() / (3.0 * chi2.len() as f64)
        };
        (mean, rejected)
    }

    /// Every node's stamp and optimized pose, in order.
    pub fn optimized_nodes(&self) -> impl Iterator<Item = (u64, [f64; 3])> + '_ {
        self.nodes
            .iter()
            .zip(self.graph.poses())
            .map(|(n, p)| (n.stamp_ns, *p))
    }

    pub fn lost_nodes(&self) -> u64 {
        self.lost_nodes
    }

    /// The nearest eligible old node to node `index` and the match of its scan against the
    /// submap around it.
    fn search(&mut self, index: usize) -> Option<(usize, Match)> {
        let c = self.config;
        let poses = self.graph.poses();
        let here = poses[index];
        let travel = self.nodes[index].travel_m;
        let nearest = (0..index)
            .filter(|&j| travel - self.nodes[j].travel_m >= c.min_travel_m)
            .map(|j| (j, (poses[j][0] - here[0]).hypot(poses[j][1] - here[1])))
            .filter(|&(_, d)| d <= c.search_radius_m)
            .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)))?
            .0;
        let half = c.submap_half_nodes as usize;
        let lo = nearest.saturating_sub(half);
        self.submap.clear();
        let hi = (nearest + half).min(index - 1);
        for (node, p) in self.nodes[lo..=hi].iter().zip(&poses[lo..=hi]) {
            if travel - node.travel_m < c.min_travel_m {
                continue;
            }
            let (s, co) = p[2].sin_cos();
            for q in &node.points {
                let (x, y) = (f64::from(q[0]), f64::from(q[1]));
                self.submap.push([
                    (p[0] + co * x - s * y) as f32,
                    (p[1] + s * x + co * y) as f32,
                ]);
            }
        }
        // No wider than the drift since the old node can explain: in a building of look-alike
        // corridors, a wider window only finds the wrong one.
        let since_m = travel - self.nodes[nearest].travel_m;
        let linear_m = c.window_m.min(c.jump_limit_m(since_m));
        self.matcher.build(&self.submap, linear_m);
        let window = Window {
            linear_m,
            angular_rad: c.window_rad,
            min_score: c.min_score,
            distinct_shift_m: c.distinct_shift_m,
            max_shifted_ratio: c.max_shifted_ratio,
        };
        let m = self
            .matcher
            .search(&self.nodes[index].points, here, &window)?;
        Some((nearest, m))
    }

    pub fn nodes(&self) -> usize {
        self.nodes.len()
    }

    pub fn closures(&self) -> &[Closure] {
        &self.closures
    }

    pub fn optimizations(&self) -> u64 {
        self.optimizations
    }
}
