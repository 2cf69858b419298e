//! What both processes of the latency bench share: the impls and modes, the payloads and
//! their topics, the service settings (ours through `bus.rs`, raw mirroring it), and the
//! peer's report.

use anyhow::{anyhow, Context, Result};
use clap::ValueEnum;
use iceoryx2::prelude::*;
use mbot_runtime::bus;
use mbot_runtime::msg::{BenchLarge, BenchMedium, BenchPayload, BenchSmall};
use mbot_runtime::topic::{Qos, Topic};

/// Which implementation a segment measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Impl {
    /// `mbot_runtime::bus` Publisher / Subscriber / Listener.
    Ours,
    /// iceoryx2 ports used directly.
    Raw,
}

/// How the peer learns that a sample arrived.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Mode {
    /// Sleeps on the event listener; the publisher's notify wakes it.
    Event,
    /// Busy-polls `receive()`.
    Poll,
}

impl Impl {
    /// The clap value name (the derive lower-cases the variant).
    pub fn as_str(self) -> &'static str {
        match self {
            Impl::Ours => "ours",
            Impl::Raw => "raw",
        }
    }
}

impl Mode {
    pub fn as_str(self) -> &'static str {
        match self {
            Mode::Event => "event",
            Mode::Poll => "poll",
        }
    }
}

/// The sequence number of the sample that tells the peer to report and exit.
pub const END_SEQ: u64 = u64::MAX;

/// Buffering of the bench topics.
const BENCH_QOS: Qos = Qos {
    history: 0,
    // 12.8 ms of samples: a stall of the peer shorter than that loses nothing. Safe overflow
    // drops the oldest, i.e. the most delayed samples, so any loss flatters the tail.
    buffer: 64,
    max_publishers: 1,
    max_subscribers: 1,
};

/// Port limits that `bus.rs` sets but `Qos` does not carry. The raw ports use the same ones,
/// so ours and raw differ only in the layer, not in the service.
const MAX_NODES: usize = 32;
const MAX_BORROWED_SAMPLES: usize = 2;
pub const MAX_LOANED_SAMPLES: usize = 2;
const MAX_LISTENERS: usize = 8;

/// A bench payload with its topic on our bus.
pub trait BenchType: BenchPayload {
    const TOPIC: Topic<Self>;
}

impl BenchType for BenchSmall {
    const TOPIC: Topic<Self> = Topic::new("bench_64", BENCH_QOS);
}
impl BenchType for BenchMedium {
    const TOPIC: Topic<Self> = Topic::new("bench_16k", BENCH_QOS);
}
impl BenchType for BenchLarge {
    const TOPIC: Topic<Self> = Topic::new("bench_160k", BENCH_QOS);
}

/// Runs `$body` with the type alias `$t` set to the bench payload of `$bytes` bytes.
macro_rules! with_payload {
    ($bytes:expr, $t:ident => $body:expr) => {{
        use mbot_runtime::msg::{BenchLarge, BenchMedium, BenchPayload, BenchSmall};
        match $bytes {
            b if b == BenchSmall::SIZE => {
                type $t = BenchSmall;
                $body
            }
            b if b == BenchMedium::SIZE => {
                type $t = BenchMedium;
                $body
            }
            b if b == BenchLarge::SIZE => {
                type $t = BenchLarge;
                $body
            }
            other => anyhow::bail!("no bench payload of {other} bytes (use 64, 16384 or 163840)"),
        }
    }};
}
pub(crate) use with_payload;

/// The raw service sits beside ours under the same robot, so names cost the same.
pub fn raw_service_name<T: BenchType>(robot: &str) -> String {
    bus::service_name(robot, &format!("raw_{}", T::SIZE))
}

/// An iceoryx2 error (they are only `Debug`) naming what failed on which name.
pub fn iox_err(what: &str, name: &str, e: impl core::fmt::Debug) -> anyhow::Error {
    anyhow!("{what} '{name}': {e:?}")
}

