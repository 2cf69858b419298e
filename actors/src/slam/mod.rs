//! SLAM at LIDAR rate: localize each scan against the map built so far with the particle
//! filter, then integrate the scan into the map at the estimated pose.
//!
//! The filter's state is the robot's pose at a scan's first beam. Between scans it moves by
//! the odometry's change over the same interval (the action model); the scan then weighs the
//! particles against a likelihood field of the current map. The scan is integrated from the
//! estimate at its first beam to the estimate moved on by the odometry's change during the
//! scan, so a scan taken while turning is not smeared. The likelihood field is rebuilt from
//! the map every `field_every_scans` scans: the map changes slowly, the field costs a
//! distance transform. With `refine.enabled`, each estimate is refined against the field
//! by a local search before it is mapped and published (the filter keeps its particles).

mod actor;
#[cfg(test)]
mod actor_tests;
mod backend_actor;
pub mod closure;
pub mod health;
pub mod nodes;
pub mod redraw;
#[cfg(test)]
mod redraw_tests;
#[cfg(test)]
mod refine_tests;

pub use actor::build_slam;
pub use backend_actor::build_slam_backend;

use crate::localization::refine::{refine, RefineConfig};
use crate::localization::{Beams, FilterConfig, LikelihoodField, ParticleFilter};
use crate::mapping::growth::grown_to_hold;
use crate::mapping::{GrowthConfig, Mapper, MapperConfig, TimedPose};
use crate::odometry::compose_delta;
use health::{Health, HealthConfig};
use mbot_maps::Grid;
use mbot_runtime::config::check::non_negative;
use mbot_runtime::config::{Invalid, Validate};
use mbot_runtime::msg::LidarScan;
use nodes::{NewNode, NodeConfig, NodeTrack};
use redraw::{Keyframes, RedrawConfig};
use serde::Deserialize;

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SlamConfig {
    pub filter: FilterConfig,
    pub mapper: MapperConfig,
    /// The map grows by whole tiles past the mapper's grid as the robot goes.
    pub growth: GrowthConfig,
    /// Spread of the particles around the start pose: x m, y m, theta rad.
    pub initial_spread: [f64; 3],
    /// Rebuild the likelihood field from the map every this many scans.
    pub field_every_scans: u32,
    /// Refine each estimate against the map before mapping it (off by default).
    pub refine: RefineConfig,
    /// Nodes for the loop-closing back end (off by default).
    pub nodes: NodeConfig,
    /// Keyframes, to redraw the map when the back end moves the nodes.
    pub redraw: RedrawConfig,
    /// When the map stops being trusted.
    pub health: HealthConfig,
}

