//! `mbot bench ...`: measurements, printed as text or one JSON object.

pub mod astar;
pub mod bare_timer;
#[cfg(feature = "zenoh")]
pub mod bridge;
pub mod deadlines;
mod ipc;
pub mod latency;
pub mod localize;
pub mod map_memory;
mod monitor_procs;
pub mod monitors;
mod peer;
pub mod pf;
mod pm_qos;
mod scheduler;
pub mod slam;
mod summary;
mod wire;

/// The longest a benchmark runs: one hour (a benchmark keeps every sample in memory).
pub const MAX_BENCH_S: f64 = 3600.0;

/// A benchmark's `flag` of seconds: above zero, at most [`MAX_BENCH_S`].
pub fn bench_seconds(flag: &str, seconds: f64) -> anyhow::Result<f64> {
    if seconds.is_finite() && seconds > 0.0 && seconds <= MAX_BENCH_S {
        Ok(seconds)
    } else {
        anyhow::bail!("{flag} must be in (0, {MAX_BENCH_S}] seconds, got {seconds}")
    }
}
