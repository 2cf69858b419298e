//! Files the recorder did not write as this build would: another layout of a wire type, a
//! raw sample of the wrong size, a file cut at a record boundary. Each is refused with what
//! is wrong and where; what can be salvaged is.

use mbot_record::codec;
use mbot_record::layout::{as_bytes, RAW_ENCODING, RAW_SCHEMA_ENCODING};
use mbot_record::writer::TOPIC_KEY;
use mbot_record::{RecordError, Recording};
use mbot_runtime::msg::Pose2D;
use mcap::records::MessageHeader;
use std::collections::BTreeMap;
use std::path::PathBuf;

fn temp_file(tag: &str) -> PathBuf {
    std::env::temp_dir().join(format!(
        "mbot-record-files-{}-{tag}.mcap",
        std::process::id()
    ))
}

/// A file with one raw pose channel whose schema data is `layout`, holding `samples`.
fn write_file(tag: &str, layout: &str, samples: &[Vec<u8>], finish: bool) -> PathBuf {
    let path = temp_file(tag);
    let file = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
    let mut w = mcap::WriteOptions::new()
        .chunk_size(Some(64))
        .create(file)
        .unwrap();
    let schema = w
        .add_schema("mbot::Pose2D", RAW_SCHEMA_ENCODING, layout.as_bytes())
        .unwrap();
    let meta = BTreeMap::from([(TOPIC_KEY.to_string(), "pose".to_string())]);
    let ch = w
        .add_channel(schema, "/raw/pose", RAW_ENCODING, &meta)
        .unwrap();
    for (i, data) in samples.iter().enumerate() {
        let header = MessageHeader {
            channel_id: ch,
            sequence: i as u32,
            log_time: 1000 * i as u64,
            publish_time: 0,
        };
        w.write_to_known_channel(&header, data).unwrap();
    }
    if finish {
        w.finish().unwrap();
    } else {
        w.flush().unwrap();
        // Dropping the writer would finish the file; taking the stream out of it does not,
        // as a recorder killed right after a flush leaves it.
        drop(w.into_inner());
    }
    path
}

fn pose(i: u64) -> Vec<u8> {
    let p = Pose2D {
        stamp_ns: i,
        x_m: i as f64,
        ..Pose2D::default()
    };
    as_bytes(&p).to_vec()
}

fn this_layout() -> String {
    (codec::find("pose").unwrap().raw_schema)().to_string()
}

#[test]
fn another_layout_of_the_type_is_refused_naming_both() {
    let other = this_layout().replace("\"size\":40", "\"size\":48");
    let path = write_file("layout", &other, &[pose(1)], true);
    let recording = Recording::open(&path, false).unwrap();
    let pose_codec = codec::find("pose").unwrap();
    let err = recording.play(&[pose_codec]).err().expect("refused");
    assert!(matches!(err, RecordError::Layout { .. }), "{err}");
    let text = err.to_string();
    assert!(
        text.contains("48 bytes") && text.contains("40 bytes"),
        "{text}"
    );
    assert!(text.contains(path.to_str().unwrap()), "{text}");
    // A topic that is not in the file at all.
    let err = recording
        .check_topics(&[codec::find("scan").unwrap()])
        .unwrap_err();
    assert!(
        err.to_string()
            .contains("no recorded raw channel for topic 'scan' (recorded: pose)"),
        "{err}"
    );
    std::fs::remove_file(&path).unwrap();
}

#[test]
fn a_raw_sample_of_the_wrong_size_is_refused_with_its_offset() {
    let path = write_file(
        "size",
        &this_layout(),
        &[pose(1), pose(2)[..39].to_vec()],
        true,
    );
    let recording = Recording::open(&path, false).unwrap();
    let mut play = recording.play(&[codec::find("pose").unwrap()]).unwrap();
    assert_eq!(play.next().unwrap().unwrap().data, pose(1));
    let err = play.next().unwrap().unwrap_err().to_string();
    assert!(
        err.contains("has 39 bytes, mbot::Pose2D has 40") && err.contains("at byte "),
        "{err}"
    );
    std::fs::remove_file(&path).unwrap();
}

#[test]
fn a_file_without_its_footer_is_refused_and_salvaged_up_to_its_last_record() {
    let samples: Vec<_> = (0..20).map(pose).collect();
    let path = write_file("unfinished", &this_layout(), &samples, false);
    let err = Recording::open(&path, false).unwrap_err();
    assert!(matches!(err, RecordError::Truncated { .. }), "{err}");
    assert!(err.to_string().contains("did not finish"), "{err}");
    let recording = Recording::open(&path, true).unwrap();
    assert!(recording.damage().is_some());
    let replayed: Vec<_> = recording
        .play(&[codec::find("pose").unwrap()])
        .unwrap()
        .map(Result::unwrap)
        .map(|s| s.data)
        .collect();
    assert_eq!(
        replayed, samples,
        "every flushed sample, in order, byte for byte"
    );
    assert_eq!(recording.duration_ns(), 19_000);
    std::fs::remove_file(&path).unwrap();
}
