//! The occupancy map reduced to a few thousand cells, each unknown, free or occupied.

use mbot_maps::Grid;

/// What a coarse cell holds; when cells merge, the larger wins (a wall in a block shows).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Cell {
    Unknown,
    Free,
    Occupied,
}

impl Cell {
    fn of_log_odds(v: i8) -> Self {
        match v {
            v if v > 0 => Self::Occupied,
            v if v < 0 => Self::Free,
            _ => Self::Unknown,
        }
    }
}

/// How far, in cells, a rectangle may reach into a cell and still be taken as ending on its
/// edge: the sides of a character and of a cell meet up to rounding only.
const EDGE: f64 = 1e-6;

/// A map downsampled by an integer factor so neither side exceeds `max_side` cells.
#[derive(Debug, Clone, PartialEq)]
pub struct MiniMap {
    pub width: usize,
    pub height: usize,
    /// World size of a coarse cell.
    pub cell_m: f64,
    pub origin_x_m: f64,
    pub origin_y_m: f64,
    /// Size of the map that was reduced, in its own cells.
    pub source_width: u32,
    pub source_height: u32,
    pub source_resolution_m: f32,
    /// Row-major, y = 0 first, like the grid.
    cells: Vec<Cell>,
    /// Coarse cell bounds (x0, y0, x1, y1), inclusive, of every cell that is not unknown.
    known: Option<(usize, usize, usize, usize)>,
}

impl MiniMap {
    pub fn new() -> Self {
        Self {
            width: 0,
            height: 0,
            cell_m: 0.0,
            origin_x_m: 0.0,
            origin_y_m: 0.0,
            source_width: 0,
            source_height: 0,
            source_resolution_m: 0.0,
            cells: Vec::new(),
            known: None,
        }
    }

    /// Reduces `grid` into this map (its storage is reused).
    pub fn update(&mut self, grid: &Grid, max_side: usize) {
        let (w, h) = (grid.width(), grid.height());
        let res = grid.resolution_m() as f32;
        let factor = w.max(h).div_ceil(max_side.max(1));
        self.width = w.div_ceil(factor);
        self.height = h.div_ceil(factor);
        self.cell_m = grid.resolution_m() * factor as f64;
        [self.origin_x_m, self.origin_y_m] = grid.origin_m();
        self.source_width = w as u32;
        self.source_height = h as u32;
        self.source_resolution_m = res;
        self.cells.clear();
        self.cells.resize(self.width * self.height, Cell::Unknown);
        let mut known: Option<(usize, usize, usize, usize)> = None;
        for (y, row) in grid.cells().chunks_exact(w).enumerate() {
            let cy = y / factor;
            for (x, &v) in row.iter().enumerate() {
                let cell = Cell::of_log_odds(v);
                if cell == Cell::Unknown {
                    continue;
                }
                let cx = x / factor;
                let slot = &mut self.cells[cy * self.width + cx];
                *slot = (*slot).max(cell);
                known = Some(known.map_or((cx, cy, cx, cy), |(x0, y0, x1, y1)| {
                    (x0.min(cx), y0.min(cy), x1.max(cx), y1.max(cy))
                }));
            }
        }
        self.known = known;
    }

    pub fn cell(&self, x: usize, y: usize) -> Cell {
        self.cells[y * self.width + x]
    }

    /// The world rectangle (x_min, y_min, x_max, y_max) of the cells that are known, or of
    /// the whole map when none is.
    pub fn known_extent_m(&self) -> (f64, f64, f64, f64) {
        let (x0, y0, x1, y1) = self.known.unwrap_or((
            0,
            0,
            self.width.saturating_sub(1),
            self.height.saturating_sub(1),
        ));
        (
            self.origin_x_m + x0 as f64 * self.cell_m,
            self.origin_y_m + y0 as f64 * self.cell_m,
            self.origin_x_m + (x1 + 1) as f64 * self.cell_m,
            self.origin_y_m + (y1 + 1) as f64 * self.cell_m,
        )
    }

