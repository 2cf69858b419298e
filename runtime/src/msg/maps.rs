//! What mapping and localization publish.

use super::{assert_no_padding, describe_fmt, Message};
use iceoryx2::prelude::ZeroCopySend;

/// Cells along each side of a map tile.
pub const TILE_SIDE: usize = 64;
/// Cells in a map tile (64 x 64: 4 KiB of log-odds).
pub const TILE_CELLS: usize = TILE_SIDE * TILE_SIDE;
/// Most particles published for display.
pub const MAX_PARTICLES: usize = 10_000;

/// One 64 x 64 tile of a log-odds occupancy map (> 0 occupied, 0 unknown, < 0 free), with
/// the geometry of the whole map it belongs to. A map of any size goes on the wire as its
/// tiles: memory on the bus follows the tile, not the map.
///
/// Cells are counted from the map's anchor: the corner of the map's first cell when it was
/// created, which never moves. Tile (`tile_x`, `tile_y`) holds anchor cells
/// [64 tile_x, 64 tile_x + 64) x [64 tile_y, 64 tile_y + 64), row-major, y first; the map
/// covers `width` x `height` cells from anchor cell (`min_cell_x`, `min_cell_y`), and cells
/// of a tile outside it are 0. A map grows by whole tiles, so its extent's corner stays on a
/// tile boundary.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("mbot::MapTile")]
pub struct MapTile {
    pub stamp_ns: u64,
    pub resolution_m: f32,
    /// World position of the anchor cell's corner.
    pub anchor_x_m: f32,
    pub anchor_y_m: f32,
    pub tile_x: i32,
    pub tile_y: i32,
    pub min_cell_x: i32,
    pub min_cell_y: i32,
    pub width: u32,
    pub height: u32,
    /// The map's publication this tile was sent in (counts from 1).
    pub revision: u32,
    pub _reserved: [u32; 2],
    pub cells: [i8; TILE_CELLS],
}
assert_no_padding!(MapTile, 56 + TILE_CELLS);

impl MapTile {
    /// An all-zero tile of no map, on the heap (it is 4 KiB).
    pub fn boxed_empty() -> Box<Self> {
        Box::new(Self {
            stamp_ns: 0,
            resolution_m: 0.0,
            anchor_x_m: 0.0,
            anchor_y_m: 0.0,
            tile_x: 0,
            tile_y: 0,
            min_cell_x: 0,
            min_cell_y: 0,
            width: 0,
            height: 0,
            revision: 0,
            _reserved: [0; 2],
            cells: [0; TILE_CELLS],
        })
    }
}

/// One weighted pose hypothesis.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("mbot::Particle")]
pub struct Particle {
    pub x_m: f32,
    pub y_m: f32,
    pub theta_rad: f32,
    pub weight: f32,
}
assert_no_padding!(Particle, 16);

/// A subset of the localization's particles, for display.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("mbot::Particles")]
pub struct Particles {
    pub stamp_ns: u64,
    pub particle_count: u32,
    /// How many particles the filter holds in all (the published ones may be a subset).
    pub filter_count: u32,
    pub particles: [Particle; MAX_PARTICLES],
}
assert_no_padding!(Particles, 16 + 16 * MAX_PARTICLES);

unsafe impl Message for MapTile {
    fn describe(&self, out: &mut String) {
        let (mut occupied, mut free) = (0usize, 0usize);
        for &c in &self.cells {
            occupied += usize::from(c > 0);
            free += usize::from(c < 0);
        }
        describe_fmt(
            out,
            format_args!(
                "t={} rev={} tile=({},{}) of {}x{} from ({},{}) res_m={:.3} occupied={} free={}",
                self.stamp_ns,
                self.revision,
                self.tile_x,
                self.tile_y,
                self.width,
                self.height,
                self.min_cell_x,
                self.min_cell_y,
                self.resolution_m,
                occupied,
                free
            ),
        );
    }
    fn stamp_ns(&self) -> u64 {
        self.stamp_ns
    }
}

unsafe impl Message for Particles {
    fn describe(&self, out: &mut String) {
        describe_fmt(
            out,
            format_args!(
                "t={} shown={} of {}",
                self.stamp_ns, self.particle_count, self.filter_count
            ),
        );
    }
    fn stamp_ns(&self) -> u64 {
        self.stamp_ns
    }
}
