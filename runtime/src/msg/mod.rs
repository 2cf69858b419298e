//! Wire types: fixed-size `#[repr(C)]` payloads that live in iceoryx2 shared memory.
//!
//! Every type here is plain old data without padding, built only from integers, floats and
//! arrays of them, so every bit pattern is a valid value. That is what lets a publisher hand
//! out a loaned shared-memory slot as `&mut T` and have the actor write its fields in place
//! (see [`crate::bus::Publisher::publish_with`]): iceoryx2 zero-fills a data segment when it
//! creates it, and after that a slot only ever holds an older sample of the same type.
//! Padding would break that argument, so each type's size is asserted at compile time.

mod bench;
mod command;
mod exploration;
pub mod inbound;
mod localization;
mod maps;
mod motion;
mod sensors;
mod slam;
mod telemetry;

pub use bench::{BenchLarge, BenchMedium, BenchPayload, BenchSmall};
pub use command::{Command, CommandAck, CommandKind, CommandOutcome};
pub use exploration::{ExplorationState, ExplorationStatus};
pub use localization::{LocalizationState, LocalizationStatus};
pub use maps::{MapTile, Particle, Particles, MAX_PARTICLES, TILE_CELLS, TILE_SIDE};
pub use motion::{MotorPwm, Path, Pose2D, TeleopTwist, Twist, WheelSpeeds, MAX_PATH_POSES};
pub use sensors::{EncoderTicks, ImuSample, LidarScan, MAX_SCAN_BEAMS};
pub use slam::{
    health_reason, GraphNode, SlamGraph, SlamHealth, SlamNode, MAX_GRAPH_NODES, MAX_NODE_POINTS,
};
pub use telemetry::{ExecutorStats, RuntimeEvent, RuntimeEventKind, TriggerKind};

use core::fmt::Write;

/// A payload that can travel on a topic.
///
/// # Safety
/// Implementors must be `#[repr(C)]`, contain no padding, no pointers and no references, and
/// accept every bit pattern as a valid value (integers, floats and arrays of them only).
pub unsafe trait Message:
    iceoryx2::prelude::ZeroCopySend + Copy + core::fmt::Debug + 'static
{
    /// Writes a one-line human summary (for `mbot monitor echo`), without the bulk arrays.
    fn describe(&self, out: &mut String);

    /// The sample's timestamp in nanoseconds on the publisher's clock.
    fn stamp_ns(&self) -> u64;
}

/// Copies `name` into a fixed, NUL-padded byte field (truncating at a char boundary).
pub fn write_name(field: &mut [u8], name: &str) {
    field.fill(0);
    let mut end = name.len().min(field.len());
    while !name.is_char_boundary(end) {
        end -= 1;
    }
    field[..end].copy_from_slice(&name.as_bytes()[..end]);
}

/// Reads a NUL-padded byte field written by [`write_name`].
pub fn read_name(field: &[u8]) -> &str {
    let end = field.iter().position(|&b| b == 0).unwrap_or(field.len());
    core::str::from_utf8(&field[..end]).unwrap_or("<invalid utf-8>")
}

pub(crate) fn describe_fmt(out: &mut String, args: core::fmt::Arguments<'_>) {
    let _ = out.write_fmt(args);
}

/// Asserts at compile time that a wire type has exactly the size of its fields (no padding).
macro_rules! assert_no_padding {
    ($t:ty, $size:expr) => {
        const _: () = assert!(core::mem::size_of::<$t>() == $size, "wire type has padding");
    };
}
pub(crate) use assert_no_padding;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_truncate_at_char_boundaries() {
        let mut field = [0u8; 8];
        write_name(&mut field, "control");
        assert_eq!(read_name(&field), "control");
        write_name(&mut field, "größenwahn");
        assert_eq!(read_name(&field), "größen");
        // 'ö' would straddle the end of the field: it is dropped whole.
        write_name(&mut field, "aaaaaaaö");
        assert_eq!(read_name(&field), "aaaaaaa");
        write_name(&mut field, "");
        assert_eq!(read_name(&field), "");
    }
}
