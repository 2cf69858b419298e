//! # mbot-maps
//!
//! The occupancy grid ([`Grid`]: int8 log-odds, > 0 occupied, 0 unknown, < 0 free, cell =
//! floor((p - origin) / resolution), row-major with y = 0 first, as the course's maps) and
//! the files it lives in:
//!
//! - [`map_server`]: ROS map_server YAML + PGM (what the simulator's worlds and exported maps
//!   are), by [`pgm`] images in P5 or P2;
//! - [`course_map`]: the course's `.map` text grids (its A* test grids and arena maps).
//!
//! [`tiles`], a map of any size cut into 64 x 64 tiles and put back together (what goes on
//! the bus), and [`distance`], the exact Euclidean distance transform over a grid that the likelihood
//! field and the planner both build on.
//!
//! One crate for both users: the simulator loads its worlds through it, mapping saves and
//! loads its maps through it. Every parser reports where input is bad (file, line, key or
//! byte offset) and never panics on any input; [`files`] writes atomically, so a failure never
//! leaves half a file.

pub mod course_map;
pub mod distance;
pub mod files;
pub mod grid;
pub mod map_server;
pub mod pgm;
pub mod tiles;

pub use distance::DistanceTransform;
pub use files::MapFileError;
pub use grid::Grid;
