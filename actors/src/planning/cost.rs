//! The planner's cost model and its grid, computed once per map.
//!
//! - Clearance: the exact Euclidean distance (cell centre to cell centre, metres) from each
//!   cell to the nearest obstacle, an obstacle being a cell with log-odds above
//!   `obstacle_log_odds`. A cell is **blocked** when that distance is at most the robot
//!   radius: the course's test counts a pose as colliding when an occupied cell lies within
//!   the radius *or at it* (`sqrt(dx^2 + dy^2) * meters_per_cell > radius` is what it skips),
//!   so the planner refuses exactly the cells the test refuses.
//! - Penalty: the course's form, `(max_cost_distance_m - d)^cost_exponent` for a cell at
//!   distance `d < max_cost_distance_m`, 0 beyond, paid once for every cell entered. The
//!   course's planner uses `max_cost_distance = 10 x robot radius` (1 m) and exponent 1; the
//!   seed report does not change them, so those are the defaults.
//! - A move to one of the 8 neighbours costs its length (1 or sqrt 2 cells, times the
//!   resolution) plus the entered cell's penalty. A diagonal move is allowed only when both
//!   cells it passes between are free too, so a path never squeezes through the point where
//!   two blocked cells touch and the polyline through its cell centres stays clear.
//! - Costs are integers (1000 units a straight step, the penalty converted at the same
//!   scale and rounded): the search compares and adds integers, is exact and deterministic,
//!   and other search implementations can be run on identical costs. The scale is lowered
//!   where a move would not fit the open set's bucket range or the dearest simple path would
//!   not fit 30 bits (huge grids, or steep penalties); at a scale of 1, penalties are
//!   capped.
//! - Heuristic: the octile distance in the same units, `(dmax - dmin) * straight + dmin *
//!   diagonal`, which is the cost of the best penalty-free path: admissible and consistent.
//!   It knows nothing of penalties, which here dominate (a path along a corridor costs
//!   several times its length), so the search raises it with landmark bounds
//!   (in `search`), which do.
//!
//! The grid is padded by one blocked cell on every side, so a neighbour is always an index
//! (no edge tests in the search). "Node" below means an index into the padded grid.

use super::open::MAX_MOVE_UNITS;
use super::search::LANDMARKS;
use mbot_maps::{DistanceTransform, Grid};
use mbot_runtime::config::check::{non_negative, positive};
use mbot_runtime::config::{Invalid, Validate};
use serde::Deserialize;

/// The planner's settings (`[params.planner]` or a part of another actor's config).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerConfig {
    /// Cells at or within this distance of an obstacle are never entered (m). Default 0.1,
    /// the course's robot radius.
    pub robot_radius_m: f64,
    /// Cells closer than this to an obstacle cost extra (m). Default 1.0.
    pub max_cost_distance_m: f64,
    /// Exponent of the penalty `(max_cost_distance_m - d)^cost_exponent`. Default 1.0.
    pub cost_exponent: f64,
    /// Cells with log-odds above this are obstacles. Default 0, as the course's test.
    pub obstacle_log_odds: i8,
    /// Whether the robot may enter unknown cells (log-odds 0 that are no obstacle). They
    /// never count as obstacles for the clearance, so a free cell beside unknown space can
    /// still be reached. Default true: the course's test grids need it (their free space is
    /// mostly unknown).
    pub unknown_is_traversable: bool,
    /// A returned path keeps every cell of the searched path within this of its segments
    /// (m), unless a corner is needed to keep a segment clear. Default 0.05, one cell of the
    /// course's grids: staircases of cells become straight segments, while the path still
    /// follows the cost model's route.
    pub simplify_tolerance_m: f64,
    /// Landmarks per component of the free space, 0 to 8: each costs one Dijkstra over its
    /// component in `set_map` and tightens every later query's heuristic. Default 4: on
    /// the course's 300 x 300 grids, `set_map` then takes about 15 ms instead of 6, and a
    /// query through the wide constriction 65 us instead of 370 (8 gain little more). Set 0
    /// where only [`super::Planner::costs_from`] is used.
    pub landmarks: usize,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        Self {
            robot_radius_m: 0.1,
            max_cost_distance_m: 1.0,
            cost_exponent: 1.0,
            obstacle_log_odds: 0,
            unknown_is_traversable: true,
            simplify_tolerance_m: 0.05,
            landmarks: 4,
        }
    }
}

impl Validate for PlannerConfig {
    fn validate(&self) -> Result<(), Invalid> {
        non_negative("robot_radius_m", self.robot_radius_m)?;
        non_negative("max_cost_distance_m", self.max_cost_distance_m)?;
        positive("cost_exponent", self.cost_exponent)?;
        non_negative("simplify_tolerance_m", self.simplify_tolerance_m)?;
        if self.landmarks > LANDMARKS {
            return Err(Invalid::new(
                "landmarks",
                format!("must be at most {LANDMARKS}, got {}", self.landmarks),
            ));
        }
        Ok(())
    }
}

