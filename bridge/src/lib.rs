//! # mbot-bridge
//!
//! iceoryx2 stops at the machine's edge; this crate takes the stack's topics beyond it with
//! Zenoh, for monitors on another machine and for fleets.
//!
//! - [`bridge::Bridge`] (`mbot bridge`) runs beside a robot's daemon: it attaches to the
//!   chosen topics (subscribers only) and publishes them on `mbot/<robot>/<topic>`
//!   ([`keys`]); a tap thread and a sender thread with a bounded queue between them
//!   ([`forward`]) mean a slow or lost link drops and counts samples, and never reaches the
//!   daemon. Commands come the other way only when the robot's operator lets each one in
//!   ([`commands`], [`inbound`]); everything else is refused with a reason.
//! - [`remote::Remote`] is a monitor's session; its [`remote::Mirror`] republishes one
//!   robot's samples on an in-process bus, so every local monitor runs on it unchanged.
//! - [`wire`] frames each sample with a wire version and its type's schema fingerprint: two
//!   builds that disagree on a type refuse each other's samples instead of misreading them.
//! - [`session`] turns the robot config's `[bridge]` section into Zenoh's config: explicit
//!   endpoints, no multicast scouting unless asked, Zenoh's TLS and user/password.

pub mod bridge;
pub mod commands;
pub mod config;
pub mod error;
pub mod forward;
pub mod inbound;
pub mod keys;
pub mod remote;
pub mod session;
pub mod wire;

pub use bridge::{Bridge, BridgeOptions, TopicCounts};
pub use commands::RemoteCommand;
pub use config::{check_endpoint, BridgeAuthConfig, BridgeConfig, BridgeTlsConfig};
pub use error::{BridgeError, FrameError};
pub use remote::{Mirror, Remote, RemoteRobot};
/// The Zenoh this crate is built on, for callers that use its sessions directly.
pub use zenoh;

#[cfg(target_endian = "big")]
compile_error!("the wire format sends samples in little-endian byte order");
