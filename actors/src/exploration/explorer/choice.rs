//! Target choice: the frontier whose cheapest cell has the lowest path cost from the robot
//! (one Dijkstra pass of the planner's cost model over the map gives every cell's cost),
//! and the goal is that cell itself: a free cell the planner can reach, at the border of
//! what is known. A frontier none of whose cells can be reached counts as unreachable.

use super::super::frontier::is_frontier_cell;
use super::{distance, Explorer, START_SEARCH_M};

impl Explorer {
    /// Whether a frontier cell lies within the arrival distance of `p`.
    pub(super) fn near_frontier(&self, p: [f64; 2]) -> bool {
        let Some(grid) = &self.grid else { return false };
        let r = (self.config.arrive_m / grid.resolution_m()).ceil() as i64;
        let (cx, cy) = grid.cell_of(p[0], p[1]);
        (-r..=r).any(|dy| (-r..=r).any(|dx| is_frontier_cell(grid, cx + dx, cy + dy)))
    }

    fn given_up_near(&self, p: [f64; 2]) -> bool {
        self.given_up
            .iter()
            .any(|&g| distance(g, p) <= self.config.give_up_radius_m)
    }

    pub(super) fn reachable(&mut self, from: [f64; 2], to: [f64; 2]) -> bool {
        self.path_cost(from, to).is_some()
    }

    /// The cost model's metres from `from` to `to`; None when no path joins them.
    pub(super) fn path_cost(&mut self, from: [f64; 2], to: [f64; 2]) -> Option<f64> {
        let grid = self.grid.as_ref()?;
        let (cx, cy) = grid.cell_of(to[0], to[1]);
        let i = grid.index(cx, cy)?;
        let from = self.planner.nearest_traversable(from, START_SEARCH_M)?;
        let cost = *self.planner.costs_from(from).ok()?.get(i)?;
        cost.is_finite().then_some(f64::from(cost))
    }

    /// Whether any segment of `path` (from the robot on) crosses an obstacle now.
    pub(super) fn blocked(&self, at: [f64; 2], path: &[[f64; 2]]) -> bool {
        let mut from = at;
        path.iter().any(|&p| {
            let clear = self.planner.segment_is_clear(from, p);
            from = p;
            !clear
        })
    }

    /// The cheapest frontier cell to drive to, if any can be reached.
    pub(super) fn choose(&mut self, at: [f64; 2]) -> Option<[f64; 2]> {
        let grid = self.grid.as_ref()?;
        let width = grid.width();
        let centers: Vec<Vec<(u32, [f64; 2])>> = (0..self.frontiers.len())
            .map(|f| {
                self.frontiers
                    .cells(f)
                    .iter()
                    .map(|&i| {
                        let (x, y) = (i as usize % width, i as usize / width);
                        (i, grid.center_of(x as i64, y as i64))
                    })
                    .filter(|(_, c)| !self.given_up_near(*c))
                    .collect()
            })
            .collect();
        let from = self.planner.nearest_traversable(at, START_SEARCH_M)?;
        let costs = self.planner.costs_from(from).ok()?;
        let mut best: Option<(f32, [f64; 2])> = None;
        self.unreachable = 0;
        for cells in &centers {
            let cheapest = cells
                .iter()
                .map(|&(i, c)| (costs[i as usize], c))
                .filter(|(cost, _)| cost.is_finite())
                .min_by(|a, b| a.0.total_cmp(&b.0));
            match cheapest {
                Some((cost, c)) if best.is_none_or(|(b, _)| cost < b) => best = Some((cost, c)),
                Some(_) => {}
                None => self.unreachable += 1,
            }
        }
        best.map(|(_, c)| c)
    }
}