/// Entered-cell cost of a blocked cell.
pub(crate) const BLOCKED: u32 = u32::MAX;
/// Cost units of a straight step, at most.
const UNITS_PER_CELL: u32 = 1000;

/// The per-cell costs of one map, in the padded layout the search runs on.
#[derive(Debug, Clone)]
pub struct CostGrid {
    width: usize,
    height: usize,
    /// Padded row length, `width + 2`.
    stride: usize,
    resolution_m: f64,
    origin_m: [f64; 2],
    /// Squared distance (cells^2) to the nearest obstacle, map layout; infinite if none.
    dist_sq_cells: Vec<f32>,
    /// Penalty (units) paid on entering each node, or [`BLOCKED`]; padded layout.
    pub(crate) enter: Vec<u32>,
    straight: u32,
    diagonal: u32,
    transform: DistanceTransform,
}

impl CostGrid {
    /// A grid with no map: every query is off the map.
    pub(crate) fn empty() -> Self {
        Self {
            width: 0,
            height: 0,
            stride: 2,
            resolution_m: 1.0,
            origin_m: [0.0; 2],
            dist_sq_cells: Vec::new(),
            enter: vec![BLOCKED; 4],
            straight: UNITS_PER_CELL,
            diagonal: diagonal_units(UNITS_PER_CELL),
            transform: DistanceTransform::new(),
        }
    }

    /// Recomputes everything for `grid` (allocates only when its size changed).
    pub(crate) fn set_map(&mut self, grid: &Grid, config: &PlannerConfig) {
        let (w, h) = (grid.width(), grid.height());
        let res = grid.resolution_m();
        (self.width, self.height, self.stride) = (w, h, w + 2);
        self.resolution_m = res;
        self.origin_m = grid.origin_m();
        self.dist_sq_cells.resize(w * h, 0.0);
        self.transform
            .compute_grid(grid, config.obstacle_log_odds, &mut self.dist_sq_cells);

        let r = config.robot_radius_m;
        let max_d = config.max_cost_distance_m;
        let unknown_blocks = !config.unknown_is_traversable && config.obstacle_log_odds >= 0;
        // Penalty (m) of a cell, None if blocked. The test is the course's, in its
        // arithmetic: sqrt, times metres per cell.
        let penalty_m = |dsq: f32, logodds: i8| {
            let d_m = f64::from(dsq).sqrt() * res;
            if d_m <= r || (unknown_blocks && logodds == 0) {
                None
            } else if d_m < max_d {
                Some((max_d - d_m).powf(config.cost_exponent))
            } else {
                Some(0.0)
            }
        };
        // The scale: a move's cost must fit the open set's buckets, and the dearest simple
        // path (every free cell once, diagonally) must fit 30 bits so that keys and the
        // landmark bounds' differences never overflow.
        let (mut worst_move_cells, mut total_cells) = (0.0f64, 0.0f64);
        for (&dsq, &v) in self.dist_sq_cells.iter().zip(grid.cells()) {
            if let Some(p) = penalty_m(dsq, v) {
                let cost = std::f64::consts::SQRT_2 + p / res;
                worst_move_cells = worst_move_cells.max(cost);
                total_cells += cost;
            }
        }
        let fit = (f64::from(MAX_MOVE_UNITS) / worst_move_cells)
            .min(f64::from(1u32 << 30) / total_cells)
            .floor();
        self.straight = fit.clamp(1.0, f64::from(UNITS_PER_CELL)) as u32;
        self.diagonal = diagonal_units(self.straight);
        let units_per_m = f64::from(self.straight) / res;
        // Only where the scale bottomed out at 1 can a penalty exceed the range.
        let max_penalty = MAX_MOVE_UNITS - self.diagonal;

        self.enter.clear();
        self.enter.resize((w + 2) * (h + 2), BLOCKED);
        let rows = self
            .dist_sq_cells
            .chunks_exact(w)
            .zip(grid.cells().chunks_exact(w));
        for (y, (row, logodds)) in rows.enumerate() {
            let out = &mut self.enter[(y + 1) * self.stride + 1..][..w];
            for ((e, &dsq), &v) in out.iter_mut().zip(row).zip(logodds) {
                *e = penalty_m(dsq, v).map_or(BLOCKED, |p| {
                    ((p * units_per_m).round() as u32).min(max_penalty)
                });
            }
        }
    }

    pub fn width(&self) -> usize {
        self.width
    }

    pub fn height(&self) -> usize {
        self.height
    }

    pub fn resolution_m(&self) -> f64 {
        self.resolution_m
    }

    pub fn origin_m(&self) -> [f64; 2] {
        self.origin_m
    }

    /// Padded row length: the node above `n` is `n + stride`.
    pub fn stride(&self) -> usize {
        self.stride
    }

