//! The daemon's `--foxglove`: the Foxglove live view beside the executors (`mbot-live`).

use anyhow::bail;
use mbot_live::{LiveConfig, LiveView};
use std::net::SocketAddr;

/// Starts the live view on `addr` when asked; refused in lockstep.
pub fn start(
    addr: Option<SocketAddr>,
    lockstep: bool,
    robot: &str,
) -> anyhow::Result<Option<LiveView>> {
    let Some(addr) = addr else {
        return Ok(None);
    };
    if lockstep {
        bail!(
            "--foxglove needs a real-time daemon: a lockstep run keeps its topics inside its own \
             process and runs faster than any viewer; drop --lockstep, or record the run and \
             open the file in Foxglove"
        );
    }
    let view = LiveView::start(robot, LiveConfig::new(addr))?;
    println!(
        "Foxglove live view on ws://{} (Foxglove: Open connection -> Foxglove WebSocket)",
        view.local_addr()
    );
    Ok(Some(view))
}

/// Stops the live view, if one runs, and says what it served.
pub fn stop(view: Option<LiveView>) {
    if let Some(view) = view {
        let s = view.stop();
        println!(
            "live view: {} viewer(s), {} messages sent, {} dropped, {} viewer(s) turned away",
            s.viewers, s.messages_sent, s.messages_dropped, s.turned_away
        );
    }
}
