//! From a searched path of cells to the few points a motion controller drives to.
//!
//! - [`cells_on_segment`]: every cell a straight segment passes through (a grid traversal,
//!   Amanatides and Woo), and where it passes through a cell corner (to within
//!   [`CORNER_TOLERANCE`] of the segment's length), the two cells beside that corner as
//!   well. A segment is clear when all of them are, which is what the
//!   course's test asks of every point of the path, whichever cell a point on a corner is
//!   counted in.
//! - [`Simplifier`]: Ramer-Douglas-Peucker over the path's points (the exact start, the
//!   centres of the cells between, the exact goal), iteratively on a preallocated stack. A
//!   stretch becomes one segment when every point of it lies within the tolerance of that
//!   segment *and* the segment is clear; otherwise it is split at its farthest point. So the
//!   result keeps the corners of the route the cost model chose (not any-angle shortcuts
//!   that would graze obstacles the cost kept the path away from), plus whatever point a
//!   clear segment needs. Every segment of the searched path itself is clear (a diagonal
//!   move never passes between two blocked cells), so splitting always ends on clear
//!   segments.

/// How near (as a fraction of the segment) two boundary crossings count as one corner. The
/// same segment computed twice (from cell centres, from metres) lands a hair to either
/// side of an exact corner; without a tolerance one check saw one side cell, the other the
/// other, and a path the planner found clear failed the check of its own segments.
pub const CORNER_TOLERANCE: f64 = 1e-9;

/// Calls `visit(x, y)` for every cell the segment from `a` to `b` (cell units: cell (i, j)
/// spans [i, i + 1) x [j, j + 1)) passes through, in order, plus the two cells beside any
/// corner it passes exactly through; stops and returns false as soon as `visit` does.
/// Non-finite points give false.
pub fn cells_on_segment(a: [f64; 2], b: [f64; 2], mut visit: impl FnMut(i64, i64) -> bool) -> bool {
    if !a.iter().chain(&b).all(|v| v.is_finite()) {
        return false;
    }
    let (mut x, mut y) = (a[0].floor() as i64, a[1].floor() as i64);
    let (ex, ey) = (b[0].floor() as i64, b[1].floor() as i64);
    if !visit(x, y) {
        return false;
    }
    // Per axis: the step, the segment parameter of the next cell boundary, and between two.
    let axis = |p: f64, cell: i64, d: f64| {
        if d > 0.0 {
            (1, (cell as f64 + 1.0 - p) / d, 1.0 / d)
        } else if d < 0.0 {
            (-1, (cell as f64 - p) / d, -1.0 / d)
        } else {
            (0, f64::INFINITY, f64::INFINITY)
        }
    };
    let (sx, mut tx, dtx) = axis(a[0], x, b[0] - a[0]);
    let (sy, mut ty, dty) = axis(a[1], y, b[1] - a[1]);
    let mut left = (ex - x).abs() + (ey - y).abs();
    while left > 0 {
        if tx < ty - CORNER_TOLERANCE {
            x += sx;
            tx += dtx;
            left -= 1;
        } else if ty < tx - CORNER_TOLERANCE {
            y += sy;
            ty += dty;
            left -= 1;
        } else {
            if !visit(x + sx, y) || !visit(x, y + sy) {
                return false;
            }
            (x, y) = (x + sx, y + sy);
            tx += dtx;
            ty += dty;
            left -= 2;
        }
        if !visit(x, y) {
            return false;
        }
    }
    // Rounding can only have swapped steps within a hair of a corner: end on the end cell.
    (x, y) == (ex, ey) || visit(ex, ey)
}

