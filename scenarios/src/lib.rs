//! # mbot-scenarios
//!
//! The scenarios the `mbot` command runs and scores, as a library: the binary parses the
//! arguments into a scenario's `Params`, calls its `run`, and prints the `Report` (as text,
//! or as JSON: the report's `serde` form is exactly what `--json` prints). Tests, benchmarks
//! and other tools call the same `run` and read the same figures, and the scoring behind
//! every published figure is tested here on small hand-built worlds.
//!
//! Like ripgrep's thin binary over its `grep-*` crates, nothing here parses a command line
//! or prints; and like copper-rs's simulations, every scenario runs the robot's real
//! schedules in lockstep on the simulator, so a run is repeatable from its seed.
//!
//! - [`harness`]: one lockstep run: a schedule with settings laid over its parameters,
//!   started on a process-local bus; settling, sending a path, watching for collisions and
//!   for the robot coming to rest, gathering the poses.
//! - [`evaluation`]: estimated trajectories against ground truth, clocks and frames aligned.
//! - [`scoring`]: maps against worlds, free start poses, pose errors.
//! - [`pictures`]: maps with paths on them, errors over time, and their colours;
//!   [`localization_track`] the pictures of a localization run.
//! - The scenarios: [`drive_square`], [`sim_slam`], [`sim_explore`], [`sim_localize`] on
//!   the simulator; [`slam_log`], [`localize_log`], [`odometry_log`] on recorded logs.
//! - [`registry`]: every actor kind a schedule may name; [`progress`]: progress bars.

pub mod clock_fit;
pub mod drive_square;
pub mod error;
pub mod evaluation;
pub mod harness;
pub mod localization_track;
pub mod localize_log;
pub mod odometry_log;
pub mod pictures;
pub mod progress;
mod registry;
pub mod relations;
pub mod scoring;
pub mod sim_explore;
pub mod sim_localize;
pub mod sim_slam;
pub mod slam_carmen;
pub mod slam_graph;
pub mod slam_log;
pub mod tour;

pub use error::{Result, ScenarioError};
pub use registry::{check_robot, registry};
