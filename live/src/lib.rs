//! # mbot-live
//!
//! The Foxglove live view: a running daemon's topics served over the Foxglove WebSocket
//! protocol (subprotocol `foxglove.websocket.v1`, also accepted under its newer name
//! `foxglove.sdk.v1`), so the Foxglove app shows the map, the scan, the poses, the path and
//! the particles as they happen.
//!
//! ## What a viewer gets
//!
//! One channel per topic, `/<topic>`, JSON in the schemas the MCAP recorder writes (the
//! encoders of [`mbot_record::json`], the same bytes): `foxglove.LaserScan`,
//! `foxglove.PoseInFrame`, `foxglove.Grid`, `mbot.<Type>` for the rest, and
//! `foxglove.FrameTransform` map -> base_link on `/tf` from the pose. A live view and a
//! recording of the same run look the same in Foxglove. Log times are CLOCK_MONOTONIC, the
//! clock of the stamps, as in `mbot record`'s files.
//!
//! ## Out of the real-time path
//!
//! It is one plain thread of the daemon's process (normal priority, any core, never an
//! executor's), attached to the topics through its own node exactly like a monitor: it only
//! opens subscribers, so an executor never waits for it. A topic that no viewer subscribed
//! to is not even read (the bus overwrites its queued samples); a watched one is read at
//! most at its send rate (the map and the particles at 2 Hz, everything else at 20 Hz by
//! default), newest sample only, encoded once for every viewer; the executors' reports and
//! the supervision events, rare and each saying something of its own, go sample by sample. With no viewer connected
//! the thread wakes ten times a second to find nobody at its socket. Sockets are
//! non-blocking and each viewer has a bounded send buffer: a slow viewer misses messages, a
//! vanished one is dropped, neither delays anything else.
//!
//! ## Why not the Foxglove SDK
//!
//! The `foxglove` crate runs its own server, but it speaks the protocol only as
//! `foxglove.sdk.v1` and refuses a client that offers `foxglove.websocket.v1` alone (as
//! older Foxglove apps and its open forks do); it also brings a tokio runtime with a thread
//! per core. The protocol's server side is small: a handshake, `serverInfo`, `advertise`,
//! `subscribe` / `unsubscribe`, and one binary frame per message ([`protocol`]), done here
//! on tungstenite.

mod client;
pub mod error;
mod map;
pub mod protocol;
mod view;

pub use error::LiveError;
pub use view::{LiveStats, LiveView};

use mbot_runtime::bus::Transport;
use std::net::{Ipv4Addr, SocketAddr, SocketAddrV4};

/// Where the live view listens unless told otherwise: the loopback, Foxglove's usual port.
pub const DEFAULT_ADDR: SocketAddr = SocketAddr::V4(SocketAddrV4::new(Ipv4Addr::LOCALHOST, 8765));

/// The largest message a viewer can be sent: a full map (400x400 cells, base64) or 10000
/// particles, as JSON, with room to spare. A viewer's buffer must hold at least one.
const LARGEST_MESSAGE_BYTES: usize = 2 << 20;

/// How the live view serves.
#[derive(Debug, Clone)]
pub struct LiveConfig {
    /// Address and port to listen on (port 0: any free port, see [`LiveView::local_addr`]).
    pub addr: SocketAddr,
    /// Shared memory between processes (the daemon), or inside this process.
    pub transport: Transport,
    /// Most messages per second sent on a topic's channel.
    pub max_rate_hz: f64,
    /// Lower rates for topics that are large to encode and send.
    pub topic_max_rate_hz: Vec<(String, f64)>,
    /// Topics sent sample by sample instead of newest at a rate: each sample says something
    /// the next does not (each executor's report, each supervision event), and they are
    /// rare by nature.
    pub every_sample: Vec<String>,
    /// Viewers connected at once; more are turned away.
    pub max_clients: usize,
    /// Bytes that may wait to be sent to one viewer; beyond, its messages are dropped.
    pub client_buffer_bytes: usize,
}