/// An iceoryx2 node configured as `bus.rs` configures its nodes.
pub fn raw_node(name: &str) -> Result<Node<ipc::Service>> {
    let node_name = NodeName::new(name).map_err(|e| iox_err("node name", name, e))?;
    NodeBuilder::new()
        .name(&node_name)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| iox_err("cannot create node", name, e))
}

type PubSubFactory<T> =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>;
type EventFactory = iceoryx2::service::port_factory::event::PortFactory<ipc::Service>;

fn service_name(name: &str) -> Result<ServiceName> {
    ServiceName::new(name).map_err(|e| iox_err("service name", name, e))
}

/// The pub/sub service with exactly the settings `bus.rs` gives `BENCH_QOS`.
pub fn raw_pubsub<T: BenchType>(node: &Node<ipc::Service>, name: &str) -> Result<PubSubFactory<T>> {
    let qos = BENCH_QOS;
    node.service_builder(&service_name(name)?)
        .publish_subscribe::<T>()
        .history_size(qos.history)
        .subscriber_max_buffer_size(subscriber_buffer(qos))
        .subscriber_max_borrowed_samples(MAX_BORROWED_SAMPLES)
        .max_publishers(qos.max_publishers)
        .max_subscribers(qos.max_subscribers)
        .max_nodes(MAX_NODES)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| iox_err("cannot open pub/sub service", name, e))
}

/// The event service paired with the pub/sub one, as `bus.rs` makes it.
pub fn raw_event(node: &Node<ipc::Service>, name: &str) -> Result<EventFactory> {
    node.service_builder(&service_name(name)?)
        .event()
        .max_notifiers(BENCH_QOS.max_publishers + 2)
        .max_listeners(MAX_LISTENERS)
        .max_nodes(MAX_NODES)
        .open_or_create()
        .map_err(|e| iox_err("cannot open event service", name, e))
}

/// The subscriber buffer `bus.rs` asks for: never shorter than the history.
fn subscriber_buffer(qos: Qos) -> usize {
    qos.buffer.max(qos.history)
}

/// The subscriber buffer of the bench topics.
pub fn raw_buffer_size() -> usize {
    subscriber_buffer(BENCH_QOS)
}

/// What the peer reports for one segment.
#[derive(Debug, Default)]
pub struct PeerReport {
    pub latencies_ns: Vec<u64>,
    /// Measured samples that never arrived.
    pub lost: u64,
    /// The peer gave up waiting before the end marker came.
    pub timed_out: bool,
}

impl PeerReport {
    /// Parses the peer's one-line JSON report (written by `peer::serve`).
    pub fn parse(line: &str) -> Result<Self> {
        let v: serde_json::Value = serde_json::from_str(line.trim())
            .with_context(|| format!("peer report is not JSON: {:.80}", line.trim()))?;
        let latencies_ns = v["latencies_ns"]
            .as_array()
            .ok_or_else(|| anyhow!("peer report has no latencies_ns array"))?
            .iter()
            .map(|x| {
                x.as_u64()
                    .ok_or_else(|| anyhow!("peer latency is not an integer: {x}"))
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Self {
            latencies_ns,
            lost: v["lost"].as_u64().unwrap_or(0),
            timed_out: v["timed_out"].as_bool().unwrap_or(false),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn value_names_match_clap() {
        for imp in [Impl::Ours, Impl::Raw] {
            assert_eq!(Impl::from_str(imp.as_str(), false), Ok(imp));
        }
        for mode in [Mode::Event, Mode::Poll] {
            assert_eq!(Mode::from_str(mode.as_str(), false), Ok(mode));
        }
    }

    #[test]
    fn peer_report_round_trips() {
        let r = PeerReport::parse("{\"latencies_ns\":[3,1,2],\"lost\":4,\"timed_out\":true}\n")
            .unwrap();
        assert_eq!(
            (r.latencies_ns, r.lost, r.timed_out),
            (vec![3, 1, 2], 4, true)
        );
        assert!(PeerReport::parse("ready").is_err());
    }
}
