//! Scan integration: log-odds updates along every beam, each cast from the pose at its time.

use super::raytrace::{Cells, End};
use mbot_maps::Grid;
use mbot_runtime::config::{Invalid, Validate};
use mbot_runtime::geometry::shortest_arc;
use mbot_runtime::msg::{LidarScan, Pose2D, MAX_SCAN_BEAMS};
use serde::Deserialize;

/// A pose with the time it held at.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TimedPose {
    pub stamp_ns: u64,
    pub x_m: f64,
    pub y_m: f64,
    pub theta_rad: f64,
}

impl From<Pose2D> for TimedPose {
    fn from(p: Pose2D) -> Self {
        Self {
            stamp_ns: p.stamp_ns,
            x_m: p.x_m,
            y_m: p.y_m,
            theta_rad: p.theta_rad,
        }
    }
}

impl TimedPose {
    pub fn new(stamp_ns: u64, x_m: f64, y_m: f64, theta_rad: f64) -> Self {
        Self {
            stamp_ns,
            x_m,
            y_m,
            theta_rad,
        }
    }

    /// The pose at `t_ns` between `self` and `after`: linear in x and y, shortest arc in
    /// theta (not wrapped). Times outside the pair take the nearer pose; a pair with no
    /// time between them gives `self`.
    pub fn interpolate(&self, after: &TimedPose, t_ns: u64) -> TimedPose {
        let span = after.stamp_ns.saturating_sub(self.stamp_ns);
        let a = if span == 0 {
            0.0
        } else {
            (t_ns.saturating_sub(self.stamp_ns) as f64 / span as f64).min(1.0)
        };
        TimedPose {
            stamp_ns: t_ns,
            x_m: self.x_m + a * (after.x_m - self.x_m),
            y_m: self.y_m + a * (after.y_m - self.y_m),
            theta_rad: self.theta_rad + a * shortest_arc(self.theta_rad, after.theta_rad),
        }
    }
}

/// How beams change the grid, and the grid a mapper starts from. Every field has a default.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MapperConfig {
    /// Log-odds added to the cell a beam ends in (0 to 127). Default 3, the course's.
    pub hit_log_odds: u8,
    /// Log-odds taken from every cell a beam crosses (0 to 127). Default 1, the course's.
    pub miss_log_odds: u8,
    /// Shorter beams are no measurement. Default 0.15 m (an RPLidar A1 is blind nearer).
    pub min_range_m: f64,
    /// A beam this long or longer saw nothing: it clears but marks no hit. Default 12 m.
    pub max_range_m: f64,
    /// How far a max-range beam clears free space (0: not at all). Default 5 m.
    pub max_range_clear_m: f64,
    /// The LIDAR's position in the robot frame (x ahead, y left). Default [0, 0].
    pub sensor_offset_m: [f64; 2],
    /// Cells across of [`Mapper::new_grid`] (1 to 4096). Default 200.
    pub width_cells: usize,
    /// Cells along y of [`Mapper::new_grid`] (1 to 4096). Default 200.
    pub height_cells: usize,
    /// Cell size of [`Mapper::new_grid`]. Default 0.05 m.
    pub resolution_m: f64,
    /// World position of the corner of cell (0, 0). Default [-5, -5] (a 10 m arena).
    pub origin_m: [f64; 2],
}

impl Default for MapperConfig {
    fn default() -> Self {
        Self {
            hit_log_odds: 3,
            miss_log_odds: 1,
            min_range_m: 0.15,
            max_range_m: 12.0,
            max_range_clear_m: 5.0,
            sensor_offset_m: [0.0, 0.0],
            width_cells: 200,
            height_cells: 200,
            resolution_m: 0.05,
            origin_m: [-5.0, -5.0],
        }
    }
}

/// Longest beam or clearing a config may ask for: keeps every ray's cell count bounded.
pub const MAX_RANGE_LIMIT_M: f64 = 1000.0;
/// A sensor farther than this many cells from the grid's origin casts nothing.
const MAX_POSITION_CELLS: f64 = (1u64 << 40) as f64;
/// Longest ray traced, in cells: beams longer are skipped (only on absurdly fine grids).
const MAX_RAY_CELLS: f64 = (1u64 << 20) as f64;

