//! The explorer's state machine, without any topic: given the latest map and pose, it picks
//! where to go next and says when it is done.
//!
//! Target choice: the frontier whose cheapest cell has the lowest path cost from the robot
//! (one Dijkstra pass of the planner's cost model over the map gives every cell's cost),
//! and the goal is that cell itself: a free cell the planner can reach, at the border of
//! what is known. A frontier none of whose cells can be reached counts as unreachable. A
//! target is dropped when its frontier disappears from the map, and given up on (for good:
//! cells near it are never chosen again) when the robot does not get there in time or gets
//! there and it is still a frontier. With no frontier left, the robot drives home.

use super::frontier::{is_frontier_cell, Frontiers};
use crate::planning::{Planner, PlannerConfig};
use mbot_maps::Grid;
use mbot_runtime::msg::ExplorationState;
use serde::Deserialize;

/// How far from the robot a plan may start when the map has closed in on the robot's own
/// cell (walls mapped a cell thicker than they are).
pub const START_SEARCH_M: f64 = 0.3;

/// `[params.explorer]`. Every field has a default.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ExplorerConfig {
    /// Frontiers of fewer cells are ignored. Default 4 (0.2 m at 0.05 m cells).
    pub min_frontier_cells: usize,
    /// A frontier target counts as reached this close. Default 0.15 m.
    pub arrive_m: f64,
    /// Home counts as reached this close. Default 0.05 m.
    pub home_arrive_m: f64,
    /// Time allowed to reach a target: this much per metre of straight-line distance...
    pub timeout_s_per_m: f64,
    /// ...plus this. Defaults 10 s/m and 20 s.
    pub timeout_base_s: f64,
    /// Targets within this of a target given up on are never chosen. Default 0.3 m.
    pub give_up_radius_m: f64,
    /// Shortest time between two replans of the same target. Default 1 s.
    pub replan_period_s: f64,
    /// The cost model the target choice uses: the planner's, with the same robot radius.
    pub planner: PlannerConfig,
}

impl Default for ExplorerConfig {
    fn default() -> Self {
        Self {
            min_frontier_cells: 4,
            arrive_m: 0.15,
            home_arrive_m: 0.05,
            timeout_s_per_m: 10.0,
            timeout_base_s: 20.0,
            give_up_radius_m: 0.3,
            replan_period_s: 1.0,
            planner: PlannerConfig::default(),
        }
    }
}

/// Where the robot is going.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Target {
    goal: [f64; 2],
    deadline_ns: u64,
    last_request_ns: u64,
}

/// What the explorer asks for after a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Request {
    /// Nothing new.
    Nothing,
    /// Plan to this goal (map frame, metres) and drive there.
    Goal([f64; 2]),
    /// Stop: the exploration ended.
    Stop,
}

/// The explorer.
pub struct Explorer {
    config: ExplorerConfig,
    planner: Planner,
    frontiers: Frontiers,
    grid: Option<Grid>,
    /// A map arrived since the last step.
    map_changed: bool,
    state: ExplorationState,
    home: [f64; 2],
    target: Option<Target>,
    given_up: Vec<[f64; 2]>,
    unreachable: usize,
    targets: usize,
}

impl Explorer {
    pub fn new(config: ExplorerConfig) -> Result<Self, crate::planning::PlanError> {
        let planner = Planner::new(config.planner.clone())?;
        Ok(Self {
            config,
            planner,
            frontiers: Frontiers::new(),
            grid: None,
            map_changed: false,
            state: ExplorationState::Initializing,
            home: [0.0; 2],
            target: None,
            given_up: Vec::new(),
            unreachable: 0,
            targets: 0,
        })
    }

    pub fn state(&self) -> ExplorationState {
        self.state
    }

    /// Frontiers in the latest map.
    pub fn frontier_count(&self) -> usize {
        self.frontiers.len()
    }

