//! # mbot-runtime
//!
//! The runtime the MBot's stack runs in: actors that share nothing but typed zero-copy
//! topics, and executors that run them on a trigger.
//!
//! - [`msg`]: the wire types, fixed-size `#[repr(C)]` structs written in place into iceoryx2
//!   shared memory. [`topic::topics`] declares each topic's name, type and buffering once.
//! - [`bus`]: publishers, subscribers and event listeners over iceoryx2, the same API between
//!   processes ([`bus::Transport::Ipc`]) and inside one ([`bus::Transport::Local`]).
//! - [`actor`]: the lifecycle (built with its ports, `start`, `tick`, `stop`) and the registry
//!   of actor kinds a schedule may name.
//! - [`executor`]: fixed-rate, on-message and on-demand executors with telemetry and
//!   supervision; [`executor::threaded`] runs them on real-time threads,
//!   [`executor::lockstep`] in simulated time, deterministically.
//! - [`schedule`] and [`config`]: the TOML files that say what runs where and what the robot
//!   is; bad files are rejected with the file, line and key.
//! - [`geometry`]: the one angle wrap, shortest turn and change of frame every crate uses.
//! - [`clock`], [`rt`], [`safety`], [`shutdown`], [`discovery`], [`wakeup`]: time, real-time
//!   thread settings, the motor-safety hook, clean stops, finding running daemons, and
//!   sleeping until any of several topics receives.
//! - [`robot_lock`]: the kernel lock that lets only one daemon run per robot name.
//!
//! Nothing on an executor's periodic path allocates: ports are opened when an actor is built,
//! samples are loaned from shared memory, and the stats histograms are preallocated.

pub mod actor;
pub mod bus;
pub mod clock;
pub mod config;
pub mod discovery;
pub mod duration;
pub mod executor;
pub mod geometry;
pub mod msg;
pub mod robot_lock;
pub mod rt;
pub mod safety;
pub mod schedule;
pub mod shutdown;
pub mod stats;
pub mod topic;
pub mod wakeup;

pub use actor::{Actor, ActorError, ActorFactory, ActorRegistry, BuildContext, TickContext};
pub use bus::{Bus, BusError, Publisher, Subscriber, Transport};
pub use clock::Clock;
pub use config::RobotConfig;
pub use schedule::Schedule;
pub use topic::{topics, Topic};
