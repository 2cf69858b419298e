//! Which commands the network may give: each name the operator lets in opens one topic
//! (and, on the `command` topic, some of its kinds). Everything else is refused.

use crate::error::BridgeError;
use mbot_runtime::msg::{Command, CommandKind};
use mbot_runtime::topics;

/// A command a robot's operator can let in from the network.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RemoteCommand {
    /// `mbot goal`: the `goal` topic.
    Goal,
    /// `mbot drive`: the `teleop` topic.
    Drive,
    /// `mbot stop`.
    Stop,
    /// `mbot explore start|stop`.
    Explore,
    /// `mbot localize`.
    Localize,
}

pub const ALL: [RemoteCommand; 5] = [
    RemoteCommand::Goal,
    RemoteCommand::Drive,
    RemoteCommand::Stop,
    RemoteCommand::Explore,
    RemoteCommand::Localize,
];

impl RemoteCommand {
    pub fn name(self) -> &'static str {
        match self {
            Self::Goal => "goal",
            Self::Drive => "drive",
            Self::Stop => "stop",
            Self::Explore => "explore",
            Self::Localize => "localize",
        }
    }

    /// The topic it arrives on.
    pub fn topic(self) -> &'static str {
        match self {
            Self::Goal => topics::GOAL.name,
            Self::Drive => topics::TELEOP.name,
            Self::Stop | Self::Explore | Self::Localize => topics::COMMAND.name,
        }
    }

    /// The command name that a sample on `topic` needs; `None` for a topic that takes none.
    pub fn needed(topic: &str, raw: &[u8]) -> Option<Self> {
        if topic == topics::GOAL.name {
            return Some(Self::Goal);
        }
        if topic == topics::TELEOP.name {
            return Some(Self::Drive);
        }
        if topic != topics::COMMAND.name || raw.len() != size_of::<Command>() {
            return None;
        }
        let kind = u32::from_le_bytes(raw[8..12].try_into().ok()?);
        match CommandKind::from_wire(kind)? {
            CommandKind::Stop => Some(Self::Stop),
            CommandKind::ExploreStart | CommandKind::ExploreStop => Some(Self::Explore),
            CommandKind::Localize => Some(Self::Localize),
        }
    }
}

/// Parses a list of command names (`goal,drive`); `none` or empty lets nothing in.
pub fn parse_list<S: AsRef<str>>(names: &[S]) -> Result<Vec<RemoteCommand>, BridgeError> {
    let mut out = Vec::new();
    for name in names.iter().flat_map(|n| n.as_ref().split(',')) {
        let name = name.trim();
        if name.is_empty() || name == "none" {
            continue;
        }
        let Some(c) = ALL.iter().find(|c| c.name() == name) else {
            return Err(BridgeError::UnknownCommand {
                name: name.to_string(),
                known: ALL.map(|c| c.name()).join(", "),
            });
        };
        if !out.contains(c) {
            out.push(*c);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use mbot_record::layout::as_bytes;

    #[test]
    fn names_parse_into_commands_and_typos_are_refused() {
        let list = parse_list(&["goal, stop", "goal"]).unwrap();
        assert_eq!(list, [RemoteCommand::Goal, RemoteCommand::Stop]);
        assert!(parse_list(&["none"]).unwrap().is_empty());
        let err = parse_list(&["gaol"]).unwrap_err().to_string();
        assert!(err.contains("'gaol'") && err.contains("explore"), "{err}");
    }

    #[test]
    fn a_command_sample_needs_the_name_of_its_kind() {
        let command = |kind: CommandKind| Command {
            stamp_ns: 1,
            kind: kind as u32,
            seq: 2,
        };
        let needed = |c: Command| RemoteCommand::needed("command", as_bytes(&c));
        assert_eq!(
            needed(command(CommandKind::Stop)),
            Some(RemoteCommand::Stop)
        );
        assert_eq!(
            needed(command(CommandKind::ExploreStop)),
            Some(RemoteCommand::Explore)
        );
        assert_eq!(
            needed(command(CommandKind::Localize)),
            Some(RemoteCommand::Localize)
        );
        let unknown = Command {
            kind: 99,
            ..command(CommandKind::Stop)
        };
        assert_eq!(needed(unknown), None);
        assert_eq!(
            RemoteCommand::needed("goal", &[]),
            Some(RemoteCommand::Goal)
        );
        assert_eq!(RemoteCommand::needed("pose", &[0; 40]), None);
    }
}
