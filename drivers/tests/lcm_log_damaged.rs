//! The replay module on truncated and corrupted copies of a course log (see
//! `course_logs`): every failure names the offset (and channel) of the event to blame.

mod course_logs;

use course_logs::{log, CONVEX, SQUARE};
use mbot_drivers::lcm_log::{summarize, LogError, LogReader, LogSource};

/// Offset, end, channel and channel length of every event of a file.
fn event_spans(bytes: &[u8]) -> Vec<(u64, u64, String, usize)> {
    LogReader::new(bytes)
        .map(|e| {
            let e = e.unwrap();
            let end = e.data_offset() + e.data.len() as u64;
            (e.offset, end, e.channel.to_string(), e.channel.len())
        })
        .collect()
}

#[test]
fn truncated_copies_fail_at_the_offset_of_the_cut_event() {
    let path = log(SQUARE);
    let bytes = std::fs::read(&path).unwrap();
    let spans = event_spans(&bytes);
    let dir = mbot_testkit::temp_dir("replay-damaged");
    // Cuts inside a header, a channel name and data, of small and large events.
    let slam_map = spans.iter().position(|s| s.2 == "SLAM_MAP").unwrap();
    let lidar = spans.iter().position(|s| s.2 == "LIDAR").unwrap();
    let mut cuts = vec![
        10,
        spans[1].0 + 3,
        spans[100].0 + 28 + 2,
        spans[lidar].0 + 28 + 5 + 1000,
        spans[slam_map].0 + 20_000,
        bytes.len() as u64 - 1,
    ];
    cuts.extend((1..40).map(|k| k * 69_997));
    for cut in cuts {
        let (offset, _, channel, channel_len) = spans
            .iter()
            .find(|s| s.0 < cut && cut < s.1)
            .cloned()
            .unwrap();
        let file = dir.join(format!("cut-{cut}.log"));
        std::fs::write(&file, &bytes[..cut as usize]).unwrap();
        let err = LogSource::open(&file).unwrap_err();
        assert_eq!(err.offset(), offset, "cut at {cut}: {err}");
        let header_end = offset + 28;
        match &err {
            LogError::TruncatedHeader { available, .. } => {
                assert!(cut < header_end);
                assert_eq!(*available, cut - offset);
            }
            LogError::TruncatedEvent { channel: c, .. } => {
                assert!(cut >= header_end);
                let whole_channel = cut >= header_end + channel_len as u64;
                assert_eq!(c.as_deref(), whole_channel.then_some(channel.as_str()));
            }
            other => panic!("cut at {cut}: unexpected {other}"),
        }
        assert!(err.to_string().contains(&format!("byte {offset}")), "{err}");
        // The summary keeps what came before the cut.
        let s = summarize(&bytes[..cut as usize]);
        assert_eq!(s.error.as_ref().map(LogError::offset), Some(offset));
        assert_eq!(
            s.events as usize,
            spans.iter().filter(|s| s.1 <= cut).count()
        );
        std::fs::remove_file(&file).unwrap();
    }
    // A cut at an event boundary is a shorter, valid log.
    let boundary = spans[500].1 as usize;
    assert_eq!(summarize(&bytes[..boundary]).events, 501);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_flipped_fingerprint_byte_names_the_offset_and_channel() {
    let path = log(SQUARE);
    let bytes = std::fs::read(&path).unwrap();
    let events: Vec<_> = LogReader::new(&bytes).map(Result::unwrap).collect();
    for (channel, nth, byte) in [
        ("LIDAR", 60, 0),
        ("TRUE_POSE", 1000, 7),
        ("MBOT_ENCODERS", 3, 4),
    ] {
        let e = events
            .iter()
            .filter(|e| e.channel == channel)
            .nth(nth)
            .unwrap();
        let mut copy = bytes.clone();
        copy[e.data_offset() as usize + byte] ^= 0x10;
        let err = LogSource::from_bytes(copy.clone()).unwrap_err();
        match &err {
            LogError::Fingerprint {
                offset,
                channel: c,
                expected,
                found,
                ..
            } => {
                assert_eq!((*offset, c.as_str()), (e.offset, channel));
                assert_eq!(*expected ^ *found, 0x10 << (8 * (7 - byte)));
            }
            other => panic!("{other}"),
        }
        let text = err.to_string();
        assert!(
            text.contains(&format!("byte {}", e.offset)) && text.contains(channel),
            "{text}"
        );
        assert_eq!(summarize(&copy).error, Some(err));
    }
}

#[test]
fn a_corrupt_beam_count_is_refused_with_its_offset() {
    let path = log(SQUARE);
    let mut bytes = std::fs::read(&path).unwrap();
    let e = LogReader::new(&bytes)
        .map(Result::unwrap)
        .find(|e| e.channel == "LIDAR")
        .unwrap();
    let (offset, at) = (e.offset, e.data_offset() + 16);
    bytes[at as usize..at as usize + 4].copy_from_slice(&(1i32 << 30).to_be_bytes());
    let err = LogSource::from_bytes(bytes).unwrap_err();
    assert!(
        matches!(&err, LogError::Decode { offset: o, at: a, channel, .. }
            if *o == offset && *a == at && channel == "LIDAR"),
        "{err}"
    );
}

#[test]
fn garbage_between_events_is_skipped_and_counted() {
    let path = log(CONVEX);
    let bytes = std::fs::read(&path).unwrap();
    let spans = event_spans(&bytes);
    let at = spans[2000].0 as usize;
    let mut copy = bytes[..at].to_vec();
    copy.extend([0xED, 0xA1, 0x00, 0x42, 0x13]);
    copy.extend(&bytes[at..]);
    let src = LogSource::from_bytes(copy).unwrap();
    let clean = LogSource::from_bytes(bytes).unwrap();
    assert_eq!((src.skipped_bytes(), src.events()), (5, clean.events()));
    assert_eq!(src.len(), clean.len());
}
