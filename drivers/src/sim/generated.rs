//! Worlds the stack has never seen, made from a seed: the tests' and the benchmarks' held-out
//! floors. Unlike the built-in worlds they have no names and no files; a run saves one with
//! `mbot_maps::map_server::save`.

use mbot_maps::Grid;

/// A fixed xorshift generator of integers in `[lo, hi)`: the worlds never change with a
/// library version.
fn draws(seed: u64) -> impl FnMut(i64, i64) -> i64 {
    let mut state = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1;
    move |lo, hi| {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        lo + (state % (hi - lo) as u64) as i64
    }
}

/// Cell (x, y) of the map_server-like grid: unknown outside, a wall, or free.
fn paint(g: &mut Grid, x: i64, y: i64, inside: bool, wall: bool) {
    let value = match (inside, wall) {
        (false, _) => 0,
        (true, true) => 100,
        (true, false) => -100,
    };
    g.set(x, y, value);
}

/// A house the stack has never seen: an outline with a wall across and another across its
/// left part, each with a doorway where `seed` puts it.
pub fn house(seed: u64) -> Grid {
    let mut next = draws(seed);
    // 7 m x 5 m inside, 0.1 m walls, in a grid with a margin of unknown around it.
    let (w, h) = (160, 120);
    let mut g = Grid::new(w, h, 0.05, [-1.0, -1.0]);
    let (x0, y0, x1, y1) = (18, 18, 18 + 2 + 140, 18 + 2 + 100);
    for y in 0..h as i64 {
        for x in 0..w as i64 {
            let inside = x >= x0 && x < x1 && y >= y0 && y < y1;
            let wall = x < x0 + 2 || x >= x1 - 2 || y < y0 + 2 || y >= y1 - 2;
            paint(&mut g, x, y, inside, wall);
        }
    }
    // A wall across at x = 4 m with a 0.8 m door, and one across the left part at y = 2.5 m.
    let (wall_x, door_y) = (x0 + 80, next(y0 + 10, y1 - 26));
    for y in y0..y1 {
        if !(door_y..door_y + 16).contains(&y) {
            g.set(wall_x, y, 100);
            g.set(wall_x + 1, y, 100);
        }
    }
    let (wall_y, door_x) = (y0 + 50, next(x0 + 10, wall_x - 26));
    for x in x0..wall_x {
        if !(door_x..door_x + 16).contains(&x) {
            g.set(x, wall_y, 100);
            g.set(x, wall_y + 1, 100);
        }
    }
    g
}

/// An office the stack has never seen: a corridor along its middle with identical rooms on
/// both sides, each entered by a 0.8 m door at the same place. From inside a room, every
/// room looks the same: a localizer must say so rather than pick one. `seed` picks how many
/// rooms a side has (three to five) and where along its room each door is.
pub fn office(seed: u64) -> Grid {
    let mut next = draws(seed);
    const ROOM_W: i64 = 50; // 2.5 m of floor a room, between 0.1 m walls
    const ROOM_D: i64 = 60; // 3 m deep
    const CORRIDOR: i64 = 30; // 1.5 m wide
    const DOOR: i64 = 16; // 0.8 m
    let rooms = next(3, 6);
    let door_at = next(4, ROOM_W - DOOR - 4);
    let (x0, y0) = (10i64, 10i64);
    let inner_w = rooms * (ROOM_W + 2) - 2;
    let inner_h = 2 * ROOM_D + CORRIDOR + 4;
    let (w, h) = (
        (inner_w + 4 + 2 * x0) as usize,
        (inner_h + 4 + 2 * y0) as usize,
    );
    let mut g = Grid::new(w, h, 0.05, [-1.0, -1.0]);
    let (x1, y1) = (x0 + inner_w + 4, y0 + inner_h + 4);
    // The corridor's walls: their inner faces.
    let (south_wall, north_wall) = (y0 + 2 + ROOM_D, y0 + 2 + ROOM_D + 2 + CORRIDOR);
    for y in 0..h as i64 {
        for x in 0..w as i64 {
            let inside = x >= x0 && x < x1 && y >= y0 && y < y1;
            let outline = x < x0 + 2 || x >= x1 - 2 || y < y0 + 2 || y >= y1 - 2;
            // Where along its room's width a cell is; the last two are the partition.
            let along = (x - x0 - 2).rem_euclid(ROOM_W + 2);
            let partition = along >= ROOM_W;
            let corridor = (south_wall + 2..north_wall).contains(&y);
            let along_wall = (south_wall..south_wall + 2).contains(&y)
                || (north_wall..north_wall + 2).contains(&y);
            let door = (door_at..door_at + DOOR).contains(&along);
            let wall = outline || (along_wall && !door) || (partition && !corridor);
            paint(&mut g, x, y, inside, wall);
        }
    }
    g
}

