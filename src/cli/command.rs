//! `mbot stop`, `mbot explore start|stop`, `mbot localize` (without `--log`): commands to a
//! running daemon from another process, on the `command` topic.
//!
//! Each actor that reads commands answers every one on `command_ack` (obeyed, not its
//! business, or a kind it does not know), so the sender can say what was done, and says so
//! when nothing in the daemon took the command. What counts is the daemon's own process:
//! a recorder or monitor reading the topic from elsewhere answers nothing.

use super::{find_daemon, monitor_role, RunningDaemon};
use crate::cli::values;
use anyhow::{bail, Context};
use clap::{Args, Subcommand};
use mbot_runtime::bus::{Bus, Transport};
use mbot_runtime::clock::monotonic_ns;
use mbot_runtime::msg::{Command, CommandKind, CommandOutcome, Message};
use mbot_runtime::{topics, Topic};
use std::time::{Duration, Instant};

/// Which running daemon a command goes to, and how long to wait for its answer.
#[derive(Debug, Args)]
pub struct TargetArgs {
    /// The robot's name (default: the only robot with a running daemon).
    #[arg(long = "robot-name", visible_alias = "robot")]
    pub robot_name: Option<String>,
    /// Give up when the robot has not answered within this long.
    #[arg(long, default_value_t = 3.0, allow_hyphen_values = true, value_parser = values::seconds)]
    pub timeout_s: f64,
    #[command(flatten)]
    pub zenoh: super::attach::ZenohArgs,
}

impl TargetArgs {
    pub fn timeout(&self) -> anyhow::Result<Duration> {
        Ok(super::duration_flag("--timeout-s", Some(self.timeout_s))?.unwrap_or_default())
    }
}

#[derive(Debug, Args)]
pub struct StopArgs {
    #[command(flatten)]
    pub target: TargetArgs,
}

#[derive(Debug, Args)]
pub struct ExploreArgs {
    #[command(subcommand)]
    pub action: ExploreAction,
}

#[derive(Debug, Subcommand)]
pub enum ExploreAction {
    /// Resume exploring (the explorer starts where it paused).
    Start(StopArgs),
    /// Pause exploring: the path is dropped and the robot stops.
    Stop(StopArgs),
}

pub fn stop(args: &StopArgs) -> anyhow::Result<()> {
    let done = send(&args.target, CommandKind::Stop)?;
    println!(
        "robot '{}' stopped (by {})",
        done.robot,
        done.obeyed_by.join(", ")
    );
    Ok(())
}

pub fn explore(args: &ExploreArgs) -> anyhow::Result<()> {
    match &args.action {
        ExploreAction::Start(a) => {
            let done = send(&a.target, CommandKind::ExploreStart)?;
            println!("exploration resumed on robot '{}'", done.robot);
        }
        ExploreAction::Stop(a) => {
            let done = send(&a.target, CommandKind::ExploreStop)?;
            println!(
                "exploration paused on robot '{}'; it stands until `mbot explore start`",
                done.robot
            );
        }
    }
    Ok(())
}

/// `mbot localize` without a log: the daemon's global localizer starts over.
pub fn localize(target: &TargetArgs) -> anyhow::Result<()> {
    let done = send(target, CommandKind::Localize)?;
    println!(
        "robot '{}' localizes again from an unknown start (by {})",
        done.robot,
        done.obeyed_by.join(", ")
    );
    Ok(())
}

/// What a command achieved.
pub struct Done {
    pub robot: String,
    /// The actors that obeyed it.
    pub obeyed_by: Vec<String>,
}

/// How many subscribers `topic` has in the daemon's own process: the actors (and executor
/// triggers) of its schedule that read it.
pub fn readers_in_daemon<T: Message>(
    bus: &Bus,
    topic: Topic<T>,
    daemon: &RunningDaemon,
) -> anyhow::Result<usize> {
    let pids = bus
        .subscriber_pids(topic)
        .with_context(|| format!("listing the readers of '{}'", topic.name))?;
    Ok(pids.iter().filter(|&&pid| pid == daemon.pid).count())
}

