//! A recorder inside the daemon that can never hold up a real-time executor.
//!
//! Two threads at normal scheduling with a raised nice value, both away from the executors:
//! the *tap* takes every sample off the topics as soon as it can (subscribers only, so a
//! publisher never waits for it) and copies its raw bytes into a bounded queue; the *writer*
//! turns them into JSON, compresses and writes them. When the writer falls behind (a slow SD
//! card, a CPU busy with SLAM), the queue fills and the tap drops the newest samples and
//! counts them per topic: memory stays bounded and the executors never notice.

use crate::codec::{Captured, Encoded, Tap, TopicCodec};
use crate::error::RecordError;
use crate::writer::McapWriter;
use mbot_runtime::bus::{Bus, Transport};
use mbot_runtime::clock::monotonic_ns;
use mbot_runtime::msg::{write_name, RuntimeEvent, RuntimeEventKind};
use mbot_runtime::Publisher;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::mpsc::{self, Receiver, SyncSender, TrySendError};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

/// How much the queue between the tap and the writer may hold.
#[derive(Debug, Clone, Copy)]
pub struct QueueLimits {
    pub samples: usize,
    pub bytes: usize,
}

impl Default for QueueLimits {
    /// Seconds of everything the stack publishes, and a few dozen maps.
    fn default() -> Self {
        Self {
            samples: 4096,
            bytes: 32 << 20,
        }
    }
}

/// The nice value of the recorder's threads: below everything else at normal priority.
const NICENESS: i32 = 10;
/// How long the tap sleeps when no topic had a sample (the smallest subscriber queue,
/// particles with 2 slots at ~8 Hz, holds 250 ms).
const TAP_IDLE: Duration = Duration::from_millis(5);

/// Per topic, what was written and what was dropped.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicCount {
    pub topic: &'static str,
    pub recorded: u64,
    pub dropped: u64,
}

struct Queued {
    topic: usize,
    log_time_ns: u64,
    stamp_ns: u64,
    raw: Vec<u8>,
}

struct Shared {
    stop: AtomicBool,
    queued_bytes: AtomicUsize,
    recorded: Vec<AtomicU64>,
    dropped: Vec<AtomicU64>,
    /// The write error that ended the recording, once one has.
    failure: std::sync::Mutex<Option<String>>,
}

/// A running background recorder; [`BackgroundRecorder::finish`] ends the file.
pub struct BackgroundRecorder {
    topics: Vec<&'static TopicCodec>,
    shared: Arc<Shared>,
    tap: Option<JoinHandle<Result<(), RecordError>>>,
    writer: Option<JoinHandle<Result<(), RecordError>>>,
}

