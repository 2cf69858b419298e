//! Frontier exploration: drive to the border between known free space and unknown space
//! until none is left, then go home.
//!
//! - [`frontier`]: frontier cells and their grouping into frontiers.
//! - [`explorer`]: the state machine (INITIALIZING, EXPLORING_MAP, RETURNING_HOME,
//!   COMPLETED_EXPLORATION, FAILED_EXPLORATION) and the target choice, as a plain struct.
//! - the `explorer` actor: runs it at a low fixed rate on SLAM's map and pose, publishes the
//!   goal (the planner, on its own executor, plans to it) and its state on `exploration`.

mod actor;
#[cfg(test)]
mod actor_tests;
pub mod explorer;
pub mod frontier;

pub use actor::build_explorer;
pub use explorer::{Explorer, ExplorerConfig, FrontierCounts, Request};
pub use frontier::{is_frontier_cell, Frontiers};
