//! `mbot monitor top`: a live screen of a running daemon's executors, topic rates, pose,
//! states and map. Subscribers only: the daemon never waits for it, and it attaches and
//! detaches as any monitor does.
//!
//! The [`model::Model`] is plain data updated from samples, [`view::render`] draws it, and
//! the loop here polls the bus into the one and hands it to the other, on a terminal
//! ([`terminal`]) or as plain-text frames for scripts ([`frames`]).

mod frames;
mod map_view;
mod minimap;
mod model;
mod rates;
mod source;
mod terminal;
mod view;
#[cfg(test)]
mod view_tests;

use super::attach::{attach, Attached, ZenohArgs};
use super::monitor_role;
use crate::cli::values;
use anyhow::{bail, Context};
use clap::Args;
use mbot_runtime::bus::Bus;
use mbot_runtime::clock::monotonic_ns;
use mbot_runtime::duration::positive_ns_from_s;
use mbot_runtime::shutdown;
use model::{DaemonProcess, Model};
use source::Source;
use std::io::IsTerminal;
use std::time::Duration;

#[derive(Debug, Args)]
pub struct TopArgs {
    #[arg(long)]
    pub robot: Option<String>,
    /// Time between two frames.
    #[arg(long, default_value_t = 500, value_parser = clap::value_parser!(u64).range(10..=60_000))]
    pub refresh_ms: u64,
    /// Print this many frames as plain text, one per refresh, then exit (without it, and
    /// when stdout is not a terminal, frames are printed until SIGINT/SIGTERM).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub frames: Option<u64>,
    /// Size of a plain-text frame, COLSxROWS.
    #[arg(long, default_value = "100x30", value_parser = parse_size)]
    pub size: FrameSize,
    /// Rates are counted over this sliding window.
    #[arg(long, default_value_t = 2.0, allow_hyphen_values = true, value_parser = values::seconds)]
    pub window_s: f64,
}

/// Columns and rows of an off-screen frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameSize {
    pub cols: u16,
    pub rows: u16,
}

fn parse_size(text: &str) -> Result<FrameSize, String> {
    let bad = || format!("'{text}': expected COLSxROWS, each 1 to 1000, such as 100x30");
    let (cols, rows) = text.split_once(['x', 'X']).ok_or_else(bad)?;
    let parse = |v: &str| {
        v.trim()
            .parse::<u16>()
            .ok()
            .filter(|n| (1..=1000).contains(n))
            .ok_or_else(bad)
    };
    Ok(FrameSize {
        cols: parse(cols)?,
        rows: parse(rows)?,
    })
}

/// How often the subscribers are drained, whatever the refresh: the smallest queues (scan:
/// 4 samples, map and particles: 2, at 8 Hz) must be read before they overflow, or the
/// rates would count only what fit.
const DRAIN_PERIOD: Duration = Duration::from_millis(50);
/// How often discovery is asked whether the daemon's process still runs.
const DAEMON_CHECK_PERIOD_NS: u64 = 1_000_000_000;

/// A monitor attached to one robot: its subscribers and what they told.
struct Session {
    // The subscribers are ports of this node: it lives as long as they do.
    _bus: Bus,
    // Declared after the bus: a remote robot's mirror stops after the subscribers close.
    attached: Attached,
    source: Source,
    model: Model,
    daemon_checked_ns: u64,
}

impl Session {
    fn attach(args: &TopArgs, zenoh: &ZenohArgs) -> anyhow::Result<Self> {
        let attached = attach(args.robot.as_deref(), "--robot", zenoh)?;
        let robot = attached.robot.clone();
        mbot_runtime::bus::validate_name(&robot)?;
        let daemon = daemon_process(&attached)?;
        if daemon == DaemonProcess::Gone {
            bail!(
                "no daemon of robot '{robot}' is running (start one with `mbot daemon`; \
                 `mbot monitor list` shows the running ones)"
            );
        }
        let bus = Bus::new(attached.transport, &robot, &monitor_role("top"))?;
        let now_ns = monotonic_ns();
        let mut model = Model::new(
            &robot,
            daemon,
            now_ns,
            positive_ns_from_s("--window-s", args.window_s)?,
        );
        let source = Source::attach(&bus, &mut model, now_ns)
            .with_context(|| format!("subscribing to the topics of robot '{robot}'"))?;
        Ok(Self {
            _bus: bus,
            attached,
            source,
            model,
            daemon_checked_ns: now_ns,
        })
    }

