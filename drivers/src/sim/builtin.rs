//! The built-in worlds, made by code. `configs/worlds/` holds the same worlds as map_server
//! YAML + plain PGM files, written by [`files`]; a test checks that they are equal, and
//! `MBOT_WRITE_WORLDS=1 cargo test -p mbot-drivers --test sim_worlds` rewrites them.
//!
//! All four use 5 cm cells and are centred on (0, 0), which is free with room to turn:
//! - `arena`: a 10 m x 10 m square of 0.1 m thick walls (outer faces at +-5 m, inner faces at
//!   +-4.9 m), with 0.5 m of unknown space around it.
//! - `obstacles`: the arena with boxes, two round pillars and a thin wall inside.
//! - `maze`: a 15 x 15 maze of 0.5 m corridors and 0.1 m walls (9.1 m across), a
//!   depth-first maze with a few walls taken out to make loops.
//! - `warehouse`: a 12 m x 12 m hall of twenty identical shelves in a grid, and along its
//!   north side a corridor entered by four identical doors: places that look alike, for
//!   SLAM's loop closure and for global localization.
//!
//! `empty` is a floor without walls (no files).

use super::world::World;

/// The names [`world`] knows.
pub const BUILTIN_WORLDS: [&str; 5] = ["arena", "obstacles", "maze", "warehouse", "empty"];

/// The ones with files in `configs/worlds/`.
pub const WORLD_FILES: [&str; 4] = ["arena", "obstacles", "maze", "warehouse"];

const CELLS_PER_M: f64 = 20.0;
const RESOLUTION_M: f64 = 1.0 / CELLS_PER_M;
const FREE: u8 = 254;
const UNKNOWN: u8 = 205;
const OCCUPIED: u8 = 0;

/// A square grid of map_server pixel values, row-major, y = 0 (bottom) first.
struct Layout {
    size: usize,
    pixels: Vec<u8>,
    description: &'static str,
}

impl Layout {
    fn new(size: usize, fill: u8, description: &'static str) -> Self {
        Self {
            size,
            pixels: vec![fill; size * size],
            description,
        }
    }

    fn origin_m(&self) -> f64 {
        // One division, so the value is the double nearest the decimal the YAML shows.
        -(self.size as f64) / (2.0 * CELLS_PER_M)
    }

    /// Sets cells x in [x0, x1), y in [y0, y1).
    fn fill(&mut self, x0: usize, x1: usize, y0: usize, y1: usize, v: u8) {
        for y in y0..y1 {
            self.pixels[y * self.size + x0..y * self.size + x1].fill(v);
        }
    }

    /// The cell index of a world coordinate on the 5 cm grid (centred on 0).
    fn cell(&self, m: f64) -> usize {
        (self.size as f64 / 2.0 + m * CELLS_PER_M).round() as usize
    }

    /// Occupies the box [x0, x1) x [y0, y1) in metres.
    fn block(&mut self, x0: f64, x1: f64, y0: f64, y1: f64) {
        let (a, b, c, d) = (self.cell(x0), self.cell(x1), self.cell(y0), self.cell(y1));
        self.fill(a, b, c, d, OCCUPIED);
    }

    /// Occupies the cells whose centres lie within `r` of (x, y), in metres.
    fn pillar(&mut self, x: f64, y: f64, r: f64) {
        let n = self.size;
        for iy in 0..n {
            for ix in 0..n {
                let cx = (ix as f64 + 0.5) * RESOLUTION_M + self.origin_m();
                let cy = (iy as f64 + 0.5) * RESOLUTION_M + self.origin_m();
                if (cx - x).powi(2) + (cy - y).powi(2) <= r * r {
                    self.pixels[iy * n + ix] = OCCUPIED;
                }
            }
        }
    }

    fn world(&self) -> World {
        let o = self.origin_m();
        World::new(
            self.size,
            self.size,
            RESOLUTION_M,
            [o, o, 0.0],
            self.pixels.iter().map(|&p| p == OCCUPIED).collect(),
        )
    }
}

/// 220 x 220 cells: the 10 m square is cells 10..210, its walls two cells thick.
fn arena(description: &'static str) -> Layout {
    let mut l = Layout::new(220, UNKNOWN, description);
    l.fill(10, 210, 10, 210, OCCUPIED);
    l.fill(12, 208, 12, 208, FREE);
    l
}

