//! The file at the byte level: chunk headers read by hand, the scan for the next chunk that
//! reads whole, and the counting of what a skipped region held.

use super::widen;
use crate::reader::{chunk_records, MAX_CHUNK_BYTES};
use mcap::records::{op, ChunkIndex, Record};
use std::io::{self, Read, Seek, SeekFrom};

/// The most a compression name may take in a chunk that a scan accepts; the spec's are "",
/// "zstd" and "lz4".
const MAX_COMPRESSION_NAME: usize = 16;
/// A chunk record from its opcode up to its records, with the longest compression name.
const CHUNK_PREFIX: usize = 9 + 28 + 4 + MAX_COMPRESSION_NAME + 8;
/// Bytes the scan reads at a time.
const WINDOW: usize = 64 << 10;
/// A message index of our chunks lists at most a few thousand messages; a length past this
/// is damage, not an index.
const MAX_INDEX_BYTES: u64 = 16 << 20;

pub(super) fn le_u64(b: &[u8], at: usize) -> Option<u64> {
    Some(u64::from_le_bytes(
        b.get(at..at.checked_add(8)?)?.try_into().ok()?,
    ))
}

pub(super) fn le_u32(b: &[u8], at: usize) -> Option<u32> {
    Some(u32::from_le_bytes(
        b.get(at..at.checked_add(4)?)?.try_into().ok()?,
    ))
}

/// The fixed fields of a chunk record, read by hand: a candidate found by scanning garbage
/// is judged on them before anything it claims is allocated or handed to a parser.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct ChunkHead {
    /// Content length, from the framing.
    len: u64,
    log_times: (u64, u64),
    uncompressed_size: u64,
    records_len: u64,
}

/// Parses `bytes`, which start at a record's opcode; None unless it is a chunk whose records
/// field lies inside its content (fields after it are allowed: records may grow new ones).
fn chunk_head(bytes: &[u8]) -> Option<ChunkHead> {
    if *bytes.first()? != op::CHUNK {
        return None;
    }
    let name_len = usize::try_from(le_u32(bytes, 37)?).ok()?;
    if name_len > MAX_COMPRESSION_NAME {
        return None;
    }
    let head = ChunkHead {
        len: le_u64(bytes, 1)?,
        log_times: (le_u64(bytes, 9)?, le_u64(bytes, 17)?),
        uncompressed_size: le_u64(bytes, 25)?,
        records_len: le_u64(bytes, 41 + name_len)?,
    };
    // A chunk still being written has all-ones lengths (the mcap writer's placeholder), so
    // this fails for it: its header is not yet the chunk's.
    let fields = 28 + 4 + name_len as u64 + 8;
    (fields.checked_add(head.records_len)? <= head.len).then_some(head)
}

