//! The world: a static occupancy bitmap on a regular grid, and where it comes from.
//!
//! A world is loaded from a built-in name (`arena`, `obstacles`, `maze`, `warehouse`, `empty`), from a ROS
//! map_server YAML file (with its PGM image), or from one of the course's `.map` grids. Cells
//! are either occupied or not: unknown cells (between map_server's thresholds, or log-odds 0 in
//! a `.map`) are free to drive through and transparent to the LIDAR, as is everything outside
//! the grid.

use std::path::Path;

/// A world that cannot be loaded, saying which file and where in it.
#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    /// The map file is unreadable or malformed (file, line, key or byte offset).
    #[error(transparent)]
    Map(#[from] mbot_maps::MapFileError),
    #[error("unknown world '{name}' (built in: {}; or a path to a map_server .yaml or a course .map file)", crate::sim::builtin::BUILTIN_WORLDS.join(", "))]
    Unknown { name: String },
}

/// A static 2D world: an occupancy bitmap, its cell size and where it lies.
#[derive(Debug, Clone, PartialEq)]
pub struct World {
    width: usize,
    height: usize,
    resolution_m: f64,
    origin: [f64; 3],
    /// Row-major, row y = 0 (the lowest y) first.
    occupied: Vec<bool>,
}

impl World {
    /// A world of `width` x `height` cells of `resolution_m`, cell (0, 0) having its corner at
    /// `origin` = [x, y, yaw] (yaw turns the grid counter-clockwise about that corner).
    /// `occupied` is row-major, y = 0 first. Panics if its length is not `width * height` or
    /// the resolution is not a positive number (the loaders check both first).
    pub fn new(
        width: usize,
        height: usize,
        resolution_m: f64,
        origin: [f64; 3],
        occupied: Vec<bool>,
    ) -> Self {
        assert_eq!(
            occupied.len(),
            width * height,
            "cells of a {width}x{height} world"
        );
        assert!(
            resolution_m.is_finite() && resolution_m > 0.0,
            "resolution {resolution_m}"
        );
        Self {
            width,
            height,
            resolution_m,
            origin,
            occupied,
        }
    }

    /// A floor without walls.
    pub fn empty() -> Self {
        Self::new(0, 0, 0.05, [0.0; 3], Vec::new())
    }

    /// A built-in world by name, a map_server YAML file (`.yaml`, `.yml`) or a course `.map`.
    pub fn load(name_or_path: &str) -> Result<Self, WorldError> {
        if let Some(world) = Self::builtin(name_or_path) {
            return Ok(world);
        }
        let path = Path::new(name_or_path);
        match path.extension().and_then(|e| e.to_str()) {
            Some("yaml" | "yml") => Ok(Self::from_grid(&mbot_maps::map_server::load(path)?)),
            Some("map") => Ok(Self::from_grid(&mbot_maps::course_map::load(path)?)),
            _ => Err(WorldError::Unknown {
                name: name_or_path.to_string(),
            }),
        }
    }

    /// The occupied cells (log-odds > 0) of an occupancy grid; unknown cells are free.
    pub fn from_grid(grid: &mbot_maps::Grid) -> Self {
        let [x, y] = grid.origin_m();
        let occupied = grid.cells().iter().map(|&c| c > 0).collect();
        Self::new(
            grid.width(),
            grid.height(),
            grid.resolution_m(),
            [x, y, 0.0],
            occupied,
        )
    }

    /// A built-in world (`arena`, `obstacles`, `maze`, `warehouse`, `empty`), made by code.
    pub fn builtin(name: &str) -> Option<Self> {
        crate::sim::builtin::world(name)
    }

    pub fn width(&self) -> usize {
        self.width
    }

    pub fn height(&self) -> usize {
        self.height
    }

    pub fn resolution_m(&self) -> f64 {
        self.resolution_m
    }

    /// [x, y, yaw] of the corner of cell (0, 0).
    pub fn origin(&self) -> [f64; 3] {
        self.origin
    }

    /// The bitmap, row-major, y = 0 first.
    pub fn cells(&self) -> &[bool] {
        &self.occupied
    }

    /// How many cells are occupied.
    pub fn occupied_count(&self) -> usize {
        self.occupied.iter().filter(|&&c| c).count()
    }

    /// Whether cell (ix, iy) is occupied; cells outside the grid are free.
    #[inline]
    pub fn cell_occupied(&self, ix: i64, iy: i64) -> bool {
        ix >= 0
            && iy >= 0
            && (ix as usize) < self.width
            && (iy as usize) < self.height
            && self.occupied[iy as usize * self.width + ix as usize]
    }