    /// Frontiers the latest target choice could not reach (or had given up on).
    pub fn unreachable_count(&self) -> usize {
        self.unreachable
    }

    /// Targets given up on so far.
    pub fn given_up_count(&self) -> usize {
        self.given_up.len()
    }

    pub fn targets_chosen(&self) -> usize {
        self.targets
    }

    /// The current goal, if any.
    pub fn goal(&self) -> Option<[f64; 2]> {
        self.target.map(|t| t.goal)
    }

    pub fn home(&self) -> [f64; 2] {
        self.home
    }

    /// Takes a new map.
    pub fn set_map(&mut self, grid: Grid) {
        self.planner.set_map(&grid);
        self.frontiers.find(&grid, self.config.min_frontier_cells);
        self.grid = Some(grid);
        self.map_changed = true;
    }

    /// One step at `now_ns` with the robot at `pose` (x, y, theta; None until known) and the
    /// path the robot follows (for the blocked-path check).
    pub fn step(&mut self, now_ns: u64, pose: Option<[f64; 3]>, path: &[[f64; 2]]) -> Request {
        let Some(pose) = pose else {
            return Request::Nothing;
        };
        let at = [pose[0], pose[1]];
        if self.grid.is_none() {
            return Request::Nothing;
        }
        let map_changed = std::mem::take(&mut self.map_changed);
        match self.state {
            ExplorationState::Initializing => {
                self.home = at;
                self.state = ExplorationState::ExploringMap;
                self.explore(now_ns, at, path, true)
            }
            ExplorationState::ExploringMap => self.explore(now_ns, at, path, map_changed),
            ExplorationState::ReturningHome => {
                // The map kept growing on the way: a new frontier means more to explore.
                if map_changed && !self.frontiers.is_empty() {
                    if let Some(goal) = self.choose(at) {
                        self.state = ExplorationState::ExploringMap;
                        self.targets += 1;
                        self.set_target(now_ns, at, goal);
                        return Request::Goal(goal);
                    }
                }
                self.return_home(now_ns, at, path)
            }
            ExplorationState::CompletedExploration | ExplorationState::FailedExploration => {
                Request::Nothing
            }
        }
    }

    /// Takes up exploring after a pause of `paused_ns`: the time allowed to reach the
    /// target is extended by the pause, and the target is planned again from where the
    /// robot is now.
    pub fn resume(&mut self, paused_ns: u64) -> Request {
        let Some(t) = self.target.as_mut() else {
            return Request::Nothing;
        };
        t.deadline_ns = t.deadline_ns.saturating_add(paused_ns);
        t.last_request_ns = t.last_request_ns.saturating_add(paused_ns);
        Request::Goal(t.goal)
    }

    fn explore(
        &mut self,
        now_ns: u64,
        at: [f64; 2],
        path: &[[f64; 2]],
        map_changed: bool,
    ) -> Request {
        if let Some(t) = self.target {
            let reached = distance(at, t.goal) <= self.config.arrive_m;
            let gone = !self.near_frontier(t.goal);
            // The map can close the way to a target (a wall seen where unknown was).
            let lost = map_changed && !gone && !self.reachable(at, t.goal);
            if reached && !gone {
                // There and still a frontier: what lies beyond cannot be seen from here.
                self.given_up.push(t.goal);
                self.target = None;
            } else if reached || gone || lost {
                self.target = None;
            } else if now_ns > t.deadline_ns {
                tracing::warn!(
                    x = t.goal[0],
                    y = t.goal[1],
                    "explorer: frontier not reached in time; giving up on it"
                );
                self.given_up.push(t.goal);
                self.target = None;
            } else {
                return self.replan_if_blocked(now_ns, at, path);
            }
        }
        let choice = self.choose(at);
        tracing::debug!(
            frontiers = self.frontiers.len(),
            unreachable = self.unreachable,
            given_up = self.given_up.len(),
            goal = ?choice,
            "explorer: target choice"
        );
        match choice {
            Some(goal) => {
                self.targets += 1;
                self.set_target(now_ns, at, goal);
                Request::Goal(goal)
            }
            None => {
                self.state = ExplorationState::ReturningHome;
                let home = self.home;
                self.set_target(now_ns, at, home);
                match self.reachable(at, home) {
                    true => Request::Goal(home),
                    false => self.fail("home cannot be reached"),
                }
            }
        }
    }

