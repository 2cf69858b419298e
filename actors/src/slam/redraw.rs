//! The map redrawn from the optimized graph.
//!
//! A loop closure moves old nodes: the map drawn from where the front end thought they were
//! is then wrong there, and a front end that took the correction would localize against
//! walls that are no longer where its pose says. So the front end keeps keyframes, a scan
//! every `every_m` or `every_rad` with its pose relative to its node, and when the back end
//! moves any node farther than `min_move_m` (or turns it more than `min_turn_rad`) from
//! where the front end has it, it clears its map and draws every keyframe again from its
//! node's optimized pose. A keyframe stands for the scans since the one before, so its
//! log-odds count that many times.
//!
//! End points are kept in centimetres (i16), 4 bytes a beam: a 360-beam keyframe every
//! 0.1 m is about 14 kB a metre driven.

use crate::localization::Beams;
use crate::mapping::Mapper;
use crate::odometry::compose_delta;
use mbot_maps::Grid;
use mbot_runtime::config::check::positive;
use mbot_runtime::config::{Invalid, Validate};
use mbot_runtime::geometry::{compose, relative_to, shortest_arc};
use serde::Deserialize;

/// `[slam.redraw]`: keyframes, and when a correction redraws the map (only with nodes on).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RedrawConfig {
    pub enabled: bool,
    pub every_m: f64,
    pub every_rad: f64,
    pub min_move_m: f64,
    pub min_turn_rad: f64,
}

impl Default for RedrawConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            every_m: 0.1,
            every_rad: 0.1,
            // Half a 0.05 m cell: less moves no wall.
            min_move_m: 0.025,
            min_turn_rad: 0.005,
        }
    }
}

impl Validate for RedrawConfig {
    fn validate(&self) -> Result<(), Invalid> {
        positive("every_m", self.every_m)?;
        positive("every_rad", self.every_rad)?;
        positive("min_move_m", self.min_move_m)?;
        positive("min_turn_rad", self.min_turn_rad)
    }
}

/// One kept scan.
#[derive(Debug, Clone, Copy)]
struct Keyframe {
    /// Index into [`Keyframes::nodes`].
    node: u32,
    /// The scan's pose relative to its node.
    relative: [f32; 3],
    /// Scans it stands for.
    weight: u8,
    /// Its end points: `points[start..start + len]`.
    start: u32,
    len: u16,
}

/// The keyframes, the nodes they hang from (stamp, pose in the front end's frame), and
/// the redraws done.
#[derive(Debug, Default)]
pub struct Keyframes {
    config: RedrawConfig,
    nodes: Vec<(u64, [f64; 3])>,
    frames: Vec<Keyframe>,
    points: Vec<[i16; 2]>,
    /// Scans since the last keyframe (the next one's weight).
    pending_scans: u32,
    last_pose: Option<[f64; 3]>,
    redraws: u64,
}

const CM_PER_M: f32 = 100.0;

impl Keyframes {
    pub fn new(config: RedrawConfig) -> Self {
        Self {
            config,
            ..Self::default()
        }
    }

    pub fn redraws(&self) -> u64 {
        self.redraws
    }

    /// A node made at the scan stamped `stamp_ns`, at `pose`.
    pub fn add_node(&mut self, stamp_ns: u64, pose: [f64; 3]) {
        if self.config.enabled {
            self.nodes.push((stamp_ns, pose));
        }
    }

    /// The scan just mapped at `pose`: kept as a keyframe when one is due. Scans before the
    /// first node are not kept (there is nothing to hang them from).
    pub fn observe(&mut self, pose: [f64; 3], beams: &Beams) {
        let Some(&(_, node_pose)) = self.nodes.last() else {
            return;
        };
        self.pending_scans += 1;
        if let Some(last) = self.last_pose {
            let d = relative_to(last, pose);
            if d[0].hypot(d[1]) < self.config.every_m && d[2].abs() < self.config.every_rad {
                return;
            }
        }
        let limit = f32::from(i16::MAX) / CM_PER_M;
        let start = self.points.len();
        self.points.extend(
            beams
                .points()
                .filter(|(x, y)| x.abs() < limit && y.abs() < limit)
                .take(usize::from(u16::MAX))
                .map(|(x, y)| [(x * CM_PER_M).round() as i16, (y * CM_PER_M).round() as i16]),
        );
        self.frames.push(Keyframe {
            node: (self.nodes.len() - 1) as u32,
            relative: relative_to(node_pose, pose).map(|v| v as f32),
            weight: self.pending_scans.min(u32::from(u8::MAX)) as u8,
            start: start as u32,
            len: (self.points.len() - start) as u16,
        });
        self.pending_scans = 0;
        self.last_pose = Some(pose);
    }

    /// Takes the back end's optimized poses (`optimized` by node stamp, oldest first): when
    /// any node moved farther than the config allows, every node it names goes to its
    /// optimized pose and the nodes after the newest it names follow that one rigidly.
    /// Returns whether they moved (and the map must be redrawn).
    pub fn take_graph(&mut self, optimized: &[(u64, [f64; 3])]) -> bool {
        if !self.config.enabled {
            return false;
        }
        let c = self.config;
        let mut moved = false;
        let mut matched = Vec::with_capacity(optimized.len());
        for &(stamp, pose) in optimized {
            let Ok(i) = self.nodes.binary_search_by_key(&stamp, |n| n.0) else {
                continue;
            };
            let was = self.nodes[i].1;
            moved |= (was[0] - pose[0]).hypot(was[1] - pose[1]) > c.min_move_m
                || shortest_arc(was[2], pose[2]).abs() > c.min_turn_rad;
            matched.push((i, pose));
        }
        let Some(&(newest, newest_pose)) = matched.last() else {
            return false;
        };
        if !moved {
            return false;
        }
        let was_newest = self.nodes[newest].1;
        for (i, pose) in matched {
            self.nodes[i].1 = pose;
        }
        for n in &mut self.nodes[newest + 1..] {
            n.1 = compose_delta(newest_pose, was_newest, n.1);
        }
        true
    }

