//! `mbot bridge`: one robot's topics on Zenoh, and the commands its operator lets in.

use crate::commands::RemoteCommand;
use crate::error::BridgeError;
use crate::forward::{self, Queued, Shared, TapLimits};
use crate::inbound::{self, InboundCounts};
use crate::session::{self, Role};
use crate::BridgeConfig;
use crate::{keys, wire};
use mbot_record::codec::{self, TopicCodec};
use mbot_runtime::discovery;
use serde_json::{json, Value};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, TrySendError};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;
use zenoh::liveliness::LivelinessToken;
use zenoh::query::{Query, Queryable};
use zenoh::{Session, Wait};

/// What a bridge forwards and lets in.
#[derive(Debug, Clone)]
pub struct BridgeOptions {
    pub robot: String,
    /// Topics sent to the network.
    pub topics: Vec<&'static TopicCodec>,
    /// Commands let in from the network.
    pub allow: Vec<RemoteCommand>,
    pub config: BridgeConfig,
}

/// Per topic, what went out and what was dropped on the way.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicCounts {
    pub topic: &'static str,
    pub sent: u64,
    pub dropped: u64,
}

/// A running bridge; dropping it (or [`Bridge::stop`]) undeclares everything.
pub struct Bridge {
    robot: String,
    topics: Vec<usize>,
    allow: Vec<RemoteCommand>,
    session: Session,
    shared: Arc<Shared>,
    inbound: Arc<InboundCounts>,
    stop: Arc<AtomicBool>,
    threads: Vec<Worker>,
    _queryables: Vec<Queryable<()>>,
    _token: LivelinessToken,
}