    fn return_home(&mut self, now_ns: u64, at: [f64; 2], path: &[[f64; 2]]) -> Request {
        let Some(t) = self.target else {
            return self.fail("no home target");
        };
        if distance(at, self.home) <= self.config.home_arrive_m {
            self.state = ExplorationState::CompletedExploration;
            self.target = None;
            return Request::Stop;
        }
        if now_ns > t.deadline_ns {
            return self.fail("home not reached in time");
        }
        match self.replan_if_blocked(now_ns, at, path) {
            Request::Goal(_) if !self.reachable(at, self.home) => {
                self.fail("home cannot be reached")
            }
            r => r,
        }
    }

    /// The target again, when the path to it crosses an obstacle now (at most once a
    /// `replan_period_s`).
    fn replan_if_blocked(&mut self, now_ns: u64, at: [f64; 2], path: &[[f64; 2]]) -> Request {
        let Some(t) = self.target else {
            return Request::Nothing;
        };
        let since_s = now_ns.saturating_sub(t.last_request_ns) as f64 * 1e-9;
        if since_s < self.config.replan_period_s || !self.blocked(at, path) {
            return Request::Nothing;
        }
        if let Some(t) = self.target.as_mut() {
            t.last_request_ns = now_ns;
        }
        Request::Goal(t.goal)
    }

    fn fail(&mut self, why: &str) -> Request {
        tracing::warn!(reason = why, "explorer: exploration failed");
        self.state = ExplorationState::FailedExploration;
        self.target = None;
        Request::Stop
    }

    fn set_target(&mut self, now_ns: u64, at: [f64; 2], goal: [f64; 2]) {
        // By the cost model's metres along the way where known: a maze's way home is many
        // times the straight line.
        let way_m = self
            .path_cost(at, goal)
            .unwrap_or_else(|| distance(at, goal));
        let allowed_s = self.config.timeout_base_s + self.config.timeout_s_per_m * way_m;
        self.target = Some(Target {
            goal,
            deadline_ns: now_ns.saturating_add((allowed_s * 1e9) as u64),
            last_request_ns: now_ns,
        });
    }

    /// Whether a frontier cell lies within the arrival distance of `p`.
    fn near_frontier(&self, p: [f64; 2]) -> bool {
        let Some(grid) = &self.grid else { return false };
        let r = (self.config.arrive_m / grid.resolution_m()).ceil() as i64;
        let (cx, cy) = grid.cell_of(p[0], p[1]);
        (-r..=r).any(|dy| (-r..=r).any(|dx| is_frontier_cell(grid, cx + dx, cy + dy)))
    }

    fn given_up_near(&self, p: [f64; 2]) -> bool {
        self.given_up
            .iter()
            .any(|&g| distance(g, p) <= self.config.give_up_radius_m)
    }

    fn reachable(&mut self, from: [f64; 2], to: [f64; 2]) -> bool {
        self.path_cost(from, to).is_some()
    }

    /// The cost model's metres from `from` to `to`; None when no path joins them.
    fn path_cost(&mut self, from: [f64; 2], to: [f64; 2]) -> Option<f64> {
        let grid = self.grid.as_ref()?;
        let (cx, cy) = grid.cell_of(to[0], to[1]);
        let i = grid.index(cx, cy)?;
        let from = self.planner.nearest_traversable(from, START_SEARCH_M)?;
        let cost = *self.planner.costs_from(from).ok()?.get(i)?;
        cost.is_finite().then_some(f64::from(cost))
    }