/// Squared distance from `p` to the segment `a`-`b`.
fn dist_sq_to_segment(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (abx, aby) = (b[0] - a[0], b[1] - a[1]);
    let (apx, apy) = (p[0] - a[0], p[1] - a[1]);
    let len_sq = abx * abx + aby * aby;
    let t = if len_sq > 0.0 {
        ((apx * abx + apy * aby) / len_sq).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let (dx, dy) = (apx - t * abx, apy - t * aby);
    dx * dx + dy * dy
}

/// Ramer-Douglas-Peucker with a clearance test, on buffers kept between runs.
#[derive(Debug, Clone, Default)]
pub struct Simplifier {
    keep: Vec<bool>,
    stack: Vec<(u32, u32)>,
}

impl Simplifier {
    /// Room for paths of up to `points` points, so runs on them never allocate.
    pub fn reserve(&mut self, points: usize) {
        if self.keep.len() < points {
            self.keep.resize(points, false);
        }
        self.stack.clear();
        self.stack.reserve(points);
    }

    /// Simplifies the `n` points `point(0..n)` and calls `emit(i)` for the kept ones in
    /// order (always the first and the last). `clear(a, b)` says whether a segment may be
    /// used; `tolerance` is in the points' units.
    pub fn run(
        &mut self,
        n: usize,
        point: impl Fn(usize) -> [f64; 2],
        tolerance: f64,
        clear: impl Fn([f64; 2], [f64; 2]) -> bool,
        mut emit: impl FnMut(usize),
    ) {
        if n == 0 {
            return;
        }
        self.reserve(n);
        let keep = &mut self.keep[..n];
        keep.fill(false);
        keep[0] = true;
        keep[n - 1] = true;
        let tol_sq = tolerance * tolerance;
        self.stack.clear();
        self.stack.push((0, (n - 1) as u32));
        while let Some((i, j)) = self.stack.pop() {
            let (i, j) = (i as usize, j as usize);
            if j <= i + 1 {
                continue;
            }
            let (a, b) = (point(i), point(j));
            let (mut worst, mut worst_sq) = (i + 1, -1.0);
            for k in i + 1..j {
                let d = dist_sq_to_segment(point(k), a, b);
                if d > worst_sq {
                    (worst, worst_sq) = (k, d);
                }
            }
            if worst_sq > tol_sq || !clear(a, b) {
                keep[worst] = true;
                self.stack.push((worst as u32, j as u32));
                self.stack.push((i as u32, worst as u32));
            }
        }
        for (i, _) in keep.iter().enumerate().filter(|(_, &k)| k) {
            emit(i);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cells(a: [f64; 2], b: [f64; 2]) -> Vec<(i64, i64)> {
        let mut v = Vec::new();
        assert!(cells_on_segment(a, b, |x, y| {
            v.push((x, y));
            true
        }));
        v
    }

    #[test]
    fn a_segment_a_hair_off_a_corner_is_judged_like_one_through_it() {
        // Found on the 32-bit build's random planning test: the planner's simplifier (from
        // cell centres) and the check of its path (from metres) computed this segment a
        // rounding error apart, on either side of the corner (1, 4), and disagreed on
        // whether it was clear.
        for blocked in [(0, 4), (1, 3)] {
            for dy in [-1e-13, 0.0, 1e-13] {
                let clear = cells_on_segment([0.5, 0.5], [1.5, 7.5 + dy], |x, y| (x, y) != blocked);
                assert!(!clear, "blocked {blocked:?}, end {dy:e} off the corner");
            }
        }
    }

    #[test]
    fn the_traversal_visits_every_crossed_cell_and_both_sides_of_a_corner() {
        assert_eq!(cells([0.5, 0.5], [2.5, 0.5]), [(0, 0), (1, 0), (2, 0)]);
        assert_eq!(
            cells([0.5, 0.5], [1.5, 1.5]),
            [(0, 0), (1, 0), (0, 1), (1, 1)]
        );
        assert_eq!(cells([2.5, 0.2], [0.5, 0.8]), [(2, 0), (1, 0), (0, 0)]);
        // A shallow slope: (0.1, 0.1) to (2.9, 1.3) crosses y = 1 at x = 2.2.
        assert_eq!(
            cells([0.1, 0.1], [2.9, 1.3]),
            [(0, 0), (1, 0), (2, 0), (2, 1)]
        );
        assert_eq!(
            cells([-0.5, -0.5], [-0.5, -2.5]),
            [(-1, -1), (-1, -2), (-1, -3)]
        );
        assert_eq!(cells([0.3, 0.3], [0.3, 0.3]), [(0, 0)]);
        assert!(!cells_on_segment([f64::NAN, 0.0], [1.0, 1.0], |_, _| true));
        // Stops at the first refusal.
        let mut seen = 0;
        assert!(!cells_on_segment([0.5, 0.5], [9.5, 0.5], |x, _| {
            seen += 1;
            x < 3
        }));
        assert_eq!(seen, 4);
    }

    fn simplify(
        points: &[[f64; 2]],
        tol: f64,
        clear: impl Fn([f64; 2], [f64; 2]) -> bool,
    ) -> Vec<usize> {
        let mut s = Simplifier::default();
        let mut out = Vec::new();
        s.run(points.len(), |i| points[i], tol, clear, |i| out.push(i));
        out
    }

    #[test]
    fn straight_runs_and_staircases_collapse_and_corners_stay() {
        let line: Vec<[f64; 2]> = (0..10).map(|i| [i as f64, 0.0]).collect();
        assert_eq!(simplify(&line, 0.0, |_, _| true), [0, 9]);
        // A slope of 1/2 as 8-connected moves, then a right angle.
        let mut path = vec![[0.0, 0.0], [1.0, 0.0], [2.0, 1.0], [3.0, 1.0], [4.0, 2.0]];
        path.extend([[4.0, 3.0], [4.0, 4.0], [4.0, 5.0]]);
        assert_eq!(simplify(&path, 1.0, |_, _| true), [0, 4, 7]);
        assert_eq!(simplify(&path[..1], 1.0, |_, _| true), [0]);
        assert_eq!(simplify(&path[..2], 1.0, |_, _| false), [0, 1]);
    }

    #[test]
    fn a_segment_that_is_not_clear_is_split() {
        let path: Vec<[f64; 2]> = (0..9).map(|i| [i as f64, 0.0]).collect();
        // Segments may not span x = 4.5 unless they start or end at 4 or 5.
        let clear = |a: [f64; 2], b: [f64; 2]| {
            let (lo, hi) = (a[0].min(b[0]), a[0].max(b[0]));
            !(lo < 4.0 && hi > 5.0)
        };
        let kept = simplify(&path, 0.5, clear);
        assert_eq!(kept.first(), Some(&0));
        assert_eq!(kept.last(), Some(&8));
        for w in kept.windows(2) {
            assert!(clear(path[w[0]], path[w[1]]), "{kept:?}");
        }
    }
}
