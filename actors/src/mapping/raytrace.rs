//! Integer Bresenham over the grid's cells: the inner loop of scan integration.

/// What happens to the last cell of a ray.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum End {
    /// The beam hit something there: add this much log-odds.
    Hit(i8),
    /// The beam saw nothing this far: the last cell is free like the others.
    Free,
}

/// Lowers a cell by `miss`, never below -127.
#[inline(always)]
fn free(cell: &mut i8, miss: i8) {
    *cell = cell.saturating_sub(miss).max(-127);
}

#[inline(always)]
fn finish(cell: &mut i8, miss: i8, end: End) {
    match end {
        End::Hit(hit) => *cell = cell.saturating_add(hit).max(-127),
        End::Free => free(cell, miss),
    }
}

/// A grid's cells seen as a rectangle.
pub(crate) struct Cells<'a> {
    pub cells: &'a mut [i8],
    pub width: i64,
    pub height: i64,
}

impl Cells<'_> {
    #[inline(always)]
    fn inside(&self, x: i64, y: i64) -> bool {
        (x as u64) < self.width as u64 && (y as u64) < self.height as u64
    }

    /// Traces cell (x0, y0) to (x1, y1): every cell before the last is free, the last one
    /// is `end`. Cells outside the grid are skipped.
    ///
    /// Bresenham along the major axis, the minor step chosen without a branch (a select),
    /// so the loop has no mispredictions.
    pub fn trace(&mut self, x0: i64, y0: i64, x1: i64, y1: i64, miss: i8, end: End) {
        let (dx, dy) = ((x1 - x0).abs(), (y1 - y0).abs());
        let (sx, sy) = ((x1 - x0).signum(), (y1 - y0).signum());
        // (steps, minor count, major step in x and y, minor step in x and y)
        let (major, minor, (mx, my), (nx, ny)) = if dx >= dy {
            (dx, dy, (sx, 0), (0, sy))
        } else {
            (dy, dx, (0, sy), (sx, 0))
        };
        let mut e = 2 * minor - major;
        let (e_straight, e_diagonal) = (2 * minor, 2 * (minor - major));
        if self.inside(x0, y0) && self.inside(x1, y1) {
            // Every cell between two cells of a rectangle is in it: walk by index alone.
            let w = self.width;
            let straight = (my * w + mx) as isize;
            let diagonal = straight + (ny * w + nx) as isize;
            let mut idx = (y0 * w + x0) as usize;
            for _ in 0..major {
                free(&mut self.cells[idx], miss);
                let step = e > 0;
                idx = idx.wrapping_add_signed(if step { diagonal } else { straight });
                e += if step { e_diagonal } else { e_straight };
            }
            debug_assert_eq!(idx, (y1 * w + x1) as usize);
            finish(&mut self.cells[idx], miss, end);
            return;
        }
        // One end is outside: the ray runs monotonically in x and y, so once it has been in
        // the grid and left it, it never comes back; and a ray whose bounding box misses the
        // grid never enters it.
        if x0.max(x1) < 0 || y0.max(y1) < 0 || x0.min(x1) >= self.width || y0.min(y1) >= self.height
        {
            return;
        }
        let (mut x, mut y) = (x0, y0);
        let mut entered = false;
        for _ in 0..major {
            if self.inside(x, y) {
                entered = true;
                let i = (y * self.width + x) as usize;
                free(&mut self.cells[i], miss);
            } else if entered {
                return;
            }
            let step = e > 0;
            x += mx + if step { nx } else { 0 };
            y += my + if step { ny } else { 0 };
            e += if step { e_diagonal } else { e_straight };
        }
        debug_assert_eq!((x, y), (x1, y1));
        if self.inside(x, y) {
            let i = (y * self.width + x) as usize;
            finish(&mut self.cells[i], miss, end);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn traced(w: i64, h: i64, a: (i64, i64), b: (i64, i64), end: End) -> Vec<i8> {
        let mut cells = vec![0i8; (w * h) as usize];
        Cells {
            cells: &mut cells,
            width: w,
            height: h,
        }
        .trace(a.0, a.1, b.0, b.1, 1, end);
        cells
    }

    #[test]
    fn a_diagonal_visits_one_cell_per_step_and_hits_the_end() {
        let c = traced(4, 4, (0, 0), (3, 3), End::Hit(3));
        for i in 0..3 {
            assert_eq!(c[i * 4 + i], -1);
        }
        assert_eq!(c[15], 3);
        assert_eq!(c.iter().filter(|&&v| v != 0).count(), 4);
    }

    #[test]
    fn clipped_rays_mark_only_their_cells_inside() {
        // From outside on the left, through the grid, ending outside on the right.
        let c = traced(4, 1, (-3, 0), (6, 0), End::Hit(3));
        assert_eq!(c, vec![-1, -1, -1, -1]);
        // Ending inside: the hit lands.
        let c = traced(4, 1, (-3, 0), (2, 0), End::Hit(3));
        assert_eq!(c, vec![-1, -1, 3, 0]);
        // Missing the grid altogether.
        let c = traced(4, 1, (-3, 1), (6, 1), End::Hit(3));
        assert!(c.iter().all(|&v| v == 0));
        // A max-range ray frees its last cell too.
        let c = traced(4, 1, (3, 0), (1, 0), End::Free);
        assert_eq!(c, vec![0, -1, -1, -1]);
    }

    #[test]
    fn both_tracers_mark_the_same_cells_one_per_major_step() {
        for (x1, y1) in (-1..14).flat_map(|x| (-1..14).map(move |y| (x, y))) {
            // In a 15 x 15 grid every end is inside: the fast tracer.
            let wide = traced(15, 15, (7, 7), (x1 + 1, y1 + 1), End::Hit(3));
            let steps = (x1 - 6).abs().max((y1 - 6).abs()) as usize;
            assert_eq!(wide[((y1 + 1) * 15 + x1 + 1) as usize], 3);
            assert_eq!(
                wide.iter().filter(|&&v| v == -1).count(),
                steps,
                "to ({x1}, {y1})"
            );
            // In the 13 x 13 grid inside it, ends on the rim are outside: the checked tracer
            // must mark the same cells.
            let narrow = traced(13, 13, (6, 6), (x1, y1), End::Hit(3));
            for (y, row) in narrow.chunks(13).enumerate() {
                assert_eq!(
                    row,
                    &wide[(y + 1) * 15 + 1..(y + 1) * 15 + 14],
                    "to ({x1}, {y1})"
                );
            }
        }
    }

    #[test]
    fn the_same_cell_is_only_the_end() {
        let c = traced(2, 2, (1, 1), (1, 1), End::Hit(3));
        assert_eq!(c, vec![0, 0, 0, 3]);
    }
}