impl BackgroundRecorder {
    /// Starts recording `topics` of `robot` into `writer` (its metadata already written).
    /// Returns once the tap's subscribers exist, so nothing published after is missed.
    pub fn start(
        transport: Transport,
        robot: &str,
        topics: &[&'static TopicCodec],
        mut writer: McapWriter,
        limits: QueueLimits,
    ) -> Result<Self, RecordError> {
        for &codec in topics {
            writer.add_topic(codec)?;
        }
        writer.flush()?;
        let shared = Arc::new(Shared {
            stop: AtomicBool::new(false),
            queued_bytes: AtomicUsize::new(0),
            recorded: topics.iter().map(|_| AtomicU64::new(0)).collect(),
            dropped: topics.iter().map(|_| AtomicU64::new(0)).collect(),
            failure: std::sync::Mutex::new(None),
        });
        let (tx, rx) = mpsc::sync_channel(limits.samples.max(1));
        let (ready_tx, ready_rx) = mpsc::channel();
        let tap = {
            let (shared, topics, robot) = (shared.clone(), topics.to_vec(), robot.to_string());
            std::thread::Builder::new()
                .name("recorder-tap".into())
                .spawn(move || {
                    lower_priority();
                    let opened = open_taps(transport, &robot, &topics);
                    let (bus, taps) = match opened {
                        Ok(t) => {
                            let _ = ready_tx.send(Ok(()));
                            t
                        }
                        Err(e) => {
                            let _ = ready_tx.send(Err(e));
                            return Ok(());
                        }
                    };
                    let result = run_tap(taps, &tx, &shared, limits.bytes);
                    drop(bus);
                    result
                })
                .map_err(|e| thread_error(writer.path(), e))?
        };
        let path = writer.path().to_path_buf();
        match ready_rx.recv() {
            Ok(Ok(())) => {}
            Ok(Err(e)) => {
                let _ = tap.join();
                return Err(e);
            }
            Err(_) => return Err(thread_error(&path, std::io::Error::other("the tap died"))),
        }
        let writer = {
            let (shared, topics, robot) = (shared.clone(), topics.to_vec(), robot.to_string());
            std::thread::Builder::new()
                .name("recorder-writer".into())
                .spawn(move || {
                    lower_priority();
                    let failed = run_writer(writer, &topics, &rx, &shared);
                    if let Err(e) = failed {
                        // Kept to the end: the event's sample lives in the publisher's memory.
                        let _event_port = report_failure(transport, &robot, &shared, &e);
                        // Drained to the end, so the tap never blocks: what it queues is lost.
                        for q in rx.iter() {
                            shared
                                .queued_bytes
                                .fetch_sub(q.raw.len(), Ordering::Relaxed);
                            shared.dropped[q.topic].fetch_add(1, Ordering::Relaxed);
                        }
                    }
                    Ok(())
                })
                .map_err(|e| thread_error(&path, e))?
        };
        Ok(Self {
            topics: topics.to_vec(),
            shared,
            tap: Some(tap),
            writer: Some(writer),
        })
    }

    /// What was written and dropped so far, per topic.
    pub fn counts(&self) -> Vec<TopicCount> {
        self.topics
            .iter()
            .enumerate()
            .map(|(i, c)| TopicCount {
                topic: c.name,
                recorded: self.shared.recorded[i].load(Ordering::Relaxed),
                dropped: self.shared.dropped[i].load(Ordering::Relaxed),
            })
            .collect()
    }

    /// The write error that ended the recording, if one has (reported when it happened, on
    /// `events` and in the log; the robot runs on).
    pub fn failure(&self) -> Option<String> {
        self.shared.failure.lock().ok().and_then(|f| f.clone())
    }

    /// Stops the tap, writes what is queued, and finishes the file. The counts come back
    /// even when a write failed: see [`Self::failure`].
    pub fn finish(mut self) -> Result<Vec<TopicCount>, RecordError> {
        self.shared.stop.store(true, Ordering::Release);
        let tap = self.tap.take().map(join).unwrap_or(Ok(()));
        let writer = self.writer.take().map(join).unwrap_or(Ok(()));
        tap.and(writer)?;
        Ok(self.counts())
    }
}

impl Drop for BackgroundRecorder {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Release);
        for handle in [self.tap.take(), self.writer.take()].into_iter().flatten() {
            let _ = handle.join();
        }
    }
}

fn join(handle: JoinHandle<Result<(), RecordError>>) -> Result<(), RecordError> {
    handle.join().unwrap_or_else(|_| {
        Err(RecordError::Io {
            path: "recorder".into(),
            source: std::io::Error::other("a recorder thread panicked"),
        })
    })
}

