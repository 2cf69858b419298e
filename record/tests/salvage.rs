//! Reading a damaged recording past its damage: a flipped bit in a chunk, garbage between
//! chunks, a file cut mid-chunk, damage in the first chunk. Salvage keeps every message of
//! the chunks that read, in order, and reports each skipped region with its offsets and,
//! where the file still tells, the log times and number of the messages lost.
//!
//! The facts about the format are the MCAP specification's (mcap.dev/spec), named where a
//! test relies on one.

mod salvage_common;

use mbot_record::replay::RECORDING_METADATA;
use mbot_record::{RecordError, Recording, SalvageReport};
use mcap::records::ChunkIndex;
use salvage_common::*;

/// The byte in the middle of a chunk's compressed records. MCAP spec, Chunk (op=0x06): the
/// records field comes last; Chunk Index (op=0x08): compressed_size is its length.
fn middle_of_records(c: &ChunkIndex) -> usize {
    (c.chunk_start_offset + c.chunk_length - c.compressed_size / 2) as usize
}

/// Asserts `got == expected` without printing hundreds of messages when they differ.
fn assert_messages(got: &[Message], expected: &[Message]) {
    let first_difference = got.iter().zip(expected).position(|(g, e)| g != e);
    assert!(
        got.len() == expected.len() && first_difference.is_none(),
        "{} messages, {} expected; first difference at {first_difference:?}",
        got.len(),
        expected.len()
    );
}

/// Opens `bytes` as a file both ways: the strict error, and the salvaged recording with its
/// report, its messages (all channels) and its raw odometry samples.
struct Opened {
    strict: RecordError,
    recording: Recording,
    messages: Vec<Message>,
    raw: Vec<Vec<u8>>,
}

fn open(tag: &str, bytes: &[u8]) -> Opened {
    let path = temp_file(tag);
    std::fs::write(&path, bytes).unwrap();
    let strict = Recording::open(&path, false).expect_err("a damaged file is refused");
    let recording = Recording::open(&path, true).unwrap();
    let messages = salvaged_messages(&path);
    let raw = play(&recording);
    std::fs::remove_file(&path).unwrap();
    Opened {
        strict,
        recording,
        messages,
        raw,
    }
}

fn damage(o: &Opened) -> &SalvageReport {
    o.recording.damage().expect("the damage is reported")
}

fn offset_of(e: &RecordError) -> u64 {
    match e {
        RecordError::Corrupt { offset, .. } | RecordError::Truncated { offset, .. } => *offset,
        other => panic!("not a damaged-file error: {other}"),
    }
}

/// The region a file without its footer ends with: nothing skipped, nothing known lost.
fn assert_did_not_finish(report: &SalvageReport, len: usize) {
    let last = report.regions.last().unwrap();
    assert_eq!((last.start, last.end), (len as u64, len as u64));
    assert_eq!((last.log_times, last.messages_lost), (None, None));
    assert!(
        last.error.to_string().contains("did not finish"),
        "{report}"
    );
}

fn flipped_bit_in_the_middle_chunk_loses_that_chunk_only(
    tag: &str,
    bytes: Vec<u8>,
    finished: bool,
) {
    let (_, written) = recording();
    let chunks = chunks(&recording().0);
    let (lost, next) = (&chunks[2], &chunks[3]);
    let mut bytes = bytes;
    let flipped = middle_of_records(lost);
    bytes[flipped] ^= 0x10;
    let o = open(tag, &bytes);

    // MCAP spec, Chunk (op=0x06): uncompressed_crc is the CRC32 of the uncompressed records;
    // the damage is named at the chunk's offset.
    assert!(
        matches!(o.strict, RecordError::Corrupt { .. }),
        "{}",
        o.strict
    );
    assert_eq!(
        offset_of(&o.strict),
        lost.chunk_start_offset,
        "{}",
        o.strict
    );
    let expected = messages_of_chunks(written, |c| c != 2);
    assert_eq!(
        o.messages, expected,
        "every message of the other chunks, in order"
    );
    assert_eq!(o.raw, raw_of(&expected));
    let report = damage(&o);
    if finished {
        assert_eq!(report.regions.len(), 1, "{report}");
    } else {
        assert_eq!(report.regions.len(), 2, "{report}");
        assert_did_not_finish(report, bytes.len());
    }
    let r = &report.regions[0];
    assert_eq!(
        (r.start, r.end),
        (lost.chunk_start_offset, next.chunk_start_offset)
    );
    assert!(r.start <= flipped as u64 && (flipped as u64) < r.end);
    // MCAP spec, Chunk (op=0x06): message_start_time and message_end_time are the earliest
    // and latest log_time in the chunk.
    let span = (log_time(2, 0), log_time(2, SAMPLES_PER_CHUNK - 1));
    assert_eq!(r.log_times, Some(span));
    // MCAP spec, Message Index (op=0x07): one per channel after each chunk, one entry per
    // message; with the summary, the Chunk Index (op=0x08) says where they are.
    assert_eq!(r.messages_lost, Some(MESSAGES_PER_CHUNK));
    assert_eq!(report.messages_read, MESSAGES_PER_CHUNK * (CHUNKS - 1));
    assert_eq!(o.recording.messages(), report.messages_read);
}

