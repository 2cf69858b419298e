//! The planner: the public face of the cost grid ([`super::cost`]), the per-map
//! precomputation (`landmarks`), the search (`search`) and the path's
//! simplification ([`super::simplify`]).
//!
//! Built for many queries on one map: everything a query touches is sized in
//! [`Planner::set_map`] and reused, so a query allocates nothing and costs only what it
//! expands; a query between two components of the free space fails without searching.

use super::cost::{CostGrid, PlannerConfig};
use super::landmarks::Landmarks;
use super::search::Search;
use super::simplify::{cells_on_segment, Simplifier};
use mbot_maps::Grid;
use mbot_runtime::config::{Invalid, Validate};

/// Why there is no plan.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    #[error(transparent)]
    Config(#[from] Invalid),
    #[error("no map yet")]
    NoMap,
    #[error("the start ({x_m}, {y_m}) is off the map")]
    StartOffMap { x_m: f64, y_m: f64 },
    #[error("the goal ({x_m}, {y_m}) is off the map")]
    GoalOffMap { x_m: f64, y_m: f64 },
    #[error("the start ({x_m}, {y_m}) is within the robot radius of an obstacle")]
    StartBlocked { x_m: f64, y_m: f64 },
    #[error("the goal ({x_m}, {y_m}) is within the robot radius of an obstacle")]
    GoalBlocked { x_m: f64, y_m: f64 },
    #[error("no path from the start to the goal")]
    NoPath,
}

/// An A* planner with its buffers; see the module docs of [`super`].
#[derive(Debug, Clone)]
pub struct Planner {
    config: PlannerConfig,
    costs: CostGrid,
    has_map: bool,
    search: Search,
    landmarks: Landmarks,
    /// The searched path's nodes, start first.
    nodes: Vec<u32>,
    path: Vec<[f64; 2]>,
    /// Indices into `nodes` where the path turns.
    turns: Vec<u32>,
    simplifier: Simplifier,
    costs_out: Vec<f32>,
    last_cost_units: Option<u32>,
}

impl Planner {
    pub fn new(config: PlannerConfig) -> Result<Self, PlanError> {
        config.validate()?;
        Ok(Self {
            config,
            costs: CostGrid::empty(),
            has_map: false,
            search: Search::default(),
            landmarks: Landmarks::default(),
            nodes: Vec::new(),
            path: Vec::new(),
            turns: Vec::new(),
            simplifier: Simplifier::default(),
            costs_out: Vec::new(),
            last_cost_units: None,
        })
    }

    pub fn config(&self) -> &PlannerConfig {
        &self.config
    }

    /// Takes a (new) map: recomputes the obstacle distances, the costs, the components and
    /// the landmarks. Allocates only when the map's size changed.
    pub fn set_map(&mut self, grid: &Grid) {
        self.costs.set_map(grid, &self.config);
        let nodes = (grid.width() + 2) * (grid.height() + 2);
        if self.search.states.len() != nodes {
            self.search.resize(nodes);
            // A shortest path visits a cell at most once.
            self.nodes = Vec::with_capacity(nodes);
            self.path = Vec::with_capacity(nodes);
            self.turns = Vec::with_capacity(nodes);
            self.simplifier.reserve(nodes);
        }
        self.landmarks
            .compute(&self.costs, &mut self.search, self.config.landmarks);
        self.costs_out
            .resize(grid.width() * grid.height(), f32::INFINITY);
        self.has_map = true;
        self.last_cost_units = None;
    }

    /// The cost grid of the current map (for running other searches on the same costs).
    pub fn cost_grid(&self) -> &CostGrid {
        &self.costs
    }

