//! The occupancy grid: int8 log-odds per cell (> 0 occupied, 0 unknown, < 0 free), as the
//! course's maps. Cell (0, 0) has its corner at `origin`; rows run along y, y = 0 first.

/// The finest and coarsest cell a map file may declare, in metres: a millimetre, ten metres.
/// Outside them a file is a mistake (a resolution in cm, 1e6 for 1e-6), not a map.
pub const MIN_RESOLUTION_M: f64 = 0.001;
pub const MAX_RESOLUTION_M: f64 = 10.0;

/// Why a map file's resolution cannot be used, if it cannot.
pub fn resolution_refusal(resolution_m: f64) -> Option<String> {
    (!(MIN_RESOLUTION_M..=MAX_RESOLUTION_M).contains(&resolution_m)).then(|| {
        format!(
            "must be between {MIN_RESOLUTION_M} and {MAX_RESOLUTION_M} m a cell, got {resolution_m}"
        )
    })
}

/// A log-odds occupancy grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    width: usize,
    height: usize,
    resolution_m: f64,
    origin_m: [f64; 2],
    cells: Vec<i8>,
}

impl Grid {
    /// An all-unknown grid. Panics on a zero size or a non-positive resolution, which are
    /// programming errors (configs are checked before they get here).
    pub fn new(width: usize, height: usize, resolution_m: f64, origin_m: [f64; 2]) -> Self {
        assert!(width > 0 && height > 0, "a grid needs cells");
        assert!(
            resolution_m > 0.0 && resolution_m.is_finite(),
            "a grid needs a positive resolution"
        );
        Self {
            width,
            height,
            resolution_m,
            origin_m,
            cells: vec![0; width * height],
        }
    }

    /// A grid of the given cells (row-major, y = 0 first); None if the count is wrong.
    pub fn from_cells(
        width: usize,
        height: usize,
        resolution_m: f64,
        origin_m: [f64; 2],
        cells: Vec<i8>,
    ) -> Option<Self> {
        (width > 0 && height > 0 && resolution_m > 0.0 && cells.len() == width * height).then_some(
            Self {
                width,
                height,
                resolution_m,
                origin_m,
                cells,
            },
        )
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

    pub fn origin_m(&self) -> [f64; 2] {
        self.origin_m
    }

    pub fn cells(&self) -> &[i8] {
        &self.cells
    }

    pub fn cells_mut(&mut self) -> &mut [i8] {
        &mut self.cells
    }

    /// The cell containing world point (x, y): floor((p - origin) / resolution), as the course.
    pub fn cell_of(&self, x_m: f64, y_m: f64) -> (i64, i64) {
        (
            ((x_m - self.origin_m[0]) / self.resolution_m).floor() as i64,
            ((y_m - self.origin_m[1]) / self.resolution_m).floor() as i64,
        )
    }

    /// The world point at the centre of a cell.
    pub fn center_of(&self, cx: i64, cy: i64) -> [f64; 2] {
        [
            self.origin_m[0] + (cx as f64 + 0.5) * self.resolution_m,
            self.origin_m[1] + (cy as f64 + 0.5) * self.resolution_m,
        ]
    }

    pub fn contains(&self, cx: i64, cy: i64) -> bool {
        cx >= 0 && cy >= 0 && (cx as usize) < self.width && (cy as usize) < self.height
    }

    /// Index of an in-bounds cell.
    pub fn index(&self, cx: i64, cy: i64) -> Option<usize> {
        self.contains(cx, cy)
            .then(|| cy as usize * self.width + cx as usize)
    }

    /// Log-odds of a cell; None outside the grid.
    pub fn get(&self, cx: i64, cy: i64) -> Option<i8> {
        self.index(cx, cy).map(|i| self.cells[i])
    }

    /// Sets a cell; false (and nothing changed) outside the grid.
    pub fn set(&mut self, cx: i64, cy: i64, value: i8) -> bool {
        match self.index(cx, cy) {
            Some(i) => {
                self.cells[i] = value;
                true
            }
            None => false,
        }
    }
}

impl Grid {
    /// This grid with `left`, `bottom`, `right` and `top` unknown cells added on each side:
    /// the same cells at the same world places, the origin moved by `left` and `bottom`.
    pub fn grown(&self, left: usize, bottom: usize, right: usize, top: usize) -> Self {
        let width = self.width + left + right;
        let height = self.height + bottom + top;
        let mut cells = vec![0; width * height];
        for (y, row) in self.cells.chunks_exact(self.width).enumerate() {
            let start = (y + bottom) * width + left;
            cells[start..start + self.width].copy_from_slice(row);
        }
        Self {
            width,
            height,
            resolution_m: self.resolution_m,
            origin_m: [
                self.origin_m[0] - left as f64 * self.resolution_m,
                self.origin_m[1] - bottom as f64 * self.resolution_m,
            ],
            cells,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_follow_the_courses_floor_rule() {
        let g = Grid::new(200, 100, 0.05, [-5.0, -2.5]);
        assert_eq!(g.cell_of(-5.0, -2.5), (0, 0));
        assert_eq!(g.cell_of(-4.951, -2.451), (0, 0));
        assert_eq!(g.cell_of(-4.94, -2.44), (1, 1));
        assert_eq!(g.cell_of(-5.01, 0.0), (-1, 50));
        let c = g.center_of(1, 1);
        assert!((c[0] + 4.925).abs() < 1e-12 && (c[1] + 2.425).abs() < 1e-12);
        assert_eq!(g.index(199, 99), Some(99 * 200 + 199));
        assert_eq!(g.index(200, 0), None);
    }

    #[test]
    fn set_and_get_stay_inside() {
        let mut g = Grid::new(3, 2, 1.0, [0.0, 0.0]);
        assert!(g.set(2, 1, 100));
        assert_eq!(g.get(2, 1), Some(100));
        assert!(!g.set(3, 0, 1));
        assert_eq!(g.cells().iter().filter(|&&c| c != 0).count(), 1);
        assert!(Grid::from_cells(2, 2, 0.1, [0.0; 2], vec![0; 3]).is_none());
    }

    #[test]
    fn a_grown_grid_keeps_every_cell_at_its_world_place() {
        let mut g = Grid::new(3, 2, 0.5, [1.0, -1.0]);
        g.set(0, 0, 10);
        g.set(2, 1, -20);
        let big = g.grown(2, 1, 0, 3);
        assert_eq!((big.width(), big.height()), (5, 6));
        assert_eq!(big.origin_m(), [0.0, -1.5]);
        for (x, y, v) in [(1.1, -0.9, 10), (2.1, -0.4, -20)] {
            let (a, b) = (g.cell_of(x, y), big.cell_of(x, y));
            assert_eq!(g.get(a.0, a.1), Some(v));
            assert_eq!(big.get(b.0, b.1), Some(v));
        }
        assert_eq!(big.cells().iter().filter(|&&c| c != 0).count(), 2);
    }
}