/// One of the bridge's threads, by name.
type Worker = (&'static str, JoinHandle<Result<(), BridgeError>>);

fn spawn(
    name: &'static str,
    body: impl FnOnce() -> Result<(), BridgeError> + Send + 'static,
) -> Result<Worker, BridgeError> {
    std::thread::Builder::new()
        .name(format!("bridge-{name}"))
        .spawn(body)
        .map(|h| (name, h))
        .map_err(|e| BridgeError::Remote(format!("cannot start the bridge's {name} thread: {e}")))
}

impl Bridge {
    /// Opens the session, attaches to the robot's topics and starts forwarding.
    pub fn start(options: BridgeOptions) -> Result<Self, BridgeError> {
        mbot_runtime::bus::validate_name(&options.robot)?;
        let session = session::open(Role::Bridge, &options.config)?;
        let robot = options.robot.clone();
        let topics = forward::topic_indices(&options.topics);
        let shared = Arc::new(Shared::default());
        let stop = Arc::new(AtomicBool::new(false));
        let inbound_counts = Arc::new(InboundCounts::default());
        let mut threads = Vec::new();

        let (tx, rx) = mpsc::sync_channel::<Queued>(options.config.queue_samples);
        let (ready_tx, ready_rx) = mpsc::sync_channel(1);
        let limits = TapLimits {
            queue_bytes: options.config.queue_bytes,
            // Validated with the config.
            bulk_period_ns: options.config.bulk_period_ns().unwrap_or(500_000_000),
        };
        {
            let (robot, topics, shared) = (robot.clone(), topics.clone(), shared.clone());
            threads.push(spawn("tap", move || {
                forward::run_tap(&robot, &topics, limits, &tx, &shared, &ready_tx)
            })?);
        }
        match ready_rx.recv() {
            Ok(Ok(())) => {}
            Ok(Err(e)) => return Err(BridgeError::Remote(e)),
            Err(_) => return Err(BridgeError::Remote("the bridge's tap thread ended".into())),
        }
        {
            let (robot, topics, shared) = (robot.clone(), topics.clone(), shared.clone());
            let session = session.clone();
            threads.push(spawn("send", move || {
                forward::run_sender(&session, &robot, &topics, &rx, &shared)
            })?);
        }
        let (query_tx, query_rx) = mpsc::sync_channel::<Query>(64);
        {
            let (robot, allow) = (robot.clone(), options.allow.clone());
            let (counts, stop) = (inbound_counts.clone(), stop.clone());
            threads.push(spawn("in", move || {
                inbound::run(&robot, &allow, &query_rx, &counts, &stop)
            })?);
        }
        {
            let (robot, session, stop) = (robot.clone(), session.clone(), stop.clone());
            threads.push(spawn("daemon", move || {
                watch_daemon(&session, &robot, &stop)
            })?);
        }

        let declare = |key: String, callback: Box<dyn Fn(Query) + Send + Sync>| {
            session
                .declare_queryable(key.clone())
                .callback(callback)
                .wait()
                .map_err(|e| BridgeError::zenoh(format!("declaring a queryable on '{key}'"), e))
        };
        let mut queryables = Vec::new();
        queryables.push(declare(
            keys::inbound(&robot, "*"),
            Box::new(move |query| {
                if let Err(TrySendError::Full(q)) = query_tx.try_send(query) {
                    let _ = q.reply_err("the robot's bridge is busy; try again").wait();
                }
            }),
        )?);
        let latest = shared.clone();
        queryables.push(declare(
            keys::all_topics(&robot),
            Box::new(move |query| answer_latest(&query, &latest.latest)),
        )?);
        let info = InfoSource {
            robot: robot.clone(),
            topics: topics.clone(),
            allow: options.allow.clone(),
            shared: shared.clone(),
            inbound: inbound_counts.clone(),
        };
        queryables.push(declare(
            keys::bridge(&robot),
            Box::new(move |query| {
                let answer = info.info().to_string();
                let _ = query.reply(query.key_expr().clone(), answer).wait();
            }),
        )?);
        let token = session
            .liveliness()
            .declare_token(keys::bridge(&robot))
            .wait()
            .map_err(|e| BridgeError::zenoh("declaring the bridge's liveliness token", e))?;
        Ok(Self {
            robot,
            topics,
            allow: options.allow,
            session,
            shared,
            inbound: inbound_counts,
            stop,
            threads,
            _queryables: queryables,
            _token: token,
        })
    }

    fn info_source(&self) -> InfoSource {
        InfoSource {
            robot: self.robot.clone(),
            topics: self.topics.clone(),
            allow: self.allow.clone(),
            shared: self.shared.clone(),
            inbound: self.inbound.clone(),
        }
    }

    pub fn robot(&self) -> &str {
        &self.robot
    }

    /// What the bridge says of itself to a monitor (`mbot monitor --zenoh E list`).
    pub fn info(&self) -> Value {
        self.info_source().info()
    }

    /// Per forwarded topic: frames sent and samples dropped.
    pub fn counts(&self) -> Vec<TopicCounts> {
        self.topics
            .iter()
            .map(|&t| TopicCounts {
                topic: codec::ALL[t].name,
                sent: self.shared.sent[t].load(Ordering::Relaxed),
                dropped: self.shared.dropped[t].load(Ordering::Relaxed),
            })
            .collect()
    }

    /// Commands let in and refused.
    pub fn commands(&self) -> (u64, u64) {
        (
            self.inbound.accepted.load(Ordering::Relaxed),
            self.inbound.refused.load(Ordering::Relaxed),
        )
    }

    /// Whether a thread ended with an error (the bridge then stops).
    pub fn failed(&self) -> bool {
        self.threads.iter().any(|(_, h)| h.is_finished())
    }

    /// Stops forwarding, sends what is queued, and closes the session.
    pub fn stop(mut self) -> Result<(), BridgeError> {
        self.shutdown()
    }

    fn shutdown(&mut self) -> Result<(), BridgeError> {
        self.stop.store(true, Ordering::Release);
        self.shared.stop.store(true, Ordering::Release);
        let mut first_error = None;
        for (name, handle) in self.threads.drain(..) {
            let result = handle.join().unwrap_or_else(|_| {
                Err(BridgeError::Remote(format!("the {name} thread panicked")))
            });
            if let Err(e) = result {
                first_error.get_or_insert(e);
            }
        }
        self._queryables.clear();
        let _ = self.session.close().wait();
        first_error.map_or(Ok(()), Err)
    }
}

impl Drop for Bridge {
    fn drop(&mut self) {
        if !self.threads.is_empty() {
            let _ = self.shutdown();
        }
    }
}

/// What the info queryable reads (shared with the bridge's threads).
struct InfoSource {
    robot: String,
    topics: Vec<usize>,
    allow: Vec<RemoteCommand>,
    shared: Arc<Shared>,
    inbound: Arc<InboundCounts>,
}

impl InfoSource {
    fn info(&self) -> Value {
        let per_topic = |counts: &[std::sync::atomic::AtomicU64]| -> Value {
            self.topics
                .iter()
                .map(|&t| {
                    (
                        codec::ALL[t].name.to_string(),
                        json!(counts[t].load(Ordering::Relaxed)),
                    )
                })
                .collect::<serde_json::Map<_, _>>()
                .into()
        };
        json!({
            "robot": self.robot,
            "wire_version": wire::WIRE_VERSION,
            "pid": std::process::id(),
            "topics": self.topics.iter().map(|&t| codec::ALL[t].name).collect::<Vec<_>>(),
            "allow_commands": self.allow.iter().map(|c| c.name()).collect::<Vec<_>>(),
            "sent": per_topic(&self.shared.sent),
            "dropped": per_topic(&self.shared.dropped),
            "commands_accepted": self.inbound.accepted.load(Ordering::Relaxed),
            "commands_refused": self.inbound.refused.load(Ordering::Relaxed),
        })
    }
}

/// Answers a monitor that attaches with the latest value of every state topic.
fn answer_latest(query: &Query, shared: &Mutex<Vec<Option<Vec<u8>>>>) {
    let wanted = query.key_expr().clone();
    let latest = shared.lock().unwrap_or_else(|e| e.into_inner()).clone();
    let Some(robot) = keys::split(wanted.as_str()).map(|(r, _)| r.to_string()) else {
        return;
    };
    for (topic, frame) in latest.into_iter().enumerate() {
        let Some(frame) = frame else { continue };
        let key = keys::topic(&robot, codec::ALL[topic].name);
        let Ok(key_expr) = zenoh::key_expr::KeyExpr::new(key) else {
            continue;
        };
        if wanted.intersects(&key_expr) {
            let _ = query.reply(key_expr, frame).wait();
        }
    }
}

/// Holds a liveliness token `mbot/<robot>/@daemon/<pid>` while the robot's daemon runs, so
/// a remote monitor sees a daemon stop (or start) as a local one does.
fn watch_daemon(session: &Session, robot: &str, stop: &AtomicBool) -> Result<(), BridgeError> {
    let mut token: Option<(i32, LivelinessToken)> = None;
    while !stop.load(Ordering::Acquire) {
        let pid = discovery::running_daemons()
            .ok()
            .and_then(|d| d.into_iter().find(|(r, _)| r == robot).map(|(_, pid)| pid));
        if token.as_ref().map(|(p, _)| *p) != pid {
            token = None;
            if let Some(pid) = pid {
                let t = session
                    .liveliness()
                    .declare_token(keys::daemon(robot, pid))
                    .wait()
                    .map_err(|e| {
                        BridgeError::zenoh("declaring the daemon's liveliness token", e)
                    })?;
                token = Some((pid, t));
            }
        }
        std::thread::sleep(Duration::from_millis(250));
    }
    Ok(())
}
