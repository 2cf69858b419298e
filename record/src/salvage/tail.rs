//! The end of a finished file: the footer, the data end before it, and the summary, each
//! only where it checks out.

use super::scan::{le_u32, le_u64, read_exact_at};
use crate::reader::split_record;
use mcap::records::{op, ChunkIndex, Record};
use std::io::{Read, Seek};

const MAX_SUMMARY_BYTES: u64 = 64 << 20;
const FOOTER_RECORD: u64 = 1 + 8 + 20;
const DATA_END_RECORD: u64 = 1 + 8 + 4;

/// A summary whose CRC holds: the records a salvaging read needs from it.
#[derive(Debug, Default)]
pub(crate) struct Summary {
    /// The Schema and Channel records, as (opcode, content), in summary order.
    pub definitions: Vec<(u8, Vec<u8>)>,
    pub(super) chunks: Vec<ChunkIndex>,
    /// The Statistics record's message count.
    pub(super) message_count: Option<u64>,
}

/// What the end of a finished file tells: where its data section ends, and its summary.
#[derive(Debug, Default)]
pub(crate) struct Tail {
    pub(super) data_end: Option<u64>,
    pub summary: Option<Summary>,
}

impl Tail {
    /// Reads the footer and what it points to; what is damaged is left out.
    pub fn read<R: Read + Seek>(file: &mut R, len: u64) -> Self {
        let Some((footer_at, footer)) = footer(file, len) else {
            return Self::default();
        };
        let (summary_start, _, _) = footer;
        // Data End is the last record of the data section: before the summary, or before
        // the footer in a file without one.
        let boundary = if summary_start == 0 {
            footer_at
        } else {
            summary_start
        };
        let data_end = boundary.checked_sub(DATA_END_RECORD).filter(|&at| {
            read_exact_at(file, at, 9)
                .is_some_and(|h| h[0] == op::DATA_END && le_u64(&h, 1) == Some(4))
        });
        let summary = (summary_start != 0)
            .then(|| summary(file, footer_at, footer))
            .flatten();
        Self { data_end, summary }
    }
}

type Footer = (u64, u64, u32);

/// The footer record's offset and its (summary_start, summary_offset_start, summary_crc).
fn footer<R: Read + Seek>(file: &mut R, len: u64) -> Option<(u64, Footer)> {
    let at = len.checked_sub(FOOTER_RECORD + 8).filter(|&at| at >= 8)?;
    let b = read_exact_at(file, at, FOOTER_RECORD + 8)?;
    let framed = b[0] == op::FOOTER && le_u64(&b, 1) == Some(20) && &b[29..] == mcap::MAGIC;
    framed.then_some(())?;
    Some((at, (le_u64(&b, 9)?, le_u64(&b, 17)?, le_u32(&b, 25)?)))
}

fn summary<R: Read + Seek>(file: &mut R, footer_at: u64, footer: Footer) -> Option<Summary> {
    let (start, offsets_start, crc) = footer;
    if start < 8 || start > footer_at || footer_at - start > MAX_SUMMARY_BYTES {
        return None;
    }
    // The CRC covers the summary up to the footer's summary_crc field.
    let checked = read_exact_at(file, start, footer_at - start + 1 + 8 + 16)?;
    if crc != 0 && crc32fast::hash(&checked) != crc {
        return None;
    }
    let end = match offsets_start {
        0 => footer_at,
        o if (start..=footer_at).contains(&o) => o,
        _ => return None,
    };
    let mut rest = &checked[..usize::try_from(end - start).ok()?];
    let mut summary = Summary::default();
    while !rest.is_empty() {
        let (opcode, body, tail) = split_record(rest)?;
        // Only what is needed is parsed: a record nobody reads cannot make the summary fail.
        if matches!(
            opcode,
            op::SCHEMA | op::CHANNEL | op::CHUNK_INDEX | op::STATISTICS
        ) {
            match mcap::parse_record(opcode, body).ok()? {
                Record::ChunkIndex(c) => summary.chunks.push(c),
                Record::Statistics(s) => summary.message_count = Some(s.message_count),
                _ => summary.definitions.push((opcode, body.to_vec())),
            }
        }
        rest = tail;
    }
    Some(summary)
}