impl Default for SlamConfig {
    fn default() -> Self {
        Self {
            // 1000 particles: ~1 ms a scan here, and steadier from seed to seed than 200.
            filter: FilterConfig::default(),
            mapper: MapperConfig::default(),
            growth: GrowthConfig::default(),
            initial_spread: [0.01, 0.01, 0.01],
            field_every_scans: 1,
            refine: RefineConfig::default(),
            nodes: NodeConfig::default(),
            redraw: RedrawConfig::default(),
            health: HealthConfig::default(),
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum SlamError {
    #[error("filter: {0}")]
    Filter(String),
    #[error("mapper: {0}")]
    Mapper(String),
}

impl From<mbot_runtime::config::Invalid> for SlamError {
    fn from(e: mbot_runtime::config::Invalid) -> Self {
        SlamError::Filter(e.to_string())
    }
}

impl Validate for SlamConfig {
    fn validate(&self) -> Result<(), Invalid> {
        self.filter.validate().map_err(|e| e.within("filter"))?;
        self.mapper.validate().map_err(|e| e.within("mapper"))?;
        self.growth.validate().map_err(|e| e.within("growth"))?;
        self.refine.validate().map_err(|e| e.within("refine"))?;
        self.nodes.validate().map_err(|e| e.within("nodes"))?;
        self.redraw.validate().map_err(|e| e.within("redraw"))?;
        self.health.validate().map_err(|e| e.within("health"))?;
        for (i, v) in self.initial_spread.iter().enumerate() {
            non_negative(&format!("initial_spread[{i}]"), *v)?;
        }
        if self.field_every_scans == 0 {
            return Err(Invalid::new("field_every_scans", "must be at least 1"));
        }
        Ok(())
    }
}

/// What one scan did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlamStep {
    /// The pose estimate at the scan's first beam.
    pub pose: [f64; 3],
    pub beams_used: usize,
    pub resampled: bool,
    /// The node made at this scan, if one was due (its points in [`Slam::nodes`]).
    pub node: Option<NewNode>,
}

/// The SLAM algorithm, without any topic.
pub struct Slam {
    config: SlamConfig,
    mapper: Mapper,
    grid: Grid,
    filter: ParticleFilter,
    field: LikelihoodField,
    start: [f64; 3],
    /// Every usable beam of the scan, for the refinement, the nodes and the health.
    beams: Beams,
    last_odometry: Option<[f64; 3]>,
    scans: u64,
    nodes: NodeTrack,
    keyframes: Keyframes,
    /// The back end's newest optimized poses (stamp, pose), oldest first, not yet taken.
    graph: Vec<(u64, [f64; 3])>,
    health: Health,
    /// The first cell's corner of the grid as made: where its tiles are numbered from.
    anchor_m: [f64; 2],
    grows: u64,
}

impl Slam {
    /// A SLAM starting at `start` (the map's frame is the frame of that pose).
    pub fn new(config: SlamConfig, start: [f64; 3], seed: u64) -> Result<Self, SlamError> {
        let mapper =
            Mapper::new(config.mapper.clone()).map_err(|e| SlamError::Mapper(e.to_string()))?;
        let grid = mapper.new_grid();
        let anchor_m = grid.origin_m();
        let mut filter = ParticleFilter::new(config.filter.clone(), seed)?;
        filter.init_at(start, config.initial_spread);
        let field = LikelihoodField::from_grid(&config.filter.sensor, &grid)?;
        Ok(Self {
            nodes: NodeTrack::new(config.nodes),
            keyframes: Keyframes::new(config.redraw),
            graph: Vec::new(),
            health: Health::new(config.health),
            config,
            mapper,
            grid,
            filter,
            field,
            start,
            beams: Beams::new(),
            last_odometry: None,
            scans: 0,
            anchor_m,
            grows: 0,
        })
    }

    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// The corner of the grid's first cell as it was made, which growing never moves: the
    /// map's tiles are numbered from it.
    pub fn anchor_m(&self) -> [f64; 2] {
        self.anchor_m
    }

    /// Times the grid grew.
    pub fn grows(&self) -> u64 {
        self.grows
    }

    pub fn filter(&self) -> &ParticleFilter {
        &self.filter
    }

    pub fn scans(&self) -> u64 {
        self.scans
    }

    /// The map's health so far.
    pub fn health(&self) -> &Health {
        &self.health
    }

    /// The node tracker: the newest node's points, the corrections taken.
    pub fn nodes(&self) -> &NodeTrack {
        &self.nodes
    }

    /// The back end's optimized graph, `(stamp, pose)` of each node oldest first (the
    /// stamp is the scan the node was made at), taken at the next node: the newest node's
    /// pose corrects the front end's, and when older ones moved the map is redrawn.
    pub fn take_graph(&mut self, optimized: impl Iterator<Item = (u64, [f64; 3])>) {
        self.graph.clear();
        self.graph.extend(optimized);
        if let Some(&(stamp_ns, pose)) = self.graph.last() {
            self.nodes.correct(stamp_ns, pose);
        }
    }

    /// Map redraws so far.
    pub fn redraws(&self) -> u64 {
        self.keyframes.redraws()
    }

    /// A node at `pose` when one is due, after taking the pending correction (the
    /// particles carried along, the map redrawn if the nodes moved): the pose to publish
    /// and map, and the node (its points from the scan's beams, loaded by [`Self::process`]).
    fn node(&mut self, scan: &LidarScan, pose: [f64; 3]) -> ([f64; 3], Option<NewNode>) {
        if !self.nodes.due(pose) {
            return (pose, None);
        }
        let mut pose = pose;
        if !self.graph.is_empty() && self.keyframes.take_graph(&self.graph) {
            self.keyframes.redraw(&self.mapper, &mut self.grid);
            self.field.update_from(&self.grid);
        }
        self.graph.clear();
        if let Some(corrected) = self.nodes.take_correction(pose) {
            for q in self.filter.particles_mut() {
                *q = compose_delta(corrected, pose, *q);
            }
            pose = corrected;
        }
        self.nodes.keep_points(self.beams.points());
        self.keyframes.add_node(scan.stamp_ns, pose);
        (pose, Some(self.nodes.make(scan.stamp_ns, pose)))
    }

    /// `estimate` refined against the map ([`RefineConfig`]), the particles moved by the
    /// same correction; unless the search went farther from it than the config allows (it
    /// climbed to another wall): `estimate` itself then, and when the refinement is off or
    /// no beam is usable (the beams are the scan's, loaded by [`Self::process`]). Searching
    /// from the pose the
    /// odometry predicts as well was tried: on Freiburg 079 it follows its own mistakes
    /// (4.6 m where the filter's estimate alone gives 0.57 m), so the filter stays the anchor.
    fn refined(&mut self, estimate: [f64; 3]) -> [f64; 3] {
        let r = self.config.refine;
        if !r.enabled || self.beams.is_empty() {
            return estimate;
        }
        let (p, _) = refine(
            &self.field,
            &self.beams,
            estimate,
            r.step_m,
            r.step_rad,
            r.levels,
        );
        let shift = (p[0] - estimate[0]).hypot(p[1] - estimate[1]);
        let turn = mbot_runtime::geometry::shortest_arc(estimate[2], p[2]).abs();
        if shift > r.max_shift_m || turn > r.max_turn_rad {
            return estimate;
        }
        // The cloud follows the correction, so the filter tracks the matched pose rather than
        // drifting with the odometry while only the map is kept right.
        let (dx, dy) = (p[0] - estimate[0], p[1] - estimate[1]);
        let dth = mbot_runtime::geometry::shortest_arc(estimate[2], p[2]);
        for q in self.filter.particles_mut() {
            *q = [
                q[0] + dx,
                q[1] + dy,
                mbot_runtime::geometry::wrap_angle(q[2] + dth),
            ];
        }
        p
    }

    /// Grows the grid (and its field) when `scan` from `pose` would write past it. The
    /// scan's motion is within the growth's margin.
    fn grow_for(&mut self, scan: &LidarScan, pose: [f64; 3]) {
        let Some(reach) = self.mapper.reach(scan, pose) else {
            return;
        };
        if let Some(bigger) = grown_to_hold(&self.grid, reach, &self.config.growth) {
            self.grid = bigger;
            self.field.update_from(&self.grid);
            self.grows += 1;
        }
    }

    /// One scan, with the odometry at its first and last beam.
    pub fn process(
        &mut self,
        scan: &LidarScan,
        odometry_start: TimedPose,
        odometry_end: TimedPose,
    ) -> SlamStep {
        let odo_start = [
            odometry_start.x_m,
            odometry_start.y_m,
            odometry_start.theta_rad,
        ];
        let odo_end = [odometry_end.x_m, odometry_end.y_m, odometry_end.theta_rad];
        let (mut beams_used, mut resampled) = (0, false);
        let motion = mbot_runtime::geometry::relative_to(odo_start, odo_end);
        // The scan's beams once, for the refinement, the node and the health alike.
        self.beams
            .load_moving(scan, &self.config.filter.sensor, motion);
        let pose = match self.last_odometry.replace(odo_start) {
            // The first scan builds the map from the start pose.
            None => self.start,
            Some(last) => {
                self.filter.predict(last, odo_start);
                let report = self.filter.update_moving(scan, &self.field, motion);
                beams_used = report.beams_used;
                resampled = self.filter.resample_if_needed();
                let estimate = self.filter.estimate();
                self.refined(estimate)
            }
        };
        let (pose, node) = self.node(scan, pose);
        self.grow_for(scan, pose);
        // Scored before the scan goes into the map, which it would fit by construction.
        self.health
            .observe(&self.grid, &self.field, &self.beams, pose);
        let end = compose_delta(pose, odo_start, odo_end);
        let before = TimedPose::new(odometry_start.stamp_ns, pose[0], pose[1], pose[2]);
        let after = TimedPose::new(odometry_end.stamp_ns, end[0], end[1], end[2]);
        self.mapper.integrate(&mut self.grid, scan, before, after);
        self.keyframes.observe(pose, &self.beams);
        self.scans += 1;
        if self
            .scans
            .is_multiple_of(u64::from(self.config.field_every_scans.max(1)))
        {
            self.field.update_from(&self.grid);
        }
        SlamStep {
            pose,
            beams_used,
            resampled,
            node,
        }
    }
}
