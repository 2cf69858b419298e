//! Occupancy mapping: a log-odds grid the LIDAR writes into, its copies on the wire and on
//! disk, and a picture of it.
//!
//! # Design
//!
//! - [`Grid`] holds int8 log-odds per cell (> 0 occupied, 0 unknown, < 0 free), row-major
//!   with y = 0 first, as the course's maps; a point falls in cell
//!   `floor((p - origin) / resolution)`.
//! - [`Mapper`] integrates one [`LidarScan`](mbot_runtime::msg::LidarScan) at a time. Each
//!   beam is cast from the pose *at that beam's own time*, interpolated between the two
//!   [`TimedPose`]s that bracket the scan (linear in x and y, shortest arc in theta): a
//!   spinning LIDAR takes a revolution's beams while the robot moves, and casting them all
//!   from one pose smears walls when the robot turns. Every cell a beam crosses (integer
//!   Bresenham from the sensor's cell to the end point's cell) loses `miss_log_odds`, the end
//!   cell gains `hit_log_odds`, and every cell stays in [-127, 127]. Beams are judged the way
//!   a LIDAR means them: a range of 0, NaN, infinity or below `min_range_m` is no
//!   measurement; a range at or beyond `max_range_m` saw nothing, so it clears free space up
//!   to `max_range_clear_m` and marks no hit.
//! - The hot path allocates nothing: the mapper keeps the unit vectors of the last scan's
//!   beam angles (they repeat scan after scan) in buffers sized at construction, computes
//!   one `sin_cos` per scan when the robot does not turn (one per beam when it does), and
//!   traces rays whose both ends lie in the grid by index arithmetic alone (the grid is
//!   convex, so the cells between them do too); other rays are traced with bounds checks.
//! - [`growth`] grows a grid by whole tiles when a scan reaches past it.
//! - [`wire`] sends a `Grid` of any size as 64 x 64 [`MapTile`](mbot_runtime::msg::MapTile)s
//!   (what changed, and a few more in turn for late subscribers) and assembles them again.
//! - [`course_map`] reads and writes the course's `.map` text; [`map_server`] writes and reads
//!   ROS map_server maps (YAML and a P5 PGM, read back from P5 or P2, see [`pgm`]). Parsers
//!   take bytes and never panic; file errors name the file and the line, key or byte offset.
//!   Files are written to a temporary name and renamed, so a failure leaves no half file.
//! - [`picture`] paints a grid and trajectories through a [`picture::MapPainter`] (a PNG
//!   canvas, say) or into an [`picture::RgbImage`] buffer; this crate writes no PNG itself.

pub mod growth;
pub mod mapper;
pub mod picture;
mod raytrace;
pub mod wire;

// The grid and its files live in mbot-maps, shared with the simulator.
pub use growth::GrowthConfig;
pub use mapper::{IntegrateStats, Mapper, MapperConfig, TimedPose};
pub use wire::{MapInbox, MapOutbox, TileBudget, WireError};
