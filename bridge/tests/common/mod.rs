//! What the bridge's tests share.

#![allow(dead_code)]

use mbot_runtime::msg::{Command, CommandKind};

/// A port nothing listens on now (the kernel's choice, released at once).
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A command as a sender makes it, stamped on its own clock (5 ns).
pub fn command(kind: CommandKind, seq: u32) -> Command {
    Command {
        stamp_ns: 5,
        kind: kind as u32,
        seq,
    }
}
