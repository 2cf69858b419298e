//! # mbot-record
//!
//! Recording the stack's topics into MCAP files, and replaying them bit for bit.
//!
//! Each recorded topic gets two channels:
//!
//! - `/<topic>`, JSON (`json` messages, `jsonschema` schemas) for viewers such as Foxglove:
//!   Foxglove's well-known schemas where one fits (`foxglove.LaserScan` for the scan,
//!   `foxglove.PoseInFrame` for the poses, `foxglove.Grid` for the map, and
//!   `foxglove.FrameTransform` map -> base_link on `/tf` from the pose), one of our own
//!   (`mbot.<Type>`) for the rest. See [`json`].
//! - `/raw/<topic>`, the wire type's `#[repr(C)]` bytes exactly as they were in shared memory
//!   (message encoding `mbot-raw`), with a schema named after the type that describes its
//!   size and field layout. Replay reads only these, and refuses a layout that differs from
//!   the running build's. See [`layout`].
//!
//! Log times are the recorder's clock when it took the sample off the topic: CLOCK_MONOTONIC
//! (the clock of the daemon's stamps) for `mbot record`, simulated time for a recorder inside
//! a lockstep run. The publish time is the sample's own stamp.
//!
//! [`writer::Recorder`] taps topics and writes them on the caller's thread (a monitor, a
//! lockstep run); [`background::BackgroundRecorder`] does it on two low-priority threads
//! behind a bounded queue that drops and counts rather than grow (the daemon's `--record`).
//! [`writer::McapWriter`] flushes the current chunk at least once a second; [`reader::McapReader`] reads a file from its start
//! without needing its summary, naming the byte offset of any damage, or with [`salvage`]
//! reads past it and reports what it skipped;
//! [`replay::Recording`] checks a file and streams its raw samples; the [`actor`]
//! `mcap_replay` publishes them in a schedule; [`check::TopicCheck`] compares what a replay
//! publishes with what was recorded.

pub mod actor;
pub mod background;
pub mod check;
pub mod codec;
pub mod error;
pub mod json;
pub mod layout;
pub mod reader;
pub mod replay;
pub mod salvage;
pub mod writer;

pub use background::{BackgroundRecorder, QueueLimits, TopicCount};
pub use codec::{TopicCodec, DEFAULT_REPLAY_TOPICS};
pub use error::RecordError;
pub use replay::Recording;
pub use salvage::{SalvageReport, SkippedRegion};
pub use writer::{McapWriter, Recorder};

/// Registers the `mcap_replay` actor.
pub fn register(registry: &mut mbot_runtime::ActorRegistry) {
    registry.register("mcap_replay", actor::build_mcap_replay);
}