fn obstacles() -> Layout {
    let mut l =
        arena("the 10 m x 10 m arena with obstacles: boxes, two round pillars and a thin wall");
    l.block(1.5, 2.5, 1.5, 2.0);
    l.block(-2.5, -2.0, 1.0, 3.0);
    l.block(2.0, 2.4, -3.0, -1.0);
    l.block(-1.0, 1.0, 3.5, 3.6);
    l.block(3.4, 3.8, 0.3, 0.7);
    l.block(-4.0, -3.2, -0.2, 0.2);
    l.pillar(-2.0, -2.5, 0.4);
    l.pillar(0.0, -3.5, 0.3);
    l
}

/// splitmix64: a fixed generator, so the maze never changes with a library version.
fn splitmix(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

fn maze() -> Layout {
    const N: usize = 15; // maze cells per side
    const PITCH: usize = 12; // 10 corridor cells + 2 wall cells
    const MARGIN: usize = 10;
    let mut l = Layout::new(
        2 * MARGIN + N * PITCH + 2,
        UNKNOWN,
        "a 15 x 15 maze of 0.5 m corridors and 0.1 m walls",
    );
    // open[0] = passage to the east neighbour, open[1] = to the north neighbour.
    let mut open = vec![[false; 2]; N * N];
    let mut seen = vec![false; N * N];
    let mut rng = 550u64;
    let mut stack = vec![(N / 2, N / 2)];
    seen[(N / 2) * N + N / 2] = true;
    while let Some(&(x, y)) = stack.last() {
        let mut next = [(0usize, 0usize, 0usize); 4];
        let mut n = 0;
        for (dx, dy) in [(1i64, 0i64), (-1, 0), (0, 1), (0, -1)] {
            let (nx, ny) = (x as i64 + dx, y as i64 + dy);
            if (0..N as i64).contains(&nx) && (0..N as i64).contains(&ny) {
                let (nx, ny) = (nx as usize, ny as usize);
                if !seen[ny * N + nx] {
                    next[n] = (nx, ny, usize::from(dy != 0));
                    n += 1;
                }
            }
        }
        if n == 0 {
            stack.pop();
            continue;
        }
        let (nx, ny, axis) = next[(splitmix(&mut rng) % n as u64) as usize];
        // The passage belongs to the lower-left cell of the pair.
        let (ox, oy) = (x.min(nx), y.min(ny));
        open[oy * N + ox][axis] = true;
        seen[ny * N + nx] = true;
        stack.push((nx, ny));
    }
    // Take out about one wall in eight of those left, for loops.
    for y in 0..N {
        for x in 0..N {
            for (axis, passage) in open[y * N + x].iter_mut().enumerate() {
                let inside = if axis == 0 { x + 1 < N } else { y + 1 < N };
                if inside && !*passage && splitmix(&mut rng).is_multiple_of(8) {
                    *passage = true;
                }
            }
        }
    }
    let size = N * PITCH + 2;
    l.fill(MARGIN, MARGIN + size, MARGIN, MARGIN + size, OCCUPIED);
    for y in 0..N {
        for x in 0..N {
            let (x0, y0) = (MARGIN + x * PITCH + 2, MARGIN + y * PITCH + 2);
            l.fill(x0, x0 + PITCH - 2, y0, y0 + PITCH - 2, FREE);
            if open[y * N + x][0] {
                l.fill(x0 + PITCH - 2, x0 + PITCH, y0, y0 + PITCH - 2, FREE);
            }
            if open[y * N + x][1] {
                l.fill(x0, x0 + PITCH - 2, y0 + PITCH - 2, y0 + PITCH, FREE);
            }
        }
    }
    l
}

/// 264 x 264 cells: walls with inner faces at +-6 m. Shelves 1.8 m x 0.5 m in four columns
/// (1.2 m apart) and five rows (1.5 m aisles), the middle aisle through (0, 0); the
/// corridor (1.3 m wide) is behind a wall at y = 4.6 m with 0.8 m doors at the columns.
fn warehouse() -> Layout {
    const COLUMNS_M: [f64; 4] = [-4.5, -1.5, 1.5, 4.5];
    const ROWS_M: [f64; 5] = [-5.0, -3.0, -1.0, 1.0, 3.0];
    let mut l = Layout::new(
        264,
        UNKNOWN,
        "a 12 m x 12 m warehouse: twenty identical shelves in a grid, and a corridor behind \
         four identical doors",
    );
    l.block(-6.1, 6.1, -6.1, 6.1);
    l.fill(l.cell(-6.0), l.cell(6.0), l.cell(-6.0), l.cell(6.0), FREE);
    for x in COLUMNS_M {
        for y in ROWS_M {
            l.block(x - 0.9, x + 0.9, y - 0.25, y + 0.25);
        }
    }
    l.block(-6.0, 6.0, 4.6, 4.7);
    for x in COLUMNS_M {
        l.fill(
            l.cell(x - 0.4),
            l.cell(x + 0.4),
            l.cell(4.6),
            l.cell(4.7),
            FREE,
        );
    }
    l
}

fn layout(name: &str) -> Option<Layout> {
    match name {
        "arena" => Some(arena(
            "a 10 m x 10 m arena: 0.1 m walls, inner faces at +-4.9 m",
        )),
        "obstacles" => Some(obstacles()),
        "maze" => Some(maze()),
        "warehouse" => Some(warehouse()),
        _ => None,
    }
}

/// A built-in world by name.
pub fn world(name: &str) -> Option<World> {
    if name == "empty" {
        return Some(World::empty());
    }
    layout(name).map(|l| l.world())
}

/// The map_server YAML and plain PGM text of a built-in world (for `configs/worlds/`).
pub fn files(name: &str) -> Option<(String, String)> {
    let l = layout(name)?;
    let o = l.origin_m();
    let yaml = format!(
        "# The built-in world '{name}': {}.\n\
         # Generated by drivers/src/sim/builtin.rs; rewrite with\n\
         # MBOT_WRITE_WORLDS=1 cargo test -p mbot-drivers --test sim_worlds\n\
         image: {name}.pgm\n\
         resolution: {RESOLUTION_M}\n\
         origin: [{o:?}, {o:?}, 0.0]\n\
         negate: 0\n\
         occupied_thresh: 0.65\n\
         free_thresh: 0.196\n\
         mode: trinary\n",
        l.description
    );
    // PGM stores the top row first.
    let n = l.size;
    let mut top_first = Vec::with_capacity(n * n);
    for y in (0..n).rev() {
        top_first.extend_from_slice(&l.pixels[y * n..(y + 1) * n]);
    }
    let comment = format!(
        "mbot built-in world '{name}' ({n} x {n} cells of {RESOLUTION_M} m): 0 occupied, \
         205 unknown, 254 free"
    );
    let pgm = mbot_maps::pgm::write_plain(n, n, &comment, &top_first);
    Some((yaml, pgm))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_builtin_has_a_free_centre_with_room_to_turn() {
        for name in BUILTIN_WORLDS {
            let w = world(name).unwrap();
            assert!(!w.disc_overlaps(0.0, 0.0, 0.2), "{name}");
        }
    }

    #[test]
    fn maze_corridors_are_half_a_metre_wide() {
        let w = world("maze").unwrap();
        assert_eq!(w.width(), 202);
        // From the centre of the middle cell, the corridor's walls are 0.25 m away on
        // each side along whichever axis is closed.
        let mut closed = 0;
        for a in 0..4 {
            let angle = f64::from(a) * core::f64::consts::FRAC_PI_2;
            if let Some(r) = w.cast_ray(0.0, 0.0, angle, 0.3) {
                assert!((r - 0.25).abs() < 1e-9, "{r}");
                closed += 1;
            }
        }
        assert!(closed >= 1, "a maze cell has at least one wall");
    }

    #[test]
    fn warehouse_doors_open_onto_the_corridor_and_shelves_line_the_aisles() {
        let w = world("warehouse").unwrap();
        assert_eq!(w.width(), 264);
        let north = core::f64::consts::FRAC_PI_2;
        // Through a door (at a column) to the corridor's far wall; beside it, the door wall.
        let through = w.cast_ray(1.5, 4.0, north, 5.0).unwrap();
        assert!((through - 2.0).abs() < 1e-9, "{through}");
        let wall = w.cast_ray(0.0, 4.0, north, 5.0).unwrap();
        assert!((wall - 0.6).abs() < 1e-9, "{wall}");
        // Down the middle aisle to the east wall; up a column to the next shelf.
        let aisle = w.cast_ray(0.0, 0.0, 0.0, 8.0).unwrap();
        assert!((aisle - 6.0).abs() < 1e-9, "{aisle}");
        let shelf = w.cast_ray(1.5, 0.0, north, 8.0).unwrap();
        assert!((shelf - 0.75).abs() < 1e-9, "{shelf}");
    }
}
