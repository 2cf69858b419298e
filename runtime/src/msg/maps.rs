//! What mapping and localization publish.

use super::{assert_no_padding, describe_fmt, Message};
use iceoryx2::prelude::ZeroCopySend;

/// Most cells a grid carries (400 x 400).
pub const MAX_GRID_CELLS: usize = 400 * 400;
/// Most particles published for display.
pub const MAX_PARTICLES: usize = 10_000;

/// A log-odds occupancy grid: > 0 occupied, 0 unknown, < 0 free; row-major, y = 0 first.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("mbot::OccupancyGrid")]
pub struct OccupancyGrid {
    pub stamp_ns: u64,
    /// World position of the corner of cell (0, 0).
    pub origin_x_m: f32,
    pub origin_y_m: f32,
    pub resolution_m: f32,
    pub width: u32,
    pub height: u32,
    pub _reserved: u32,
    pub cells: [i8; MAX_GRID_CELLS],
}
assert_no_padding!(OccupancyGrid, 32 + MAX_GRID_CELLS);

impl OccupancyGrid {
    /// An empty grid (no cells, every slot `fill`), on the heap (it is 160 KiB).
    pub fn boxed_filled(fill: i8) -> Box<Self> {
        Box::new(Self {
            stamp_ns: 0,
            origin_x_m: 0.0,
            origin_y_m: 0.0,
            resolution_m: 0.0,
            width: 0,
            height: 0,
            _reserved: 0,
            cells: [fill; MAX_GRID_CELLS],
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

unsafe impl Message for OccupancyGrid {
    fn describe(&self, out: &mut String) {
        let n = (self.width as usize * self.height as usize).min(MAX_GRID_CELLS);
        let (mut occupied, mut free) = (0usize, 0usize);
        for &c in &self.cells[..n] {
            occupied += usize::from(c > 0);
            free += usize::from(c < 0);
        }
        describe_fmt(
            out,
            format_args!(
                "t={} {}x{} res_m={:.3} origin=({:.2},{:.2}) occupied={} free={}",
                self.stamp_ns,
                self.width,
                self.height,
                self.resolution_m,
                self.origin_x_m,
                self.origin_y_m,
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
