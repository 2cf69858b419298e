//! The control chain's controllers and their actors.
//!
//! - [`follower::PathFollower`]: a path to (v, w) by regulated pure pursuit, carrying speed
//!   through corners (`motion_control`, by default).
//! - [`motion::MotionController`]: waypoints to (v, w), section II-F (`motion_control` with
//!   `[motion] controller = "waypoints"`).
//! - [`teleop::Teleop`]: an operator's (v, w) over path following while fresh, with a
//!   deadman (in `motion_control`).
//! - [`velocity::VelocityController`]: (v, w) to wheel set points, eq. 7 (`velocity_control`).
//! - [`wheel::WheelController`]: set points to duty, open loop (eq. 3) or with the wheel PID
//!   of Table II on top (`wheel_control`).

pub mod calibration;
mod config;
pub mod filter;
pub mod follower;
pub mod motion;
pub mod pid;
pub mod sweep;
pub mod teleop;
pub mod velocity;
pub mod wheel;

mod actors;
#[cfg(test)]
mod follower_tests;
#[cfg(test)]
mod motion_control_tests;
#[cfg(test)]
mod sweep_tests;
#[cfg(test)]
mod velocity_control_tests;
#[cfg(test)]
mod wheel_control_tests;

pub use actors::{build_motion_control, build_velocity_control, build_wheel_control};
pub use config::{FollowerConfig, MotionConfig, PathController, VelocityConfig, WheelPidConfig};
