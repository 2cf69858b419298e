//! What the bridge's tests share.

#![allow(dead_code)]

use mbot_runtime::msg::{Command, CommandKind};

pub use mbot_testkit::free_port;

/// A command as a sender makes it, stamped on its own clock (5 ns).
pub fn command(kind: CommandKind, seq: u32) -> Command {
    Command {
        stamp_ns: 5,
        kind: kind as u32,
        seq,
    }
}