    /// Takes what arrived into the model, and now and then asks whether the daemon runs.
    fn poll(&mut self, now_ns: u64) -> anyhow::Result<()> {
        self.source.poll(&mut self.model, now_ns)?;
        if now_ns.saturating_sub(self.daemon_checked_ns) >= DAEMON_CHECK_PERIOD_NS {
            self.daemon_checked_ns = now_ns;
            self.model.daemon = daemon_process(&self.attached)?;
        }
        Ok(())
    }
}

fn daemon_process(attached: &Attached) -> anyhow::Result<DaemonProcess> {
    let pid = attached
        .daemon_pid()
        .context("looking for running daemons")?;
    Ok(pid.map_or(DaemonProcess::Gone, |pid| DaemonProcess::Running { pid }))
}

/// What woke a front end's wait.
enum Wake {
    Timeout,
    /// Draw now (the terminal was resized).
    Redraw,
    Quit,
}

/// Where frames go: a terminal, or plain text on stdout.
trait Screen {
    /// Draws one frame; false when no more are wanted.
    fn draw(&mut self, model: &Model, now_ns: u64) -> anyhow::Result<bool>;
    /// Waits up to `timeout` for the user.
    fn wait(&mut self, timeout: Duration) -> anyhow::Result<Wake>;
}

/// Polls the bus every [`DRAIN_PERIOD`] and draws every `refresh`, until the screen has
/// drawn its frames, the user quits, or SIGINT/SIGTERM.
fn run_loop(
    session: &mut Session,
    screen: &mut dyn Screen,
    refresh: Duration,
    draw_at_once: bool,
) -> anyhow::Result<()> {
    let refresh_ns = refresh.as_nanos() as u64;
    let mut next_frame_ns = monotonic_ns() + if draw_at_once { 0 } else { refresh_ns };
    loop {
        let now_ns = monotonic_ns();
        session.poll(now_ns)?;
        if now_ns >= next_frame_ns {
            if !screen.draw(&session.model, now_ns)? {
                return Ok(());
            }
            // One refresh after this frame was due, not after it was drawn, so frames keep
            // their pace; a frame more than a refresh late is not caught up on.
            next_frame_ns += refresh_ns;
            if next_frame_ns <= now_ns {
                next_frame_ns = now_ns + refresh_ns;
            }
        }
        if shutdown::requested() {
            return Ok(());
        }
        let until_frame = Duration::from_nanos(next_frame_ns.saturating_sub(monotonic_ns()));
        match screen.wait(until_frame.min(DRAIN_PERIOD))? {
            Wake::Timeout => {}
            Wake::Redraw => next_frame_ns = 0,
            Wake::Quit => return Ok(()),
        }
    }
}

pub fn run(args: &TopArgs, zenoh: &ZenohArgs) -> anyhow::Result<()> {
    let mut session = Session::attach(args, zenoh)?;
    shutdown::install_signal_handlers();
    let refresh = Duration::from_millis(args.refresh_ms);
    if args.frames.is_some() || !std::io::stdout().is_terminal() {
        let mut screen = frames::PlainFrames::new(args.size, args.frames);
        run_loop(&mut session, &mut screen, refresh, false)
    } else {
        let mut screen = terminal::Interactive::enter()?;
        run_loop(&mut session, &mut screen, refresh, true)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_size_is_cols_x_rows() {
        assert_eq!(
            parse_size("100x30"),
            Ok(FrameSize {
                cols: 100,
                rows: 30
            })
        );
        assert_eq!(parse_size("80X24"), Ok(FrameSize { cols: 80, rows: 24 }));
        for bad in ["100", "0x30", "100x", "axb", "2000x10", "100x30x2"] {
            let err = parse_size(bad).unwrap_err();
            assert!(err.contains(bad) && err.contains("COLSxROWS"), "{err}");
        }
    }
}
