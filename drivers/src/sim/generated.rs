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

#[cfg(test)]
mod tests {
    use super::*;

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
