//! What can go wrong between a robot and the network.

use mbot_runtime::BusError;

/// A failure of the bridge or of a remote monitor, saying what and where.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    #[error(transparent)]
    Bus(#[from] BusError),
    #[error(transparent)]
    Record(#[from] mbot_record::RecordError),
    #[error("zenoh: {what}: {reason}")]
    Zenoh { what: String, reason: String },
    #[error("bridge config: key 'bridge.{key}': {message}")]
    Config { key: String, message: String },
    #[error("unknown command '{name}' (known: {known})")]
    UnknownCommand { name: String, known: String },
    #[error("{0}")]
    Remote(String),
}

impl BridgeError {
    pub(crate) fn zenoh(what: impl Into<String>, reason: impl core::fmt::Display) -> Self {
        Self::Zenoh {
            what: what.into(),
            reason: reason.to_string(),
        }
    }
}

/// Why bytes from the network are not a sample of the topic they came on.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    #[error("{len} bytes, shorter than the {header}-byte header")]
    Short { len: usize, header: usize },
    #[error("bytes 0..4 are {found:02x?}, not the frame magic \"MBOT\"")]
    Magic { found: [u8; 4] },
    #[error("wire version {found} at byte 4, this build speaks version {ours}")]
    Version { found: u16, ours: u16 },
    #[error("schema {found:#018x} at byte 8 is not this build's {ours:#018x} for {type_name} (the two builds disagree on its layout)")]
    Schema {
        found: u64,
        ours: u64,
        type_name: &'static str,
    },
    #[error("payload of {found} bytes (header says {declared}), {type_name} takes {ours}")]
    Length {
        found: usize,
        declared: usize,
        ours: usize,
        type_name: &'static str,
    },
    #[error("no topic '{0}' in this build")]
    UnknownTopic(String),
}