#[test]
fn a_flipped_bit_in_a_chunk_loses_that_chunk_and_is_reported_with_its_times_and_count() {
    let bytes = recording().0.clone();
    flipped_bit_in_the_middle_chunk_loses_that_chunk_only("flip", bytes.clone(), true);
    // Without the summary, the chunk's own header and the message indexes after it tell the
    // same.
    let unfinished = unfinished(&bytes);
    flipped_bit_in_the_middle_chunk_loses_that_chunk_only("flip-unfinished", unfinished, false);
}

/// 100 bytes from splitmix64, seeded: the same garbage every run.
fn garbage() -> Vec<u8> {
    let mut state = 0x5eed_u64;
    let mut next = || {
        state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        (z ^ (z >> 31)) as u8
    };
    (0..100).map(|_| next()).collect()
}

#[test]
fn garbage_between_two_chunks_loses_no_message() {
    let (bytes, written) = recording();
    let chunks = chunks(bytes);
    // MCAP spec, Message Index (op=0x07): the records between two chunks are the first one's
    // message indexes; garbage over them loses no message.
    let gap = chunks[1].chunk_start_offset + chunks[1].chunk_length;
    assert!(
        chunks[2].chunk_start_offset - gap >= 100,
        "room for the garbage"
    );
    let at = gap as usize..gap as usize + 100;
    for (tag, mut bytes, finished) in [
        ("garbage", bytes.clone(), true),
        ("garbage-unfinished", unfinished(bytes), false),
    ] {
        bytes[at.clone()].copy_from_slice(&garbage());
        let o = open(tag, &bytes);
        assert_eq!(offset_of(&o.strict), gap, "{}", o.strict);
        assert_messages(&o.messages, written);
        let report = damage(&o);
        assert_eq!(
            report.regions.len(),
            if finished { 1 } else { 2 },
            "{report}"
        );
        let r = &report.regions[0];
        assert_eq!((r.start, r.end), (gap, chunks[2].chunk_start_offset));
        if finished {
            // MCAP spec, Chunk Index (op=0x08): one per chunk in the summary; none lies in
            // the region.
            assert_eq!((r.log_times, r.messages_lost), (None, Some(0)));
        } else {
            // Without the summary, garbage tells nothing of what it covers.
            assert_eq!((r.log_times, r.messages_lost), (None, None));
            assert_did_not_finish(report, bytes.len());
        }
        assert_eq!(report.messages_read, MESSAGES_PER_CHUNK * CHUNKS);
    }
}

