//! A map of any size as 64 x 64 tiles: what the map's publisher sends and what its
//! subscribers assemble.
//!
//! A map's cells are counted from its *anchor*, the corner of its first cell when it was
//! made, which never moves; a map grows by whole tiles, so the corner of its extent stays on
//! a tile boundary and a tile, once numbered, keeps its number. The sender hashes each tile
//! and sends those that changed since they were last sent, then a few more in turn, so a
//! subscriber that joins late (or missed a tile) holds the whole map after one round. The
//! assembler puts tiles back into one [`Grid`] of the map's extent; tiles it has not yet
//! received read as unknown, and [`TileAssembler::complete`] says when there are none.

use crate::Grid;

/// Cells along each side of a tile.
pub const TILE_SIDE: usize = 64;
/// Cells in a tile.
pub const TILE_CELLS: usize = TILE_SIDE * TILE_SIDE;
/// Most cells a map may have (16384 x 16384 at most along a side): beyond it a tile's
/// geometry is a mistake, not a building.
pub const MAX_MAP_CELLS: u64 = 1 << 26;
const MAX_MAP_SIDE: u64 = 16_384;

/// Where a map's cells are.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Extent {
    pub resolution_m: f64,
    /// World position of the anchor cell's corner.
    pub anchor_m: [f64; 2],
    /// The map's first cell, in anchor cells (a multiple of [`TILE_SIDE`]).
    pub min_cell: [i64; 2],
    pub width: usize,
    pub height: usize,
}

/// Why a tile cannot be taken.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TileError {
    #[error("a {width} x {height} map: a map has 1 to {MAX_MAP_CELLS} cells, at most {MAX_MAP_SIDE} a side")]
    Size { width: u64, height: u64 },
    #[error("resolution {0} m is not positive")]
    Resolution(f64),
    #[error("anchor ({0}, {1}) is not a finite point")]
    Anchor(f64, f64),
    #[error("the map's first cell ({0}, {1}) is not on a tile boundary")]
    Unaligned(i64, i64),
    #[error("tile ({0}, {1}) is outside the map")]
    Outside(i64, i64),
}

impl Extent {
    /// The extent of `grid`, whose origin is a whole number of tiles from `anchor_m`.
    pub fn of(grid: &Grid, anchor_m: [f64; 2]) -> Self {
        let res = grid.resolution_m();
        let origin = grid.origin_m();
        let cell = |i: usize| ((origin[i] - anchor_m[i]) / res).round() as i64;
        Self {
            resolution_m: res,
            anchor_m,
            min_cell: [cell(0), cell(1)],
            width: grid.width(),
            height: grid.height(),
        }
    }

    /// Refuses an extent no map has (sizes, resolution, anchor, alignment).
    pub fn check(&self) -> Result<(), TileError> {
        let (w, h) = (self.width as u64, self.height as u64);
        if w == 0 || h == 0 || w > MAX_MAP_SIDE || h > MAX_MAP_SIDE || w * h > MAX_MAP_CELLS {
            return Err(TileError::Size {
                width: w,
                height: h,
            });
        }
        if !(self.resolution_m.is_finite() && self.resolution_m > 0.0) {
            return Err(TileError::Resolution(self.resolution_m));
        }
        if !(self.anchor_m[0].is_finite() && self.anchor_m[1].is_finite()) {
            return Err(TileError::Anchor(self.anchor_m[0], self.anchor_m[1]));
        }
        let side = TILE_SIDE as i64;
        if self.min_cell[0] % side != 0 || self.min_cell[1] % side != 0 {
            return Err(TileError::Unaligned(self.min_cell[0], self.min_cell[1]));
        }
        Ok(())
    }

    /// World position of the map's first cell's corner.
    pub fn origin_m(&self) -> [f64; 2] {
        [
            self.anchor_m[0] + self.min_cell[0] as f64 * self.resolution_m,
            self.anchor_m[1] + self.min_cell[1] as f64 * self.resolution_m,
        ]
    }

    /// The first tile and the number of tiles along x and y.
    pub fn tiles(&self) -> ([i64; 2], [usize; 2]) {
        let side = TILE_SIDE as i64;
        let first = [
            self.min_cell[0].div_euclid(side),
            self.min_cell[1].div_euclid(side),
        ];
        let count = [
            self.width.div_ceil(TILE_SIDE),
            self.height.div_ceil(TILE_SIDE),
        ];
        (first, count)
    }

    pub fn tile_count(&self) -> usize {
        let (_, [nx, ny]) = self.tiles();
        nx * ny
    }

