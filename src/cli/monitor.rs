//! `mbot monitor ...`: processes that attach to a running daemon, watch it and ask it things.
//! Attaching opens subscribers only; the daemon's executors never wait for a monitor.

use super::attach::{attach, ZenohArgs};
use super::{monitor_role, resolve_robot};
use crate::cli::values;
use anyhow::{bail, Context};
use clap::{Args, Subcommand};
use mbot_runtime::bus::{Bus, Transport};
use mbot_runtime::discovery;
use mbot_runtime::msg::ExecutorStats;
use mbot_runtime::topics;
use std::collections::BTreeMap;
use std::io::{IsTerminal, Write};
use std::time::{Duration, Instant};

/// `mbot monitor [--zenoh ENDPOINT]... COMMAND`.
#[derive(Debug, Args)]
pub struct MonitorArgs {
    #[command(flatten)]
    pub zenoh: ZenohArgs,
    #[command(subcommand)]
    pub command: MonitorCommand,
}

#[derive(Debug, Subcommand)]
pub enum MonitorCommand {
    /// Running daemons, their nodes and topics.
    List,
    /// Print a topic's samples, one line each.
    Echo(EchoArgs),
    /// Live executor telemetry (refreshed in place on a terminal).
    Stats(StatsArgs),
    /// Ask an on-demand executor to run once.
    Request(RequestArgs),
    /// A live screen: executors, topic rates, pose, states and the map.
    Top(super::top::TopArgs),
}

#[derive(Debug, Args)]
pub struct EchoArgs {
    /// Topic name (see `mbot monitor list`).
    pub topic: String,
    #[arg(long)]
    pub robot: Option<String>,
    /// Stop after this many samples.
    #[arg(long)]
    pub count: Option<u64>,
    /// Give up when no sample arrives for this long.
    #[arg(long, default_value_t = 10.0, allow_hyphen_values = true, value_parser = values::seconds_or_zero)]
    pub timeout_s: f64,
}

#[derive(Debug, Args)]
pub struct StatsArgs {
    #[arg(long)]
    pub robot: Option<String>,
    /// Stop after this many reports (one per executor per window).
    #[arg(long)]
    pub count: Option<u64>,
    /// One JSON object per report instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Give up when no report arrives for this long.
    #[arg(long, default_value_t = 10.0, allow_hyphen_values = true, value_parser = values::seconds_or_zero)]
    pub timeout_s: f64,
}

#[derive(Debug, Args)]
pub struct RequestArgs {
    /// The on-demand executor's name in the schedule.
    pub executor: String,
    #[arg(long)]
    pub robot: Option<String>,
}

pub fn run(args: &MonitorArgs) -> anyhow::Result<()> {
    let zenoh = &args.zenoh;
    match &args.command {
        MonitorCommand::List if zenoh.is_remote() => super::attach::list_remote(zenoh),
        MonitorCommand::List => list(),
        MonitorCommand::Echo(a) => echo(a, zenoh),
        MonitorCommand::Stats(a) => stats(a, zenoh),
        MonitorCommand::Request(_) if zenoh.is_remote() => {
            bail!("`monitor request` runs on the robot's machine only: the bridge lets no requests in")
        }
        MonitorCommand::Request(a) => request(a),
        MonitorCommand::Top(a) => super::top::run(a, zenoh),
    }
}

fn list() -> anyhow::Result<()> {
    let daemons = discovery::running_daemons()?;
    if daemons.is_empty() {
        println!("no daemon running");
    }
    for (robot, pid) in &daemons {
        println!("daemon {robot} (pid {pid})");
    }
    println!("\nnodes:");
    for n in discovery::list_nodes()? {
        println!(
            "  {:<40} pid {:<8} {}",
            n.name,
            n.pid,
            if n.alive { "alive" } else { "dead" }
        );
    }
    println!("\ntopics:");
    for s in discovery::list_services()?
        .iter()
        .filter(|s| s.pattern == "publish_subscribe")
    {
        let short = s.name.rsplit('/').next().unwrap_or(&s.name);
        let ty = topics::find(short).map_or("?", |t| t.type_name);
        println!("  {:<40} {:<14} {} node(s)", s.name, ty, s.nodes);
    }
    Ok(())
}

fn echo(args: &EchoArgs, zenoh: &ZenohArgs) -> anyhow::Result<()> {
    let Some(info) = topics::find(&args.topic) else {
        let known: Vec<_> = topics::ALL.iter().map(|t| t.name).collect();
        bail!(
            "unknown topic '{}' (known: {})",
            args.topic,
            known.join(", ")
        );
    };
    let attached = attach(args.robot.as_deref(), "--robot", zenoh)?;
    let robot = attached.robot.clone();
    let bus = Bus::new(attached.transport, &robot, &monitor_role("echo"))?;
    let mut subscriber = (info.open)(&bus)?;
    let listener = (info.open_listener)(&bus)?;
    let timeout =
        super::duration_flag("--timeout-s", Some(args.timeout_s.max(1e-9)))?.unwrap_or_default();
    let mut last = Instant::now();
    let mut seen = 0u64;
    let mut line = String::new();
    let stdout = std::io::stdout();
    loop {
        line.clear();
        if subscriber.describe_next(&mut line)? {
            seen += 1;
            last = Instant::now();
            writeln!(stdout.lock(), "{line}")?;
            if args.count.is_some_and(|c| seen >= c) {
                return Ok(());
            }
            continue;
        }
        if last.elapsed() >= timeout {
            bail!(
                "no sample on mbot/{robot}/{} for {:.1} s{}",
                info.name,
                args.timeout_s,
                refused_note(&attached)
            );
        }
        listener.wait(Duration::from_millis(100))?;
    }
}