#[test]
fn a_file_cut_mid_chunk_keeps_every_complete_chunk() {
    let (bytes, written) = recording();
    let chunks = chunks(bytes);
    let cut = &chunks[3];
    let mut bytes = bytes[..(cut.chunk_start_offset + cut.chunk_length / 2) as usize].to_vec();
    let o = open("cut", &bytes);
    assert!(
        matches!(o.strict, RecordError::Truncated { .. }),
        "{}",
        o.strict
    );
    assert_eq!(offset_of(&o.strict), cut.chunk_start_offset);
    let expected = messages_of_chunks(written, |c| c < 3);
    assert_messages(&o.messages, &expected);
    assert_eq!(o.raw, raw_of(&expected));
    let report = damage(&o);
    assert_eq!(report.regions.len(), 1, "{report}");
    let r = &report.regions[0];
    assert_eq!(
        (r.start, r.end),
        (cut.chunk_start_offset, bytes.len() as u64)
    );
    // The chunk's header came through; its message indexes and the summary did not.
    let span = (log_time(3, 0), log_time(3, SAMPLES_PER_CHUNK - 1));
    assert_eq!((r.log_times, r.messages_lost), (Some(span), None));
    assert_eq!(report.messages_read, 3 * MESSAGES_PER_CHUNK);

    // Killed while that chunk was being written: the mcap writer streams a chunk behind a
    // placeholder header (all-ones lengths, zero times) that it fills in when the chunk
    // closes, so nothing is known of its messages.
    let at = cut.chunk_start_offset as usize;
    bytes[at + 1..at + 9].fill(0xff);
    bytes[at + 9..at + 25].fill(0);
    bytes[at + 25..at + 37].fill(0xff);
    let compression_len = u32::from_le_bytes(bytes[at + 37..at + 41].try_into().unwrap());
    let records_len_at = at + 41 + compression_len as usize;
    bytes[records_len_at..records_len_at + 8].fill(0xff);
    let o = open("killed", &bytes);
    assert!(
        o.strict.to_string().contains("still being written"),
        "{}",
        o.strict
    );
    assert_messages(&o.messages, &expected);
    let r = &damage(&o).regions[0];
    assert_eq!(
        (r.start, r.end),
        (cut.chunk_start_offset, bytes.len() as u64)
    );
    assert_eq!((r.log_times, r.messages_lost), (None, None));
}

#[test]
fn damage_in_the_first_chunk_loses_only_it_when_the_summary_has_the_channels() {
    let (bytes, written) = recording();
    let chunks = chunks(bytes);
    let mut damaged = bytes.clone();
    damaged[middle_of_records(&chunks[0])] ^= 0x01;
    let o = open("first", &damaged);
    assert_eq!(offset_of(&o.strict), chunks[0].chunk_start_offset);
    // MCAP spec, Summary Section: Schema and Channel records there duplicate those of the
    // data section, so the later chunks' messages still have their channels.
    let expected = messages_of_chunks(written, |c| c != 0);
    assert_messages(&o.messages, &expected);
    assert_eq!(o.raw, raw_of(&expected));
    assert!(o.recording.metadata(RECORDING_METADATA).is_some());
    let report = damage(&o);
    assert_eq!(report.regions.len(), 1, "{report}");
    let r = &report.regions[0];
    assert_eq!(
        (r.start, r.end),
        (chunks[0].chunk_start_offset, chunks[1].chunk_start_offset)
    );
    let span = (log_time(0, 0), log_time(0, SAMPLES_PER_CHUNK - 1));
    assert_eq!(
        (r.log_times, r.messages_lost),
        (Some(span), Some(MESSAGES_PER_CHUNK))
    );

    // Without a summary the channels were only in that chunk (MCAP spec, Chunk (op=0x06):
    // messages reference channels recorded earlier in the file): every later chunk reads,
    // but its messages have no channel, so each is reported lost with its times and count.
    let mut damaged = unfinished(bytes);
    damaged[middle_of_records(&chunks[0])] ^= 0x01;
    let o = open("first-unfinished", &damaged);
    assert!(o.messages.is_empty() && o.raw.is_empty());
    let report = damage(&o);
    // The last region runs to the end of the file, which has no footer.
    assert_eq!(report.regions.len() as u64, CHUNKS, "{report}");
    assert_eq!(report.regions[4].end, damaged.len() as u64);
    for (c, r) in report.regions.iter().enumerate() {
        assert_eq!(r.start, chunks[c].chunk_start_offset);
        let span = (
            log_time(c as u64, 0),
            log_time(c as u64, SAMPLES_PER_CHUNK - 1),
        );
        assert_eq!(
            (r.log_times, r.messages_lost),
            (Some(span), Some(MESSAGES_PER_CHUNK))
        );
    }
    assert!(report.regions[1]
        .error
        .to_string()
        .contains("unknown channel"));
    assert_eq!(report.messages_read, 0);
}