    /// The tile at position `i` (row-major from the first tile).
    pub fn tile_at(&self, i: usize) -> [i64; 2] {
        let (first, [nx, _]) = self.tiles();
        [first[0] + (i % nx) as i64, first[1] + (i / nx) as i64]
    }

    /// Position of `tile` in row-major order; None outside the map.
    pub fn tile_index(&self, tile: [i64; 2]) -> Option<usize> {
        let (first, [nx, ny]) = self.tiles();
        let (dx, dy) = (tile[0] - first[0], tile[1] - first[1]);
        (dx >= 0 && dy >= 0 && (dx as usize) < nx && (dy as usize) < ny)
            .then(|| dy as usize * nx + dx as usize)
    }

    /// The grid cells of `tile`: (first grid cell x, y, columns, rows) inside the map.
    fn tile_cells(&self, tile: [i64; 2]) -> (usize, usize, usize, usize) {
        let side = TILE_SIDE as i64;
        let x0 = (tile[0] * side - self.min_cell[0]) as usize;
        let y0 = (tile[1] * side - self.min_cell[1]) as usize;
        (
            x0,
            y0,
            TILE_SIDE.min(self.width - x0),
            TILE_SIDE.min(self.height - y0),
        )
    }

    fn same_frame(&self, other: &Extent) -> bool {
        self.resolution_m == other.resolution_m && self.anchor_m == other.anchor_m
    }
}

/// Copies `tile` of `grid` (of extent `extent`) into `out`, row-major; cells of the tile
/// outside the map are 0. `tile` must be in the map.
pub fn read_tile(grid: &Grid, extent: &Extent, tile: [i64; 2], out: &mut [i8; TILE_CELLS]) {
    let (x0, y0, cols, rows) = extent.tile_cells(tile);
    out.fill(0);
    let cells = grid.cells();
    for r in 0..rows {
        let from = (y0 + r) * grid.width() + x0;
        out[r * TILE_SIDE..r * TILE_SIDE + cols].copy_from_slice(&cells[from..from + cols]);
    }
}

/// A tile's content, for change detection. A collision would only delay that tile to the
/// sender's next round.
fn hash(cells: &[i8; TILE_CELLS]) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for chunk in cells.chunks_exact(8) {
        let word = u64::from_le_bytes(std::array::from_fn(|i| chunk[i] as u8));
        h = (h ^ word)
            .wrapping_mul(0x0000_0100_0000_01b3)
            .rotate_left(29);
    }
    h
}

/// The publisher's side: which tiles to send.
#[derive(Debug)]
pub struct TileSender {
    extent: Option<Extent>,
    /// Hash of each tile as last sent (row-major over the extent's tiles); None: never sent.
    sent: Vec<Option<u64>>,
    /// The pass each tile was last sent in (a refresh skips the tiles just sent).
    sent_in: Vec<u64>,
    pass: u64,
    cursor: usize,
    scratch: Box<[i8; TILE_CELLS]>,
}

impl Default for TileSender {
    fn default() -> Self {
        Self::new()
    }
}

impl TileSender {
    pub fn new() -> Self {
        Self {
            extent: None,
            sent: Vec::new(),
            sent_in: Vec::new(),
            pass: 0,
            cursor: 0,
            scratch: Box::new([0; TILE_CELLS]),
        }
    }

    /// Sends (through `send`) up to `max_changed` tiles of `grid` that changed since they
    /// were last sent (or were never sent), then up to `refresh` others in turn whatever
    /// their state. Returns how many were sent. Allocates only when the map's extent changes.
    pub fn send<E>(
        &mut self,
        grid: &Grid,
        anchor_m: [f64; 2],
        max_changed: usize,
        refresh: usize,
        mut send: impl FnMut(&Extent, [i64; 2], &[i8; TILE_CELLS]) -> Result<(), E>,
    ) -> Result<usize, E> {
        let extent = Extent::of(grid, anchor_m);
        if self.extent != Some(extent) {
            self.reshape(extent);
        }
        let n = extent.tile_count();
        self.pass += 1;
        let mut sent = 0;
        for i in 0..n {
            if sent == max_changed {
                break;
            }
            let tile = extent.tile_at(i);
            read_tile(grid, &extent, tile, &mut self.scratch);
            let h = hash(&self.scratch);
            if self.sent[i] != Some(h) {
                send(&extent, tile, &self.scratch)?;
                self.sent[i] = Some(h);
                self.sent_in[i] = self.pass;
                sent += 1;
            }
        }
        let mut refreshed = 0;
        for _ in 0..n {
            if refreshed == refresh {
                break;
            }
            self.cursor = (self.cursor + 1) % n;
            if self.sent_in[self.cursor] == self.pass {
                continue;
            }
            let tile = extent.tile_at(self.cursor);
            read_tile(grid, &extent, tile, &mut self.scratch);
            send(&extent, tile, &self.scratch)?;
            self.sent[self.cursor] = Some(hash(&self.scratch));
            self.sent_in[self.cursor] = self.pass;
            refreshed += 1;
        }
        Ok(sent + refreshed)
    }

