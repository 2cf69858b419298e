//! The `mcap_replay` actor: publishes a recording's raw samples on their topics at their
//! recorded times, as the driver published them live. On a fixed-rate executor in lockstep,
//! a tick at time t publishes every sample logged up to t since the recording's start, in
//! recorded order, before the executors that those topics wake run: what they see is what
//! they saw when it was recorded.

use crate::codec::Player;
use crate::replay::{replay_topics, Playback, Recording, Replayed};
use mbot_runtime::actor::{Actor, ActorError, BuildContext, TickContext};
use mbot_runtime::config::{Invalid, Validate};
use serde::Deserialize;
use std::path::PathBuf;

/// `[params.mcap_replay]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Params {
    /// The MCAP file written by `mbot record`.
    file: PathBuf,
    /// Topics to publish (default: the driver's, the odometry and the ground truth).
    #[serde(default)]
    topics: Vec<String>,
    /// Replay what reads of a damaged file, skipping the damage, instead of refusing it.
    #[serde(default)]
    salvage: bool,
}

impl Validate for Params {
    // The file and the topics are checked when the recording is opened, at build.
    fn validate(&self) -> Result<(), Invalid> {
        Ok(())
    }
}

struct McapReplay {
    playback: Playback,
    players: Vec<(&'static str, Box<dyn Player>)>,
    start_log_ns: u64,
    epoch_ns: Option<u64>,
    next: Option<Replayed>,
    finished: bool,
}

fn failed(e: impl ToString) -> ActorError {
    ActorError::Failed(e.to_string())
}

/// Makes the `mcap_replay` actor: reads the file through once, opens a publisher per topic.
pub fn build_mcap_replay(ctx: &mut BuildContext) -> Result<Box<dyn Actor>, ActorError> {
    let p: Params = ctx.params()?;
    let invalid = |reason: String| ActorError::Params {
        actor: ctx.actor.to_string(),
        reason,
    };
    let topics = replay_topics(&p.topics).map_err(|e| invalid(e.to_string()))?;
    let recording = Recording::open(&p.file, p.salvage).map_err(|e| invalid(e.to_string()))?;
    if let Some(damage) = recording.damage() {
        tracing::warn!("replaying past damage: {damage}");
    }
    let playback = recording
        .play(&topics)
        .map_err(|e| invalid(e.to_string()))?;
    let mut players = Vec::new();
    for codec in &topics {
        players.push((codec.name, (codec.open_player)(ctx.bus)?));
    }
    tracing::info!(
        file = %p.file.display(),
        messages = recording.messages(),
        duration_s = recording.duration_ns() as f64 * 1e-9,
        "replaying"
    );
    Ok(Box::new(McapReplay {
        playback,
        players,
        start_log_ns: recording.first_log_time().unwrap_or(0),
        epoch_ns: None,
        next: None,
        finished: false,
    }))
}

impl Actor for McapReplay {
    fn name(&self) -> &str {
        "mcap_replay"
    }

    fn tick(&mut self, ctx: &TickContext) -> Result<(), ActorError> {
        let now = ctx.now_ns();
        // The replay's time zero is its first tick; after a restart it continues.
        let epoch = *self.epoch_ns.get_or_insert(now);
        let elapsed = now.saturating_sub(epoch);
        while !self.finished {
            let sample = match self.next.take() {
                Some(s) => s,
                None => match self.playback.next() {
                    Some(s) => s.map_err(failed)?,
                    None => {
                        self.finished = true;
                        tracing::info!("mcap_replay: end of the recording");
                        break;
                    }
                },
            };
            if sample.log_time.saturating_sub(self.start_log_ns) > elapsed {
                self.next = Some(sample);
                break;
            }
            if let Some((_, player)) = self.players.iter().find(|(n, _)| *n == sample.codec.name) {
                if !player.publish(&sample.data)? {
                    return Err(failed(format!(
                        "a raw sample of '{}' has the wrong size",
                        sample.codec.name
                    )));
                }
            }
        }
        Ok(())
    }
}
