//! A picture of a grid and trajectories over it, painted through a [`MapPainter`] (a PNG
//! canvas, say, wrapped in a local newtype) or rendered into an [`RgbImage`] buffer. This
//! crate writes no image file: the caller saves the buffer or owns the canvas.
//!
//! Shades follow map_saver's: unknown grey (205), free lighter up to white at -127, occupied
//! darker down to black at +127.

use mbot_maps::Grid;

/// Something that draws in world coordinates (metres, x right, y up).
pub trait MapPainter {
    /// Fills the world rectangle [x0, x1] x [y0, y1].
    fn fill_rect(&mut self, x0: f64, y0: f64, x1: f64, y1: f64, rgb: [u8; 3]);
    /// A line through world points.
    fn polyline(&mut self, points: &[[f64; 2]], rgb: [u8; 3]);
}

/// A path to draw over the map.
#[derive(Debug, Clone, Copy)]
pub struct Trajectory<'a> {
    pub points: &'a [[f64; 2]],
    pub rgb: [u8; 3],
}

/// The colour of a cell.
pub fn cell_rgb(log_odds: i8) -> [u8; 3] {
    let v = i32::from(log_odds).clamp(-127, 127);
    let g = if v >= 0 {
        205 - v * 205 / 127
    } else {
        205 + (-v) * 50 / 127
    };
    [g as u8; 3]
}

/// Paints the grid's cells (runs of one colour along a row as one rectangle), then the
/// trajectories over them.
pub fn paint(grid: &Grid, trajectories: &[Trajectory], painter: &mut impl MapPainter) {
    let (w, res) = (grid.width(), grid.resolution_m());
    let [ox, oy] = grid.origin_m();
    for (y, row) in grid.cells().chunks_exact(w).enumerate() {
        let mut start = 0;
        while start < w {
            let rgb = cell_rgb(row[start]);
            let mut end = start + 1;
            while end < w && cell_rgb(row[end]) == rgb {
                end += 1;
            }
            let (y0, y1) = (oy + y as f64 * res, oy + (y + 1) as f64 * res);
            painter.fill_rect(ox + start as f64 * res, y0, ox + end as f64 * res, y1, rgb);
            start = end;
        }
    }
    for t in trajectories {
        painter.polyline(t.points, t.rgb);
    }
}

/// An RGB picture: 3 bytes a pixel, row-major, top row (highest y) first.
#[derive(Debug, Clone, PartialEq)]
pub struct RgbImage {
    pub width: usize,
    pub height: usize,
    pub pixels: Vec<u8>,
    /// World position of the lower-left corner and pixels per metre.
    origin_m: [f64; 2],
    px_per_m: f64,
}

impl RgbImage {
    pub fn pixel(&self, col: usize, row: usize) -> Option<[u8; 3]> {
        (col < self.width && row < self.height).then(|| {
            let i = (row * self.width + col) * 3;
            [self.pixels[i], self.pixels[i + 1], self.pixels[i + 2]]
        })
    }

    /// Pixel column and row (fractional) of a world point.
    pub fn to_px(&self, x: f64, y: f64) -> (f64, f64) {
        (
            (x - self.origin_m[0]) * self.px_per_m,
            self.height as f64 - (y - self.origin_m[1]) * self.px_per_m,
        )
    }

    fn put(&mut self, col: i64, row: i64, rgb: [u8; 3]) {
        if (col as u64) < self.width as u64 && (row as u64) < self.height as u64 {
            let i = (row as usize * self.width + col as usize) * 3;
            self.pixels[i..i + 3].copy_from_slice(&rgb);
        }
    }
}

impl MapPainter for RgbImage {
    fn fill_rect(&mut self, x0: f64, y0: f64, x1: f64, y1: f64, rgb: [u8; 3]) {
        let (c0, r1) = self.to_px(x0.min(x1), y0.min(y1));
        let (c1, r0) = self.to_px(x0.max(x1), y0.max(y1));
        let clip = |v: f64, n: usize| v.round().clamp(0.0, n as f64) as usize;
        let (c0, c1) = (clip(c0, self.width), clip(c1, self.width));
        for row in clip(r0, self.height)..clip(r1, self.height) {
            let i = row * self.width * 3;
            for px in self.pixels[i + c0 * 3..i + c1 * 3].chunks_exact_mut(3) {
                px.copy_from_slice(&rgb);
            }
        }
    }

    /// Two pixels wide.
    fn polyline(&mut self, points: &[[f64; 2]], rgb: [u8; 3]) {
        for pair in points.windows(2) {
            let (x0, y0) = self.to_px(pair[0][0], pair[0][1]);
            let (x1, y1) = self.to_px(pair[1][0], pair[1][1]);
            if ![x0, y0, x1, y1].iter().all(|v| v.abs() < 1e7) {
                continue;
            }
            let steps = (x1 - x0).abs().max((y1 - y0).abs()).ceil().max(1.0) as i64;
            for i in 0..=steps {
                let t = i as f64 / steps as f64;
                let (c, r) = ((x0 + t * (x1 - x0)) as i64, (y0 + t * (y1 - y0)) as i64);
                for (dc, dr) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                    self.put(c + dc - 1, r + dr - 1, rgb);
                }
            }
        }
    }
}

/// The grid at `px_per_cell` pixels a cell (at least 1), trajectories drawn over it.
pub fn render(grid: &Grid, px_per_cell: usize, trajectories: &[Trajectory]) -> RgbImage {
    let k = px_per_cell.max(1);
    let (width, height) = (grid.width() * k, grid.height() * k);
    let mut image = RgbImage {
        width,
        height,
        pixels: vec![255; width * height * 3],
        origin_m: grid.origin_m(),
        px_per_m: k as f64 / grid.resolution_m(),
    };
    paint(grid, trajectories, &mut image);
    image
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_land_upside_up_and_shades_run_black_grey_white() {
        assert_eq!([127, 0, -127].map(|v| cell_rgb(v)[0]), [0, 205, 255]);
        assert_eq!(cell_rgb(-128), cell_rgb(-127));
        let mut g = Grid::new(3, 2, 0.5, [-1.0, 2.0]);
        g.set(0, 1, 100); // top left in the picture
        g.set(2, 0, -100); // bottom right
        let path = [[-0.75, 2.25], [-0.75, 2.25]];
        let img = render(
            &g,
            2,
            &[Trajectory {
                points: &path,
                rgb: [255, 0, 0],
            }],
        );
        assert_eq!((img.width, img.height), (6, 4));
        assert_eq!(img.pixel(0, 0), Some(cell_rgb(100)));
        assert_eq!(img.pixel(5, 3), Some(cell_rgb(-100)));
        assert_eq!(img.pixel(3, 1), Some(cell_rgb(0)));
        // The path's point is the centre of cell (0, 0): pixel (1, 3) in the picture.
        assert_eq!(img.pixel(1, 3), Some([255, 0, 0]));
        assert_eq!(img.pixel(4, 0), Some(cell_rgb(0)));
    }
}
