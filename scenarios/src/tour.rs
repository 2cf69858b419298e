//! A yardstick for an exploration's path length: a tour through the final map's free area.
//!
//! The map's free space that the robot may stand in and can reach from home is cut into
//! squares of [`TOUR_CELL_M`]; each square holding any of it is one stop, at its cell
//! nearest the square's centre. From home, the tour goes each time to the nearest stop not
//! yet visited by the planner's shortest path (its cost model with the robot's radius and
//! no clearance penalty, so its costs are metres driven), and back home at the end. A
//! greedy tour is no shortest one, but it is a fixed, reproducible measure of what driving
//! through every part of the map costs: an exploration that drives far more than it did
//! more than explore.

use mbot_actors::exploration::explorer::START_SEARCH_M;
use mbot_actors::planning::{Planner, PlannerConfig};
use mbot_maps::Grid;

/// Side of the squares the tour visits, metres.
pub const TOUR_CELL_M: f64 = 1.0;

/// The tour's length in metres, from and back to `home`; None when the robot may not stand
/// near home on this map.
pub fn tour_length_m(grid: &Grid, home: [f64; 2], robot_radius_m: f64) -> Option<f64> {
    let mut planner = Planner::new(PlannerConfig {
        robot_radius_m,
        max_cost_distance_m: 0.0,
        unknown_is_traversable: false,
        landmarks: 0,
        ..PlannerConfig::default()
    })
    .ok()?;
    planner.set_map(grid);
    let home = planner.nearest_traversable(home, START_SEARCH_M)?;
    let stops = stops_of(grid, &mut planner, home)?;
    let (hx, hy) = grid.cell_of(home[0], home[1]);
    let home_index = grid.index(hx, hy)?;
    let mut left = stops;
    let (mut at, mut total_m) = (home, 0.0);
    while !left.is_empty() {
        let costs = planner.costs_from(at).ok()?;
        let (k, cost) = left
            .iter()
            .enumerate()
            .map(|(k, &(i, _))| (k, costs[i]))
            .min_by(|a, b| a.1.total_cmp(&b.1))?;
        if !cost.is_finite() {
            break;
        }
        total_m += f64::from(cost);
        at = left.swap_remove(k).1;
    }
    let back = planner.costs_from(at).ok()?[home_index];
    back.is_finite().then(|| total_m + f64::from(back))
}

/// Per square of the tour's grid that holds reachable free space, its cell (index, centre)
/// nearest the square's centre.
fn stops_of(grid: &Grid, planner: &mut Planner, home: [f64; 2]) -> Option<Vec<(usize, [f64; 2])>> {
    let costs = planner.costs_from(home).ok()?.to_vec();
    let origin = grid.origin_m();
    let square = |v: f64, o: f64| ((v - o) / TOUR_CELL_M).floor() as i64;
    let mut best: std::collections::BTreeMap<(i64, i64), (f64, usize, [f64; 2])> =
        std::collections::BTreeMap::new();
    for cy in 0..grid.height() as i64 {
        for cx in 0..grid.width() as i64 {
            let Some(i) = grid.index(cx, cy) else {
                continue;
            };
            if !costs[i].is_finite() {
                continue;
            }
            let c = grid.center_of(cx, cy);
            let key = (square(c[0], origin[0]), square(c[1], origin[1]));
            let centre = [
                origin[0] + (key.0 as f64 + 0.5) * TOUR_CELL_M,
                origin[1] + (key.1 as f64 + 0.5) * TOUR_CELL_M,
            ];
            let d = (c[0] - centre[0]).hypot(c[1] - centre[1]);
            let entry = best.entry(key).or_insert((f64::INFINITY, i, c));
            if d < entry.0 {
                *entry = (d, i, c);
            }
        }
    }
    Some(best.into_values().map(|(_, i, c)| (i, c)).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A corridor 4 m long and 0.6 m wide, walls round it, all known.
    fn corridor() -> Grid {
        let mut g = Grid::new(84, 16, 0.05, [0.0, 0.0]);
        for y in 0..16 {
            for x in 0..84 {
                let wall = x < 2 || y < 2 || x >= 82 || y >= 14;
                g.set(x, y, if wall { 100 } else { -50 });
            }
        }
        g
    }

    #[test]
    fn a_corridor_is_toured_to_its_far_square_and_back() {
        let g = corridor();
        let length = tour_length_m(&g, [0.3, 0.4], 0.1).unwrap();
        // Free from x = 0.2 (the robot stands from 0.3) to 4.0 (to 3.9): four squares, the
        // far one's stop near x = 3.5, so about 3.2 m out and as much back.
        assert!((6.0..7.0).contains(&length), "{length}");
        // Standing in a wall there is no tour.
        assert!(tour_length_m(&g, [-5.0, -5.0], 0.1).is_none());
    }
}
