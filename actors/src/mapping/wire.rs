//! Copies between the algorithm's [`Grid`] and the wire's fixed-size [`OccupancyGrid`].
//!
//! The wire holds at most [`MAX_GRID_CELLS`] (400 x 400) cells, row-major with y = 0 first
//! like the grid, and its origin and resolution in f32. Reading it back takes each f32 at its
//! shortest decimal (0.05f32 becomes 0.05, not 0.05000000074505806), so a grid with short
//! decimal geometry survives the round trip exactly.

use mbot_maps::Grid;
use mbot_runtime::msg::{OccupancyGrid, MAX_GRID_CELLS};

/// Why a grid cannot go on or come off the wire.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WireError {
    #[error(
        "a {width} x {height} grid has more cells than the wire's {MAX_GRID_CELLS} (400 x 400)"
    )]
    TooLarge { width: u64, height: u64 },
    #[error("the wire grid is {width} x {height}: it has no cells")]
    Empty { width: u32, height: u32 },
    #[error("resolution {0} m is not a positive f32")]
    Resolution(f64),
    #[error("origin ({0}, {1}) is not a finite f32 point")]
    Origin(f64, f64),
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

/// Writes `grid` into `out` in place (cells past the grid's are zeroed); no allocation.
pub fn to_wire(grid: &Grid, stamp_ns: u64, out: &mut OccupancyGrid) -> Result<(), WireError> {
    let (w, h) = (grid.width(), grid.height());
    let n = w
        .checked_mul(h)
        .filter(|&n| n <= MAX_GRID_CELLS)
        .ok_or(WireError::TooLarge {
            width: w as u64,
            height: h as u64,
        })?;
    let res = grid.resolution_m() as f32;
    if !(res.is_finite() && res > 0.0) {
        return Err(WireError::Resolution(grid.resolution_m()));
    }
    let [ox, oy] = grid.origin_m();
    if !((ox as f32).is_finite() && (oy as f32).is_finite()) {
        return Err(WireError::Origin(ox, oy));
    }
    out.stamp_ns = stamp_ns;
    out.origin_x_m = ox as f32;
    out.origin_y_m = oy as f32;
    out.resolution_m = res;
    out.width = w as u32;
    out.height = h as u32;
    out._reserved = 0;
    out.cells[..n].copy_from_slice(grid.cells());
    out.cells[n..].fill(0);
    Ok(())
}

/// Checks a wire grid's geometry: (cell count, resolution, origin).
fn geometry(msg: &OccupancyGrid) -> Result<(usize, f64, [f64; 2]), WireError> {
    let (w, h) = (u64::from(msg.width), u64::from(msg.height));
    if w == 0 || h == 0 {
        return Err(WireError::Empty {
            width: msg.width,
            height: msg.height,
        });
    }
    if w * h > MAX_GRID_CELLS as u64 {
        return Err(WireError::TooLarge {
            width: w,
            height: h,
        });
    }
    if !(msg.resolution_m.is_finite() && msg.resolution_m > 0.0) {
        return Err(WireError::Resolution(f64::from(msg.resolution_m)));
    }
    if !(msg.origin_x_m.is_finite() && msg.origin_y_m.is_finite()) {
        return Err(WireError::Origin(
            f64::from(msg.origin_x_m),
            f64::from(msg.origin_y_m),
        ));
    }
    Ok((
        (w * h) as usize,
        widen(msg.resolution_m),
        [widen(msg.origin_x_m), widen(msg.origin_y_m)],
    ))
}

/// A grid holding the wire grid's cells.
pub fn from_wire(msg: &OccupancyGrid) -> Result<Grid, WireError> {
    let (n, res, origin) = geometry(msg)?;
    Ok(Grid::from_cells(
        msg.width as usize,
        msg.height as usize,
        res,
        origin,
        msg.cells[..n].to_vec(),
    )
    .expect("the geometry was checked"))
}

/// Copies the wire grid into `grid`: in place, with no allocation, when the geometry is the
/// same; otherwise `grid` is replaced.
pub fn copy_from_wire(msg: &OccupancyGrid, grid: &mut Grid) -> Result<(), WireError> {
    let (n, res, origin) = geometry(msg)?;
    if grid.width() == msg.width as usize
        && grid.height() == msg.height as usize
        && grid.resolution_m() == res
        && grid.origin_m() == origin
    {
        grid.cells_mut().copy_from_slice(&msg.cells[..n]);
        Ok(())
    } else {
        *grid = from_wire(msg)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn blank() -> Box<OccupancyGrid> {
        OccupancyGrid::boxed_filled(7)
    }

    #[test]
    fn a_grid_survives_the_wire_exactly() {
        let mut g = Grid::new(300, 120, 0.05, [-7.5, -3.1]);
        g.set(0, 0, 127);
        g.set(299, 119, -128);
        g.set(17, 40, -3);
        let mut msg = blank();
        to_wire(&g, 42, &mut msg).unwrap();
        assert_eq!((msg.stamp_ns, msg.width, msg.height), (42, 300, 120));
        assert!(msg.cells[300 * 120..].iter().all(|&c| c == 0));
        assert_eq!(from_wire(&msg).unwrap(), g);
        let mut other = Grid::new(1, 1, 1.0, [0.0; 2]);
        copy_from_wire(&msg, &mut other).unwrap();
        assert_eq!(other, g);
        msg.cells[0] = 5;
        copy_from_wire(&msg, &mut other).unwrap();
        assert_eq!(other.get(0, 0), Some(5));
    }

    #[test]
    fn grids_larger_than_400_by_400_are_refused() {
        let mut msg = blank();
        let big = Grid::new(401, 400, 0.05, [0.0; 2]);
        assert!(matches!(
            to_wire(&big, 0, &mut msg),
            Err(WireError::TooLarge { width: 401, .. })
        ));
        assert!(to_wire(&Grid::new(400, 400, 0.05, [0.0; 2]), 0, &mut msg).is_ok());
        msg.height = 401;
        assert!(matches!(from_wire(&msg), Err(WireError::TooLarge { .. })));
        msg.height = 0;
        assert!(matches!(from_wire(&msg), Err(WireError::Empty { .. })));
        msg.height = 4;
        msg.resolution_m = f32::NAN;
        assert!(matches!(from_wire(&msg), Err(WireError::Resolution(_))));
    }
}
