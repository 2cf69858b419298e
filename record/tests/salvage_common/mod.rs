//! The recording the salvage tests damage, and how they read it back: written once by the
//! crate's writer, several chunks, every message listed in the order it was written.

use mbot_record::codec::{self, Captured};
use mbot_record::reader::{Entry, McapReader};
use mbot_record::replay::RECORDING_METADATA;
use mbot_record::writer::recording_metadata;
use mbot_record::{layout, McapWriter, Recording};
use mbot_runtime::msg::Pose2D;
use mcap::records::ChunkIndex;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::time::Duration;

pub const CHUNKS: u64 = 5;
pub const SAMPLES_PER_CHUNK: u64 = 20;
/// Each sample is written twice: on the raw channel and on the JSON one.
pub const MESSAGES_PER_CHUNK: u64 = 2 * SAMPLES_PER_CHUNK;

/// A message as written: channel topic, log time, data.
pub type Message = (String, u64, Vec<u8>);

pub fn log_time(chunk: u64, sample: u64) -> u64 {
    1_000_000_000 + chunk * 1_000_000 + sample * 1_000
}

pub fn temp_file(tag: &str) -> PathBuf {
    std::env::temp_dir().join(format!(
        "mbot-record-salvage-{}-{tag}.mcap",
        std::process::id()
    ))
}

fn pose(t: u64) -> Vec<u8> {
    let p = Pose2D {
        stamp_ns: t,
        x_m: t as f64 * 1e-9,
        ..Pose2D::default()
    };
    layout::as_bytes(&p).to_vec()
}

/// A finished recording of `CHUNKS` chunks, written by the crate's writer (a flush closes a
/// chunk), and every message in the order it was written.
pub fn recording() -> &'static (Vec<u8>, Vec<Message>) {
    static FILE: OnceLock<(Vec<u8>, Vec<Message>)> = OnceLock::new();
    FILE.get_or_init(|| {
        let path = temp_file("source");
        let odometry = codec::find("odometry").unwrap();
        let mut w = McapWriter::create(&path, Duration::from_secs(3600)).unwrap();
        let meta = recording_metadata("salvage", &[odometry], "test", "test", Some(7));
        w.add_metadata(RECORDING_METADATA, meta).unwrap();
        w.add_topic(odometry).unwrap();
        let mut written = Vec::new();
        for c in 0..CHUNKS {
            for i in 0..SAMPLES_PER_CHUNK {
                let t = log_time(c, i);
                let (raw, json) = (pose(t), format!("{{\"t\":{t}}}").into_bytes());
                let sample = Captured {
                    stamp_ns: t,
                    raw: &raw,
                    json: &json,
                    transform: None,
                };
                w.write("odometry", t, &sample).unwrap();
                written.push(("/raw/odometry".to_string(), t, raw));
                written.push(("/odometry".to_string(), t, json));
            }
            w.flush().unwrap();
        }
        w.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        (bytes, written)
    })
}

/// The chunk indexes of the undamaged file, in file order.
pub fn chunks(bytes: &[u8]) -> Vec<ChunkIndex> {
    let summary = mcap::Summary::read(bytes).unwrap().unwrap();
    let mut chunks = summary.chunk_indexes;
    chunks.sort_by_key(|c| c.chunk_start_offset);
    assert_eq!(chunks.len() as u64, CHUNKS, "one chunk per flush");
    chunks
}

/// The file as a recorder killed right after its last flush leaves it: every chunk and its
/// message indexes, no data end, summary or footer.
pub fn unfinished(bytes: &[u8]) -> Vec<u8> {
    let last = &chunks(bytes)[CHUNKS as usize - 1];
    let end = last.chunk_start_offset + last.chunk_length + last.message_index_length;
    bytes[..end as usize].to_vec()
}

pub fn messages_of_chunks(written: &[Message], keep: impl Fn(u64) -> bool) -> Vec<Message> {
    let per = MESSAGES_PER_CHUNK as usize;
    let chunks = written.chunks(per).enumerate();
    chunks
        .filter(|(c, _)| keep(*c as u64))
        .flat_map(|(_, m)| m.to_vec())
        .collect()
}
/// Every message a salvaging read hands out, in order.
pub fn salvaged_messages(path: &Path) -> Vec<Message> {
    McapReader::open_salvaging(path)
        .unwrap()
        .filter_map(|e| match e.unwrap() {
            Entry::Message(m) => Some((m.channel.topic.clone(), m.log_time, m.data)),
            Entry::Metadata { .. } => None,
        })
        .collect()
}
/// The raw odometry samples a replay publishes; none when no raw sample was read.
pub fn play(recording: &Recording) -> Vec<Vec<u8>> {
    if recording.raw_topics().next().is_none() {
        return Vec::new();
    }
    let odometry = codec::find("odometry").unwrap();
    let samples = recording.play(&[odometry]).unwrap();
    samples.map(|s| s.unwrap().data).collect()
}
pub fn raw_of(messages: &[Message]) -> Vec<Vec<u8>> {
    let raw = messages.iter().filter(|m| m.0 == "/raw/odometry");
    raw.map(|m| m.2.clone()).collect()
}
