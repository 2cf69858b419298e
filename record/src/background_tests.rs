//! The background recorder: every sample in order, drops counted when the writer lags.

use super::*;
use mbot_runtime::msg::EncoderTicks;
use mbot_runtime::topics;

fn temp_file(tag: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("mbot-bg-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join("run.mcap")
}

/// Publishes `n` encoder samples on a fresh robot's bus into a background recorder with
/// `limits`, then finishes it; returns its counts and the file.
fn record_encoders(tag: &str, n: i64, limits: QueueLimits) -> (TopicCount, std::path::PathBuf) {
    let robot = format!("bg{}{tag}", std::process::id());
    let bus = Bus::new(Transport::Local, &robot, "test").unwrap();
    let publisher = bus.publisher(topics::ENCODERS).unwrap();
    let path = temp_file(tag);
    let writer = McapWriter::create(&path, Duration::from_secs(1)).unwrap();
    let encoders = crate::codec::find("encoders").unwrap();
    let rec =
        BackgroundRecorder::start(Transport::Local, &robot, &[encoders], writer, limits).unwrap();
    for i in 0..n {
        let sample = EncoderTicks {
            stamp_ns: 1_000 + i as u64,
            left_ticks: i,
            right_ticks: -i,
            left_delta: 1,
            right_delta: -1,
            dt_ns: 20_000_000,
        };
        publisher.publish(&sample).unwrap();
    }
    let counts = rec.finish().unwrap();
    (counts[0].clone(), path)
}

fn raw_messages(path: &std::path::Path) -> Vec<Vec<u8>> {
    let bytes = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(Result::unwrap)
        .filter(|m| m.channel.topic == "/raw/encoders")
        .map(|m| m.data.into_owned())
        .collect()
}

#[test]
fn every_sample_published_before_the_finish_is_in_the_file_in_order() {
    // Fewer than the topic's subscriber queue holds, so the tap cannot lose any.
    let (count, path) = record_encoders("all", 50, QueueLimits::default());
    assert_eq!((count.recorded, count.dropped), (50, 0));
    let raws = raw_messages(&path);
    assert_eq!(raws.len(), 50);
    for (i, raw) in raws.iter().enumerate() {
        // left_ticks sits after the stamp.
        assert_eq!(i64::from_ne_bytes(raw[8..16].try_into().unwrap()), i as i64);
    }
}

#[test]
fn a_full_queue_drops_and_counts_instead_of_growing() {
    // Room for no sample at all: everything is counted as dropped, nothing written.
    let limits = QueueLimits {
        samples: 4,
        bytes: 10,
    };
    let (count, path) = record_encoders("full", 30, limits);
    assert_eq!((count.recorded, count.dropped), (0, 30));
    assert!(raw_messages(&path).is_empty());
}

#[test]
fn raw_bytes_encode_to_the_json_the_direct_tap_writes() {
    let encoders = crate::codec::find("encoders").unwrap();
    let sample = EncoderTicks {
        stamp_ns: 7,
        left_ticks: 3,
        right_ticks: 4,
        left_delta: 1,
        right_delta: 2,
        dt_ns: 20,
    };
    let mut out = Encoded::default();
    let raw = crate::layout::as_bytes(&sample);
    assert!((encoders.encode_raw)(raw, &mut out).unwrap());
    let json: serde_json::Value = serde_json::from_slice(&out.json).unwrap();
    assert_eq!(json, crate::json::Recordable::to_json(&sample));
    assert!(!out.has_transform);
    assert!(!(encoders.encode_raw)(&raw[1..], &mut out).unwrap());
    // The pose also gives its frame transform.
    let pose = crate::codec::find("pose").unwrap();
    let p = mbot_runtime::msg::Pose2D::default();
    assert!((pose.encode_raw)(crate::layout::as_bytes(&p), &mut out).unwrap());
    assert!(out.has_transform && !out.transform.is_empty());
}