    fn reshape(&mut self, extent: Extent) {
        let mut sent = vec![None; extent.tile_count()];
        if let Some(old) = self.extent.filter(|o| o.same_frame(&extent)) {
            for (i, h) in self.sent.iter().enumerate() {
                if let Some(j) = extent.tile_index(old.tile_at(i)) {
                    sent[j] = *h;
                }
            }
        }
        self.sent = sent;
        self.sent_in = vec![0; extent.tile_count()];
        self.cursor = 0;
        self.extent = Some(extent);
    }
}

/// The subscriber's side: the map put back together from its tiles.
#[derive(Debug, Default)]
pub struct TileAssembler {
    grid: Option<Grid>,
    extent: Option<Extent>,
    received: Vec<bool>,
    missing: usize,
    changed: bool,
}

impl TileAssembler {
    pub fn new() -> Self {
        Self::default()
    }

    /// Takes one tile of a map of extent `extent`. A tile of another extent reshapes the
    /// map (a grown map keeps what it held; another anchor or resolution starts afresh).
    pub fn apply(
        &mut self,
        extent: Extent,
        tile: [i64; 2],
        cells: &[i8; TILE_CELLS],
    ) -> Result<(), TileError> {
        extent.check()?;
        let i = extent
            .tile_index(tile)
            .ok_or(TileError::Outside(tile[0], tile[1]))?;
        if self.extent != Some(extent) {
            self.reshape(extent);
        }
        let grid = self.grid.as_mut().expect("reshaped");
        let (x0, y0, cols, rows) = extent.tile_cells(tile);
        let width = grid.width();
        let out = grid.cells_mut();
        for r in 0..rows {
            let to = (y0 + r) * width + x0;
            let row = &cells[r * TILE_SIDE..r * TILE_SIDE + cols];
            if out[to..to + cols] != *row {
                out[to..to + cols].copy_from_slice(row);
                self.changed = true;
            }
        }
        if !self.received[i] {
            self.received[i] = true;
            self.missing -= 1;
        }
        Ok(())
    }

    fn reshape(&mut self, extent: Extent) {
        let mut grid = Grid::new(
            extent.width,
            extent.height,
            extent.resolution_m,
            extent.origin_m(),
        );
        let mut received = vec![false; extent.tile_count()];
        if let (Some(old), Some(old_grid)) = (self.extent, &self.grid) {
            if old.same_frame(&extent) {
                for (i, &got) in self.received.iter().enumerate() {
                    let tile = old.tile_at(i);
                    if let Some(j) = extent.tile_index(tile) {
                        received[j] = got;
                        copy_tile(old_grid, &old, &mut grid, &extent, tile);
                    }
                }
            }
        }
        self.missing = received.iter().filter(|&&r| !r).count();
        self.received = received;
        self.grid = Some(grid);
        self.extent = Some(extent);
        self.changed = true;
    }

    /// The map as assembled so far; None before the first tile.
    pub fn grid(&self) -> Option<&Grid> {
        self.grid.as_ref()
    }

    /// Every tile of the map's extent has been received at least once.
    pub fn complete(&self) -> bool {
        self.grid.is_some() && self.missing == 0
    }

    /// Whether a cell changed since the last call.
    pub fn take_changed(&mut self) -> bool {
        std::mem::take(&mut self.changed)
    }
}

/// Copies the cells `tile` has in both maps from `from` to `to`.
fn copy_tile(from: &Grid, from_extent: &Extent, to: &mut Grid, to_extent: &Extent, tile: [i64; 2]) {
    let mut cells = [0i8; TILE_CELLS];
    read_tile(from, from_extent, tile, &mut cells);
    let (x0, y0, cols, rows) = to_extent.tile_cells(tile);
    let width = to.width();
    for r in 0..rows {
        let at = (y0 + r) * width + x0;
        to.cells_mut()[at..at + cols].copy_from_slice(&cells[r * TILE_SIDE..r * TILE_SIDE + cols]);
    }
}

#[cfg(test)]
#[path = "tiles_tests.rs"]
mod tests;