    /// Whether any segment of `path` (from the robot on) crosses an obstacle now.
    fn blocked(&self, at: [f64; 2], path: &[[f64; 2]]) -> bool {
        let mut from = at;
        path.iter().any(|&p| {
            let clear = self.planner.segment_is_clear(from, p);
            from = p;
            !clear
        })
    }

    /// The cheapest frontier cell to drive to, if any can be reached.
    fn choose(&mut self, at: [f64; 2]) -> Option<[f64; 2]> {
        let grid = self.grid.as_ref()?;
        let width = grid.width();
        let centers: Vec<Vec<(u32, [f64; 2])>> = (0..self.frontiers.len())
            .map(|f| {
                self.frontiers
                    .cells(f)
                    .iter()
                    .map(|&i| {
                        let (x, y) = (i as usize % width, i as usize / width);
                        (i, grid.center_of(x as i64, y as i64))
                    })
                    .filter(|(_, c)| !self.given_up_near(*c))
                    .collect()
            })
            .collect();
        let from = self.planner.nearest_traversable(at, START_SEARCH_M)?;
        let costs = self.planner.costs_from(from).ok()?;
        let mut best: Option<(f32, [f64; 2])> = None;
        self.unreachable = 0;
        for cells in &centers {
            let cheapest = cells
                .iter()
                .map(|&(i, c)| (costs[i as usize], c))
                .filter(|(cost, _)| cost.is_finite())
                .min_by(|a, b| a.0.total_cmp(&b.0));
            match cheapest {
                Some((cost, c)) if best.is_none_or(|(b, _)| cost < b) => best = Some((cost, c)),
                Some(_) => {}
                None => self.unreachable += 1,
            }
        }
        best.map(|(_, c)| c)
    }
}