    /// A world point in grid units (cells) of the grid's own frame.
    #[inline]
    pub(crate) fn to_grid(&self, x: f64, y: f64) -> (f64, f64) {
        let (dx, dy) = (x - self.origin[0], y - self.origin[1]);
        let (gx, gy) = if self.origin[2] == 0.0 {
            (dx, dy)
        } else {
            let (s, c) = self.origin[2].sin_cos();
            (c * dx + s * dy, -s * dx + c * dy)
        };
        (gx / self.resolution_m, gy / self.resolution_m)
    }

    /// The cell holding a world point: `floor((p - origin) / resolution)` in the grid's frame.
    pub fn cell_of(&self, x: f64, y: f64) -> (i64, i64) {
        let (gx, gy) = self.to_grid(x, y);
        (gx.floor() as i64, gy.floor() as i64)
    }

    /// Whether the world point (x, y) lies on the world's grid; a world without cells (the
    /// empty floor) holds every point.
    pub fn contains(&self, x: f64, y: f64) -> bool {
        if self.width == 0 || self.height == 0 {
            return true;
        }
        let (ix, iy) = self.cell_of(x, y);
        ix >= 0 && iy >= 0 && (ix as usize) < self.width && (iy as usize) < self.height
    }

    /// Whether the world point (x, y) lies in an occupied cell.
    pub fn is_occupied(&self, x: f64, y: f64) -> bool {
        let (ix, iy) = self.cell_of(x, y);
        self.cell_occupied(ix, iy)
    }

    /// Whether a disc of `radius_m` centred at (x, y) overlaps an occupied cell (touching is
    /// not overlapping).
    pub fn disc_overlaps(&self, x: f64, y: f64, radius_m: f64) -> bool {
        if self.occupied.is_empty() {
            return false;
        }
        let (gx, gy) = self.to_grid(x, y);
        let r = radius_m / self.resolution_m;
        let (x0, x1) = ((gx - r).floor() as i64, (gx + r).floor() as i64);
        let (y0, y1) = ((gy - r).floor() as i64, (gy + r).floor() as i64);
        let (w, h) = (self.width as i64, self.height as i64);
        if x1 < 0 || y1 < 0 || x0 >= w || y0 >= h {
            return false;
        }
        let r2 = r * r;
        for iy in y0.max(0)..=y1.min(h - 1) {
            let row = &self.occupied[iy as usize * self.width..][..self.width];
            let cy = gy.clamp(iy as f64, (iy + 1) as f64) - gy;
            for ix in x0.max(0)..=x1.min(w - 1) {
                if row[ix as usize] {
                    let cx = gx.clamp(ix as f64, (ix + 1) as f64) - gx;
                    if cx * cx + cy * cy < r2 {
                        return true;
                    }
                }
            }
        }
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn one_cell() -> World {
        // 3 x 3 cells of 1 m from (-1.5, -1.5): only the centre cell is occupied.
        let mut cells = vec![false; 9];
        cells[4] = true;
        World::new(3, 3, 1.0, [-1.5, -1.5, 0.0], cells)
    }

    #[test]
    fn cells_are_floor_of_position_over_resolution() {
        let w = one_cell();
        assert!(w.is_occupied(0.0, 0.0));
        assert!(w.is_occupied(0.49, -0.49));
        assert!(!w.is_occupied(0.51, 0.0));
        assert!(!w.is_occupied(10.0, 10.0));
        assert_eq!(w.cell_of(-1.5, -1.5), (0, 0));
        assert_eq!(w.cell_of(-1.6, 0.0), (-1, 1));
    }

    #[test]
    fn discs_overlap_only_when_closer_than_their_radius() {
        let w = one_cell();
        assert!(w.disc_overlaps(0.9, 0.0, 0.41));
        assert!(!w.disc_overlaps(0.9, 0.0, 0.39));
        // Diagonal to the corner (0.5, 0.5).
        assert!(!w.disc_overlaps(1.0, 1.0, 0.7));
        assert!(w.disc_overlaps(1.0, 1.0, 0.71));
        assert!(!World::empty().disc_overlaps(0.0, 0.0, 1.0));
    }

    #[test]
    fn a_rotated_grid_turns_about_its_origin() {
        let mut cells = vec![false; 2];
        cells[1] = true;
        // Two 1 m cells along the grid's x axis, turned a quarter left: cell 1 is at y in [1, 2].
        let w = World::new(2, 1, 1.0, [0.0, 0.0, core::f64::consts::FRAC_PI_2], cells);
        assert!(w.is_occupied(-0.5, 1.5));
        assert!(!w.is_occupied(-0.5, 0.5));
        assert!(!w.is_occupied(1.5, 0.5));
    }
}
