//! The monitor's side: a Zenoh session to one or more robots' bridges, and a *mirror* that
//! republishes one robot's samples on an in-process bus ([`Transport::Local`]) under the
//! same topics. Every monitor (`echo`, `stats`, `top`, `record`) then runs unchanged on
//! the mirror, exactly as it does on the robot's shared memory.
//!
//! The mirror fetches the bridge's latest states when it starts (the late-joiner history a
//! local subscriber gets), then takes each frame from Zenoh's callback into a bounded
//! queue (dropping and counting when full) and publishes it from its own thread: the
//! bus's ports stay on one thread, and Zenoh's threads never wait for a monitor.

use crate::error::BridgeError;
use crate::session::{self, Role};
use crate::BridgeConfig;
use crate::{keys, wire};
use mbot_record::codec::{self, Player};
use mbot_runtime::bus::{Bus, Transport};
use serde_json::Value;
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;
use zenoh::query::ConsolidationMode;
use zenoh::sample::SampleKind;
use zenoh::{Session, Wait};

/// A robot seen through the network.
#[derive(Debug, Clone, PartialEq)]
pub struct RemoteRobot {
    pub robot: String,
    /// Its daemon's pid on the robot, while one runs.
    pub daemon_pid: Option<i32>,
    /// What its bridge says of itself (topics, commands let in, counts).
    pub info: Value,
}

/// A Zenoh session of a monitor.
pub struct Remote {
    session: Session,
}

impl Remote {
    /// Connects to `endpoints` (with the TLS and authentication of `config`, if any).
    pub fn connect(endpoints: &[String], config: &BridgeConfig) -> Result<Self, BridgeError> {
        let config = BridgeConfig {
            connect: endpoints.to_vec(),
            ..config.clone()
        };
        Ok(Self {
            session: session::open(Role::Monitor, &config)?,
        })
    }

    pub fn session(&self) -> &Session {
        &self.session
    }

    /// Every robot whose bridge is reachable, with its daemon's state.
    pub fn robots(&self, timeout: Duration) -> Result<Vec<RemoteRobot>, BridgeError> {
        let mut out: BTreeMap<String, RemoteRobot> = BTreeMap::new();
        for key in self.liveliness(keys::ALL_BRIDGES, timeout)? {
            if let Some((robot, _)) = keys::split(&key) {
                out.entry(robot.to_string()).or_insert(RemoteRobot {
                    robot: robot.to_string(),
                    daemon_pid: None,
                    info: Value::Null,
                });
            }
        }
        for key in self.liveliness(keys::ALL_DAEMONS, timeout)? {
            if let Some((robot, pid)) = keys::split(&key) {
                if let Some(r) = out.get_mut(robot) {
                    r.daemon_pid = pid.parse().ok();
                }
            }
        }
        for robot in out.values_mut() {
            robot.info = self.bridge_info(&robot.robot, timeout)?;
        }
        Ok(out.into_values().collect())
    }

    fn liveliness(&self, key: &str, timeout: Duration) -> Result<Vec<String>, BridgeError> {
        let replies = self
            .session
            .liveliness()
            .get(key)
            .timeout(timeout)
            .wait()
            .map_err(|e| BridgeError::zenoh(format!("asking for '{key}'"), e))?;
        let mut keys = Vec::new();
        while let Ok(reply) = replies.recv() {
            if let Ok(sample) = reply.result() {
                keys.push(sample.key_expr().as_str().to_string());
            }
        }
        Ok(keys)
    }

    /// What robot `robot`'s bridge says of itself.
    pub fn bridge_info(&self, robot: &str, timeout: Duration) -> Result<Value, BridgeError> {
        let key = keys::bridge(robot);
        let replies = self
            .session
            .get(&key)
            .timeout(timeout)
            .wait()
            .map_err(|e| BridgeError::zenoh(format!("asking '{key}'"), e))?;
        while let Ok(reply) = replies.recv() {
            if let Ok(sample) = reply.result() {
                let bytes = sample.payload().to_bytes();
                return serde_json::from_slice(&bytes).map_err(|e| {
                    BridgeError::Remote(format!("robot '{robot}''s bridge answered garbage: {e}"))
                });
            }
        }
        Err(BridgeError::Remote(format!(
            "robot '{robot}''s bridge did not answer within {:.1} s",
            timeout.as_secs_f64()
        )))
    }

