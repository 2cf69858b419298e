//! `mbot bench ...`: measurements, printed as text or one JSON object.

pub mod astar;
pub mod bare_timer;
#[cfg(feature = "zenoh")]
pub mod bridge;
pub mod deadlines;
mod ipc;
pub mod latency;
mod monitor_procs;
pub mod monitors;
mod peer;
pub mod pf;
mod pm_qos;
mod scheduler;
mod summary;
mod wire;