impl Validate for MapperConfig {
    fn validate(&self) -> Result<(), Invalid> {
        let check = |ok: bool, key: &'static str, message: String| {
            if ok {
                Ok(())
            } else {
                Err(Invalid::new(key, message))
            }
        };
        let in_limit = |v: f64| v.is_finite() && (0.0..=MAX_RANGE_LIMIT_M).contains(&v);
        let c = self;
        check(
            c.hit_log_odds <= 127,
            "hit_log_odds",
            format!("{} is not in 0..=127", c.hit_log_odds),
        )?;
        check(
            c.miss_log_odds <= 127,
            "miss_log_odds",
            format!("{} is not in 0..=127", c.miss_log_odds),
        )?;
        check(
            in_limit(c.min_range_m),
            "min_range_m",
            format!("{} is not in [0, {MAX_RANGE_LIMIT_M}] m", c.min_range_m),
        )?;
        check(
            in_limit(c.max_range_m) && c.max_range_m > c.min_range_m,
            "max_range_m",
            format!(
                "{} is not in (min_range_m, {MAX_RANGE_LIMIT_M}] m",
                c.max_range_m
            ),
        )?;
        check(
            in_limit(c.max_range_clear_m),
            "max_range_clear_m",
            format!(
                "{} is not in [0, {MAX_RANGE_LIMIT_M}] m",
                c.max_range_clear_m
            ),
        )?;
        check(
            c.sensor_offset_m
                .iter()
                .all(|v| v.is_finite() && v.abs() <= 10.0),
            "sensor_offset_m",
            format!("{:?} is not within 10 m of the robot", c.sensor_offset_m),
        )?;
        for (key, n) in [
            ("width_cells", c.width_cells),
            ("height_cells", c.height_cells),
        ] {
            check(
                (1..=4096).contains(&n),
                key,
                format!("{n} is not in 1..=4096"),
            )?;
        }
        if let Some(why) = mbot_maps::grid::resolution_refusal(c.resolution_m) {
            return Err(Invalid::new("resolution_m", why));
        }
        check(
            c.origin_m.iter().all(|v| v.is_finite()),
            "origin_m",
            format!("{:?} is not a finite point", c.origin_m),
        )
    }
}

/// What one scan did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct IntegrateStats {
    /// Beams that marked a hit.
    pub hits: usize,
    /// Max-range beams (cleared free space, no hit).
    pub max_range: usize,
    /// Beams that were no measurement: 0, NaN, infinite, negative, too near, at an angle
    /// that is not finite (or over 2^20 cells long); or all the scan's beams when a pose was not finite or absurdly far
    /// (2^40 cells) from the grid.
    pub skipped: usize,
}

/// Integrates LIDAR scans into a [`Grid`]; allocates only in [`Mapper::new`].
#[derive(Debug, Clone)]
pub struct Mapper {
    config: MapperConfig,
    hit: i8,
    miss: i8,
    /// Bits of the beam angles `unit` was computed for; the first `cached` are valid.
    angle_bits: Vec<u32>,
    /// (cos, sin) of each cached beam angle.
    unit: Vec<[f64; 2]>,
    cached: usize,
}

impl Mapper {
    pub fn new(config: MapperConfig) -> Result<Self, Invalid> {
        config.validate()?;
        Ok(Self {
            hit: config.hit_log_odds as i8,
            miss: config.miss_log_odds as i8,
            config,
            angle_bits: vec![0; MAX_SCAN_BEAMS],
            unit: vec![[1.0, 0.0]; MAX_SCAN_BEAMS],
            cached: 0,
        })
    }

    pub fn config(&self) -> &MapperConfig {
        &self.config
    }

    /// An all-unknown grid of the configured size.
    pub fn new_grid(&self) -> Grid {
        let c = &self.config;
        Grid::new(c.width_cells, c.height_cells, c.resolution_m, c.origin_m)
    }

    /// Makes `unit` hold the scan's beam directions, recomputing only when they changed.
    fn refresh_angles(&mut self, angles: &[f32]) {
        let n = angles.len();
        let same = self.cached == n
            && self.angle_bits[..n]
                .iter()
                .zip(angles)
                .all(|(&b, a)| b == a.to_bits());
        if same {
            return;
        }
        for ((bits, unit), a) in self.angle_bits.iter_mut().zip(&mut self.unit).zip(angles) {
            *bits = a.to_bits();
            let (s, c) = f64::from(*a).sin_cos();
            *unit = [c, s];
        }
        self.cached = n;
    }