/// Sends `kind` to the daemon and waits until every command reader in it has answered.
fn send(target: &TargetArgs, kind: CommandKind) -> anyhow::Result<Done> {
    let timeout = target.timeout()?;
    // One command per process: the pid tells this sender's answers from another's.
    let seq = std::process::id();
    let command = Command {
        stamp_ns: monotonic_ns(),
        kind: kind as u32,
        seq,
    };
    if target.zenoh.is_remote() {
        let attached =
            super::attach::attach(target.robot_name.as_deref(), "--robot-name", &target.zenoh)?;
        let bus = Bus::new(
            attached.transport,
            &attached.robot,
            &monitor_role("command"),
        )?;
        // Subscribed before sending, so no answer can be missed.
        let answers = bus.subscriber(topics::COMMAND_ACK)?;
        let woken = bus.listener(topics::COMMAND_ACK)?;
        let raw = mbot_record::layout::as_bytes(&command);
        let readers = attached
            .send_remote(topics::COMMAND.name, raw, timeout)?
            .readers;
        if readers == 0 {
            bail!(
                "robot '{}' takes no commands: nothing in its daemon reads 'command' (its bridge \
                 let the command in)",
                attached.robot
            );
        }
        return await_answers(
            &attached.robot,
            &answers,
            &woken,
            readers,
            &command,
            timeout,
        );
    }
    let daemon = find_daemon(target.robot_name.as_deref(), "--robot-name")?;
    let robot = daemon.robot.clone();
    let bus = Bus::new(Transport::Ipc, &robot, &monitor_role("command"))?;
    let readers = readers_in_daemon(&bus, topics::COMMAND, &daemon)?;
    if readers == 0 {
        bail!(
            "robot '{robot}' takes no commands: nothing in its daemon (pid {}) reads 'command' \
             (motion_control, explorer and global_localizer do; a --lockstep daemon takes none \
             from other processes)",
            daemon.pid
        );
    }
    let answers = bus.subscriber(topics::COMMAND_ACK)?;
    let woken = bus.listener(topics::COMMAND_ACK)?;
    // Kept until the answers: a subscriber that has not yet connected to a publisher that
    // is gone never gets its sample.
    let commands = bus.publisher(topics::COMMAND)?;
    commands.publish(&command)?;
    await_answers(&robot, &answers, &woken, readers, &command, timeout)
}

/// Waits until `readers` command readers have answered `command`, and says what was done.
fn await_answers(
    robot: &str,
    answers: &mbot_runtime::Subscriber<mbot_runtime::msg::CommandAck>,
    woken: &mbot_runtime::bus::Listener,
    readers: usize,
    command: &Command,
    timeout: Duration,
) -> anyhow::Result<Done> {
    let (seq, kind) = (command.seq, command.kind().unwrap_or(CommandKind::Stop));
    let robot = robot.to_string();
    let deadline = Instant::now() + timeout;
    let mut heard: Vec<(String, CommandOutcome)> = Vec::new();
    while heard.len() < readers {
        while let Some(a) = answers.receive()? {
            if a.seq == seq && a.kind == kind as u32 {
                let outcome = a.outcome().unwrap_or(CommandOutcome::UnknownKind);
                heard.push((a.actor().to_string(), outcome));
            }
        }
        let left = deadline.saturating_duration_since(Instant::now());
        if heard.len() >= readers || left.is_zero() {
            break;
        }
        woken.wait(left.min(Duration::from_millis(50)))?;
    }
    let names = |wanted: CommandOutcome| -> Vec<String> {
        heard
            .iter()
            .filter(|(_, o)| *o == wanted)
            .map(|(a, _)| a.clone())
            .collect()
    };
    let obeyed_by = names(CommandOutcome::Obeyed);
    if !obeyed_by.is_empty() {
        return Ok(Done { robot, obeyed_by });
    }
    if heard.is_empty() {
        bail!(
            "robot '{robot}' did not answer '{}' within {:.1} s",
            kind.as_str(),
            timeout.as_secs_f64()
        );
    }
    if !names(CommandOutcome::UnknownKind).is_empty() {
        bail!(
            "robot '{robot}' does not know the command '{}' (its daemon is an older build)",
            kind.as_str()
        );
    }
    bail!(
        "robot '{robot}' runs no actor that takes '{}' (its command readers: {})",
        kind.as_str(),
        names(CommandOutcome::Ignored).join(", ")
    )
}
