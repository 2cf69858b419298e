//! Commands to a running robot from another process, and their acknowledgements.

use super::{assert_no_padding, describe_fmt, read_name, Message};
use iceoryx2::prelude::ZeroCopySend;

/// What a [`Command`] asks for (stored as `u32` on the wire).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum CommandKind {
    /// Stop where it stands: drop the path, end teleoperation, pause exploration.
    Stop = 0,
    /// Resume (or begin) exploring.
    ExploreStart = 1,
    /// Pause exploring; the robot stops.
    ExploreStop = 2,
    /// Global localization starts over from an unknown start.
    Localize = 3,
}

impl CommandKind {
    pub fn from_wire(v: u32) -> Option<Self> {
        match v {
            0 => Some(Self::Stop),
            1 => Some(Self::ExploreStart),
            2 => Some(Self::ExploreStop),
            3 => Some(Self::Localize),
            _ => None,
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            Self::Stop => "stop",
            Self::ExploreStart => "explore start",
            Self::ExploreStop => "explore stop",
            Self::Localize => "localize",
        }
    }
}

/// One command. `seq` is chosen by the sender, and acknowledgements carry it back.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("mbot::Command")]
pub struct Command {
    pub stamp_ns: u64,
    /// A [`CommandKind`] as `u32`.
    pub kind: u32,
    pub seq: u32,
}
assert_no_padding!(Command, 16);

impl Command {
    pub fn kind(&self) -> Option<CommandKind> {
        CommandKind::from_wire(self.kind)
    }
}

/// What an actor did with a command (stored as `u32` on the wire).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum CommandOutcome {
    /// Not a command this actor takes.
    Ignored = 0,
    /// Done.
    Obeyed = 1,
    /// A kind this build does not know (a newer sender).
    UnknownKind = 2,
}

impl CommandOutcome {
    pub fn from_wire(v: u32) -> Option<Self> {
        match v {
            0 => Some(Self::Ignored),
            1 => Some(Self::Obeyed),
            2 => Some(Self::UnknownKind),
            _ => None,
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            Self::Ignored => "ignored",
            Self::Obeyed => "obeyed",
            Self::UnknownKind => "unknown_kind",
        }
    }
}

/// An actor's answer to one command: every actor that reads commands answers each one.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("mbot::CommandAck")]
pub struct CommandAck {
    pub stamp_ns: u64,
    /// The command's `seq` and `kind`, as received.
    pub seq: u32,
    pub kind: u32,
    /// A [`CommandOutcome`] as `u32`.
    pub outcome: u32,
    pub _reserved: u32,
    /// The answering actor's name in the schedule, NUL-padded.
    pub actor: [u8; 32],
}
assert_no_padding!(CommandAck, 8 + 16 + 32);

impl CommandAck {
    pub fn actor(&self) -> &str {
        read_name(&self.actor)
    }

    pub fn outcome(&self) -> Option<CommandOutcome> {
        CommandOutcome::from_wire(self.outcome)
    }
}

unsafe impl Message for Command {
    fn describe(&self, out: &mut String) {
        match self.kind() {
            Some(k) => describe_fmt(
                out,
                format_args!("t={} kind={} seq={}", self.stamp_ns, k.as_str(), self.seq),
            ),
            None => describe_fmt(
                out,
                format_args!("t={} kind={}? seq={}", self.stamp_ns, self.kind, self.seq),
            ),
        }
    }
    fn stamp_ns(&self) -> u64 {
        self.stamp_ns
    }
}

unsafe impl Message for CommandAck {
    fn describe(&self, out: &mut String) {
        describe_fmt(
            out,
            format_args!(
                "t={} seq={} kind={} actor={} outcome={}",
                self.stamp_ns,
                self.seq,
                CommandKind::from_wire(self.kind).map_or("?", CommandKind::as_str),
                self.actor(),
                self.outcome().map_or("?", CommandOutcome::as_str)
            ),
        );
    }
    fn stamp_ns(&self) -> u64 {
        self.stamp_ns
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kinds_and_outcomes_round_trip_through_the_wire() {
        for v in 0..4 {
            assert_eq!(CommandKind::from_wire(v).unwrap() as u32, v);
        }
        assert!(CommandKind::from_wire(4).is_none());
        assert!(CommandKind::from_wire(u32::MAX).is_none());
        for v in 0..3 {
            assert_eq!(CommandOutcome::from_wire(v).unwrap() as u32, v);
        }
        assert!(CommandOutcome::from_wire(3).is_none());
        let unknown = Command {
            stamp_ns: 1,
            kind: 9,
            seq: 4,
        };
        assert_eq!(unknown.kind(), None);
        let mut line = String::new();
        unknown.describe(&mut line);
        assert_eq!(line, "t=1 kind=9? seq=4");
    }
}