    /// A path from `start` to `goal` (metres, map frame): the first point is `start`, the
    /// last is `goal`, and between them the corners of the cheapest route of cells plus any
    /// point needed to keep every segment clear of obstacles by the robot radius.
    pub fn plan(&mut self, start: [f64; 2], goal: [f64; 2]) -> Result<&[[f64; 2]], PlanError> {
        self.last_cost_units = None;
        let s = self.endpoint(start, true)?;
        let g = self.endpoint(goal, false)?;
        if !self.landmarks.connected(s, g) {
            return Err(PlanError::NoPath);
        }
        let table = (self.config.landmarks > 0).then_some(&self.landmarks.table[..]);
        let cost = self
            .search
            .run::<true>(&self.costs, s, g, table)
            .ok_or(PlanError::NoPath)?;
        self.last_cost_units = Some(cost);
        self.nodes.clear();
        let mut n = g;
        while n != s {
            self.nodes.push(n);
            n = self.search.states[n as usize].parent;
        }
        self.nodes.push(s);
        self.nodes.reverse();
        self.simplify(start, goal);
        Ok(&self.path)
    }

    /// Cost of the last successful plan's route of cells (metres of the cost model: path
    /// length plus penalties); None after a failed one.
    pub fn last_plan_cost(&self) -> Option<f64> {
        self.last_cost_units
            .map(|u| self.costs.units_to_m(u64::from(u)))
    }

    /// Path cost (the cost model of [`Self::plan`], metres) from `start` to every cell of the
    /// map, row-major as the grid; infinite where unreachable.
    pub fn costs_from(&mut self, start: [f64; 2]) -> Result<&[f32], PlanError> {
        let s = self.endpoint(start, true)?;
        self.search.run::<false>(&self.costs, s, s, None);
        let generation = self.search.generation();
        let (w, h) = (self.costs.width(), self.costs.height());
        let stride = self.costs.stride();
        let scale = self.costs.units_to_m(1);
        for y in 0..h {
            let states = &self.search.states[(y + 1) * stride + 1..][..w];
            for (out, st) in self.costs_out[y * w..][..w].iter_mut().zip(states) {
                *out = if st.generation == generation {
                    (f64::from(st.g) * scale) as f32
                } else {
                    f32::INFINITY
                };
            }
        }
        Ok(&self.costs_out)
    }

    /// Whether the point is on the map and the robot may stand there.
    pub fn is_traversable(&self, x_m: f64, y_m: f64) -> bool {
        self.has_map
            && self
                .costs
                .node_of(x_m, y_m)
                .is_some_and(|n| self.costs.node_is_free(n))
    }

    /// The centre of the traversable cell nearest to `p` within `max_m` (ties: the first in
    /// row order), or `p` itself when it is traversable. A robot the map has closed in on
    /// (its walls drawn a cell thicker, a bump) starts its plans from there.
    pub fn nearest_traversable(&self, p: [f64; 2], max_m: f64) -> Option<[f64; 2]> {
        if self.is_traversable(p[0], p[1]) {
            return Some(p);
        }
        let n = self.costs.node_of(p[0], p[1])?;
        let (cx, cy) = self.costs.cell_of_node(n);
        let r = (max_m / self.costs.resolution_m()).ceil() as isize;
        let mut best: Option<(isize, [f64; 2])> = None;
        for dy in -r..=r {
            for dx in -r..=r {
                let d2 = dx * dx + dy * dy;
                if d2 > r * r || best.is_some_and(|(b, _)| d2 >= b) {
                    continue;
                }
                let (x, y) = (cx + dx, cy + dy);
                if x < 0 || y < 0 || !self.costs.cell_is_free(x as i64, y as i64) {
                    continue;
                }
                best = Some((
                    d2,
                    self.costs.center_m(self.costs.node(x as usize, y as usize)),
                ));
            }
        }
        best.map(|(_, c)| c)
    }

    /// Distance (m) from the point's cell centre to the nearest obstacle's (infinite when
    /// the map has none); None off the map.
    pub fn obstacle_distance_m(&self, x_m: f64, y_m: f64) -> Option<f64> {
        let c = self.costs.cell_at(self.costs.to_cells(x_m, y_m))?;
        self.has_map
            .then(|| self.costs.obstacle_distance_m(c.0, c.1))
    }

