//! The live view's thread: it accepts viewers, reads their requests, takes the newest sample
//! of each topic a viewer subscribed to (at most at the topic's rate), encodes it once and
//! sends it to every viewer that wants it.

use crate::client::Client;
use crate::error::LiveError;
use crate::map::MapChannel;
use crate::protocol::{self, Channel};
use crate::{LiveConfig, Pace};
use mbot_record::codec::{self, Tap, TopicCodec, TF_TOPIC};
use mbot_record::json::foxglove;
use mbot_runtime::bus::Bus;
use mbot_runtime::clock::monotonic_ns;
use std::collections::BTreeMap;
use std::io::ErrorKind;
use std::net::{SocketAddr, TcpListener};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::thread::JoinHandle;
use std::time::Duration;

/// A round's pause while viewers are connected: well inside the shortest send interval
/// (50 ms at the default 20 Hz), so the rates hold.
const ACTIVE_ROUND: Duration = Duration::from_millis(10);
/// A round's pause with no viewer: one `accept` that finds nobody, ten times a second.
const IDLE_ROUND: Duration = Duration::from_millis(100);
/// Samples of an every-sample topic sent per round: more than its queue holds.
const MAX_SAMPLES_PER_ROUND: usize = 32;

/// What the live view did, for the daemon's summary.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LiveStats {
    /// Viewers that completed the handshake.
    pub viewers: u64,
    /// Viewers turned away because `max_clients` were connected.
    pub turned_away: u64,
    /// Messages sent (or queued to be sent) to viewers.
    pub messages_sent: u64,
    /// Messages a slow viewer missed because its buffer was full.
    pub messages_dropped: u64,
}

/// The running live view. Stopping it (or dropping it) closes every viewer's connection and
/// detaches from the topics.
pub struct LiveView {
    addr: SocketAddr,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<LiveStats>>,
}

impl LiveView {
    /// Binds `config.addr` (so a taken address is an error here, before anything else
    /// starts), then starts the thread that attaches to `robot`'s topics and serves viewers.
    pub fn start(robot: &str, config: LiveConfig) -> Result<Self, LiveError> {
        let paces = config.paces()?;
        let listener =
            TcpListener::bind(config.addr).map_err(|e| LiveError::bind(config.addr, e))?;
        let addr = listener
            .local_addr()
            .map_err(|e| LiveError::bind(config.addr, e))?;
        listener
            .set_nonblocking(true)
            .map_err(|e| LiveError::bind(addr, e))?;
        let stop = Arc::new(AtomicBool::new(false));
        let (ready_tx, ready_rx) = mpsc::channel();
        let robot = robot.to_string();
        let stopping = stop.clone();
        // A plain thread, spawned from the daemon's main thread: normal priority, any core,
        // never one of the executors' real-time threads.
        let thread = std::thread::Builder::new()
            .name("mbot-live".into())
            .spawn(
                move || match Server::attach(&robot, &config, paces, listener) {
                    Ok(server) => {
                        let _ = ready_tx.send(Ok(()));
                        server.run(&stopping)
                    }
                    Err(e) => {
                        let _ = ready_tx.send(Err(e));
                        LiveStats::default()
                    }
                },
            )
            .map_err(LiveError::Thread)?;
        let attached = ready_rx.recv().unwrap_or_else(|_| {
            Err(LiveError::Thread(std::io::Error::other(
                "the live view's thread ended while starting",
            )))
        });
        if let Err(e) = attached {
            let _ = thread.join();
            return Err(e);
        }
        tracing::info!("Foxglove live view on ws://{addr}");
        Ok(Self {
            addr,
            stop,
            thread: Some(thread),
        })
    }

    /// The address it listens on (with the port chosen if the config gave port 0).
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// Closes every connection, detaches from the topics; returns what it did.
    pub fn stop(mut self) -> LiveStats {
        self.shut_down()
    }

    fn shut_down(&mut self) -> LiveStats {
        self.stop.store(true, Ordering::Release);
        match self.thread.take().map(JoinHandle::join) {
            Some(Ok(stats)) => stats,
            Some(Err(_)) => {
                tracing::warn!("the live view's thread panicked");
                LiveStats::default()
            }
            None => LiveStats::default(),
        }
    }
}

impl Drop for LiveView {
    fn drop(&mut self) {
        self.shut_down();
    }
}

/// The newest message of a topic, kept so a viewer that subscribes later gets it at once
/// (the map, the goal and the path change seldom).
struct Latest {
    log_time_ns: u64,
    json: Vec<u8>,
    transform: Option<Vec<u8>>,
}