/// A square hall `side_m` metres inside (0.2 m walls, centred on the origin) with 0.4 m
/// pillars every 6 m, each moved up to 0.6 m by `seed`, so a 12 m LIDAR sees some from
/// anywhere; lanes 3 m wide around the square of side 36 m stay clear for a robot driving it.
/// For the memory a map of a building's size takes (`mbot bench map-memory`).
pub fn hall(side_m: f64, seed: u64) -> Grid {
    let mut next = draws(seed);
    let res = 0.05;
    let inner = (side_m / res).round() as i64;
    let margin = 10i64;
    let n = (inner + 8 + 2 * margin) as usize;
    let half_m = n as f64 * res / 2.0;
    let mut g = Grid::new(n, n, res, [-half_m, -half_m]);
    let (x0, x1) = (margin, margin + inner + 8);
    let pillar_cells = 8i64;
    let mut pillars = Vec::new();
    let mut at = -(side_m / 2.0).floor() + 3.0;
    let mut centres = Vec::new();
    while at < side_m / 2.0 - 1.0 {
        centres.push(at);
        at += 6.0;
    }
    for &px in &centres {
        for &py in &centres {
            let jitter = |v: i64| v as f64 * 0.05;
            let (jx, jy) = (jitter(next(-12, 13)), jitter(next(-12, 13)));
            pillars.push(g.cell_of(px + jx, py + jy));
        }
    }
    for y in 0..n as i64 {
        for x in 0..n as i64 {
            let inside = x >= x0 && x < x1 && y >= x0 && y < x1;
            let outline = x < x0 + 4 || x >= x1 - 4 || y < x0 + 4 || y >= x1 - 4;
            let half = pillar_cells / 2;
            let pillar = pillars.iter().any(|&(cx, cy)| {
                (-half..half).contains(&(x - cx)) && (-half..half).contains(&(y - cy))
            });
            paint(&mut g, x, y, inside, outline || pillar);
        }
    }
    g
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_hall_keeps_the_robots_square_clear_and_has_pillars() {
        let g = hall(50.0, 1);
        // 50 m inside, a margin around.
        assert!(g.width() >= 1000 && g.width() == g.height());
        let at = |x: f64, y: f64| {
            let (cx, cy) = g.cell_of(x, y);
            g.get(cx, cy).unwrap()
        };
        // The robot's square (side 36 m) and 1 m either side are clear all the way round.
        for i in 0..=720 {
            let t = -18.0 + i as f64 * 0.05;
            for off in [-1.0, 0.0, 1.0] {
                for (x, y) in [
                    (t, -18.0 + off),
                    (18.0 + off, t),
                    (t, 18.0 + off),
                    (-18.0 + off, t),
                ] {
                    assert!(at(x, y) < 0, "({x}, {y}) is not free");
                }
            }
        }
        // The walls stand just outside the 50 m: from 25.0 to 25.2 m off the centre.
        assert!(at(0.0, 25.1) > 0 && at(-25.1, 0.0) > 0, "the walls");
        assert!(
            at(0.0, 24.95) < 0 && at(-24.95, 0.0) < 0,
            "inside the walls"
        );
        let walls = g.cells().iter().filter(|&&c| c > 0).count();
        // 0.2 m walls all round (4 x 50 m x 4 cells) and 64 pillars of 8 x 8 cells.
        assert_eq!(walls, 4 * 1008 * 4 - 4 * 16 + 64 * 64, "{walls}");
    }

    /// The free cells reachable from (cx, cy) by 4-neighbour steps.
    fn reachable(g: &Grid, cx: i64, cy: i64) -> usize {
        let mut seen = vec![false; g.width() * g.height()];
        let mut stack = vec![(cx, cy)];
        let mut n = 0;
        while let Some((x, y)) = stack.pop() {
            let inside = x >= 0 && y >= 0 && (x as usize) < g.width() && (y as usize) < g.height();
            if !inside
                || g.get(x, y).is_none_or(|v| v >= 0)
                || seen[y as usize * g.width() + x as usize]
            {
                continue;
            }
            seen[y as usize * g.width() + x as usize] = true;
            n += 1;
            stack.extend([(x + 1, y), (x - 1, y), (x, y + 1), (x, y - 1)]);
        }
        n
    }

    #[test]
    fn every_office_room_is_the_same_and_opens_onto_the_corridor() {
        for seed in 1..=6 {
            let g = office(seed);
            let free = g.cells().iter().filter(|&&v| v < 0).count();
            // One connected floor: every room's door opens.
            assert_eq!(reachable(&g, 20, 20), free, "seed {seed}");
            // Room k is room 0 moved k room widths east, cell for cell (south side).
            let rooms = (g.width() as i64 - 24 + 2) / 52;
            assert!((3..=5).contains(&rooms), "seed {seed}: {rooms} rooms");
            for k in 1..rooms {
                for y in 12..72 {
                    for x in 12..62 {
                        assert_eq!(g.get(x, y), g.get(x + 52 * k, y), "seed {seed} ({x}, {y})");
                    }
                }
            }
        }
    }

    #[test]
    fn house_floors_are_connected() {
        for seed in 1..=6 {
            let g = house(seed);
            let free = g.cells().iter().filter(|&&v| v < 0).count();
            assert_eq!(reachable(&g, 40, 40), free, "seed {seed}");
        }
    }
}
