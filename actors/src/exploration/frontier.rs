//! Frontiers: known free cells that border unknown ones (a 4-neighbour unknown), grouped.
//!
//! A cell is free when its log-odds is below zero, unknown when it is exactly zero (never
//! seen), occupied above. Frontier cells are grown into groups by breadth-first search over
//! their 8-neighbours; groups shorter than a minimum are dropped (a single unknown cell
//! between two beams is no place to explore). Grouping by 4-neighbours would split every
//! frontier that runs diagonally into single cells, since a staircase's cells touch only at
//! their corners, and the minimum would then drop all of them: a corridor seen at a grazing
//! angle would look explored.

use mbot_maps::Grid;
use std::collections::VecDeque;

/// The frontiers of one map. Buffers are kept between calls.
#[derive(Debug, Default, Clone)]
pub struct Frontiers {
    /// Cell indices (row-major) of every kept frontier, group after group.
    cells: Vec<u32>,
    /// (first index into `cells`, length) of each group.
    groups: Vec<(u32, u32)>,
    /// Groups found but shorter than the minimum.
    too_small: usize,
    /// Generation at which a cell was last queued; a new search bumps the generation
    /// instead of clearing.
    seen: Vec<u32>,
    generation: u32,
    queue: VecDeque<u32>,
}

const NEIGHBOURS_8: [(i64, i64); 8] = [
    (1, 0),
    (-1, 0),
    (0, 1),
    (0, -1),
    (1, 1),
    (1, -1),
    (-1, 1),
    (-1, -1),
];

fn is_free(v: i8) -> bool {
    v < 0
}

fn is_unknown(v: i8) -> bool {
    v == 0
}

/// Whether cell (x, y) of `grid` is a frontier cell: free, with an unknown 4-neighbour or
/// on the grid's edge next to nothing known (the edge is unknown space too).
pub fn is_frontier_cell(grid: &Grid, cx: i64, cy: i64) -> bool {
    match grid.get(cx, cy) {
        Some(v) if is_free(v) => [(1, 0), (-1, 0), (0, 1), (0, -1)]
            .iter()
            .any(|(dx, dy)| grid.get(cx + dx, cy + dy).is_some_and(is_unknown)),
        _ => false,
    }
}

impl Frontiers {
    pub fn new() -> Self {
        Self::default()
    }

    /// Finds the frontiers of `grid` with at least `min_cells` cells.
    pub fn find(&mut self, grid: &Grid, min_cells: usize) {
        let (w, h) = (grid.width(), grid.height());
        self.cells.clear();
        self.groups.clear();
        self.too_small = 0;
        if self.seen.len() != w * h {
            self.seen = vec![0; w * h];
            self.generation = 0;
        }
        self.generation = self.generation.wrapping_add(1);
        if self.generation == 0 {
            self.seen.fill(0);
            self.generation = 1;
        }
        let g = self.generation;
        for start in 0..w * h {
            let (sx, sy) = ((start % w) as i64, (start / w) as i64);
            if self.seen[start] == g || !is_frontier_cell(grid, sx, sy) {
                continue;
            }
            let first = self.cells.len();
            self.seen[start] = g;
            self.queue.push_back(start as u32);
            while let Some(i) = self.queue.pop_front() {
                self.cells.push(i);
                let (x, y) = ((i as usize % w) as i64, (i as usize / w) as i64);
                for (dx, dy) in NEIGHBOURS_8 {
                    let (nx, ny) = (x + dx, y + dy);
                    let Some(n) = grid.index(nx, ny) else {
                        continue;
                    };
                    if self.seen[n] != g && is_frontier_cell(grid, nx, ny) {
                        self.seen[n] = g;
                        self.queue.push_back(n as u32);
                    }
                }
            }
            let len = self.cells.len() - first;
            if len >= min_cells.max(1) {
                self.groups.push((first as u32, len as u32));
            } else {
                self.cells.truncate(first);
                self.too_small += 1;
            }
        }
    }

    /// How many frontiers were kept.
    pub fn len(&self) -> usize {
        self.groups.len()
    }

    pub fn is_empty(&self) -> bool {
        self.groups.is_empty()
    }

    /// How many were found but dropped as shorter than the minimum.
    pub fn too_small(&self) -> usize {
        self.too_small
    }

    /// The cells (row-major indices) of frontier `i`.
    pub fn cells(&self, i: usize) -> &[u32] {
        let (first, len) = self.groups[i];
        &self.cells[first as usize..(first + len) as usize]
    }

    /// Every kept frontier cell.
    pub fn all_cells(&self) -> &[u32] {
        &self.cells
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 20 x 10 grid: the left half known (free, with a wall at x = 3), the right unknown.
    fn half_known() -> Grid {
        let mut g = Grid::new(20, 10, 0.05, [0.0, 0.0]);
        for y in 0..10 {
            for x in 0..10 {
                g.set(x, y, if x == 3 && y < 8 { 50 } else { -20 });
            }
        }
        g
    }

    #[test]
    fn the_border_with_unknown_space_is_one_frontier() {
        let g = half_known();
        let mut f = Frontiers::new();
        f.find(&g, 3);
        assert_eq!(f.len(), 1);
        // Column x = 9, every row.
        let mut cells: Vec<u32> = f.cells(0).to_vec();
        cells.sort_unstable();
        assert_eq!(cells, (0..10).map(|y| y * 20 + 9).collect::<Vec<u32>>());
        assert!(!is_frontier_cell(&g, 8, 5) && !is_frontier_cell(&g, 10, 5));
    }

    #[test]
    fn short_frontiers_are_dropped_and_separate_ones_kept_apart() {
        let mut g = half_known();
        // A wall across the border splits it: rows 0-3 and 5-9. One unknown cell inside
        // the known half makes a frontier of its four neighbours (they touch diagonally).
        for x in 8..12 {
            g.set(x, 4, 50);
        }
        g.set(5, 6, 0);
        let mut f = Frontiers::new();
        f.find(&g, 3);
        let mut sizes: Vec<usize> = (0..f.len()).map(|i| f.cells(i).len()).collect();
        sizes.sort_unstable();
        assert_eq!(sizes, vec![4, 4, 5]);
        assert_eq!(f.too_small(), 0);
        f.find(&g, 5);
        assert_eq!(f.len(), 1);
        assert_eq!(f.cells(0).len(), 5);
        // Dropped, but counted.
        assert_eq!(f.too_small(), 2);
    }

    #[test]
    fn a_diagonal_frontier_is_one_group() {
        // Known free below the diagonal x = y, unknown above it: a staircase of frontier
        // cells that touch only at their corners.
        let mut g = Grid::new(12, 12, 0.05, [0.0, 0.0]);
        for y in 0..12 {
            for x in 0..12 {
                g.set(x, y, if x > y { -20 } else { 0 });
            }
        }
        let mut f = Frontiers::new();
        f.find(&g, 4);
        assert_eq!(f.len(), 1);
        assert_eq!(f.cells(0).len(), 11);
    }

    #[test]
    fn a_fully_known_map_has_no_frontier() {
        let mut g = Grid::new(8, 8, 0.05, [0.0, 0.0]);
        g.cells_mut().fill(-10);
        let mut f = Frontiers::new();
        f.find(&g, 1);
        assert!(f.is_empty());
        // Searches reuse their buffers and do not see stale marks.
        g.set(4, 4, 0);
        f.find(&g, 1);
        assert_eq!(f.all_cells().len(), 4);
    }
}
