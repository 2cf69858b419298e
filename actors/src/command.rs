//! Commands from another process (`mbot stop`, `mbot explore`, `mbot localize`), as the
//! actors that take them read them: each command is answered on `command_ack`, so the
//! sender knows which actor did what.
//!
//! Reading a command neither allocates nor blocks: the ack is written in place, with the
//! actor's name copied once when the inbox is built. A kind this build does not know (a
//! newer sender) is answered as such and counted, never obeyed.

use mbot_runtime::msg::{write_name, Command, CommandAck, CommandKind, CommandOutcome};
use mbot_runtime::{topics, Bus, BusError, Publisher, Subscriber};

/// One actor's subscription to commands, with the publisher of its answers.
pub struct CommandInbox {
    commands: Subscriber<Command>,
    acks: Publisher<CommandAck>,
    actor: [u8; 32],
    unknown_kinds: u64,
}

impl CommandInbox {
    /// The inbox of the actor `actor` (its name in the schedule, which the answers carry).
    pub fn new(bus: &Bus, actor: &str) -> Result<Self, BusError> {
        let mut name = [0u8; 32];
        write_name(&mut name, actor);
        Ok(Self {
            commands: bus.subscriber(topics::COMMAND)?,
            acks: bus.publisher(topics::COMMAND_ACK)?,
            actor: name,
            unknown_kinds: 0,
        })
    }

    /// Takes every queued command in order; `obey` does what the actor does for a kind and
    /// says whether it took it. Each command is answered.
    pub fn take(
        &mut self,
        now_ns: u64,
        mut obey: impl FnMut(CommandKind) -> bool,
    ) -> Result<(), BusError> {
        while let Some(command) = self.commands.receive()? {
            let outcome = match command.kind() {
                Some(kind) if obey(kind) => CommandOutcome::Obeyed,
                Some(_) => CommandOutcome::Ignored,
                None => {
                    self.unknown_kinds += 1;
                    CommandOutcome::UnknownKind
                }
            };
            let actor = self.actor;
            self.acks.publish_with(|ack| {
                *ack = CommandAck {
                    stamp_ns: now_ns,
                    seq: command.seq,
                    kind: command.kind,
                    outcome: outcome as u32,
                    _reserved: 0,
                    actor,
                };
            })?;
        }
        Ok(())
    }

    /// Commands of a kind this build does not know, received so far.
    pub fn unknown_kinds(&self) -> u64 {
        self.unknown_kinds
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mbot_runtime::Transport;

    #[test]
    fn known_kinds_are_obeyed_or_ignored_and_unknown_ones_counted_and_answered() {
        let robot = format!("inbox-{}", std::process::id());
        let bus = Bus::new(Transport::Local, &robot, "test").unwrap();
        let mut inbox = CommandInbox::new(&bus, "explorer").unwrap();
        let sender = bus.publisher(topics::COMMAND).unwrap();
        let answers = bus.subscriber(topics::COMMAND_ACK).unwrap();
        for (kind, seq) in [(CommandKind::ExploreStop as u32, 7), (42, 8), (3, 9)] {
            sender
                .publish(&Command {
                    stamp_ns: 1,
                    kind,
                    seq,
                })
                .unwrap();
        }
        let mut seen = Vec::new();
        inbox
            .take(100, |kind| {
                seen.push(kind);
                kind == CommandKind::ExploreStop
            })
            .unwrap();
        // The unknown kind never reaches the actor.
        assert_eq!(seen, [CommandKind::ExploreStop, CommandKind::Localize]);
        assert_eq!(inbox.unknown_kinds(), 1);
        let mut acks = Vec::new();
        while let Some(a) = answers.receive().unwrap() {
            acks.push((
                a.seq,
                a.kind,
                a.outcome(),
                a.actor().to_string(),
                a.stamp_ns,
            ));
        }
        assert_eq!(
            acks,
            [
                (7, 2, Some(CommandOutcome::Obeyed), "explorer".into(), 100),
                (
                    8,
                    42,
                    Some(CommandOutcome::UnknownKind),
                    "explorer".into(),
                    100
                ),
                (9, 3, Some(CommandOutcome::Ignored), "explorer".into(), 100),
            ]
        );
        // Nothing queued: nothing answered.
        inbox.take(200, |_| panic!("no command")).unwrap();
        assert!(answers.receive().unwrap().is_none());
    }
}