    /// Sends one sample of a command topic to robot `robot`; the bridge's answer (JSON) when
    /// it was let in, its reason as the error when refused.
    pub fn send(
        &self,
        robot: &str,
        topic: &str,
        raw: &[u8],
        timeout: Duration,
    ) -> Result<Value, BridgeError> {
        let index = wire::topic_index(topic)
            .ok_or_else(|| BridgeError::Remote(format!("no topic '{topic}' in this build")))?;
        let mut frame = Vec::new();
        wire::encode(
            index,
            mbot_runtime::clock::monotonic_ns(),
            0,
            raw,
            &mut frame,
        );
        let key = keys::inbound(robot, topic);
        let replies = self
            .session
            .get(&key)
            .payload(frame)
            .timeout(timeout)
            .wait()
            .map_err(|e| BridgeError::zenoh(format!("sending on '{key}'"), e))?;
        match replies.recv() {
            Ok(reply) => match reply.result() {
                Ok(sample) => serde_json::from_slice(&sample.payload().to_bytes())
                    .map_err(|e| BridgeError::Remote(format!("bad answer from '{key}': {e}"))),
                Err(refusal) => Err(BridgeError::Remote(
                    String::from_utf8_lossy(&refusal.payload().to_bytes()).into_owned(),
                )),
            },
            Err(_) => Err(BridgeError::Remote(format!(
                "no bridge of robot '{robot}' answered within {:.1} s",
                timeout.as_secs_f64()
            ))),
        }
    }

    /// Starts mirroring `robot`'s topics onto this process's local bus.
    pub fn mirror(&self, robot: &str) -> Result<Mirror, BridgeError> {
        Mirror::start(&self.session, robot)
    }
}

/// Counts of a mirror.
#[derive(Debug, Default)]
pub struct MirrorCounts {
    pub received: AtomicU64,
    /// Frames dropped because the mirror's queue was full.
    pub dropped: AtomicU64,
    /// Frames refused (another build's wire types); the first reason is kept.
    pub refused: AtomicU64,
    /// Samples the sender numbered but that never arrived.
    pub lost: AtomicU64,
}

/// One robot's topics, republished on this process's local bus.
pub struct Mirror {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    daemon: Arc<Mutex<Option<i32>>>,
    counts: Arc<MirrorCounts>,
    refusal: Arc<Mutex<Option<String>>>,
    _subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
}

/// How often the mirror hands late subscribers the history.
const REFRESH_NS: u64 = 20_000_000;
/// Frames waiting for the mirror's thread.
const MIRROR_QUEUE: usize = 1024;

impl Mirror {
    fn start(session: &Session, robot: &str) -> Result<Self, BridgeError> {
        mbot_runtime::bus::validate_name(robot)?;
        let (tx, rx) = mpsc::sync_channel::<(usize, Vec<u8>)>(MIRROR_QUEUE);
        let counts = Arc::new(MirrorCounts::default());
        let daemon = Arc::new(Mutex::new(None));
        let refusal = Arc::new(Mutex::new(None));
        let stop = Arc::new(AtomicBool::new(false));
        let (ready_tx, ready_rx) = mpsc::sync_channel(1);
        let thread = {
            let (robot, stop, counts, refusal) = (
                robot.to_string(),
                stop.clone(),
                counts.clone(),
                refusal.clone(),
            );
            std::thread::Builder::new()
                .name("zenoh-mirror".into())
                .spawn(move || mirror_loop(&robot, &rx, &stop, &counts, &refusal, &ready_tx))
                .map_err(|e| BridgeError::Remote(format!("cannot start the mirror: {e}")))?
        };
        match ready_rx.recv() {
            Ok(Ok(())) => {}
            Ok(Err(e)) => return Err(BridgeError::Remote(e)),
            Err(_) => return Err(BridgeError::Remote("the mirror thread ended".into())),
        }
        let frames = {
            let (tx, counts) = (tx.clone(), counts.clone());
            session
                .declare_subscriber(keys::all_topics(robot))
                .callback(move |sample| {
                    let key = sample.key_expr().as_str();
                    let Some(topic) = keys::split(key).and_then(|(_, t)| wire::topic_index(t))
                    else {
                        return;
                    };
                    offer(
                        &tx,
                        &counts,
                        topic,
                        sample.payload().to_bytes().into_owned(),
                    );
                })
                .wait()
                .map_err(|e| BridgeError::zenoh("subscribing to the robot's topics", e))?
        };
        let alive = {
            let daemon = daemon.clone();
            session
                .liveliness()
                .declare_subscriber(format!("mbot/{robot}/@daemon/*"))
                .history(true)
                .callback(move |sample| {
                    let pid = keys::split(sample.key_expr().as_str())
                        .and_then(|(_, pid)| pid.parse::<i32>().ok());
                    let mut d = daemon.lock().unwrap_or_else(|e| e.into_inner());
                    match sample.kind() {
                        SampleKind::Put => *d = pid,
                        SampleKind::Delete => {
                            if *d == pid {
                                *d = None;
                            }
                        }
                    }
                })
                .wait()
                .map_err(|e| BridgeError::zenoh("watching the robot's daemon", e))?
        };
        // Known before the first question about it (the subscriber's history comes later).
        let tokens = session
            .liveliness()
            .get(format!("mbot/{robot}/@daemon/*"))
            .timeout(Duration::from_secs(2))
            .wait()
            .map_err(|e| BridgeError::zenoh("asking for the robot's daemon", e))?;
        while let Ok(reply) = tokens.recv() {
            if let Ok(sample) = reply.result() {
                let pid = keys::split(sample.key_expr().as_str()).and_then(|(_, p)| p.parse().ok());
                *daemon.lock().unwrap_or_else(|e| e.into_inner()) = pid;
            }
        }
        // The states a local subscriber would find waiting (after subscribing, so nothing
        // published meanwhile is missed; a duplicate is harmless for a state).
        let replies = session
            .get(keys::all_topics(robot))
            .consolidation(ConsolidationMode::None)
            .timeout(Duration::from_secs(2))
            .wait()
            .map_err(|e| BridgeError::zenoh("asking for the robot's latest states", e))?;
        while let Ok(reply) = replies.recv() {
            if let Ok(sample) = reply.result() {
                let key = sample.key_expr().as_str();
                if let Some(topic) = keys::split(key).and_then(|(_, t)| wire::topic_index(t)) {
                    offer(
                        &tx,
                        &counts,
                        topic,
                        sample.payload().to_bytes().into_owned(),
                    );
                }
            }
        }
        Ok(Self {
            stop,
            thread: Some(thread),
            daemon,
            counts,
            refusal,
            _subscribers: vec![frames, alive],
        })
    }