/// Reads into `buf` from `at`: as many bytes as the file has there, up to its length.
fn read_at<R: Read + Seek>(file: &mut R, at: u64, buf: &mut [u8]) -> io::Result<usize> {
    file.seek(SeekFrom::Start(at))?;
    let mut n = 0;
    while n < buf.len() {
        match file.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

/// Exactly `len` bytes from `at`, or None.
pub(super) fn read_exact_at<R: Read + Seek>(file: &mut R, at: u64, len: u64) -> Option<Vec<u8>> {
    let mut buf = vec![0u8; usize::try_from(len).ok()?];
    (read_at(file, at, &mut buf).ok()? == buf.len()).then_some(buf)
}

/// The content of the record of type `opcode` at `at`, if it is one of at most `max` bytes.
fn record_at<R: Read + Seek>(file: &mut R, at: u64, opcode: u8, max: u64) -> Option<Vec<u8>> {
    let head = read_exact_at(file, at, 9)?;
    let len = le_u64(&head, 1)?;
    (head[0] == opcode && len <= max).then_some(())?;
    read_exact_at(file, at.checked_add(9)?, len)
}

/// Does a chunk that reads whole start at `at` and end by `until`? Its framing, its header,
/// then its records decompressed to the stated size with the stated CRC, each framed.
fn chunk_reads_whole<R: Read + Seek>(file: &mut R, at: u64, prefix: &[u8], until: u64) -> bool {
    let Some(head) = chunk_head(prefix) else {
        return false;
    };
    let fits = at
        .checked_add(9)
        .and_then(|p| p.checked_add(head.len))
        .is_some_and(|end| end <= until);
    let plausible = head.log_times.0 <= head.log_times.1
        && head.uncompressed_size <= MAX_CHUNK_BYTES
        && head.records_len <= MAX_CHUNK_BYTES;
    if !(fits && plausible) {
        return false;
    }
    read_exact_at(file, at + 9, head.len).is_some_and(|body| chunk_records(&body).is_ok())
}

/// The offset of the first chunk in `from..until` that reads whole and ends by `until`.
pub(super) fn next_chunk<R: Read + Seek>(
    file: &mut R,
    from: u64,
    until: u64,
) -> io::Result<Option<u64>> {
    let mut window = vec![0u8; WINDOW];
    let mut prefix = [0u8; CHUNK_PREFIX];
    let mut pos = from;
    while pos < until {
        let want = usize::try_from(until - pos).map_or(WINDOW, |left| left.min(WINDOW));
        let n = read_at(file, pos, &mut window[..want])?;
        if n == 0 {
            break;
        }
        for i in (0..n).filter(|&i| window[i] == op::CHUNK) {
            let at = pos + i as u64;
            let got = if i + CHUNK_PREFIX <= n {
                prefix.copy_from_slice(&window[i..i + CHUNK_PREFIX]);
                CHUNK_PREFIX
            } else {
                read_at(file, at, &mut prefix)?
            };
            if chunk_reads_whole(file, at, &prefix[..got], until) {
                return Ok(Some(at));
            }
        }
        pos += n as u64;
    }
    Ok(None)
}

/// Messages of a chunk by its message indexes, read where its index says they are.
pub(super) fn indexed_messages<R: Read + Seek>(file: &mut R, chunk: &ChunkIndex) -> Option<u64> {
    // An empty map means the chunk's messages were not indexed, not that it had none.
    if chunk.message_index_offsets.is_empty() {
        return None;
    }
    let mut n = 0;
    for (&channel, &at) in &chunk.message_index_offsets {
        let body = record_at(file, at, op::MESSAGE_INDEX, MAX_INDEX_BYTES)?;
        match mcap::parse_record(op::MESSAGE_INDEX, &body).ok()? {
            Record::MessageIndex(ix) if ix.channel_id == channel => n += ix.records.len() as u64,
            _ => return None,
        }
    }
    Some(n)
}

/// Walks `start..end` by its framing, without a summary: the log times of the chunk headers
/// that read, and the messages of the message indexes after them when every chunk has its
/// indexes and the records chain up to `end` exactly.
pub(super) fn walk<R: Read + Seek>(
    file: &mut R,
    start: u64,
    end: u64,
) -> (Option<(u64, u64)>, Option<u64>) {
    let (mut pos, mut times, mut count, mut unindexed) = (start, None, Some(0u64), false);
    let mut head = [0u8; CHUNK_PREFIX];
    while pos < end {
        let Ok(got @ 9..) = read_at(file, pos, &mut head) else {
            return (times, None);
        };
        let next = le_u64(&head, 1)
            .and_then(|len| pos.checked_add(9)?.checked_add(len))
            .filter(|&next| next <= end);
        match head[0] {
            op::CHUNK => {
                count = count.filter(|_| !unindexed);
                unindexed = true;
                // Zero times are those of a chunk without messages, or of a placeholder.
                let (a, b) = chunk_head(&head[..got]).map_or((0, 0), |h| h.log_times);
                if a <= b && (a, b) != (0, 0) {
                    times = widen(times, (a, b));
                }
            }
            op::MESSAGE_INDEX if next.is_some() => {
                let entries =
                    record_at(file, pos, op::MESSAGE_INDEX, MAX_INDEX_BYTES).and_then(|body| {
                        match mcap::parse_record(op::MESSAGE_INDEX, &body) {
                            Ok(Record::MessageIndex(ix)) => Some(ix.records.len() as u64),
                            _ => None,
                        }
                    });
                count = count.zip(entries).map(|(a, b)| a + b);
                unindexed = false;
            }
            op::MESSAGE if next.is_some() => {
                count = count.map(|n| n + 1);
                if let Some(t) = le_u64(&head[..got], 9 + 6) {
                    times = widen(times, (t, t));
                }
            }
            _ => {}
        }
        let Some(next) = next else {
            return (times, None);
        };
        pos = next;
    }
    (times, count.filter(|_| !unindexed))
}
