//! Occupancy mapping: a log-odds grid the LIDAR writes into.

pub mod grid;

pub use grid::Grid;