    /// Cost units of a straight and of a diagonal step.
    pub fn step_units(&self) -> (u32, u32) {
        (self.straight, self.diagonal)
    }

    /// A cost in units as metres of the cost model (a step of one cell costs the resolution).
    pub fn units_to_m(&self, units: u64) -> f64 {
        units as f64 * self.resolution_m / f64::from(self.straight)
    }

    /// A world point in cell units (cell (i, j) spans [i, i + 1) x [j, j + 1)).
    pub fn to_cells(&self, x_m: f64, y_m: f64) -> [f64; 2] {
        [
            (x_m - self.origin_m[0]) / self.resolution_m,
            (y_m - self.origin_m[1]) / self.resolution_m,
        ]
    }

    /// The map cell (x, y) of a point in cell units, if on the map.
    pub fn cell_at(&self, p_cells: [f64; 2]) -> Option<(usize, usize)> {
        let (x, y) = (p_cells[0].floor(), p_cells[1].floor());
        let inside = x >= 0.0 && y >= 0.0 && x < self.width as f64 && y < self.height as f64;
        inside.then_some((x as usize, y as usize))
    }

    /// The node of a world point, if on the map.
    pub fn node_of(&self, x_m: f64, y_m: f64) -> Option<u32> {
        self.cell_at(self.to_cells(x_m, y_m))
            .map(|(x, y)| self.node(x, y))
    }

    /// The node of map cell (x, y).
    pub fn node(&self, x: usize, y: usize) -> u32 {
        ((y + 1) * self.stride + x + 1) as u32
    }

    /// Map cell (x, y) of a node (padding nodes give out-of-range cells).
    pub fn cell_of_node(&self, n: u32) -> (isize, isize) {
        let n = n as usize;
        (
            (n % self.stride) as isize - 1,
            (n / self.stride) as isize - 1,
        )
    }

    /// The world point at a node's cell centre.
    pub fn center_m(&self, n: u32) -> [f64; 2] {
        let (x, y) = self.cell_of_node(n);
        [
            self.origin_m[0] + (x as f64 + 0.5) * self.resolution_m,
            self.origin_m[1] + (y as f64 + 0.5) * self.resolution_m,
        ]
    }

    /// Whether map cell (x, y), signed, is on the map and free to enter.
    pub fn cell_is_free(&self, x: i64, y: i64) -> bool {
        let inside = x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height;
        inside && self.enter[self.node(x as usize, y as usize) as usize] != BLOCKED
    }

    pub fn node_is_free(&self, n: u32) -> bool {
        self.enter[n as usize] != BLOCKED
    }

    /// Distance (m) from map cell (x, y)'s centre to the nearest obstacle's; infinite when
    /// the map has none.
    pub fn obstacle_distance_m(&self, x: usize, y: usize) -> f64 {
        f64::from(self.dist_sq_cells[y * self.width + x]).sqrt() * self.resolution_m
    }

    /// The admissible, consistent octile heuristic between two nodes.
    #[inline(always)]
    pub fn heuristic(&self, a: u32, b: u32) -> u32 {
        let s = self.stride as u32;
        let dx = (a % s).abs_diff(b % s);
        let dy = (a / s).abs_diff(b / s);
        octile(dx, dy, self.straight, self.diagonal)
    }

    /// The moves out of node `n` and their costs (units), in the order the planner tries
    /// them. Offered so other search implementations run on identical costs.
    pub fn successors(&self, n: u32) -> impl Iterator<Item = (u32, u32)> + '_ {
        let s = self.stride as isize;
        let free = move |d: isize| self.node_is_free((n as isize + d) as u32);
        let straight = [1, -1, s, -s];
        let diagonal = [(1, s), (1, -s), (-1, s), (-1, -s)];
        let st = straight
            .into_iter()
            .filter(move |&d| free(d))
            .map(move |d| self.step(n, d, self.straight));
        let dg = diagonal
            .into_iter()
            .filter(move |&(dx, dy)| free(dx) && free(dy) && free(dx + dy))
            .map(move |(dx, dy)| self.step(n, dx + dy, self.diagonal));
        st.chain(dg)
    }

    fn step(&self, n: u32, d: isize, length: u32) -> (u32, u32) {
        let to = (n as isize + d) as u32;
        (to, length + self.enter[to as usize])
    }
}

#[inline(always)]
pub(crate) fn octile(dx: u32, dy: u32, straight: u32, diagonal: u32) -> u32 {
    let (lo, hi) = if dx < dy { (dx, dy) } else { (dy, dx) };
    (hi - lo) * straight + lo * diagonal
}

fn diagonal_units(straight: u32) -> u32 {
    (f64::from(straight) * std::f64::consts::SQRT_2).round() as u32
}

#[cfg(test)]
#[path = "cost_tests.rs"]
mod tests;