    /// Clears `grid` and draws every keyframe from its node's pose.
    pub fn redraw(&mut self, mapper: &Mapper, grid: &mut Grid) {
        grid.cells_mut().fill(0);
        for f in &self.frames {
            let node = self.nodes[f.node as usize].1;
            let pose = compose(node, f.relative.map(f64::from));
            let points = &self.points[f.start as usize..f.start as usize + usize::from(f.len)];
            let ends = points
                .iter()
                .map(|p| [f32::from(p[0]) / CM_PER_M, f32::from(p[1]) / CM_PER_M]);
            mapper.integrate_points(grid, pose, ends, f.weight);
        }
        self.redraws += 1;
    }

    /// The current pose of the node made at `stamp_ns`, if kept.
    #[cfg(test)]
    fn node_pose(&self, stamp_ns: u64) -> Option<[f64; 3]> {
        let i = self.nodes.binary_search_by_key(&stamp_ns, |n| n.0).ok()?;
        Some(self.nodes[i].1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::localization::SensorConfig;
    use crate::mapping::MapperConfig;
    use mbot_runtime::msg::LidarScan;

    /// Beams of one point `ahead_m` in front of the robot.
    fn one_point(ahead_m: f32) -> Beams {
        let mut s = LidarScan::boxed_empty();
        s.beam_count = 1;
        s.range_m[0] = ahead_m;
        let mut b = Beams::new();
        b.load(&s, &SensorConfig::default());
        b
    }

    fn keyframes() -> Keyframes {
        Keyframes::new(RedrawConfig::default())
    }

    #[test]
    fn a_keyframe_is_kept_every_tenth_of_a_metre_and_stands_for_the_scans_between() {
        let mut k = keyframes();
        let b = one_point(1.0);
        k.observe([0.0; 3], &b);
        assert!(k.frames.is_empty(), "no node yet: nothing to hang it from");
        k.add_node(1, [0.0; 3]);
        for i in 0..10 {
            k.observe([0.03 * f64::from(i), 0.0, 0.0], &b);
        }
        // At 0.0, 0.12 and 0.24 m: the second stands for the four scans since the first.
        let weights: Vec<u8> = k.frames.iter().map(|f| f.weight).collect();
        assert_eq!(weights, [1, 4, 4]);
        assert_eq!(k.points.len(), 3);
        assert_eq!(k.points[0], [100, 0], "1 m ahead, in centimetres");
    }

    #[test]
    fn a_graph_that_moves_a_node_moves_the_later_ones_rigidly() {
        let mut k = keyframes();
        k.add_node(1, [0.0; 3]);
        k.add_node(2, [1.0, 0.0, 0.0]);
        k.add_node(3, [2.0, 0.0, 0.0]);
        // Agreeing to within a centimetre: nothing to redraw.
        assert!(!k.take_graph(&[(1, [0.0; 3]), (2, [1.01, 0.0, 0.0])]));
        assert_eq!(k.node_pose(2), Some([1.0, 0.0, 0.0]));
        // Node 2 is a quarter turn left: node 3, a metre ahead of it, follows.
        let turned = [1.0, 0.0, std::f64::consts::FRAC_PI_2];
        assert!(k.take_graph(&[(1, [0.0; 3]), (2, turned)]));
        let third = k.node_pose(3).unwrap();
        assert!(
            (third[0] - 1.0).abs() < 1e-9 && (third[1] - 1.0).abs() < 1e-9,
            "{third:?}"
        );
        assert!(
            !k.take_graph(&[(99, [5.0; 3])]),
            "a graph of unknown nodes moves nothing"
        );
    }

    #[test]
    fn a_redraw_draws_each_keyframe_from_its_nodes_optimized_pose() {
        let mapper = Mapper::new(MapperConfig::default()).unwrap();
        let mut grid = mapper.new_grid();
        let mut k = keyframes();
        k.add_node(1, [0.0; 3]);
        // Two keyframes 0.2 m apart side by side, each seeing a point 1 m ahead; the second
        // stands for two scans.
        let b = one_point(1.0);
        k.observe([0.0; 3], &b);
        k.observe([0.0, 0.05, 0.0], &b);
        k.observe([0.0, 0.2, 0.0], &b);
        // The back end puts the node 0.5 m up.
        assert!(k.take_graph(&[(1, [0.0, 0.5, 0.0])]));
        grid.set(0, 0, 77);
        k.redraw(&mapper, &mut grid);
        assert_eq!(grid.get(0, 0), Some(0), "cleared first");
        let at = |x: f64, y: f64| {
            let (cx, cy) = grid.cell_of(x, y);
            grid.get(cx, cy).unwrap()
        };
        // Hits where the points are seen from the moved node: the second counted twice.
        assert_eq!(at(1.01, 0.51), 3);
        assert_eq!(at(1.01, 0.71), 6);
        assert_eq!(at(1.01, 0.01), 0, "nothing where they were first drawn");
        assert!(at(0.51, 0.51) < 0, "the rays between are free");
        assert_eq!(k.redraws(), 1);
    }
}