    /// What the world rectangle [x_min, x_max) x [y_min, y_max) holds: the largest of the
    /// coarse cells it touches, unknown outside the map.
    pub fn region(&self, x_min_m: f64, y_min_m: f64, x_max_m: f64, y_max_m: f64) -> Cell {
        if self.width == 0 {
            return Cell::Unknown;
        }
        // In cells, with a rectangle that only touches a cell's edge (up to rounding) not
        // reading it; one narrower than a cell reads the cell it lies in.
        let first = |v_m: f64, origin_m: f64| ((v_m - origin_m) / self.cell_m + EDGE).floor();
        let last = |lo: f64, v_m: f64, origin_m: f64| {
            (((v_m - origin_m) / self.cell_m - EDGE).ceil() - 1.0).max(lo)
        };
        let ix0 = first(x_min_m, self.origin_x_m);
        let ix1 = last(ix0, x_max_m, self.origin_x_m);
        let iy0 = first(y_min_m, self.origin_y_m);
        let iy1 = last(iy0, y_max_m, self.origin_y_m);
        if ix1 < 0.0 || iy1 < 0.0 || ix0 >= self.width as f64 || iy0 >= self.height as f64 {
            return Cell::Unknown;
        }
        let clamp = |i: f64, n: usize| i.clamp(0.0, n as f64 - 1.0) as usize;
        let (x0, x1) = (clamp(ix0, self.width), clamp(ix1, self.width));
        let (y0, y1) = (clamp(iy0, self.height), clamp(iy1, self.height));
        let mut best = Cell::Unknown;
        for y in y0..=y1 {
            for x in x0..=x1 {
                best = best.max(self.cell(x, y));
                if best == Cell::Occupied {
                    return best;
                }
            }
        }
        best
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A `width` x `height` grid at `resolution_m`, every cell `fill`.
    pub(crate) fn grid(width: usize, height: usize, resolution_m: f64, fill: i8) -> Grid {
        let mut g = Grid::new(width, height, resolution_m, [0.0; 2]);
        g.cells_mut().fill(fill);
        g
    }

    #[test]
    fn a_block_with_a_wall_is_occupied_and_free_space_stays_free() {
        let mut g = grid(400, 200, 0.05, -50);
        // One occupied cell at (201, 3), one unknown block at the top right.
        g.set(201, 3, 100);
        for y in 196..200i64 {
            for x in 396..400i64 {
                g.set(x, y, 0);
            }
        }
        let mut m = MiniMap::new();
        m.update(&g, 100);
        // 400 / 100: blocks of 4 x 4 cells, 0.2 m each.
        assert_eq!((m.width, m.height), (100, 50));
        assert!((m.cell_m - 0.2).abs() < 1e-6);
        assert_eq!(m.cell(50, 0), Cell::Occupied);
        assert_eq!(m.cell(49, 0), Cell::Free);
        assert_eq!(m.cell(99, 49), Cell::Unknown);
        assert_eq!(m.region(10.0, 0.0, 10.4, 0.4), Cell::Occupied);
        assert_eq!(m.region(9.0, 0.0, 10.0, 0.4), Cell::Free);
        assert_eq!(m.region(-5.0, -5.0, -1.0, -1.0), Cell::Unknown);
    }

    #[test]
    fn the_known_extent_bounds_what_was_mapped() {
        let mut g = grid(100, 100, 0.1, 0);
        for y in 20..30i64 {
            for x in 40..70i64 {
                g.set(x, y, -10);
            }
        }
        let mut m = MiniMap::new();
        m.update(&g, 100);
        let (x0, y0, x1, y1) = m.known_extent_m();
        assert!(
            (x0 - 4.0).abs() < 1e-6 && (x1 - 7.0).abs() < 1e-6,
            "{x0} {x1}"
        );
        assert!(
            (y0 - 2.0).abs() < 1e-6 && (y1 - 3.0).abs() < 1e-6,
            "{y0} {y1}"
        );
    }
}
