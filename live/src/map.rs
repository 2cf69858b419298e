//! The map for viewers: the map goes out on the bus tile by tile, and a viewer's 3D panel
//! draws the newest `foxglove.Grid` of a topic, so the live view puts the tiles back
//! together and sends the whole map on `/map`, at most at the topic's rate and only when
//! a cell changed.

use mbot_maps::tiles::{Extent, TileAssembler};
use mbot_record::json::foxglove::grid_json;
use mbot_runtime::bus::{Bus, BusError, Subscriber};
use mbot_runtime::msg::MapTile;
use mbot_runtime::topics;

pub(crate) struct MapChannel {
    tiles: Subscriber<MapTile>,
    assembler: TileAssembler,
    stamp_ns: u64,
    /// Why the last refused tile was refused, said once.
    warned: bool,
}

impl MapChannel {
    pub(crate) fn open(bus: &Bus) -> Result<Self, BusError> {
        Ok(Self {
            tiles: bus.subscriber(topics::MAP)?,
            assembler: TileAssembler::new(),
            stamp_ns: 0,
            warned: false,
        })
    }

    /// Takes every tile waiting (every round: a queue left undrained would drop tiles).
    pub(crate) fn take(&mut self) -> Result<(), BusError> {
        while let Some(tile) = self.tiles.receive()? {
            let extent = Extent {
                resolution_m: f64::from(tile.resolution_m),
                anchor_m: [f64::from(tile.anchor_x_m), f64::from(tile.anchor_y_m)],
                min_cell: [i64::from(tile.min_cell_x), i64::from(tile.min_cell_y)],
                width: tile.width as usize,
                height: tile.height as usize,
            };
            let at = [i64::from(tile.tile_x), i64::from(tile.tile_y)];
            match self.assembler.apply(extent, at, &tile.cells) {
                Ok(()) => self.stamp_ns = tile.stamp_ns,
                Err(e) if !self.warned => {
                    self.warned = true;
                    tracing::warn!("live view: a map tile refused: {e}");
                }
                Err(_) => {}
            }
        }
        Ok(())
    }

    /// The whole map as JSON, when a cell changed since the last.
    pub(crate) fn changed_json(&mut self) -> Option<Vec<u8>> {
        if !self.assembler.take_changed() {
            return None;
        }
        let grid = self.assembler.grid()?;
        let json = grid_json(
            self.stamp_ns,
            grid.origin_m(),
            grid.resolution_m(),
            grid.width(),
            grid.cells(),
        );
        Some(json.to_string().into_bytes())
    }
}
