//! Hand-built worlds for the actor tests: rooms as grids, scans cast in them, maps sent on
//! the wire, so each test states its whole input.

use crate::mapping::wire;
use mbot_maps::Grid;
use mbot_runtime::msg::{Pose2D, MAX_SCAN_BEAMS};
use mbot_runtime::topics;
use mbot_testkit::{Harness, HarnessError};

/// Log-odds the tests write: certainly free, certainly occupied.
pub const FREE: i8 = -100;
pub const WALL: i8 = 100;

/// Sets every cell whose centre lies in the box [x0, x1) x [y0, y1) (metres).
pub fn fill(g: &mut Grid, [x0, y0, x1, y1]: [f64; 4], value: i8) {
    for cy in 0..g.height() as i64 {
        for cx in 0..g.width() as i64 {
            let [x, y] = g.center_of(cx, cy);
            if (x0..x1).contains(&x) && (y0..y1).contains(&y) {
                g.set(cx, cy, value);
            }
        }
    }
}

/// A `width_m` x `height_m` room of 5 cm cells, its inside from the origin, free, walled
/// by one cell all round; the grid has a 0.5 m margin of unknown cells.
pub fn room(width_m: f64, height_m: f64) -> Grid {
    let cells = |m: f64| ((m + 1.0) / 0.05).round() as usize;
    let mut g = Grid::new(cells(width_m), cells(height_m), 0.05, [-0.5, -0.5]);
    fill(
        &mut g,
        [-0.05, -0.05, width_m + 0.05, height_m + 0.05],
        WALL,
    );
    fill(&mut g, [0.0, 0.0, width_m, height_m], FREE);
    g
}

/// A scan of `beams` beams evenly round the robot at `pose`, each range found by marching
/// its ray in 5 mm steps to the first occupied cell (0, no return, past 8 m or the grid).
pub fn cast_scan(g: &Grid, pose: [f64; 3], beams: usize, stamp_ns: u64) -> ScanSpec {
    let ranges = (0..beams)
        .map(|i| {
            let angle = std::f64::consts::TAU * i as f64 / beams as f64;
            (angle, ray_range(g, pose, angle))
        })
        .collect();
    ScanSpec { stamp_ns, ranges }
}

/// The range along the beam at `angle` from `pose`, marched in 5 mm steps to the first
/// occupied cell (0: no return, past 8 m or the grid).
pub fn ray_range(g: &Grid, pose: [f64; 3], angle: f64) -> f64 {
    let (s, c) = (pose[2] + angle).sin_cos();
    let mut r = 0.0;
    loop {
        r += 0.005;
        let (cx, cy) = g.cell_of(pose[0] + r * c, pose[1] + r * s);
        match g.get(cx, cy) {
            Some(v) if v > 0 => return r,
            None => return 0.0,
            _ if r > 8.0 => return 0.0,
            _ => {}
        }
    }
}

/// The same range on `beams` beams evenly round the robot.
pub fn uniform_scan(range_m: f64, beams: usize, stamp_ns: u64) -> ScanSpec {
    let ranges = (0..beams)
        .map(|i| (std::f64::consts::TAU * i as f64 / beams as f64, range_m))
        .collect();
    ScanSpec { stamp_ns, ranges }
}

/// A scan's beams (angle, range), all taken at its stamp.
pub struct ScanSpec {
    pub stamp_ns: u64,
    pub ranges: Vec<(f64, f64)>,
}

impl ScanSpec {
    /// Writes the scan into `scan`, every beam at its stamp.
    pub fn write_to(&self, scan: &mut mbot_runtime::msg::LidarScan) {
        let n = self.ranges.len().min(MAX_SCAN_BEAMS);
        scan.stamp_ns = self.stamp_ns;
        scan.beam_count = n as u32;
        for (i, &(angle, range)) in self.ranges.iter().take(n).enumerate() {
            scan.angle_rad[i] = angle as f32;
            scan.range_m[i] = range as f32;
            scan.time_offset_ns[i] = 0;
        }
    }

    /// Publishes the scan on `scan`, written in place (a scan is 32 KiB).
    pub fn publish(&self, h: &mut Harness) -> Result<(), HarnessError> {
        h.publish_with(topics::SCAN, |s| {
            s._reserved = 0;
            s.range_m.fill(0.0);
            s.angle_rad.fill(0.0);
            s.time_offset_ns.fill(0);
            s.intensity.fill(0.0);
            self.write_to(s);
        })
    }
}

/// Publishes every tile of `g` on `map`, anchored at its own corner.
pub fn publish_map(h: &mut Harness, g: &Grid, stamp_ns: u64) -> Result<(), HarnessError> {
    let mut tiles = Vec::new();
    mbot_maps::tiles::TileSender::new()
        .send(g, g.origin_m(), usize::MAX, 0, |e, t, c| {
            tiles.push((*e, t, Box::new(*c)));
            Ok::<(), ()>(())
        })
        .expect("collecting cannot fail");
    for (extent, tile, cells) in tiles {
        h.publish_with(topics::MAP, |out| {
            wire::write_tile(&extent, tile, &cells, stamp_ns, 1, out)
                .expect("the test's grid fits the wire")
        })?;
    }
    Ok(())
}

/// A pose message with its reference time at its stamp.
pub fn pose(stamp_ns: u64, x_m: f64, y_m: f64, theta_rad: f64) -> Pose2D {
    Pose2D {
        stamp_ns,
        x_m,
        y_m,
        theta_rad,
        utime_ref_ns: stamp_ns,
    }
}

/// SLAM's config for a 6 m x 3 m [`room`]: a 160 x 100 cell map from (-1, -1).
pub fn room_slam_config() -> crate::slam::SlamConfig {
    crate::slam::SlamConfig {
        mapper: crate::mapping::MapperConfig {
            width_cells: 160,
            height_cells: 100,
            origin_m: [-1.0, -1.0],
            ..crate::mapping::MapperConfig::default()
        },
        ..crate::slam::SlamConfig::default()
    }
}
