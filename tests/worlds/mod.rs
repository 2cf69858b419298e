//! Worlds the stack has never seen, made by the tests themselves.

use mbot_maps::Grid;

/// A house the stack has never seen: an outline with a wall across and another across its
/// left part, each with a doorway where `seed` puts it.
pub fn house(seed: u64) -> Grid {
    let mut state = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1;
    let mut next = |lo: i64, hi: i64| {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        lo + (state % (hi - lo) as u64) as i64
    };
    // 7 m x 5 m inside, 0.1 m walls, in a grid with a margin of unknown around it.
    let (w, h) = (160, 120);
    let mut g = Grid::new(w, h, 0.05, [-1.0, -1.0]);
    let (x0, y0, x1, y1) = (18, 18, 18 + 2 + 140, 18 + 2 + 100);
    for y in 0..h as i64 {
        for x in 0..w as i64 {
            let inside = x >= x0 && x < x1 && y >= y0 && y < y1;
            let wall = inside && (x < x0 + 2 || x >= x1 - 2 || y < y0 + 2 || y >= y1 - 2);
            g.set(
                x,
                y,
                if !inside {
                    0
                } else if wall {
                    100
                } else {
                    -100
                },
            );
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
