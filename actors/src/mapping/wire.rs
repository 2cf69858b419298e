//! The map on the wire: a [`Grid`] of any size goes out as [`MapTile`]s and comes back
//! together through a [`MapInbox`].
//!
//! The sender ([`MapOutbox`]) sends the tiles that changed since they last went out, at
//! most `max_changed` a publication, and `refresh` more in turn, so a subscriber that joins
//! late holds the whole map after one round (see [`mbot_maps::tiles`]). Geometry travels in
//! f32; reading it back takes each f32 at its shortest decimal (0.05f32 becomes 0.05, not
//! 0.05000000074505806), so a grid with short decimal geometry survives the trip exactly.

use mbot_maps::tiles::{Extent, TileAssembler, TileError, TileSender, TILE_CELLS};
use mbot_maps::Grid;
use mbot_runtime::msg::MapTile;
use mbot_runtime::{BusError, Publisher, Subscriber};

/// Why a map cannot go on or come off the wire.
#[derive(Debug, thiserror::Error)]
pub enum WireError {
    #[error("map tile: {0}")]
    Tile(#[from] TileError),
    #[error("the map's anchor ({0}, {1}) or resolution {2} is not a finite f32")]
    Geometry(f64, f64, f64),
    #[error("the map's extent does not fit the wire's 32-bit cell numbers")]
    Range,
    #[error(transparent)]
    Bus(#[from] BusError),
}

/// `v` at the shortest decimal that reads back as the same f32; no allocation.
fn widen(v: f32) -> f64 {
    use std::io::Write;
    let mut buf = [0u8; 64];
    let mut out = &mut buf[..];
    if write!(out, "{v}").is_err() {
        return f64::from(v);
    }
    let len = 64 - out.len();
    std::str::from_utf8(&buf[..len])
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(f64::from(v))
}

/// Fills `out` with one tile; no allocation.
pub fn write_tile(
    extent: &Extent,
    tile: [i64; 2],
    cells: &[i8; TILE_CELLS],
    stamp_ns: u64,
    revision: u32,
    out: &mut MapTile,
) -> Result<(), WireError> {
    let [ax, ay] = extent.anchor_m.map(|v| v as f32);
    let res = extent.resolution_m as f32;
    if !(ax.is_finite() && ay.is_finite() && res.is_finite() && res > 0.0) {
        return Err(WireError::Geometry(
            extent.anchor_m[0],
            extent.anchor_m[1],
            extent.resolution_m,
        ));
    }
    let i32_of = |v: i64| i32::try_from(v).map_err(|_| WireError::Range);
    out.stamp_ns = stamp_ns;
    out.resolution_m = res;
    out.anchor_x_m = ax;
    out.anchor_y_m = ay;
    out.tile_x = i32_of(tile[0])?;
    out.tile_y = i32_of(tile[1])?;
    out.min_cell_x = i32_of(extent.min_cell[0])?;
    out.min_cell_y = i32_of(extent.min_cell[1])?;
    out.width = u32::try_from(extent.width).map_err(|_| WireError::Range)?;
    out.height = u32::try_from(extent.height).map_err(|_| WireError::Range)?;
    out.revision = revision;
    out._reserved = [0; 2];
    out.cells.copy_from_slice(cells);
    Ok(())
}

/// A wire tile's map extent and tile number, checked.
pub fn read_tile(msg: &MapTile) -> Result<(Extent, [i64; 2]), WireError> {
    let extent = Extent {
        resolution_m: widen(msg.resolution_m),
        anchor_m: [widen(msg.anchor_x_m), widen(msg.anchor_y_m)],
        min_cell: [i64::from(msg.min_cell_x), i64::from(msg.min_cell_y)],
        width: msg.width as usize,
        height: msg.height as usize,
    };
    extent.check()?;
    let tile = [i64::from(msg.tile_x), i64::from(msg.tile_y)];
    if extent.tile_index(tile).is_none() {
        return Err(TileError::Outside(tile[0], tile[1]).into());
    }
    Ok((extent, tile))
}

/// How many tiles a publication sends.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TileBudget {
    /// Most changed tiles a publication sends (the rest go in the next ones). With
    /// `refresh`, at most the topic's queue; the default leaves room for two publications,
    /// so a subscriber that drains as often as the map goes out loses none.
    #[serde(default = "max_changed")]
    pub max_changed: usize,
    /// Tiles sent in turn whatever their state, for subscribers that joined late.
    #[serde(default = "refresh")]
    pub refresh: usize,
}

fn max_changed() -> usize {
    48
}

fn refresh() -> usize {
    8
}

impl Default for TileBudget {
    fn default() -> Self {
        Self {
            max_changed: max_changed(),
            refresh: refresh(),
        }
    }
}

impl TileBudget {
    /// Refuses a budget the topic's queue cannot hold.
    pub fn check(&self) -> Result<(), String> {
        let queue = mbot_runtime::topics::MAP.qos.buffer;
        if self.max_changed == 0 || self.max_changed + self.refresh > queue {
            return Err(format!(
                "max_changed + refresh must be 1 to {queue} (the map topic's queue), got {} + {}",
                self.max_changed, self.refresh
            ));
        }
        Ok(())
    }
}

/// The publisher's side of the map.
pub struct MapOutbox {
    sender: TileSender,
    anchor_m: [f64; 2],
    revision: u32,
    budget: TileBudget,
}

impl MapOutbox {
    /// The map whose first cell's corner is at `anchor_m`, for as long as it lives.
    pub fn new(anchor_m: [f64; 2], budget: TileBudget) -> Self {
        Self {
            sender: TileSender::new(),
            anchor_m,
            revision: 0,
            budget,
        }
    }

