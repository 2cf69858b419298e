//! What the scenario commands share: watching a run for collisions and for the robot
//! coming to rest, and writing a map with paths drawn on it.

use mbot_actors::mapping::{map_server, picture, Grid};
use mbot_runtime::bus::Bus;
use mbot_runtime::msg::{RuntimeEvent, RuntimeEventKind, Twist};
use mbot_runtime::{topics, Subscriber};
use std::path::{Path, PathBuf};

/// Blue for the ground truth, red for an estimate.
pub const TRUTH_RGB: [u8; 3] = [40, 80, 220];
pub const ESTIMATE_RGB: [u8; 3] = [220, 40, 40];

/// Counts collisions on `events` and tells when the robot has been still for a second
/// (50 control ticks) after it first moved.
pub struct RunWatch {
    events: Subscriber<RuntimeEvent>,
    commands: Subscriber<Twist>,
    pub collisions: u64,
    moved: bool,
    still_ticks: u32,
}

impl RunWatch {
    pub fn new(bus: &Bus) -> anyhow::Result<Self> {
        Ok(Self {
            events: bus.subscriber(topics::EVENTS)?,
            commands: bus.subscriber(topics::CMD_VEL)?,
            collisions: 0,
            moved: false,
            still_ticks: 0,
        })
    }

    /// Reads what arrived; true once the robot has rested a second after driving.
    pub fn poll(&mut self) -> anyhow::Result<bool> {
        while let Some(e) = self.events.receive()? {
            self.collisions +=
                u64::from(RuntimeEventKind::from_wire(e.kind) == Some(RuntimeEventKind::Collision));
        }
        if let Some(c) = self.commands.latest()? {
            let idle = c.v_mps == 0.0 && c.w_radps == 0.0;
            self.moved |= !idle;
            self.still_ticks = if idle && self.moved {
                self.still_ticks + 1
            } else {
                0
            };
        }
        Ok(self.still_ticks >= 50)
    }
}

/// Writes `grid` as PREFIX.yaml + PREFIX.pgm and a picture PREFIX.png with `paths` (points,
/// colour) drawn on it; returns the YAML's and the picture's paths.
pub fn save_map(
    grid: &Grid,
    prefix: &Path,
    paths: &[(&[[f64; 2]], [u8; 3])],
) -> anyhow::Result<(PathBuf, PathBuf)> {
    let yaml = prefix.with_extension("yaml");
    map_server::save(grid, &yaml)?;
    let png = prefix.with_extension("png");
    let lines: Vec<_> = paths
        .iter()
        .map(|&(points, rgb)| picture::Trajectory { points, rgb })
        .collect();
    let image = picture::render(grid, 3, &lines);
    mbot_viz::save_rgb_png(&png, image.width, image.height, &image.pixels)?;
    Ok((yaml, png))
}
