//! A map that grows as the robot goes: when a scan would write past the grid, the grid gains
//! whole 64-cell tiles on that side ([`Grid::grown`]), so its corner stays on the tile
//! boundary its tiles are numbered from, and memory follows what was seen.

use super::Mapper;
use mbot_maps::tiles::TILE_SIDE;
use mbot_maps::Grid;
use mbot_runtime::config::{Invalid, Validate};
use mbot_runtime::msg::{LidarScan, MAX_SCAN_BEAMS};
use serde::Deserialize;

#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GrowthConfig {
    /// Grow the grid when a scan reaches past it; off: the grid is fixed at start.
    pub enabled: bool,
    /// Cells of free margin kept between what a scan reaches and the grid's edge.
    pub margin_cells: usize,
    /// The grid never grows past this many cells (default 4096 x 4096: 205 m a side at
    /// 0.05 m, 16 MiB of cells); beyond it, a scan writes what falls inside.
    pub max_cells: u64,
}

impl Default for GrowthConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            margin_cells: 16,
            max_cells: 4096 * 4096,
        }
    }
}

impl Validate for GrowthConfig {
    fn validate(&self) -> Result<(), Invalid> {
        if self.max_cells == 0 {
            return Err(Invalid::new("max_cells", "must be at least 1"));
        }
        Ok(())
    }
}

impl Mapper {
    /// The box (min x, min y, max x, max y, in metres) of everything `scan` writes when cast
    /// from `pose` (the sensor offset and each beam's range as [`Mapper::integrate`] takes
    /// it: a beam at or past the maximum range clears to `max_range_clear_m`). None when no
    /// beam writes anything.
    pub fn reach(&self, scan: &LidarScan, pose: [f64; 3]) -> Option<[f64; 4]> {
        let c = self.config();
        let (sin, cos) = pose[2].sin_cos();
        let [sox, soy] = c.sensor_offset_m;
        let sensor = [
            pose[0] + cos * sox - sin * soy,
            pose[1] + sin * sox + cos * soy,
        ];
        let n = (scan.beam_count as usize).min(MAX_SCAN_BEAMS);
        let mut bounds: Option<[f64; 4]> = None;
        for (&r, &a) in scan.range_m[..n].iter().zip(&scan.angle_rad[..n]) {
            let r = f64::from(r);
            if !r.is_finite() || r <= 0.0 || r < c.min_range_m {
                continue;
            }
            let r = if r >= c.max_range_m {
                c.max_range_clear_m
            } else {
                r
            };
            let (s, co) = (pose[2] + f64::from(a)).sin_cos();
            let [x, y] = [sensor[0] + co * r, sensor[1] + s * r];
            let b = bounds.get_or_insert([x, y, x, y]);
            *b = [b[0].min(x), b[1].min(y), b[2].max(x), b[3].max(y)];
        }
        bounds
    }
}

/// `grid` grown by whole tiles to hold `reach` with `margin_cells` to spare, if it does not
/// already and the result stays within `max_cells`; None otherwise.
pub fn grown_to_hold(grid: &Grid, reach: [f64; 4], config: &GrowthConfig) -> Option<Grid> {
    if !config.enabled || reach.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let res = grid.resolution_m();
    let margin = config.margin_cells as f64 * res;
    let [ox, oy] = grid.origin_m();
    let (ex, ey) = (
        ox + grid.width() as f64 * res,
        oy + grid.height() as f64 * res,
    );
    let tile_m = TILE_SIDE as f64 * res;
    // Whole tiles needed to move an edge out by `short` metres.
    let tiles = |short: f64| -> usize {
        if short > 0.0 {
            (short / tile_m).ceil() as usize * TILE_SIDE
        } else {
            0
        }
    };
    let left = tiles(ox - (reach[0] - margin));
    let bottom = tiles(oy - (reach[1] - margin));
    let right = tiles(reach[2] + margin - ex);
    let top = tiles(reach[3] + margin - ey);
    if left + bottom + right + top == 0 {
        return None;
    }
    let cells = (grid.width() + left + right) as u64 * (grid.height() + bottom + top) as u64;
    (cells <= config.max_cells).then(|| grid.grown(left, bottom, right, top))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mapping::MapperConfig;

    fn scan(ranges: &[(f32, f32)]) -> Box<LidarScan> {
        let mut s = LidarScan::boxed_empty();
        s.beam_count = ranges.len() as u32;
        for (i, &(r, a)) in ranges.iter().enumerate() {
            s.range_m[i] = r;
            s.angle_rad[i] = a;
        }
        s
    }

    #[test]
    fn the_reach_is_where_the_beams_end_and_a_max_range_beam_clears_to_its_limit() {
        let config = MapperConfig {
            max_range_m: 10.0,
            max_range_clear_m: 3.0,
            sensor_offset_m: [0.0; 2],
            ..MapperConfig::default()
        };
        let m = Mapper::new(config).unwrap();
        let half_pi = std::f32::consts::FRAC_PI_2;
        let s = scan(&[(2.0, 0.0), (12.0, half_pi), (f32::NAN, 1.0), (0.0, 2.0)]);
        let b = m.reach(&s, [1.0, 1.0, 0.0]).unwrap();
        let expected = [1.0, 1.0, 3.0, 4.0];
        for (got, want) in b.iter().zip(expected) {
            assert!((got - want).abs() < 1e-6, "{b:?}");
        }
        assert!(m.reach(&scan(&[(0.0, 0.0)]), [0.0; 3]).is_none());
    }

    #[test]
    fn a_grid_grows_by_whole_tiles_on_the_side_a_scan_leaves_it() {
        let g = Grid::new(100, 100, 0.05, [0.0, 0.0]);
        let config = GrowthConfig::default();
        // Inside with the margin to spare: no growth.
        assert!(grown_to_hold(&g, [1.0, 1.0, 4.0, 4.0], &config).is_none());
        // 0.5 m past the east edge: one tile east (3.2 m), nothing elsewhere.
        let big = grown_to_hold(&g, [1.0, 1.0, 5.5, 4.0], &config).unwrap();
        assert_eq!(
            (big.width(), big.height(), big.origin_m()),
            (164, 100, [0.0, 0.0])
        );
        // 4 m past the south-west corner: two tiles west and south, the origin moved.
        let big = grown_to_hold(&g, [-4.0, -4.0, 1.0, 1.0], &config).unwrap();
        assert_eq!((big.width(), big.height()), (228, 228));
        let o = big.origin_m();
        assert!(
            (o[0] + 6.4).abs() < 1e-9 && (o[1] + 6.4).abs() < 1e-9,
            "{o:?}"
        );
        // Beyond the cap, or when off, the grid stays.
        let capped = GrowthConfig {
            max_cells: 100 * 163,
            ..config
        };
        assert!(grown_to_hold(&g, [1.0, 1.0, 5.5, 4.0], &capped).is_none());
        let off = GrowthConfig {
            enabled: false,
            ..config
        };
        assert!(grown_to_hold(&g, [-4.0, -4.0, 1.0, 1.0], &off).is_none());
    }
}
