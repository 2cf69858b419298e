//! How a run is scored against the world it ran in: how much of the reachable free space the
//! map knows and how well it agrees, where a trial may start, and how far an estimate is off.
//! The published figures come from these, so each is tested on a world drawn by hand.

use crate::error::{Result, ScenarioError};
use mbot_actors::localization::Rng;
use mbot_drivers::sim::World;
use mbot_maps::Grid;
use mbot_runtime::geometry::wrap_angle;
use std::collections::VecDeque;

/// Free cells of `world` 4-connected to `start` (row-major flags), within the world's grid.
pub fn reachable_free(world: &World, start: [f64; 2]) -> Vec<bool> {
    let (w, h) = (world.width(), world.height());
    let mut seen = vec![false; w * h];
    let (sx, sy) = world.cell_of(start[0], start[1]);
    if sx < 0 || sy < 0 || sx as usize >= w || sy as usize >= h || world.cell_occupied(sx, sy) {
        return seen;
    }
    let mut queue = VecDeque::from([(sx as usize, sy as usize)]);
    seen[sy as usize * w + sx as usize] = true;
    while let Some((x, y)) = queue.pop_front() {
        for (dx, dy) in [(1i64, 0i64), (-1, 0), (0, 1), (0, -1)] {
            let (nx, ny) = (x as i64 + dx, y as i64 + dy);
            if nx < 0 || ny < 0 || nx as usize >= w || ny as usize >= h {
                continue;
            }
            let i = ny as usize * w + nx as usize;
            if !seen[i] && !world.cell_occupied(nx, ny) {
                seen[i] = true;
                queue.push_back((nx as usize, ny as usize));
            }
        }
    }
    seen
}

/// The centre of world cell (x, y), assuming an unrotated world grid.
pub fn world_center(world: &World, x: usize, y: usize) -> [f64; 2] {
    let o = world.origin();
    let r = world.resolution_m();
    [o[0] + (x as f64 + 0.5) * r, o[1] + (y as f64 + 0.5) * r]
}

/// Steps (8-connected) from every cell to the nearest occupied one: a brushfire; u32::MAX
/// where no wall is reachable.
fn wall_distances(world: &World) -> Vec<u32> {
    let (w, h) = (world.width(), world.height());
    let mut dist = vec![u32::MAX; w * h];
    let mut queue = VecDeque::new();
    for y in 0..h {
        for x in 0..w {
            if world.cell_occupied(x as i64, y as i64) {
                dist[y * w + x] = 0;
                queue.push_back((x, y));
            }
        }
    }
    while let Some((x, y)) = queue.pop_front() {
        let d = dist[y * w + x] + 1;
        for dy in -1i64..=1 {
            for dx in -1i64..=1 {
                let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                if nx < 0 || ny < 0 || nx as usize >= w || ny as usize >= h {
                    continue;
                }
                let i = ny as usize * w + nx as usize;
                if dist[i] > d {
                    dist[i] = d;
                    queue.push_back((nx as usize, ny as usize));
                }
            }
        }
    }
    dist
}

/// The free cell farthest from any occupied cell (a brushfire of 8-connected steps).
pub fn roomiest_free_cell(world: &World) -> Option<[f64; 2]> {
    let (w, h) = (world.width(), world.height());
    let dist = wall_distances(world);
    // Cells that no wall encloses touch the grid's edge: prefer the enclosed ones by
    // treating the edge as a wall too.
    let best = (0..w * h)
        .filter(|&i| dist[i] != 0 && dist[i] != u32::MAX)
        .max_by_key(|&i| {
            let (x, y) = (i % w, i / w);
            let edge = x.min(y).min(w - 1 - x).min(h - 1 - y) as u32;
            (dist[i].min(edge), std::cmp::Reverse(i))
        })?;
    Some(world_center(world, best % w, best / w))
}

/// How a map scores against the world it was made in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MapScore {
    /// The fraction of the world's free cells reachable from the start that the map knows
    /// (free or occupied).
    pub coverage: f64,
    /// Of the map's known cells inside the world, the fraction whose occupancy matches.
    pub agreement: f64,
}