/// Where a topic's messages come from.
enum Source {
    Tap(Box<dyn Tap>),
    /// The map, put together from its tiles.
    Map(Box<MapChannel>),
}

struct LiveTopic {
    codec: &'static TopicCodec,
    source: Source,
    channel_id: u32,
    /// The `/tf` channel, for the topic that carries the robot's frame.
    tf_channel_id: Option<u32>,
    pace: Pace,
    last_taken_ns: Option<u64>,
    latest: Option<Latest>,
    warned: bool,
}

struct Server {
    listener: TcpListener,
    // Declared before the bus: the subscribers are dropped before their node.
    topics: Vec<LiveTopic>,
    _bus: Bus,
    server_info: String,
    advertise: String,
    clients: Vec<Client>,
    max_clients: usize,
    client_buffer_bytes: usize,
    stats: LiveStats,
}

impl Server {
    fn attach(
        robot: &str,
        config: &LiveConfig,
        paces: Vec<Pace>,
        listener: TcpListener,
    ) -> Result<Self, LiveError> {
        let bus = Bus::new(config.transport, robot, "live")?;
        let tf_channel_id = codec::ALL.len() as u32 + 1;
        let mut channels = Vec::new();
        let mut topics = Vec::new();
        for (i, (codec, pace)) in codec::ALL.iter().zip(paces).enumerate() {
            let channel_id = i as u32 + 1;
            let (schema_name, schema) = (codec.json_schema)();
            channels.push(Channel {
                id: channel_id,
                topic: codec.json_topic(),
                schema_name,
                schema: schema.to_string(),
            });
            let source = if codec.name == mbot_runtime::topics::MAP.name {
                Source::Map(Box::new(MapChannel::open(&bus)?))
            } else {
                Source::Tap((codec.open_tap)(&bus)?)
            };
            topics.push(LiveTopic {
                codec,
                source,
                channel_id,
                tf_channel_id: codec.frame_transform.then_some(tf_channel_id),
                pace,
                last_taken_ns: None,
                latest: None,
                warned: false,
            });
        }
        let (tf_name, tf_schema) = foxglove::frame_transform_schema();
        channels.push(Channel {
            id: tf_channel_id,
            topic: TF_TOPIC.to_string(),
            schema_name: tf_name,
            schema: tf_schema.to_string(),
        });
        let metadata = BTreeMap::from([
            ("robot".to_string(), robot.to_string()),
            // The log time of every message, and the clock of the stamps in them.
            ("log_clock".to_string(), "CLOCK_MONOTONIC".to_string()),
            (
                "mbot_version".to_string(),
                env!("CARGO_PKG_VERSION").to_string(),
            ),
        ]);
        let session = format!("{}-{}", std::process::id(), monotonic_ns());
        Ok(Self {
            listener,
            topics,
            _bus: bus,
            server_info: protocol::server_info(&format!("mbot {robot}"), &session, &metadata),
            advertise: protocol::advertise(&channels),
            clients: Vec::new(),
            max_clients: config.max_clients,
            client_buffer_bytes: config.client_buffer_bytes,
            stats: LiveStats::default(),
        })
    }

    fn run(mut self, stop: &AtomicBool) -> LiveStats {
        while !stop.load(Ordering::Acquire) {
            self.accept();
            self.serve_requests();
            self.publish(monotonic_ns());
            for c in &mut self.clients {
                c.flush();
            }
            self.drop_closed();
            std::thread::sleep(if self.clients.is_empty() {
                IDLE_ROUND
            } else {
                ACTIVE_ROUND
            });
        }
        for c in &mut self.clients {
            c.close();
        }
        self.drop_closed();
        self.stats
    }

    fn accept(&mut self) {
        loop {
            match self.listener.accept() {
                Ok((stream, peer)) if self.clients.len() >= self.max_clients => {
                    tracing::warn!(
                        "viewer {peer} turned away: {} viewers are connected",
                        self.max_clients
                    );
                    self.stats.turned_away += 1;
                    drop(stream);
                }
                Ok((stream, peer)) => {
                    self.clients
                        .push(Client::start(stream, peer, self.client_buffer_bytes))
                }
                Err(e) if e.kind() == ErrorKind::WouldBlock => break,
                Err(e) => {
                    // Out of descriptors, or a connection reset before it was taken: the
                    // next round tries again.
                    tracing::debug!("accepting a viewer: {e}");
                    break;
                }
            }
        }
    }