fn distance(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 4 m x 2 m room of 0.05 m cells (80 x 40), walls all round, the left `known_x`
    /// cells known (free), the rest unknown.
    fn room(known_x: i64) -> Grid {
        let mut g = Grid::new(80, 40, 0.05, [0.0, 0.0]);
        for y in 0..40 {
            for x in 0..80 {
                let wall = x == 0 || y == 0 || x == 79 || y == 39;
                let v = if x >= known_x {
                    0
                } else if wall {
                    100
                } else {
                    -50
                };
                g.set(x, y, v);
            }
        }
        g
    }

    fn explorer() -> Explorer {
        Explorer::new(ExplorerConfig {
            planner: PlannerConfig {
                unknown_is_traversable: false,
                landmarks: 0,
                ..PlannerConfig::default()
            },
            ..ExplorerConfig::default()
        })
        .unwrap()
    }

    const S: u64 = 1_000_000_000;

    #[test]
    fn it_drives_to_the_frontier_then_home_and_completes() {
        let mut e = explorer();
        assert_eq!(e.step(0, Some([0.5, 1.0, 0.0]), &[]), Request::Nothing);
        e.set_map(room(30));
        assert_eq!(e.state(), ExplorationState::Initializing);
        let Request::Goal(goal) = e.step(S, Some([0.5, 1.0, 0.0]), &[]) else {
            panic!("no goal")
        };
        assert_eq!(e.state(), ExplorationState::ExploringMap);
        // The frontier is the known region's last column, x in [1.45, 1.5).
        assert!((goal[0] - 1.475).abs() < 1e-9, "{goal:?}");
        assert_eq!(e.frontier_count(), 1);
        // On the way there: nothing new.
        assert_eq!(
            e.step(2 * S, Some([1.0, 1.0, 0.0]), &[goal]),
            Request::Nothing
        );
        // The whole room is known now: no frontier is left, so home.
        e.set_map(room(80));
        assert_eq!(
            e.step(3 * S, Some([1.4, 1.0, 0.0]), &[]),
            Request::Goal([0.5, 1.0])
        );
        assert_eq!(e.state(), ExplorationState::ReturningHome);
        assert_eq!(
            e.step(4 * S, Some([0.9, 1.0, 0.0]), &[[0.5, 1.0]]),
            Request::Nothing
        );
        assert_eq!(e.step(5 * S, Some([0.52, 1.0, 0.0]), &[]), Request::Stop);
        assert_eq!(e.state(), ExplorationState::CompletedExploration);
        assert_eq!(e.targets_chosen(), 1);
    }

    #[test]
    fn a_frontier_behind_a_wall_is_unreachable_and_a_slow_target_is_given_up() {
        let mut e = explorer();
        let mut g = room(80);
        // A strip of unknown cells behind a wall at x = 2 m: the free cells round it are a
        // frontier that no path reaches.
        for y in 1..39 {
            g.set(40, y, 100);
        }
        for y in 10..20 {
            g.set(50, y, 0);
        }
        e.set_map(g.clone());
        assert_eq!(
            e.step(0, Some([0.5, 1.0, 0.0]), &[]),
            Request::Goal([0.5, 1.0])
        );
        assert_eq!(e.state(), ExplorationState::ReturningHome);
        assert_eq!((e.frontier_count(), e.unreachable_count()), (1, 1));

        // A reachable frontier the robot never gets to is given up after its deadline.
        let mut e = explorer();
        e.set_map(room(30));
        let Request::Goal(goal) = e.step(0, Some([0.5, 1.0, 0.0]), &[]) else {
            panic!("no goal")
        };
        // Allowed: 20 s plus 10 s per metre of the cost model's way there (under 100 m).
        assert_eq!(
            e.step(20 * S, Some([0.5, 1.0, 0.0]), &[goal]),
            Request::Nothing
        );
        assert_eq!(e.given_up_count(), 0);
        let next = e.step(1100 * S, Some([0.5, 1.0, 0.0]), &[goal]);
        assert_eq!(e.given_up_count(), 1);
        // The next target is another part of the same frontier, away from the one given up.
        match next {
            Request::Goal(g2) => assert!((g2[0] - goal[0]).hypot(g2[1] - goal[1]) > 0.3),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn a_resume_replans_the_target_and_the_pause_does_not_count_against_it() {
        let mut e = explorer();
        assert_eq!(e.resume(S), Request::Nothing, "no target yet");
        e.set_map(room(30));
        let Request::Goal(goal) = e.step(0, Some([0.5, 1.0, 0.0]), &[]) else {
            panic!("no goal")
        };
        // Paused for 2000 s, far beyond the target's time: resuming asks for it again...
        assert_eq!(e.resume(2000 * S), Request::Goal(goal));
        // ...and it is not given up on at once.
        assert_eq!(
            e.step(2001 * S, Some([0.5, 1.0, 0.0]), &[goal]),
            Request::Nothing
        );
        assert_eq!(e.given_up_count(), 0);
        assert_eq!(e.state(), ExplorationState::ExploringMap);
    }

    #[test]
    fn a_blocked_path_is_replanned_at_most_once_a_period() {
        let mut e = explorer();
        e.set_map(room(30));
        let Request::Goal(goal) = e.step(0, Some([0.5, 1.0, 0.0]), &[]) else {
            panic!("no goal")
        };
        // A path through the wall at y = 0 is blocked.
        let bad = [[1.0, 0.0], goal];
        assert_eq!(e.step(S / 2, Some([0.5, 1.0, 0.0]), &bad), Request::Nothing);
        assert_eq!(e.step(S, Some([0.5, 1.0, 0.0]), &bad), Request::Goal(goal));
        assert_eq!(
            e.step(S + S / 2, Some([0.5, 1.0, 0.0]), &bad),
            Request::Nothing
        );
        assert_eq!(
            e.step(3 * S, Some([0.5, 1.0, 0.0]), &[goal]),
            Request::Nothing
        );
    }
}