    /// Integrates one scan taken between `before` and `after`: each beam is cast from the
    /// pose interpolated at `scan.stamp_ns + time_offset_ns` (see [`TimedPose::interpolate`]).
    pub fn integrate(
        &mut self,
        grid: &mut Grid,
        scan: &LidarScan,
        before: TimedPose,
        after: TimedPose,
    ) -> IntegrateStats {
        let n = (scan.beam_count as usize).min(MAX_SCAN_BEAMS);
        let mut stats = IntegrateStats::default();
        let [ox, oy] = grid.origin_m();
        // Cell indices of every sensor position and ray end stay far from overflowing.
        let far = MAX_POSITION_CELLS * grid.resolution_m() - 10.0;
        let usable = |p: &TimedPose| {
            p.theta_rad.is_finite() && (p.x_m - ox).abs() < far && (p.y_m - oy).abs() < far
        };
        if !usable(&before) || !usable(&after) {
            stats.skipped = n;
            return stats;
        }
        self.refresh_angles(&scan.angle_rad[..n]);

        let c = &self.config;
        let (min_range, max_range) = (c.min_range_m, c.max_range_m);
        let clear = c.max_range_clear_m;
        let [sox, soy] = c.sensor_offset_m;
        let (hit, miss) = (self.hit, self.miss);
        let span = after.stamp_ns.saturating_sub(before.stamp_ns);
        let inv_span = if span == 0 { 0.0 } else { 1.0 / span as f64 };
        let (dx, dy) = (after.x_m - before.x_m, after.y_m - before.y_m);
        let dtheta = if span == 0 {
            0.0
        } else {
            shortest_arc(before.theta_rad, after.theta_rad)
        };
        let (mut sin, mut cos) = before.theta_rad.sin_cos();
        let (width, height) = (grid.width() as i64, grid.height() as i64);
        let res = grid.resolution_m();
        let max_ray_m = MAX_RAY_CELLS * res;
        // Grid::cell_of, while the cells are borrowed.
        let cell = |x: f64, y: f64| {
            (
                ((x - ox) / res).floor() as i64,
                ((y - oy) / res).floor() as i64,
            )
        };
        let mut cells = Cells {
            cells: grid.cells_mut(),
            width,
            height,
        };

        for i in 0..n {
            let range = f64::from(scan.range_m[i]);
            // NaN fails every comparison, so it is skipped too.
            let hit_beam = range >= min_range && range < max_range && range > 0.0;
            let (length, end) = if hit_beam {
                (range, End::Hit(hit))
            } else if range >= max_range && range.is_finite() {
                if clear <= 0.0 {
                    stats.max_range += 1;
                    continue;
                }
                (clear, End::Free)
            } else {
                stats.skipped += 1;
                continue;
            };
            let [uc, us] = self.unit[i];
            // A beam angle that is not finite, or a ray of more than MAX_RAY_CELLS cells
            // (only on absurdly fine grids), is no measurement either.
            if !(uc.is_finite() && us.is_finite()) || length > max_ray_m {
                stats.skipped += 1;
                continue;
            }
            let a = if span == 0 {
                0.0
            } else {
                let t = scan
                    .stamp_ns
                    .saturating_add(u64::from(scan.time_offset_ns[i]));
                (t.saturating_sub(before.stamp_ns) as f64 * inv_span).min(1.0)
            };
            if dtheta != 0.0 {
                (sin, cos) = (before.theta_rad + a * dtheta).sin_cos();
            }
            let sx = before.x_m + a * dx + cos * sox - sin * soy;
            let sy = before.y_m + a * dy + sin * sox + cos * soy;
            let (ux, uy) = (cos * uc - sin * us, sin * uc + cos * us);
            let (x0, y0) = cell(sx, sy);
            let (x1, y1) = cell(sx + length * ux, sy + length * uy);
            cells.trace(x0, y0, x1, y1, miss, end);
            if hit_beam {
                stats.hits += 1;
            } else {
                stats.max_range += 1;
            }
        }
        stats
    }
    /// Integrates end points seen from `pose` (in its robot frame, the sensor at the config's
    /// offset), each beam counted `weight` times: a keyframe redrawn
    /// ([`crate::slam::redraw`]). Points out of the grid's reach are skipped.
    pub fn integrate_points(
        &self,
        grid: &mut Grid,
        pose: [f64; 3],
        ends: impl Iterator<Item = [f32; 2]>,
        weight: u8,
    ) {
        let [ox, oy] = grid.origin_m();
        let far = MAX_POSITION_CELLS * grid.resolution_m() - 10.0;
        if !pose[2].is_finite() || (pose[0] - ox).abs() >= far || (pose[1] - oy).abs() >= far {
            return;
        }
        let w = i8::try_from(weight).unwrap_or(i8::MAX);
        let (hit, miss) = (self.hit.saturating_mul(w), self.miss.saturating_mul(w));
        let (sin, cos) = pose[2].sin_cos();
        let [sox, soy] = self.config.sensor_offset_m;
        let (sx, sy) = (
            pose[0] + cos * sox - sin * soy,
            pose[1] + sin * sox + cos * soy,
        );
        let res = grid.resolution_m();
        let cell = |x: f64, y: f64| {
            (
                ((x - ox) / res).floor() as i64,
                ((y - oy) / res).floor() as i64,
            )
        };
        let (width, height) = (grid.width() as i64, grid.height() as i64);
        let mut cells = Cells {
            cells: grid.cells_mut(),
            width,
            height,
        };
        let (x0, y0) = cell(sx, sy);
        for [px, py] in ends {
            let (px, py) = (f64::from(px), f64::from(py));
            let (x1, y1) = cell(pose[0] + cos * px - sin * py, pose[1] + sin * px + cos * py);
            if (x1 - x0).abs().max((y1 - y0).abs()) as f64 > MAX_RAY_CELLS {
                continue;
            }
            cells.trace(x0, y0, x1, y1, miss, End::Hit(hit));
        }
    }
}

#[cfg(test)]
#[path = "mapper_tests.rs"]
mod tests;
