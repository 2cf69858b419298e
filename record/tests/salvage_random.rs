//! Random damage: bit flips anywhere in a recording (finished, or as a killed recorder
//! leaves it), and flips inside one chunk. Every generator is seeded.
//!
//! The facts about the format are the MCAP specification's (mcap.dev/spec), named where a
//! test relies on one.

mod salvage_common;

use mbot_record::{RecordError, Recording};
use proptest::prelude::*;
use salvage_common::*;
use std::sync::atomic::{AtomicU64, Ordering};

/// Is `got` a subsequence of `written`: only messages that were written, in write order?
fn written_in_order(got: &[Message], written: &[Message]) -> bool {
    let mut rest = written.iter();
    got.iter().all(|m| rest.any(|w| w == m))
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 200,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x7361_6c76),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn random_flips_never_panic_nor_invent_or_reorder_messages(
        finished in any::<bool>(),
        flips in proptest::collection::vec((any::<prop::sample::Index>(), 0u8..8), 1..6),
    ) {
        static CASE: AtomicU64 = AtomicU64::new(0);
        let (bytes, written) = recording();
        let mut bytes = if finished { bytes.clone() } else { unfinished(bytes) };
        let mut magic_hit = false;
        for (at, bit) in &flips {
            let at = at.index(bytes.len());
            magic_hit |= at < mcap::MAGIC.len();
            bytes[at] ^= 1 << bit;
        }
        let path = temp_file(&format!("prop-{}", CASE.fetch_add(1, Ordering::Relaxed)));
        std::fs::write(&path, &bytes).unwrap();
        let _ = Recording::open(&path, false);
        match Recording::open(&path, true) {
            Err(RecordError::NotMcap { .. }) if magic_hit => {}
            Err(e) => prop_assert!(false, "salvage refused the file: {e}"),
            Ok(recording) => {
                // MCAP spec, Chunk (op=0x06): the CRC32 of a chunk's uncompressed records
                // catches its damage, so a chunk is kept as written or not at all.
                let got = salvaged_messages(&path);
                prop_assert!(written_in_order(&got, written), "a message not written, or out of order");
                prop_assert_eq!(recording.messages(), got.len() as u64);
                // Every raw sample read is replayed, and nothing else.
                prop_assert_eq!(play(&recording), raw_of(&got));
                if let Some(report) = recording.damage() {
                    prop_assert_eq!(report.messages_read, got.len() as u64);
                    for pair in report.regions.windows(2) {
                        prop_assert!(pair[0].end <= pair[1].start, "{}", report);
                    }
                    for r in &report.regions {
                        prop_assert!(r.start <= r.end && r.end <= bytes.len() as u64);
                    }
                }
            }
        }
        std::fs::remove_file(&path).unwrap();
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 100,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x6368_756e),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn flips_inside_one_chunk_lose_exactly_that_chunk(
        finished in any::<bool>(),
        chunk in 0..CHUNKS as usize,
        flips in proptest::collection::vec((any::<prop::sample::Index>(), 0u8..8), 1..4),
    ) {
        static CASE: AtomicU64 = AtomicU64::new(0);
        let (bytes, written) = recording();
        let chunks = chunks(bytes);
        let c = &chunks[chunk];
        let records = (c.chunk_start_offset + c.chunk_length - c.compressed_size) as usize;
        let mut damaged = if finished { bytes.clone() } else { unfinished(bytes) };
        for (at, bit) in &flips {
            damaged[records + at.index(c.compressed_size as usize)] ^= 1 << bit;
        }
        let path = temp_file(&format!("chunk-{}", CASE.fetch_add(1, Ordering::Relaxed)));
        std::fs::write(&path, &damaged).unwrap();
        let recording = Recording::open(&path, true).unwrap();
        let got = salvaged_messages(&path);
        std::fs::remove_file(&path).unwrap();
        // A flip zstd ignores (its frame header has an unused bit) leaves the chunk whole.
        if got.len() == written.len() {
            prop_assert!(&got == written);
            let regions = recording.damage().map_or(&[][..], |r| &r.regions[..]);
            prop_assert!(regions.iter().all(|r| r.start != c.chunk_start_offset));
            return Ok(());
        }
        let report = recording.damage().unwrap();
        // Without the summary, the first chunk's channels are lost with it (MCAP spec, Chunk
        // (op=0x06): messages reference channels recorded earlier in the file).
        let expected = if !finished && chunk == 0 {
            Vec::new()
        } else {
            messages_of_chunks(written, |k| k != chunk as u64)
        };
        prop_assert!(got == expected, "{} messages, {} expected", got.len(), expected.len());
        let r = &report.regions[0];
        // MCAP spec: Message Index records (op=0x07) follow each chunk, and Data End (op=0x0F)
        // ends the data section, where reading goes on after the last chunk.
        let end = chunks.get(chunk + 1).map_or(c.chunk_start_offset + c.chunk_length + c.message_index_length, |n| n.chunk_start_offset);
        prop_assert_eq!((r.start, r.end), (c.chunk_start_offset, end));
        let span = (log_time(chunk as u64, 0), log_time(chunk as u64, SAMPLES_PER_CHUNK - 1));
        prop_assert_eq!((r.log_times, r.messages_lost), (Some(span), Some(MESSAGES_PER_CHUNK)));
        prop_assert_eq!(report.messages_read, expected.len() as u64);
    }
}
