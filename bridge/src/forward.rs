//! Robot to network: a *tap* thread takes every sample off the chosen topics (subscribers
//! only, woken by the topics' own events), frames it and offers it to a bounded queue; a
//! *sender* thread puts the frames on Zenoh. A link that stalls fills the queue, and the tap
//! then drops the newest samples and counts them: memory stays bounded, the daemon's
//! executors never notice, and the counts say what a remote monitor missed.

use crate::error::BridgeError;
use crate::wire;
use mbot_record::codec::{self, TopicCodec};
use mbot_runtime::bus::{Bus, Transport};
use mbot_runtime::clock::monotonic_ns;
use mbot_runtime::wakeup::Wakeup;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError};
use std::sync::Mutex;
use std::time::Duration;
use zenoh::qos::CongestionControl;
use zenoh::{Session, Wait};

/// What the tap and sender share with the bridge (and its queryables).
pub struct Shared {
    pub stop: AtomicBool,
    pub queued_bytes: AtomicUsize,
    /// Per topic of [`codec::ALL`]: frames handed to Zenoh.
    pub sent: Vec<AtomicU64>,
    /// Per topic: samples dropped because the queue was full.
    pub dropped: Vec<AtomicU64>,
    /// Per topic: the newest frame of a topic that keeps its latest value for late joiners
    /// (a state: pose, goal, path), answered to a monitor that attaches.
    pub latest: Mutex<Vec<Option<Vec<u8>>>>,
}

impl Default for Shared {
    fn default() -> Self {
        let n = codec::ALL.len();
        Self {
            stop: AtomicBool::new(false),
            queued_bytes: AtomicUsize::new(0),
            sent: (0..n).map(|_| AtomicU64::new(0)).collect(),
            dropped: (0..n).map(|_| AtomicU64::new(0)).collect(),
            latest: Mutex::new(vec![None; n]),
        }
    }
}

/// A frame on its way to the sender.
pub struct Queued {
    pub topic: usize,
    pub frame: Vec<u8>,
}

/// Whether late joiners of `topic` get its latest value (its iceoryx2 history).
pub fn keeps_latest(topic: usize) -> bool {
    mbot_runtime::topics::ALL[topic].qos.history > 0
}

/// How the tap thins and bounds what it forwards.
#[derive(Debug, Clone, Copy)]
pub struct TapLimits {
    pub queue_bytes: usize,
    /// Minimum time between two forwarded samples of a bulk topic (particles, the graph).
    pub bulk_period_ns: u64,
}

/// Large samples (particles, the graph), thinned to the configured rate; the map's tiles
/// all go, each says something the others do not.
fn is_bulk(topic: usize) -> bool {
    mbot_runtime::topics::ALL[topic].qos == mbot_runtime::topic::Qos::BULK
}

/// The tap thread's body: until `shared.stop`, forwards every sample of `topics` (indices
/// into [`codec::ALL`]). Ports are opened here: iceoryx2 ports stay on their thread.
pub fn run_tap(
    robot: &str,
    topics: &[usize],
    limits: TapLimits,
    tx: &SyncSender<Queued>,
    shared: &Shared,
    ready: &SyncSender<Result<(), String>>,
) -> Result<(), BridgeError> {
    let opened = (|| -> Result<_, BridgeError> {
        let bus = Bus::new(
            Transport::Ipc,
            robot,
            &format!("bridge-{}", std::process::id()),
        )?;
        let mut taps = Vec::new();
        let mut listeners = Vec::new();
        for &t in topics {
            let info = &mbot_runtime::topics::ALL[t];
            taps.push((t, (codec::ALL[t].open_raw_tap)(&bus)?));
            listeners.push((info.open_listener)(&bus)?);
        }
        Ok((bus, taps, listeners))
    })();
    let (_bus, mut taps, listeners) = match opened {
        Ok(v) => {
            let _ = ready.send(Ok(()));
            v
        }
        Err(e) => {
            let _ = ready.send(Err(e.to_string()));
            return Err(e);
        }
    };
    let wakeup = Wakeup::new(&listeners.iter().collect::<Vec<_>>())?;
    let mut seq = vec![0u32; codec::ALL.len()];
    let mut last_bulk_ns = vec![0u64; codec::ALL.len()];
    while !shared.stop.load(Ordering::Acquire) {
        match &wakeup {
            Some(w) => {
                w.wait(Duration::from_millis(100))?;
            }
            None => std::thread::sleep(Duration::from_millis(2)),
        }
        for l in &listeners {
            l.drain()?;
        }
        for (topic, tap) in &mut taps {
            let topic = *topic;
            while let Some(sample) = tap.next()? {
                if is_bulk(topic) {
                    let now = monotonic_ns();
                    if now.saturating_sub(last_bulk_ns[topic]) < limits.bulk_period_ns {
                        continue;
                    }
                    last_bulk_ns[topic] = now;
                }
                let size = wire::HEADER_BYTES + sample.raw.len();
                if shared.queued_bytes.load(Ordering::Relaxed) + size > limits.queue_bytes {
                    shared.dropped[topic].fetch_add(1, Ordering::Relaxed);
                    continue;
                }
                let mut frame = Vec::new();
                wire::encode(topic, sample.stamp_ns, seq[topic], sample.raw, &mut frame);
                seq[topic] = seq[topic].wrapping_add(1);
                match tx.try_send(Queued { topic, frame }) {
                    Ok(()) => {
                        shared.queued_bytes.fetch_add(size, Ordering::Relaxed);
                    }
                    Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => {
                        shared.dropped[topic].fetch_add(1, Ordering::Relaxed);
                    }
                }
            }
        }
    }
    Ok(())
}

