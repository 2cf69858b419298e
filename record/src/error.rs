//! What can go wrong recording and replaying.

use mbot_runtime::BusError;
use std::path::PathBuf;

/// A failure of the recorder or of the replay, naming the file and, for a damaged file, the
/// byte offset of the record where reading stopped.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: cannot write the MCAP file: {source}")]
    Write {
        path: PathBuf,
        source: mcap::McapError,
    },
    #[error("{path}: not an MCAP file (byte 0 does not start with the MCAP magic)")]
    NotMcap { path: PathBuf },
    /// The file ends in the middle of a record, or without the footer a finished recording
    /// has: a recorder that was killed, a copy that was cut short.
    #[error("{path}: truncated at byte {offset}: {reason}")]
    Truncated {
        path: PathBuf,
        offset: u64,
        reason: String,
    },
    /// A record that cannot be read: bad length, bad CRC, undecodable chunk.
    #[error("{path}: corrupt record at byte {offset}: {reason}")]
    Corrupt {
        path: PathBuf,
        offset: u64,
        reason: String,
    },
    /// The raw bytes were written by a build whose wire type differs from this one's.
    #[error("{path}: topic '{topic}' was recorded with another layout of {type_name} ({recorded}); this build has {current}")]
    Layout {
        path: PathBuf,
        topic: String,
        type_name: String,
        recorded: String,
        current: String,
    },
    #[error("{path}: no recorded raw channel for topic '{topic}' (recorded: {recorded})")]
    NotRecorded {
        path: PathBuf,
        topic: String,
        recorded: String,
    },
    #[error("unknown topic '{topic}' (known: {known})")]
    UnknownTopic { topic: String, known: String },
    #[error("{path}: raw sample of '{topic}' at byte {offset} has {got} bytes, {type_name} has {expected}")]
    SampleSize {
        path: PathBuf,
        topic: String,
        type_name: String,
        offset: u64,
        got: usize,
        expected: usize,
    },
    #[error("cannot encode a sample as JSON: {0}")]
    Json(#[from] serde_json::Error),
    #[error(transparent)]
    Bus(#[from] BusError),
}