    /// The robot's daemon's pid while it runs, as its bridge says.
    pub fn daemon_pid(&self) -> Option<i32> {
        *self.daemon.lock().unwrap_or_else(|e| e.into_inner())
    }

    pub fn counts(&self) -> &MirrorCounts {
        &self.counts
    }

    /// Why frames were refused, if any were.
    pub fn refusal(&self) -> Option<String> {
        self.refusal
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }
}

impl Drop for Mirror {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
        self._subscribers.clear();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn offer(tx: &SyncSender<(usize, Vec<u8>)>, counts: &MirrorCounts, topic: usize, frame: Vec<u8>) {
    match tx.try_send((topic, frame)) {
        Ok(()) => {}
        Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => {
            counts.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }
}

fn mirror_loop(
    robot: &str,
    rx: &Receiver<(usize, Vec<u8>)>,
    stop: &AtomicBool,
    counts: &MirrorCounts,
    refusal: &Mutex<Option<String>>,
    ready: &SyncSender<Result<(), String>>,
) {
    let bus = match Bus::new(Transport::Local, robot, "zenoh-mirror") {
        Ok(bus) => {
            let _ = ready.send(Ok(()));
            bus
        }
        Err(e) => {
            let _ = ready.send(Err(e.to_string()));
            return;
        }
    };
    let mut players: Vec<Option<Box<dyn Player>>> = (0..codec::ALL.len()).map(|_| None).collect();
    let mut next_seq: Vec<Option<u32>> = vec![None; codec::ALL.len()];
    let mut refreshed_ns = 0u64;
    while !stop.load(Ordering::Acquire) {
        // A state the robot publishes rarely (a goal, a path) is still handed to a monitor
        // that subscribes after it arrived.
        let now_ns = mbot_runtime::clock::monotonic_ns();
        if now_ns.saturating_sub(refreshed_ns) >= REFRESH_NS {
            refreshed_ns = now_ns;
            for p in players.iter().flatten() {
                let _ = p.refresh();
            }
        }
        let Ok((topic, frame)) = rx.recv_timeout(Duration::from_millis(20)) else {
            continue;
        };
        let (header, raw) = match wire::decode(topic, &frame) {
            Ok(v) => v,
            Err(e) => {
                counts.refused.fetch_add(1, Ordering::Relaxed);
                let mut r = refusal.lock().unwrap_or_else(|e| e.into_inner());
                if r.is_none() {
                    let why = format!("robot '{robot}', topic '{}': {e}", codec::ALL[topic].name);
                    tracing::warn!("refused from the network: {why}");
                    *r = Some(why);
                }
                continue;
            }
        };
        if let Some(expected) = next_seq[topic] {
            let gap = header.seq.wrapping_sub(expected);
            // A state fetched at attach repeats a number; a gap this large is a restart.
            if gap > 0 && gap < 1 << 20 {
                counts.lost.fetch_add(u64::from(gap), Ordering::Relaxed);
            }
        }
        next_seq[topic] = Some(header.seq.wrapping_add(1));
        if players[topic].is_none() {
            match (codec::ALL[topic].open_player)(&bus) {
                Ok(p) => players[topic] = Some(p),
                Err(e) => {
                    tracing::warn!("mirror: cannot publish '{}': {e}", codec::ALL[topic].name);
                    continue;
                }
            }
        }
        if let Some(p) = &players[topic] {
            if matches!(p.publish(raw), Ok(true)) {
                counts.received.fetch_add(1, Ordering::Relaxed);
            }
        }
    }
}