    fn serve_requests(&mut self) {
        let channels = self.topics.len() as u32 + 1;
        for c in &mut self.clients {
            if c.advance_handshake() {
                tracing::info!("viewer {} connected", c.peer());
                self.stats.viewers += 1;
                c.send_text(&self.server_info);
                c.send_text(&self.advertise);
            }
            let requests = c.read_requests(|id| (1..=channels).contains(&id));
            // A new subscription gets the newest message at once, not at the next sample.
            for s in requests.subscribed {
                let latest = self.topics.iter().find_map(|t| {
                    let latest = t.latest.as_ref()?;
                    if s.channel_id == t.channel_id {
                        Some((latest.log_time_ns, &latest.json[..]))
                    } else if Some(s.channel_id) == t.tf_channel_id {
                        Some((latest.log_time_ns, latest.transform.as_deref()?))
                    } else {
                        None
                    }
                });
                if let Some((log_time_ns, payload)) = latest {
                    c.send_to(s.id, log_time_ns, payload);
                }
            }
        }
    }

    /// Takes and sends what each topic someone subscribed to has for them: the newest
    /// sample once its interval has passed, or every sample. A topic nobody watches is not
    /// read: its samples are overwritten in the subscriber's queue.
    fn publish(&mut self, now_ns: u64) {
        for t in &mut self.topics {
            let json_wanted = self.clients.iter().any(|c| c.wants(t.channel_id));
            let tf_wanted = t
                .tf_channel_id
                .is_some_and(|id| self.clients.iter().any(|c| c.wants(id)));
            let due = match t.pace {
                Pace::Newest { interval_ns } => t
                    .last_taken_ns
                    .is_none_or(|last| now_ns.saturating_sub(last) >= interval_ns),
                Pace::Every => true,
            };
            let tap = match &mut t.source {
                Source::Map(map) => {
                    // Every round, watched or not: the whole map is kept for a viewer that
                    // subscribes later.
                    if let Err(e) = map.take() {
                        warn_once(&mut t.warned, t.codec.name, &e);
                    }
                    if due {
                        if let Some(json) = map.changed_json() {
                            t.last_taken_ns = Some(now_ns);
                            let latest = keep_json(&mut t.latest, json, None, now_ns);
                            for c in &mut self.clients {
                                c.send_data(t.channel_id, now_ns, &latest.json);
                            }
                        }
                    }
                    continue;
                }
                Source::Tap(tap) => tap,
            };
            if !(json_wanted || tf_wanted) || !due {
                continue;
            }
            let rounds = match t.pace {
                Pace::Newest { .. } => 1,
                Pace::Every => MAX_SAMPLES_PER_ROUND,
            };
            for _ in 0..rounds {
                let taken = match t.pace {
                    Pace::Newest { .. } => tap.latest(),
                    Pace::Every => tap.next(),
                };
                let sample = match taken {
                    Ok(Some(sample)) => sample,
                    Ok(None) => break,
                    Err(e) => {
                        warn_once(&mut t.warned, t.codec.name, &e);
                        break;
                    }
                };
                t.last_taken_ns = Some(now_ns);
                let latest = keep_json(
                    &mut t.latest,
                    sample.json.to_vec(),
                    sample.transform.map(<[u8]>::to_vec),
                    now_ns,
                );
                for c in &mut self.clients {
                    c.send_data(t.channel_id, now_ns, &latest.json);
                    if let (Some(id), Some(tf)) = (t.tf_channel_id, &latest.transform) {
                        c.send_data(id, now_ns, tf);
                    }
                }
            }
        }
    }

    fn drop_closed(&mut self) {
        let stats = &mut self.stats;
        self.clients.retain(|c| {
            if !c.is_closed() {
                return true;
            }
            stats.messages_sent += c.sent;
            stats.messages_dropped += c.dropped;
            if c.sent > 0 {
                tracing::info!(
                    "viewer {} left: {} messages sent, {} dropped",
                    c.peer(),
                    c.sent,
                    c.dropped
                );
            }
            false
        });
    }
}

/// Keeps `json` (and its transform) as the topic's newest message, taken at `now_ns`.
fn keep_json(
    latest: &mut Option<Latest>,
    json: Vec<u8>,
    transform: Option<Vec<u8>>,
    now_ns: u64,
) -> &Latest {
    latest.insert(Latest {
        log_time_ns: now_ns,
        json,
        transform,
    })
}

/// Says once per topic why it could not be read.
fn warn_once(warned: &mut bool, topic: &str, e: &dyn std::fmt::Display) {
    if !*warned {
        *warned = true;
        tracing::warn!("live view: topic '{topic}': {e}");
    }
}