impl LiveConfig {
    /// The defaults, listening on `addr`.
    pub fn new(addr: SocketAddr) -> Self {
        Self {
            addr,
            transport: Transport::Ipc,
            max_rate_hz: 20.0,
            // The map: the whole map, put together from its tiles, when it changed.
            topic_max_rate_hz: vec![("map".into(), 2.0), ("particles".into(), 2.0)],
            every_sample: vec!["executor_stats".into(), "events".into()],
            max_clients: 4,
            client_buffer_bytes: 4 << 20,
        }
    }

    /// Checks the settings; how each topic is sent, in the order of
    /// [`mbot_record::codec::ALL`].
    fn paces(&self) -> Result<Vec<Pace>, LiveError> {
        let setting = |setting: &str, reason: String| LiveError::Setting {
            setting: setting.to_string(),
            reason,
        };
        let interval = |setting_name: &str, hz: f64| {
            mbot_runtime::duration::period_ns_from_hz(setting_name, hz)
                .map_err(|e| setting(setting_name, e.message))
        };
        let index = |setting_name: &str, topic: &str| {
            let codec = mbot_record::codec::find(topic)
                .map_err(|e| setting(setting_name, e.to_string()))?;
            Ok::<_, LiveError>(
                mbot_record::codec::ALL
                    .iter()
                    .position(|c| c.name == codec.name)
                    .expect("found in the table"),
            )
        };
        let default = Pace::Newest {
            interval_ns: interval("max_rate_hz", self.max_rate_hz)?,
        };
        let mut paces = vec![default; mbot_record::codec::ALL.len()];
        for (topic, hz) in &self.topic_max_rate_hz {
            paces[index("topic_max_rate_hz", topic)?] = Pace::Newest {
                interval_ns: interval(&format!("topic_max_rate_hz.{topic}"), *hz)?,
            };
        }
        for topic in &self.every_sample {
            paces[index("every_sample", topic)?] = Pace::Every;
        }
        if self.max_clients == 0 {
            return Err(setting(
                "max_clients",
                "at least one viewer must be allowed".into(),
            ));
        }
        if self.client_buffer_bytes < LARGEST_MESSAGE_BYTES {
            return Err(setting(
                "client_buffer_bytes",
                format!(
                    "{} bytes cannot hold the largest message; give at least {LARGEST_MESSAGE_BYTES}",
                    self.client_buffer_bytes
                ),
            ));
        }
        Ok(paces)
    }
}

/// How a watched topic is sent.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Pace {
    /// The newest sample, at most once per interval; the ones between are skipped unread.
    Newest { interval_ns: u64 },
    /// Every sample.
    Every,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_rates_slow_the_map_and_particles_and_bad_settings_are_named() {
        let config = LiveConfig::new(DEFAULT_ADDR);
        let paces = config.paces().unwrap();
        let of = |name: &str| {
            let i = mbot_record::codec::ALL
                .iter()
                .position(|c| c.name == name)
                .unwrap();
            paces[i]
        };
        let newest = |interval_ns| Pace::Newest { interval_ns };
        assert_eq!(of("map"), newest(500_000_000));
        assert_eq!(of("particles"), newest(500_000_000));
        assert_eq!(of("scan"), newest(50_000_000));
        assert_eq!(of("executor_stats"), Pace::Every);
        assert_eq!(of("events"), Pace::Every);
        assert_eq!(DEFAULT_ADDR.to_string(), "127.0.0.1:8765");

        let mut bad = config.clone();
        bad.topic_max_rate_hz.push(("mpa".into(), 1.0));
        let err = bad.paces().unwrap_err().to_string();
        assert!(
            err.contains("topic_max_rate_hz") && err.contains("unknown topic 'mpa'"),
            "{err}"
        );
        let mut bad = config.clone();
        bad.max_rate_hz = 0.0;
        let err = bad.paces().unwrap_err().to_string();
        assert!(
            err.contains("'max_rate_hz'") && err.contains("got 0"),
            "{err}"
        );
        let mut bad = config.clone();
        bad.every_sample.push("evnets".into());
        let err = bad.paces().unwrap_err().to_string();
        assert!(
            err.contains("'every_sample'") && err.contains("evnets"),
            "{err}"
        );
        let mut bad = config;
        bad.client_buffer_bytes = 1000;
        let err = bad.paces().unwrap_err().to_string();
        assert!(err.contains("client_buffer_bytes"), "{err}");
    }
}
