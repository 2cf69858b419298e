//! # mbot-actors
//!
//! The stack's algorithms as plain structs with unit tests, each with a thin actor wrapper
//! that reads topics, calls it and publishes. The algorithm never sees a topic or a file.
//!
//! - [`odometry`]: wheel odometry (the seed's eqs. 4-6, midpoint heading).
//! - [`control`]: the robot-frame velocity to wheel map (eq. 7) and the open-loop motor
//!   map (eq. 3).
//! - [`safety`]: a geofence that stops the motors when the robot leaves its area.
//! - [`planning`]: a straight-line planner, run on demand.
//! - [`demo`]: a velocity pattern that drives the demo schedule.

pub mod control;
pub mod demo;
pub mod odometry;
pub mod planning;
pub mod safety;

use mbot_runtime::ActorRegistry;

/// Registers every actor kind of this crate.
pub fn register(registry: &mut ActorRegistry) {
    registry.register("odometry", odometry::build);
    registry.register("diff_drive", control::build_diff_drive);
    registry.register("twist_pattern", demo::build);
    registry.register("geofence", safety::build);
    registry.register("line_planner", planning::build);
}