/// The sender thread's body: puts each queued frame on `mbot/<robot>/<topic>` until the
/// tap is gone and the queue is empty.
pub fn run_sender(
    session: &Session,
    robot: &str,
    topics: &[usize],
    rx: &Receiver<Queued>,
    shared: &Shared,
) -> Result<(), BridgeError> {
    let mut publishers = Vec::with_capacity(codec::ALL.len());
    for (t, c) in codec::ALL.iter().enumerate() {
        if !topics.contains(&t) {
            publishers.push(None);
            continue;
        }
        let key = crate::keys::topic(robot, c.name);
        // Block: a stalled link holds this thread, not the daemon, and the tap's queue
        // counts what it could not take. Zenoh's own queue never drops silently.
        let publisher = session
            .declare_publisher(key.clone())
            .congestion_control(CongestionControl::Block)
            .wait()
            .map_err(|e| BridgeError::zenoh(format!("declaring a publisher on '{key}'"), e))?;
        publishers.push(Some(publisher));
    }
    while let Ok(q) = rx.recv() {
        shared
            .queued_bytes
            .fetch_sub(q.frame.len(), Ordering::Relaxed);
        let Some(publisher) = &publishers[q.topic] else {
            continue;
        };
        if keeps_latest(q.topic) {
            let mut latest = shared.latest.lock().unwrap_or_else(|e| e.into_inner());
            latest[q.topic] = Some(q.frame.clone());
        }
        if let Err(e) = publisher.put(q.frame).wait() {
            tracing::warn!("bridge: cannot send on '{}': {e}", codec::ALL[q.topic].name);
            shared.dropped[q.topic].fetch_add(1, Ordering::Relaxed);
            continue;
        }
        shared.sent[q.topic].fetch_add(1, Ordering::Relaxed);
    }
    Ok(())
}

/// The topics of a list of names, as indices into [`codec::ALL`].
pub fn topic_indices(codecs: &[&'static TopicCodec]) -> Vec<usize> {
    codecs
        .iter()
        .filter_map(|c| wire::topic_index(c.name))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use mbot_runtime::msg::Twist;
    use std::sync::Arc;

    #[test]
    fn a_stalled_sender_fills_the_queue_and_the_tap_drops_and_counts_the_rest() {
        let robot = format!("fwdq{}", std::process::id());
        let topic = wire::topic_index("cmd_vel").unwrap();
        let shared = Arc::new(Shared::default());
        // Nobody takes from the queue: a link that stalls.
        let (tx, rx) = std::sync::mpsc::sync_channel(3);
        let (ready_tx, ready_rx) = std::sync::mpsc::sync_channel(1);
        let tap = {
            let (robot, shared) = (robot.clone(), shared.clone());
            std::thread::spawn(move || {
                let limits = TapLimits {
                    queue_bytes: 1 << 20,
                    bulk_period_ns: 0,
                };
                run_tap(&robot, &[topic], limits, &tx, &shared, &ready_tx)
            })
        };
        ready_rx.recv().unwrap().unwrap();
        let bus = Bus::new(Transport::Ipc, &robot, "publisher").unwrap();
        let publisher = bus.publisher(mbot_runtime::topics::CMD_VEL).unwrap();
        for i in 0..10 {
            publisher
                .publish(&Twist {
                    stamp_ns: i,
                    v_mps: 0.1,
                    w_radps: 0.0,
                })
                .unwrap();
        }
        let deadline = std::time::Instant::now() + Duration::from_secs(5);
        while shared.dropped[topic].load(Ordering::Relaxed) < 7 {
            assert!(std::time::Instant::now() < deadline, "the tap did not drop");
            std::thread::sleep(Duration::from_millis(5));
        }
        shared.stop.store(true, Ordering::Release);
        tap.join().unwrap().unwrap();
        assert_eq!(shared.dropped[topic].load(Ordering::Relaxed), 7);
        // The three queued are the oldest, in order, each a frame of its sample.
        let stamps: Vec<u64> = rx
            .try_iter()
            .map(|q| wire::decode(q.topic, &q.frame).unwrap().0.stamp_ns)
            .collect();
        assert_eq!(stamps, [0, 1, 2]);
        assert_eq!(
            shared.queued_bytes.load(Ordering::Relaxed),
            3 * (wire::HEADER_BYTES + 16)
        );
    }

    #[test]
    fn late_joiners_get_the_states_and_not_the_streams() {
        let keeps = |name| keeps_latest(wire::topic_index(name).unwrap());
        for state in [
            "pose",
            "goal",
            "path",
            "exploration",
            "localization",
            "scan",
        ] {
            assert!(keeps(state), "{state}");
        }
        for stream in [
            "encoders",
            "imu",
            "cmd_vel",
            "teleop",
            "command",
            "executor_stats",
            // The map's tiles: a late joiner holds the whole map after one round of the
            // publisher's refreshes, not from the last tile sent.
            "map",
        ] {
            assert!(!keeps(stream), "{stream}");
        }
    }
}