/// What a remote monitor that heard nothing should know: samples came, but were refused.
fn refused_note(attached: &super::attach::Attached) -> String {
    attached.refusal().map_or_else(String::new, |why| {
        format!(" (samples from the network were refused: {why})")
    })
}

fn stats(args: &StatsArgs, zenoh: &ZenohArgs) -> anyhow::Result<()> {
    let attached = attach(args.robot.as_deref(), "--robot", zenoh)?;
    let robot = attached.robot.clone();
    let bus = Bus::new(attached.transport, &robot, &monitor_role("stats"))?;
    let subscriber = bus.subscriber(topics::EXECUTOR_STATS)?;
    let listener = bus.listener(topics::EXECUTOR_STATS)?;
    let live = !args.json && std::io::stdout().is_terminal();
    let timeout =
        super::duration_flag("--timeout-s", Some(args.timeout_s.max(1e-9)))?.unwrap_or_default();
    let mut latest: BTreeMap<String, ExecutorStats> = BTreeMap::new();
    let mut last = Instant::now();
    let mut seen = 0u64;
    loop {
        let mut updated = false;
        while let Some(s) = subscriber.receive()? {
            seen += 1;
            updated = true;
            last = Instant::now();
            if args.json {
                println!("{}", stats_json(&s));
            } else if !live {
                println!("{}", stats_row(&s));
            }
            latest.insert(s.name().to_string(), *s);
            if args.count.is_some_and(|c| seen >= c) {
                break;
            }
        }
        if live && updated {
            // Home and clear: the table is redrawn in place.
            print!(
                "\x1b[H\x1b[2J{}\n{}",
                stats_header(&robot),
                latest
                    .values()
                    .map(stats_row)
                    .collect::<Vec<_>>()
                    .join("\n")
            );
            println!();
        }
        if args.count.is_some_and(|c| seen >= c) {
            return Ok(());
        }
        if last.elapsed() >= timeout {
            bail!(
                "no executor stats from robot '{robot}' for {:.1} s{}",
                args.timeout_s,
                refused_note(&attached)
            );
        }
        listener
            .wait(Duration::from_millis(200))
            .context("waiting for stats")?;
    }
}

fn stats_header(robot: &str) -> String {
    format!(
        "robot {robot}\n{:<12} {:<10} {:>4} {:>4} {:>9} {:>7} {:>8} {:>9} {:>9} {:>9} {:>9} {:>9}",
        "executor",
        "trigger",
        "fifo",
        "core",
        "runs",
        "missed",
        "failures",
        "run_p50us",
        "run_p99us",
        "late_p50",
        "late_p99",
        "late_max"
    )
}

fn stats_row(s: &ExecutorStats) -> String {
    let us = |ns: u64| ns as f64 / 1e3;
    format!(
        "{:<12} {:<10} {:>4} {:>4} {:>9} {:>7} {:>8} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>9.1}",
        s.name(),
        s.trigger_kind().map_or("?", |t| t.as_str()),
        if s.fifo == 1 { "yes" } else { "no" },
        if s.core < 0 {
            "-".to_string()
        } else {
            s.core.to_string()
        },
        s.total_ticks,
        s.total_missed,
        s.total_failures,
        us(s.run_p50_ns),
        us(s.run_p99_ns),
        us(s.late_p50_ns),
        us(s.late_p99_ns),
        us(s.late_max_ns)
    )
}

/// One report as JSON (what `--json` prints, one object a line).
pub fn stats_json(s: &ExecutorStats) -> serde_json::Value {
    serde_json::json!({
        "executor": s.name(),
        "trigger": s.trigger_kind().map(|t| t.as_str()),
        "stamp_ns": s.stamp_ns,
        "fifo": s.fifo == 1,
        "core": if s.core < 0 { None } else { Some(s.core) },
        "period_ns": s.period_ns,
        "total_ticks": s.total_ticks,
        "total_missed": s.total_missed,
        "total_failures": s.total_failures,
        "total_restarts": s.total_restarts,
        "window_ticks": s.window_ticks,
        "window_ns": s.window_ns,
        "run_p50_ns": s.run_p50_ns,
        "run_p99_ns": s.run_p99_ns,
        "run_max_ns": s.run_max_ns,
        "late_p50_ns": s.late_p50_ns,
        "late_p99_ns": s.late_p99_ns,
        "late_max_ns": s.late_max_ns,
    })
}

fn request(args: &RequestArgs) -> anyhow::Result<()> {
    mbot_runtime::bus::validate_name(&args.executor)?;
    let robot = resolve_robot(args.robot.as_deref())?;
    let bus = Bus::new(Transport::Ipc, &robot, &monitor_role("request"))?;
    bus.requester(&args.executor)?.request()?;
    println!(
        "asked executor '{}' of robot '{robot}' to run",
        args.executor
    );
    Ok(())
}
