//! Target choice: the frontier with the lowest score, its cheapest cell's path cost from
//! the robot (one Dijkstra pass of the planner's cost model over the map gives every cell's
//! cost) less what its length promises (`gain_m_per_m`), and the goal is that cell itself: a free cell the planner can reach, at the border of
//! what is known. Every frontier not chosen is counted under its reason: none of its cells
//! is one the robot may stand in (`inside_clearance`), none is reached by a path
//! (`unreachable`), or it was given up on (`seen_from_there`, `timed_out`).

use super::super::frontier::is_frontier_cell;
use super::{distance, Explorer, FrontierCounts, GiveUp, START_SEARCH_M};

impl Explorer {
    /// Whether a frontier cell lies within the arrival distance of `p`.
    pub(super) fn near_frontier(&self, p: [f64; 2]) -> bool {
        let Some(grid) = &self.grid else { return false };
        let r = (self.config.arrive_m / grid.resolution_m()).ceil() as i64;
        let (cx, cy) = grid.cell_of(p[0], p[1]);
        (-r..=r).any(|dy| (-r..=r).any(|dx| is_frontier_cell(grid, cx + dx, cy + dy)))
    }

    /// Why a target near `p` was given up on, if one was.
    fn given_up_near(&self, p: [f64; 2]) -> Option<GiveUp> {
        self.given_up
            .iter()
            .filter(|g| distance(g.at, p) <= self.config.give_up_radius_m)
            .map(|g| g.why)
            .max_by_key(|why| match why {
                GiveUp::TimedOut(1) => 0,
                _ => 1,
            })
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

    /// The cheapest frontier cell to drive to, if any can be reached, and what is made of
    /// every frontier ([`Explorer::frontier_counts`]). A frontier timed out on once is
    /// tried again only when no other can be reached.
    pub(super) fn choose(&mut self, at: [f64; 2]) -> Option<[f64; 2]> {
        let grid = self.grid.as_ref()?;
        let (width, resolution_m) = (grid.width(), grid.resolution_m());
        let mut counts = FrontierCounts {
            too_small: self.frontiers.too_small(),
            ..FrontierCounts::default()
        };
        // Per frontier: its cells not given up on for good, each with whether it is a
        // retry; or, when none is left, why.
        type Open = (Vec<(u32, [f64; 2], bool)>, Option<GiveUp>);
        let mut open: Vec<Open> = Vec::with_capacity(self.frontiers.len());
        for f in 0..self.frontiers.len() {
            let mut cells = Vec::new();
            let mut why = None;
            for &i in self.frontiers.cells(f) {
                let (x, y) = (i as usize % width, i as usize / width);
                let c = grid.center_of(x as i64, y as i64);
                match self.given_up_near(c) {
                    None => cells.push((i, c, false)),
                    Some(GiveUp::TimedOut(1)) => cells.push((i, c, true)),
                    Some(w) => why = Some(w),
                }
            }
            open.push((cells, why));
        }
        // A frontier with nothing left to try is counted by why its tried part was given
        // up on, else as out of the robot's reach.
        let given_up = |counts: &mut FrontierCounts, why: Option<GiveUp>| match why {
            Some(GiveUp::SeenFromThere) => counts.seen_from_there += 1,
            Some(GiveUp::TimedOut(_)) => counts.timed_out += 1,
            None => counts.inside_clearance += 1,
        };
        for (cells, why) in &open {
            if cells.is_empty() {
                given_up(&mut counts, *why);
            }
        }
        let Some(from) = self.planner.nearest_traversable(at, START_SEARCH_M) else {
            // Nowhere to plan from: nothing can be reached.
            counts.unreachable = open.iter().filter(|(c, _)| !c.is_empty()).count();
            self.counts = counts;
            return None;
        };
        let standable: Vec<Vec<bool>> = open
            .iter()
            .map(|(cells, _)| {
                cells
                    .iter()
                    .map(|&(_, c, _)| self.planner.is_traversable(c[0], c[1]))
                    .collect()
            })
            .collect();
        let costs = self.planner.costs_from(from).ok()?;
        let mut best: [Option<(f64, [f64; 2])>; 2] = [None, None];
        for ((cells, why), standable) in open.iter().zip(&standable) {
            if cells.is_empty() {
                continue;
            }
            if !standable.iter().any(|&s| s) {
                given_up(&mut counts, *why);
                continue;
            }
            // What the frontier promises: its length, the unknown it opens onto.
            let gain_m = self.config.gain_m_per_m * cells.len() as f64 * resolution_m;
            let mut reached = false;
            for &(i, c, retry) in cells {
                let cost = costs[i as usize];
                if !cost.is_finite() {
                    continue;
                }
                reached = true;
                let score = f64::from(cost) - gain_m;
                let tier = &mut best[usize::from(retry)];
                if tier.is_none_or(|(b, _)| score < b) {
                    *tier = Some((score, c));
                }
            }
            if reached {
                counts.reachable += 1;
            } else {
                counts.unreachable += 1;
            }
        }
        self.counts = counts;
        best[0].or(best[1]).map(|(_, c)| c)
    }
}
