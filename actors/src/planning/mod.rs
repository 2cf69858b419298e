//! Path planning: an A* planner over the occupancy grid, and the straight-line planner actor.
//!
//! - [`Planner`] ([`astar`]): a plain struct, no topics. [`Planner::set_map`] computes, once
//!   per map, the obstacle distances (the exact transform of [`mbot_maps::distance`]) and the
//!   per-cell costs ([`cost`]), the connected components and landmarks for the heuristic;
//!   [`Planner::plan`] searches A* over 8-connected integer cells and returns the route's
//!   corners ([`simplify`]);
//!   [`Planner::costs_from`] is Dijkstra over the same costs, for an explorer choosing the
//!   cheapest frontier. Queries allocate nothing: every buffer is sized with the map
//!   (`tests/planning_alloc.rs` counts).
//! - [`queries`]: the course's test queries and its rule for passing one.
//! - the `astar_planner` actor: plans from the latest pose to each goal on the latest map,
//!   on an executor of its own that a goal wakes.
//! - [`line`](mod@line): the `line_planner` actor, waypoints on the straight line to the goal.

mod actor;
pub mod astar;
#[cfg(test)]
mod astar_actor_tests;
pub mod cost;
mod landmarks;
pub mod line;
#[cfg(test)]
mod line_actor_tests;
mod open;
pub mod queries;
mod search;
pub mod simplify;

pub use actor::build_astar_planner;
pub use astar::{PlanError, Planner};
pub use cost::{CostGrid, PlannerConfig};
pub use line::{build_line_planner, straight_line};
