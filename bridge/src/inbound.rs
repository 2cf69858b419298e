//! Network to robot: commands arrive as queries on `mbot/<robot>/@in/<topic>`, so each
//! sender hears back whether its command was let in. Only the command names the robot's
//! operator allowed reach the robot's topics; everything else is refused, counted and
//! answered with why. Nothing else from the network is ever published on the robot.

use crate::commands::RemoteCommand;
use crate::error::BridgeError;
use crate::wire;
use mbot_record::codec::{self, Player};
use mbot_runtime::bus::{Bus, Transport};
use mbot_runtime::clock::monotonic_ns;
use mbot_runtime::{discovery, topics};
use serde_json::json;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::Receiver;
use std::time::Duration;
use zenoh::query::Query;
use zenoh::Wait;

/// Counts of what the network asked for.
#[derive(Debug, Default)]
pub struct InboundCounts {
    pub accepted: AtomicU64,
    pub refused: AtomicU64,
}

/// What became of one query.
enum Verdict {
    Accepted {
        command: RemoteCommand,
        readers: usize,
        stamp_ns: u64,
    },
    Refused(String),
}

struct Gate {
    robot: String,
    allowed: Vec<RemoteCommand>,
    bus: Bus,
    /// Per topic of [`codec::ALL`], a publisher for the allowed command topics only.
    players: Vec<Option<Box<dyn Player>>>,
}

impl Gate {
    fn open(robot: &str, allowed: &[RemoteCommand]) -> Result<Self, BridgeError> {
        let bus = Bus::new(
            Transport::Ipc,
            robot,
            &format!("bridge-in-{}", std::process::id()),
        )?;
        let mut players: Vec<Option<Box<dyn Player>>> = Vec::new();
        for c in codec::ALL {
            let wanted = allowed.iter().any(|a| a.topic() == c.name);
            players.push(if wanted {
                Some((c.open_player)(&bus)?)
            } else {
                None
            });
        }
        Ok(Self {
            robot: robot.to_string(),
            allowed: allowed.to_vec(),
            bus,
            players,
        })
    }

    fn allowed_list(&self) -> String {
        if self.allowed.is_empty() {
            "none".to_string()
        } else {
            self.allowed
                .iter()
                .map(|c| c.name())
                .collect::<Vec<_>>()
                .join(", ")
        }
    }

    fn judge(&self, topic_name: &str, payload: &[u8]) -> Verdict {
        let robot = &self.robot;
        let Some(topic) = wire::topic_index(topic_name) else {
            return Verdict::Refused(format!("robot '{robot}' has no topic '{topic_name}'"));
        };
        let raw = match wire::decode(topic, payload) {
            Ok((_, raw)) => raw,
            Err(e) => return Verdict::Refused(format!("'{topic_name}': {e}")),
        };
        let Some(command) = RemoteCommand::needed(topic_name, raw) else {
            return Verdict::Refused(format!(
                "robot '{robot}' takes nothing on '{topic_name}' from the network"
            ));
        };
        if !self.allowed.contains(&command) {
            return Verdict::Refused(format!(
                "robot '{robot}' does not let '{}' in from the network (allowed: {}; its \
                 operator opens a command with `mbot bridge --allow-commands {}`)",
                command.name(),
                self.allowed_list(),
                command.name()
            ));
        }
        // The same check as every other way in: no NaN or infinity reaches the robot.
        if let Err(e) = mbot_runtime::msg::inbound::check_raw(topic_name, raw) {
            return Verdict::Refused(format!("'{topic_name}': {e}"));
        }
        let Some(player) = &self.players[topic] else {
            return Verdict::Refused(format!("'{topic_name}' is not open"));
        };
        // Stamped on the robot's clock: the sender's monotonic clock means nothing here.
        let mut stamped = raw.to_vec();
        let stamp_ns = monotonic_ns();
        stamped[..8].copy_from_slice(&stamp_ns.to_le_bytes());
        match player.publish(&stamped) {
            Ok(true) => Verdict::Accepted {
                command,
                readers: self.readers(topic_name),
                stamp_ns,
            },
            Ok(false) => Verdict::Refused(format!("'{topic_name}': wrong payload size")),
            Err(e) => Verdict::Refused(format!("cannot publish on the robot: {e}")),
        }
    }

    /// How many readers of the topic run in the robot's daemon (0 when none runs).
    fn readers(&self, topic_name: &str) -> usize {
        let Ok(daemons) = discovery::running_daemons() else {
            return 0;
        };
        let Some(&(_, pid)) = daemons.iter().find(|(r, _)| *r == self.robot) else {
            return 0;
        };
        let pids = match topic_name {
            "goal" => self.bus.subscriber_pids(topics::GOAL),
            "teleop" => self.bus.subscriber_pids(topics::TELEOP),
            _ => self.bus.subscriber_pids(topics::COMMAND),
        };
        pids.map_or(0, |p| p.iter().filter(|&&p| p == pid).count())
    }
}

/// The inbound thread's body: answers every query until `stop`.
pub fn run(
    robot: &str,
    allowed: &[RemoteCommand],
    queries: &Receiver<Query>,
    counts: &InboundCounts,
    stop: &AtomicBool,
) -> Result<(), BridgeError> {
    let gate = Gate::open(robot, allowed)?;
    while !stop.load(Ordering::Acquire) {
        let Ok(query) = queries.recv_timeout(Duration::from_millis(100)) else {
            continue;
        };
        let topic_name = query.key_expr().as_str().rsplit('/').next().unwrap_or("");
        let payload = query
            .payload()
            .map(|p| p.to_bytes().into_owned())
            .unwrap_or_default();
        let answer = match gate.judge(topic_name, &payload) {
            Verdict::Accepted {
                command,
                readers,
                stamp_ns,
            } => {
                counts.accepted.fetch_add(1, Ordering::Relaxed);
                let reply = json!({
                    "accepted": command.name(),
                    "readers": readers,
                    "stamp_ns": stamp_ns,
                });
                query
                    .reply(query.key_expr().clone(), reply.to_string())
                    .wait()
            }
            Verdict::Refused(why) => {
                counts.refused.fetch_add(1, Ordering::Relaxed);
                tracing::warn!("bridge: refused from the network: {why}");
                query.reply_err(why).wait()
            }
        };
        if let Err(e) = answer {
            tracing::warn!("bridge: cannot answer a command query: {e}");
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use mbot_record::layout::RawLayout;
    use mbot_runtime::msg::{Command, Pose2D, TeleopTwist};

    #[test]
    fn every_command_type_begins_with_its_stamp() {
        for fields in [Command::fields(), Pose2D::fields(), TeleopTwist::fields()] {
            assert_eq!(
                (fields[0].name, fields[0].offset, fields[0].size),
                ("stamp_ns", 0, 8)
            );
        }
    }
}