fn thread_error(path: &std::path::Path, source: std::io::Error) -> RecordError {
    RecordError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Raises the calling thread's nice value; a failure only costs priority, so it is ignored.
fn lower_priority() {
    // SAFETY: gettid takes no arguments; setpriority on this thread's id changes only it.
    unsafe {
        let tid = libc::gettid();
        libc::setpriority(libc::PRIO_PROCESS, tid as libc::id_t, NICENESS);
    }
}

type Taps = Vec<Box<dyn Tap>>;

fn open_taps(
    transport: Transport,
    robot: &str,
    topics: &[&'static TopicCodec],
) -> Result<(Bus, Taps), RecordError> {
    let role = format!("recorder-{}", std::process::id());
    let bus = Bus::new(transport, robot, &role)?;
    let mut taps = Vec::with_capacity(topics.len());
    for codec in topics {
        taps.push((codec.open_raw_tap)(&bus)?);
    }
    Ok((bus, taps))
}

fn run_tap(
    mut taps: Taps,
    tx: &SyncSender<Queued>,
    shared: &Shared,
    max_bytes: usize,
) -> Result<(), RecordError> {
    loop {
        // Read before draining: what was published before the stop still goes in.
        let stopping = shared.stop.load(Ordering::Acquire);
        let mut taken = 0;
        for (topic, tap) in taps.iter_mut().enumerate() {
            while let Some(sample) = tap.next()? {
                taken += 1;
                offer(topic, &sample, tx, shared, max_bytes);
            }
        }
        if stopping {
            return Ok(());
        }
        if taken == 0 {
            std::thread::sleep(TAP_IDLE);
        }
    }
}

fn offer(
    topic: usize,
    sample: &Captured<'_>,
    tx: &SyncSender<Queued>,
    shared: &Shared,
    max_bytes: usize,
) {
    let size = sample.raw.len();
    if shared.queued_bytes.load(Ordering::Relaxed) + size > max_bytes {
        shared.dropped[topic].fetch_add(1, Ordering::Relaxed);
        return;
    }
    let queued = Queued {
        topic,
        log_time_ns: monotonic_ns(),
        stamp_ns: sample.stamp_ns,
        raw: sample.raw.to_vec(),
    };
    match tx.try_send(queued) {
        Ok(()) => {
            shared.queued_bytes.fetch_add(size, Ordering::Relaxed);
        }
        Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => {
            shared.dropped[topic].fetch_add(1, Ordering::Relaxed);
        }
    }
}

/// Says at once that the recording failed: a warning in the log and a `recording_failed`
/// event on the robot's `events` topic, from this (the writer's) thread.
fn report_failure(
    transport: Transport,
    robot: &str,
    shared: &Shared,
    e: &RecordError,
) -> Option<(Bus, Publisher<RuntimeEvent>)> {
    // With its causes: the file's error alone says "I/O error", its source says ENOSPC.
    let mut text = e.to_string();
    let mut cause = std::error::Error::source(e);
    while let Some(c) = cause {
        let more = c.to_string();
        if !text.contains(&more) {
            text = format!("{text}: {more}");
        }
        cause = c.source();
    }
    tracing::warn!("recording stopped: {text}; the robot runs on, unrecorded");
    if let Ok(mut f) = shared.failure.lock() {
        *f = Some(text.clone());
    }
    let role = format!("recorder-writer-{}", std::process::id());
    let port = Bus::new(transport, robot, &role).and_then(|bus| {
        let events = bus.publisher(mbot_runtime::topics::EVENTS)?;
        events.publish_with(|ev: &mut RuntimeEvent| {
            ev.stamp_ns = monotonic_ns();
            ev.kind = RuntimeEventKind::RecordingFailed as u32;
            write_name(&mut ev.actor, "recorder");
            write_name(&mut ev.detail, &text);
        })?;
        Ok((bus, events))
    });
    port.map_err(|e| tracing::warn!("cannot publish the recording's failure on events: {e}"))
        .ok()
}

fn run_writer(
    mut writer: McapWriter,
    topics: &[&'static TopicCodec],
    rx: &Receiver<Queued>,
    shared: &Shared,
) -> Result<(), RecordError> {
    let mut encoded = Encoded::default();
    // Ends when the tap has stopped and everything it queued is written.
    loop {
        match rx.recv_timeout(Duration::from_millis(100)) {
            Ok(q) => {
                shared
                    .queued_bytes
                    .fetch_sub(q.raw.len(), Ordering::Relaxed);
                let codec = topics[q.topic];
                if (codec.encode_raw)(&q.raw, &mut encoded)? {
                    let sample = Captured {
                        stamp_ns: q.stamp_ns,
                        raw: &q.raw,
                        json: &encoded.json,
                        transform: encoded.has_transform.then_some(&encoded.transform[..]),
                    };
                    writer.write(codec.name, q.log_time_ns, &sample)?;
                    shared.recorded[q.topic].fetch_add(1, Ordering::Relaxed);
                }
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        }
        writer.flush_if_due()?;
    }
    writer.finish()
}

#[cfg(test)]
#[path = "background_tests.rs"]
mod tests;
