//! The explorer's state machine, without any topic: given the latest map and pose, it picks
//! where to go next (see `choice.rs`) and says when it is done.
//!
//! A target is dropped when its frontier disappears from the map, and given up on (for
//! good: cells near it are never chosen again) when the robot does not get there in time
//! or gets there and it is still a frontier. With no frontier left, the robot drives home.

mod choice;
#[cfg(test)]
mod tests;

use super::frontier::Frontiers;
use crate::planning::{Planner, PlannerConfig};
use mbot_maps::Grid;
use mbot_runtime::config::check::{non_negative, positive};
use mbot_runtime::config::{Invalid, Validate};
use mbot_runtime::duration::saturating_ns_from_s;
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
    /// What a metre of frontier is worth in metres of path: a frontier is scored by its
    /// path cost less this times its length, the lowest chosen (explore_lite's
    /// `gain_scale` over its `potential_scale`, 1 over 3). Default 0.33; 0 takes the
    /// nearest frontier whatever its size.
    pub gain_m_per_m: f64,
    /// The cost model the target choice uses: the planner's, with the same robot radius.
    pub planner: PlannerConfig,
}

impl Validate for ExplorerConfig {
    fn validate(&self) -> Result<(), Invalid> {
        for (key, v) in [
            ("arrive_m", self.arrive_m),
            ("home_arrive_m", self.home_arrive_m),
            ("replan_period_s", self.replan_period_s),
        ] {
            positive(key, v)?;
        }
        for (key, v) in [
            ("timeout_s_per_m", self.timeout_s_per_m),
            ("timeout_base_s", self.timeout_base_s),
            ("give_up_radius_m", self.give_up_radius_m),
            ("gain_m_per_m", self.gain_m_per_m),
        ] {
            non_negative(key, v)?;
        }
        self.planner.validate().map_err(|e| e.within("planner"))
    }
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
            gain_m_per_m: 0.33,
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

/// Why a frontier was given up on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum GiveUp {
    /// Reached, and still a frontier: what lies beyond cannot be seen from there.
    SeenFromThere,
    /// Not reached in the time allowed, on this many tries: after the first it is tried
    /// again once nothing else is left, after the second never.
    TimedOut(u8),
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct GivenUp {
    at: [f64; 2],
    why: GiveUp,
}

/// The frontiers of the latest choice, each counted once under what the explorer makes of
/// it (borders shorter than the minimum are not frontiers, but counted too).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FrontierCounts {
    pub reachable: usize,
    pub too_small: usize,
    pub inside_clearance: usize,
    pub unreachable: usize,
    pub seen_from_there: usize,
    pub timed_out: usize,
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
    given_up: Vec<GivenUp>,
    counts: FrontierCounts,
    targets: usize,
    /// What SLAM said last about its map (trusted until it says otherwise).
    map_trusted: bool,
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
            counts: FrontierCounts::default(),
            targets: 0,
            map_trusted: true,
        })
    }

    /// SLAM's latest word on its map: a run that ends while it is not trusted ends
    /// `MapNotTrusted`, not complete.
    pub fn set_map_trusted(&mut self, trusted: bool) {
        self.map_trusted = trusted;
    }

    pub fn state(&self) -> ExplorationState {
        self.state
    }

    /// Frontiers in the latest map.
    pub fn frontier_count(&self) -> usize {
        self.frontiers.len()
    }

    /// What the latest target choice made of each frontier.
    pub fn frontier_counts(&self) -> FrontierCounts {
        self.counts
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
        if map_changed && self.frontiers.is_empty() {
            // No choice will be made to count them: nothing is left but borders too small.
            self.counts = FrontierCounts {
                too_small: self.frontiers.too_small(),
                ..FrontierCounts::default()
            };
        }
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
            ExplorationState::CompletedExploration
            | ExplorationState::FailedExploration
            | ExplorationState::MapNotTrusted => Request::Nothing,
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
                self.give_up(t.goal, GiveUp::SeenFromThere);
                self.target = None;
            } else if reached || gone || lost {
                self.target = None;
            } else if now_ns > t.deadline_ns {
                tracing::warn!(
                    x = t.goal[0],
                    y = t.goal[1],
                    "explorer: frontier not reached in time; giving up on it"
                );
                self.give_up(t.goal, GiveUp::TimedOut(1));
                self.target = None;
            } else {
                return self.replan_if_blocked(now_ns, at, path);
            }
        }
        let choice = self.choose(at);
        tracing::debug!(
            frontiers = self.frontiers.len(),
            counts = ?self.counts,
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
            self.state = if self.map_trusted {
                ExplorationState::CompletedExploration
            } else {
                tracing::warn!(
                    "explorer: home with no frontier left, but SLAM does not trust its map"
                );
                ExplorationState::MapNotTrusted
            };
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

    /// Records giving up on `goal`: a second timeout near a first one makes it final.
    fn give_up(&mut self, goal: [f64; 2], why: GiveUp) {
        let r = self.config.give_up_radius_m;
        if let Some(g) = self
            .given_up
            .iter_mut()
            .find(|g| distance(g.at, goal) <= r && matches!(g.why, GiveUp::TimedOut(_)))
        {
            g.why = match why {
                GiveUp::TimedOut(_) => GiveUp::TimedOut(2),
                seen => seen,
            };
            return;
        }
        self.given_up.push(GivenUp { at: goal, why });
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
            deadline_ns: now_ns.saturating_add(saturating_ns_from_s(allowed_s)),
            last_request_ns: now_ns,
        });
    }
}

fn distance(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}
