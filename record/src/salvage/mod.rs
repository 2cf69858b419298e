//! Reading past damage. With salvage, a record that cannot be read does not end the reading:
//! it is skipped up to the next chunk that reads whole, and the skipped bytes are reported
//! with what is known of the messages they held.
//!
//! What this relies on, from the MCAP specification (mcap.dev/spec):
//! - every record is framed as opcode (1 byte), content length (uint64), content;
//! - a Chunk (op 0x06) carries the log times of its first and last message, the size and
//!   CRC32 of its uncompressed records (a CRC of zero: none computed), and its records;
//! - Message Index records (op 0x07) follow each chunk, one per channel in it, each listing
//!   (log time, offset) of that channel's messages in the chunk;
//! - the summary repeats every Schema and Channel, and has a Chunk Index (op 0x08) per chunk
//!   (where the chunk lies, its log times, where its message indexes are) and a Statistics
//!   record (op 0x0B) with the file's message count; the footer's summary CRC covers it;
//! - Data End (op 0x0F) is the last record of the data section.

mod scan;
mod tail;

pub(crate) use tail::Tail;

use crate::error::RecordError;
use scan::{indexed_messages, next_chunk, walk};
use std::collections::HashSet;
use std::fmt;
use std::io::{Read, Seek, SeekFrom};

/// A stretch of the file that was skipped as damaged.
#[derive(Debug)]
pub struct SkippedRegion {
    /// Byte offset of the record that could not be read.
    pub start: u64,
    /// Byte offset where reading went on (a chunk that reads whole, the data end), or the
    /// file's length.
    pub end: u64,
    /// Log times of the first and last message lost, when the header of each lost chunk was
    /// readable (or the summary's index of it).
    pub log_times: Option<(u64, u64)>,
    /// Messages lost, when message indexes (or the summary) account for all of the region.
    pub messages_lost: Option<u64>,
    /// What was wrong at `start`.
    pub error: RecordError,
}

/// What a salvaging read skipped, and what it kept.
#[derive(Debug)]
pub struct SalvageReport {
    /// The damaged regions, in file order.
    pub regions: Vec<SkippedRegion>,
    /// Messages read from the rest of the file, on every channel.
    pub messages_read: u64,
}

impl fmt::Display for SkippedRegion {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "bytes {}..{} skipped, ", self.start, self.end)?;
        match self.messages_lost {
            Some(n) => write!(f, "{n} messages lost")?,
            None => write!(f, "an unknown number of messages lost")?,
        }
        match self.log_times {
            Some((a, b)) => write!(f, " (logged {a}..={b} ns)")?,
            None => write!(f, " (log times unknown)")?,
        }
        write!(f, ": {}", self.error)
    }
}

impl fmt::Display for SalvageReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} damaged region(s) skipped, {} messages read",
            self.regions.len(),
            self.messages_read
        )?;
        for region in &self.regions {
            write!(f, "; {region}")?;
        }
        Ok(())
    }
}

fn widen(span: Option<(u64, u64)>, (a, b): (u64, u64)) -> Option<(u64, u64)> {
    Some(span.map_or((a, b), |(x, y)| (x.min(a), y.max(b))))
}

/// A salvaging read's state: the file's tail, the regions skipped, the chunks read.
#[derive(Debug)]
pub(crate) struct Salvage {
    pub tail: Tail,
    regions: Vec<SkippedRegion>,
    /// Offsets of the chunks read whole, and of the summary's chunks counted as lost.
    read_chunks: HashSet<u64>,
    counted: HashSet<u64>,
}

impl Salvage {
    pub fn new(tail: Tail) -> Self {
        Self {
            tail,
            regions: Vec::new(),
            read_chunks: HashSet::new(),
            counted: HashSet::new(),
        }
    }

    /// The chunk at `offset` was read whole.
    pub fn chunk_read(&mut self, offset: u64) {
        self.read_chunks.insert(offset);
    }

    /// Skips the damage found at `start` (`error`), `past_data` when the data section was
    /// read through before it. Returns where reading goes on, with `file` there; None when
    /// nothing after it can be read.
    pub fn skip<R: Read + Seek>(
        &mut self,
        file: &mut R,
        len: u64,
        start: u64,
        past_data: bool,
        error: RecordError,
    ) -> Option<u64> {
        let past_data = past_data || self.tail.data_end.is_some_and(|d| start >= d);
        let until = self.tail.data_end.filter(|&d| d > start).unwrap_or(len);
        // After a read failed, nothing more can be trusted to read.
        let readable = !matches!(error, RecordError::Io { .. });
        let resume = (readable && !past_data && start < len)
            .then(|| match next_chunk(file, start + 1, until) {
                Ok(Some(chunk)) => Some(chunk),
                Ok(None) => (until < len).then_some(until),
                Err(_) => None,
            })
            .flatten();
        let mut end = resume.unwrap_or(len);
        let (log_times, mut messages_lost) = if past_data {
            (None, Some(0))
        } else if start == end {
            // The file ends where a record should start: what was never written is unknown.
            (None, None)
        } else {
            self.lost(file, start, end)
        };
        // Last: counting what was lost reads elsewhere in the file.
        let resume = resume.filter(|&at| file.seek(SeekFrom::Start(at)).is_ok());
        if resume.is_none() && end < len {
            (end, messages_lost) = (len, None);
        }
        self.regions.push(SkippedRegion {
            start,
            end,
            log_times,
            messages_lost,
            error,
        });
        resume
    }

    /// What the region `start..end` held: from the summary's chunk indexes when it was
    /// readable, else from the region's own records.
    fn lost<R: Read + Seek>(
        &mut self,
        file: &mut R,
        start: u64,
        end: u64,
    ) -> (Option<(u64, u64)>, Option<u64>) {
        let Some(summary) = &self.tail.summary else {
            return walk(file, start, end);
        };
        let (mut times, mut count) = (None, Some(0u64));
        for c in &summary.chunks {
            let at = c.chunk_start_offset;
            let overlaps = at < end && at.saturating_add(c.chunk_length) > start;
            if !overlaps || self.read_chunks.contains(&at) || !self.counted.insert(at) {
                continue;
            }
            if (c.message_start_time, c.message_end_time) != (0, 0) {
                times = widen(times, (c.message_start_time, c.message_end_time));
            }
            count = count.zip(indexed_messages(file, c)).map(|(a, b)| a + b);
        }
        (times, count)
    }

    /// The report, once the reader has ended having read `messages_read` messages (`ended`).
    pub fn report(mut self, messages_read: u64, ended: bool) -> SalvageReport {
        // The statistics count every message of the file: what was neither read nor counted
        // lost elsewhere was lost in the one region that could not be counted.
        let total = self.tail.summary.as_ref().and_then(|s| s.message_count);
        let unknown: Vec<usize> = (0..self.regions.len())
            .filter(|&i| self.regions[i].messages_lost.is_none())
            .collect();
        if let (true, Some(total), &[i]) = (ended, total, unknown.as_slice()) {
            let known: u64 = self.regions.iter().filter_map(|r| r.messages_lost).sum();
            self.regions[i].messages_lost = total
                .checked_sub(messages_read)
                .and_then(|n| n.checked_sub(known));
        }
        SalvageReport {
            regions: self.regions,
            messages_read,
        }
    }
}