    /// Publishes what changed in `grid` (and a few tiles in turn); returns how many tiles.
    pub fn publish(
        &mut self,
        grid: &Grid,
        stamp_ns: u64,
        out: &Publisher<MapTile>,
    ) -> Result<usize, WireError> {
        self.revision = self.revision.wrapping_add(1);
        let revision = self.revision;
        let TileBudget {
            max_changed,
            refresh,
        } = self.budget;
        self.sender
            .send(grid, self.anchor_m, max_changed, refresh, |e, t, c| {
                let mut result = Ok(());
                out.publish_when(|m| {
                    result = write_tile(e, t, c, stamp_ns, revision, m);
                    result.is_ok()
                })?;
                result
            })
    }
}

/// The subscriber's side: every tile received, in one grid.
#[derive(Default)]
pub struct MapInbox {
    assembler: TileAssembler,
}

impl MapInbox {
    pub fn new() -> Self {
        Self::default()
    }

    /// Takes every tile waiting in `tiles`; true when a cell changed.
    pub fn drain(&mut self, tiles: &Subscriber<MapTile>) -> Result<bool, WireError> {
        while let Some(tile) = tiles.receive()? {
            self.take(&tile)?;
        }
        Ok(self.assembler.take_changed())
    }

    /// Takes one tile.
    pub fn take(&mut self, tile: &MapTile) -> Result<(), WireError> {
        let (extent, at) = read_tile(tile)?;
        self.assembler.apply(extent, at, &tile.cells)?;
        Ok(())
    }

    /// Whether a cell changed since the last call (or since [`Self::drain`]).
    pub fn take_changed(&mut self) -> bool {
        self.assembler.take_changed()
    }

    /// The map, once every tile of it came.
    pub fn map(&self) -> Option<&Grid> {
        self.assembler
            .complete()
            .then(|| self.assembler.grid())
            .flatten()
    }

    /// The map as far as it came (tiles still missing read as unknown).
    pub fn partial(&self) -> Option<&Grid> {
        self.assembler.grid()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn blank() -> Box<MapTile> {
        MapTile::boxed_empty()
    }

    #[test]
    fn a_grid_survives_the_wire_exactly() {
        let mut g = Grid::new(300, 120, 0.05, [-7.5, -3.1]);
        g.set(0, 0, 127);
        g.set(299, 119, -128);
        g.set(17, 40, -3);
        let mut sender = TileSender::new();
        let mut inbox = MapInbox::new();
        let mut msg = blank();
        let sent = sender
            .send(&g, g.origin_m(), 64, 0, |e, t, c| {
                write_tile(e, t, c, 42, 1, &mut msg)?;
                assert_eq!((msg.stamp_ns, msg.width, msg.height), (42, 300, 120));
                inbox.take(&msg)
            })
            .unwrap();
        assert_eq!(sent, 5 * 2);
        assert_eq!(inbox.map(), Some(&g));
    }

    #[test]
    fn tiles_of_no_map_are_refused_with_their_reason() {
        let mut msg = blank();
        msg.resolution_m = 0.05;
        msg.width = 100;
        msg.height = 0;
        assert!(matches!(
            read_tile(&msg),
            Err(WireError::Tile(TileError::Size { .. }))
        ));
        msg.height = 100;
        msg.tile_x = 2;
        assert!(matches!(
            read_tile(&msg),
            Err(WireError::Tile(TileError::Outside(2, 0)))
        ));
        msg.tile_x = 0;
        msg.min_cell_x = 5;
        assert!(matches!(
            read_tile(&msg),
            Err(WireError::Tile(TileError::Unaligned(5, 0)))
        ));
        msg.min_cell_x = 0;
        msg.resolution_m = f32::NAN;
        assert!(read_tile(&msg).is_err());
        let mut inbox = MapInbox::new();
        assert!(inbox.take(&msg).is_err());
        assert!(inbox.partial().is_none());
    }

    #[test]
    fn a_budget_larger_than_the_queue_is_refused() {
        assert!(TileBudget::default().check().is_ok());
        let big = TileBudget {
            max_changed: 200,
            refresh: 0,
        };
        assert!(big.check().unwrap_err().contains("map topic's queue"));
    }
}