/// Scores `grid` against `world`, the robot having started at `start`.
pub fn score_map(world: &World, grid: &Grid, start: [f64; 2]) -> MapScore {
    let reachable = reachable_free(world, start);
    let (w, h) = (world.width(), world.height());
    let (mut compared, mut agree) = (0usize, 0usize);
    for gy in 0..grid.height() as i64 {
        for gx in 0..grid.width() as i64 {
            let v = grid.get(gx, gy).unwrap_or(0);
            if v == 0 {
                continue;
            }
            let [cx, cy] = grid.center_of(gx, gy);
            let (wx, wy) = world.cell_of(cx, cy);
            if wx < 0 || wy < 0 || wx as usize >= w || wy as usize >= h {
                continue;
            }
            compared += 1;
            agree += usize::from((v > 0) == world.cell_occupied(wx, wy));
        }
    }
    let ratio = |a: usize, b: usize| if b == 0 { 0.0 } else { a as f64 / b as f64 };
    MapScore {
        coverage: coverage(world, &reachable, grid),
        agreement: ratio(agree, compared),
    }
}

/// The fraction of the world's `reachable` free cells ([`reachable_free`], row-major) that
/// `grid` knows: computed once, the flood fill serves every score of a run.
pub fn coverage(world: &World, reachable: &[bool], grid: &Grid) -> f64 {
    let (w, h) = (world.width(), world.height());
    let (mut free, mut known) = (0usize, 0usize);
    for y in 0..h {
        for x in 0..w {
            if !reachable[y * w + x] {
                continue;
            }
            free += 1;
            let [cx, cy] = world_center(world, x, y);
            let (gx, gy) = grid.cell_of(cx, cy);
            known += usize::from(grid.get(gx, gy).is_some_and(|v| v != 0));
        }
    }
    if free == 0 {
        0.0
    } else {
        known as f64 / free as f64
    }
}

/// A pose whose disc of `clearance_m` is free and enclosed by walls, drawn from `rng`.
pub fn random_free_pose(world: &World, rng: &mut Rng, clearance_m: f64) -> Result<[f64; 3]> {
    let o = world.origin();
    let r = world.resolution_m();
    let (w, h) = (world.width() as f64 * r, world.height() as f64 * r);
    for _ in 0..100_000 {
        let (x, y) = (o[0] + rng.uniform() * w, o[1] + rng.uniform() * h);
        if !world.disc_overlaps(x, y, clearance_m) && inside_walls(world, x, y) {
            let theta = (rng.uniform() * 2.0 - 1.0) * std::f64::consts::PI;
            return Ok([x, y, theta]);
        }
    }
    Err(ScenarioError::Missing(
        "no free pose found in the world".into(),
    ))
}

/// Whether (x, y) is enclosed: a wall lies in each of the four directions.
pub fn inside_walls(world: &World, x: f64, y: f64) -> bool {
    let r = world.resolution_m();
    let reach = (world.width().max(world.height()) as f64) * r;
    [(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)]
        .iter()
        .all(|(dx, dy)| {
            let mut d = 0.0;
            while d < reach {
                if world.is_occupied(x + dx * d, y + dy * d) {
                    return true;
                }
                d += r / 2.0;
            }
            false
        })
}