    /// Whether the robot can drive the straight segment: every cell it passes through is on
    /// the map and clear of obstacles by the robot radius.
    pub fn segment_is_clear(&self, a: [f64; 2], b: [f64; 2]) -> bool {
        let (a, b) = (
            self.costs.to_cells(a[0], a[1]),
            self.costs.to_cells(b[0], b[1]),
        );
        self.has_map && self.clear_cells(a, b)
    }

    /// How close the straight segment comes to an obstacle: the least distance from the
    /// cells it passes through to the nearest obstacle (m; infinite with no obstacle or no
    /// map).
    pub fn segment_clearance_m(&self, a: [f64; 2], b: [f64; 2]) -> f64 {
        if !self.has_map {
            return f64::INFINITY;
        }
        let (a, b) = (
            self.costs.to_cells(a[0], a[1]),
            self.costs.to_cells(b[0], b[1]),
        );
        let (w, h) = (self.costs.width() as i64, self.costs.height() as i64);
        let mut least = f64::INFINITY;
        cells_on_segment(a, b, |x, y| {
            if (0..w).contains(&x) && (0..h).contains(&y) {
                least = least.min(self.costs.obstacle_distance_m(x as usize, y as usize));
            }
            true
        });
        least
    }

    fn clear_cells(&self, a: [f64; 2], b: [f64; 2]) -> bool {
        cells_on_segment(a, b, |x, y| self.costs.cell_is_free(x, y))
    }

    fn endpoint(&self, p: [f64; 2], is_start: bool) -> Result<u32, PlanError> {
        if !self.has_map {
            return Err(PlanError::NoMap);
        }
        let (x_m, y_m) = (p[0], p[1]);
        match (self.costs.node_of(x_m, y_m), is_start) {
            (None, true) => Err(PlanError::StartOffMap { x_m, y_m }),
            (None, false) => Err(PlanError::GoalOffMap { x_m, y_m }),
            (Some(n), _) if self.costs.node_is_free(n) => Ok(n),
            (Some(_), true) => Err(PlanError::StartBlocked { x_m, y_m }),
            (Some(_), false) => Err(PlanError::GoalBlocked { x_m, y_m }),
        }
    }

    /// The searched nodes as the returned path.
    fn simplify(&mut self, start: [f64; 2], goal: [f64; 2]) {
        let Self {
            costs,
            nodes,
            path,
            turns,
            simplifier,
            config,
            ..
        } = self;
        path.clear();
        let n = nodes.len();
        if n == 1 {
            // Start and goal share a cell: still a path, of one segment inside it.
            path.extend([start, goal]);
            return;
        }
        // Only turns can be kept: along a straight run the distance to any chord is convex,
        // so its largest is at a turn. The cells next to the ends count as turns, the exact
        // start and goal being off their cells' centres.
        turns.clear();
        turns.push(0);
        for i in 1..n - 1 {
            let before = nodes[i].wrapping_sub(nodes[i - 1]);
            let after = nodes[i + 1].wrapping_sub(nodes[i]);
            if before != after || i == 1 || i == n - 2 {
                turns.push(i as u32);
            }
        }
        turns.push((n - 1) as u32);
        let stride = costs.stride();
        let (start_c, goal_c) = (
            costs.to_cells(start[0], start[1]),
            costs.to_cells(goal[0], goal[1]),
        );
        let point = |k: usize| {
            let i = turns[k] as usize;
            if i == 0 {
                start_c
            } else if i + 1 == n {
                goal_c
            } else {
                let node = nodes[i] as usize;
                [(node % stride) as f64 - 0.5, (node / stride) as f64 - 0.5]
            }
        };
        let tolerance = config.simplify_tolerance_m / costs.resolution_m();
        let clear = |a, b| cells_on_segment(a, b, |x, y| costs.cell_is_free(x, y));
        simplifier.run(turns.len(), point, tolerance, clear, |k| {
            let i = turns[k] as usize;
            path.push(if i == 0 {
                start
            } else if i + 1 == n {
                goal
            } else {
                costs.center_m(nodes[i])
            });
        });
    }
}