/// Position (m) and heading (rad, magnitude) error of `estimate` against `truth`.
pub fn pose_error(estimate: [f64; 3], truth: [f64; 3]) -> (f64, f64) {
    (
        (estimate[0] - truth[0]).hypot(estimate[1] - truth[1]),
        wrap_angle(estimate[2] - truth[2]).abs(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A world drawn as text, top row first: `#` a wall, anything else free; 1 m cells,
    /// origin at (0, 0).
    fn world(rows: &[&str]) -> World {
        let (w, h) = (rows[0].len(), rows.len());
        let mut cells = vec![false; w * h];
        for (r, row) in rows.iter().enumerate() {
            for (x, c) in row.chars().enumerate() {
                cells[(h - 1 - r) * w + x] = c == '#';
            }
        }
        World::new(w, h, 1.0, [0.0; 3], cells)
    }

    /// Two rooms, 3 and 1 free cells, apart.
    fn two_rooms() -> World {
        world(&["#######", "#...#.#", "#######"])
    }

    #[test]
    fn only_the_free_cells_connected_to_the_start_are_reachable() {
        let w = two_rooms();
        let reachable = reachable_free(&w, [1.5, 1.5]);
        assert_eq!(reachable.iter().filter(|&&r| r).count(), 3);
        assert!(reachable[7 + 1] && reachable[7 + 3] && !reachable[7 + 5]);
        assert_eq!(
            reachable_free(&w, [5.5, 1.5])
                .iter()
                .filter(|&&r| r)
                .count(),
            1
        );
        // On a wall, or off the grid: nothing.
        assert!(!reachable_free(&w, [0.5, 0.5]).contains(&true));
        assert!(!reachable_free(&w, [-3.0, 1.5]).contains(&true));
    }

    #[test]
    fn the_roomiest_cell_is_the_middle_of_the_room_and_ties_go_to_the_first() {
        let square = [
            "#######", "#.....#", "#.....#", "#.....#", "#.....#", "#.....#", "#######",
        ];
        assert_eq!(roomiest_free_cell(&world(&square)), Some([3.5, 3.5]));
        // Three cells two steps from the walls: the lowest index wins.
        let w = world(&["#######", "#.....#", "#.....#", "#.....#", "#######"]);
        assert_eq!(roomiest_free_cell(&w), Some([2.5, 2.5]));
        assert_eq!(roomiest_free_cell(&world(&["###"])), None);
    }

    #[test]
    fn a_map_is_scored_on_the_reachable_cells_and_its_known_ones() {
        let w = two_rooms();
        // A map of the first room (x 1..4, y 1) that knows two of its free cells and calls
        // one wall free: 2 of 3 reachable cells known; 2 of 3 known cells right.
        let mut grid = Grid::new(7, 3, 1.0, [0.0, 0.0]);
        grid.set(1, 1, -50);
        grid.set(2, 1, -50);
        grid.set(0, 1, -50);
        let s = score_map(&w, &grid, [1.5, 1.5]);
        assert!((s.coverage - 2.0 / 3.0).abs() < 1e-12, "{s:?}");
        assert!((s.agreement - 2.0 / 3.0).abs() < 1e-12, "{s:?}");
        // An unknown map covers nothing and is compared nowhere.
        let empty = Grid::new(7, 3, 1.0, [0.0, 0.0]);
        let s = score_map(&w, &empty, [1.5, 1.5]);
        assert_eq!((s.coverage, s.agreement), (0.0, 0.0));
    }

    #[test]
    fn a_point_is_inside_walls_only_with_a_wall_each_way() {
        let closed = two_rooms();
        assert!(inside_walls(&closed, 2.5, 1.5));
        let open = world(&["#####", "#....", "#####"]);
        assert!(!inside_walls(&open, 2.5, 1.5));
    }

    #[test]
    fn random_poses_are_free_enclosed_and_repeatable() {
        let w = world(&["#######", "#.....#", "#.....#", "#.....#", "#######"]);
        let draw = |seed| {
            let mut rng = Rng::new(seed);
            random_free_pose(&w, &mut rng, 0.4).unwrap()
        };
        let p = draw(7);
        assert_eq!(p, draw(7));
        assert!(!w.disc_overlaps(p[0], p[1], 0.4) && inside_walls(&w, p[0], p[1]));
        assert!(p[2].abs() <= std::f64::consts::PI);
        let full = world(&["###", "###"]);
        assert!(random_free_pose(&full, &mut Rng::new(1), 0.1).is_err());
    }

    #[test]
    fn pose_errors_take_the_shorter_way_round() {
        let (m, rad) = pose_error([3.0, 4.0, 3.0], [0.0, 0.0, -3.0]);
        assert!((m - 5.0).abs() < 1e-12);
        assert!(
            (rad - (2.0 * std::f64::consts::PI - 6.0)).abs() < 1e-12,
            "{rad}"
        );
    }
}
