//! An RGB raster in pixel coordinates (column right, row down): what the map canvas and the
//! time plots draw into. Everything drawn outside the picture is clipped, never an error.

use crate::{save_rgb_png, Rgb, VizError};
use std::path::Path;

pub struct Raster {
    width: usize,
    height: usize,
    pixels: Vec<u8>,
}

/// The size only: a picture's bytes say nothing in a debug print.
impl std::fmt::Debug for Raster {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Raster({}x{})", self.width, self.height)
    }
}

impl Raster {
    /// A `width` x `height` picture (at least 1 x 1) filled with `background`.
    pub fn new(width: usize, height: usize, background: Rgb) -> Self {
        let (width, height) = (width.max(1), height.max(1));
        Self {
            width,
            height,
            pixels: [background.0, background.1, background.2].repeat(width * height),
        }
    }

    /// A picture of RGB8 `pixels`, rows top first (another renderer's output to draw on).
    pub fn from_rgb(width: usize, height: usize, pixels: Vec<u8>) -> Result<Self, VizError> {
        if width == 0 || height == 0 || pixels.len() != width * height * 3 {
            return Err(VizError::Size {
                width,
                height,
                bytes: pixels.len(),
            });
        }
        Ok(Self {
            width,
            height,
            pixels,
        })
    }

    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// RGB8 bytes, rows top first.
    pub fn pixels(&self) -> &[u8] {
        &self.pixels
    }

    pub fn pixel(&self, col: usize, row: usize) -> Option<Rgb> {
        (col < self.width && row < self.height).then(|| {
            let i = (row * self.width + col) * 3;
            Rgb(self.pixels[i], self.pixels[i + 1], self.pixels[i + 2])
        })
    }

    /// How many pixels have colour `c`.
    pub fn count(&self, c: Rgb) -> usize {
        self.pixels
            .chunks_exact(3)
            .filter(|p| p == &[c.0, c.1, c.2])
            .count()
    }

    pub fn put(&mut self, col: i64, row: i64, c: Rgb) {
        if col >= 0 && row >= 0 && (col as usize) < self.width && (row as usize) < self.height {
            let i = (row as usize * self.width + col as usize) * 3;
            self.pixels[i..i + 3].copy_from_slice(&[c.0, c.1, c.2]);
        }
    }

    /// Fills columns [col0, col1) of rows [row0, row1).
    pub fn fill(&mut self, col0: i64, row0: i64, col1: i64, row1: i64, c: Rgb) {
        for row in row0..row1 {
            for col in col0..col1 {
                self.put(col, row, c);
            }
        }
    }

    /// A filled square `size_px` wide centred on a pixel.
    pub fn dot(&mut self, col: i64, row: i64, size_px: i64, c: Rgb) {
        let half = size_px / 2;
        self.fill(col - half, row - half, col + half + 1, row + half + 1, c);
    }

    /// A line `thickness_px` wide between two (fractional) pixel positions.
    pub fn line(&mut self, from: (f64, f64), to: (f64, f64), thickness_px: i64, c: Rgb) {
        let ((x0, y0), (x1, y1)) = (from, to);
        // Far off-picture points (a huge value at a fine scale) would take forever to step.
        if ![x0, y0, x1, y1].iter().all(|v| v.abs() < 1e7) {
            return;
        }
        let steps = (x1 - x0).abs().max((y1 - y0).abs()).ceil().max(1.0) as i64;
        for i in 0..=steps {
            let t = i as f64 / steps as f64;
            let (x, y) = (
                (x0 + t * (x1 - x0)).round() as i64,
                (y0 + t * (y1 - y0)).round() as i64,
            );
            self.dot(x, y, thickness_px, c);
        }
    }

    /// Writes the picture as PNG, atomically.
    pub fn save_png(&self, path: &Path) -> Result<(), VizError> {
        save_rgb_png(path, self.width, self.height, &self.pixels)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{BLACK, RED, WHITE};

    #[test]
    fn drawing_off_the_picture_is_clipped() {
        let mut r = Raster::new(10, 5, WHITE);
        r.fill(-5, -5, 100, 1, BLACK);
        assert_eq!(r.count(BLACK), 10);
        r.line((-20.0, 3.0), (40.0, 3.0), 1, RED);
        assert_eq!(r.count(RED), 10);
        r.line((0.0, 0.0), (1e12, 0.0), 1, RED);
        assert_eq!(r.count(RED), 10);
        assert_eq!(r.pixel(10, 0), None);
    }

    #[test]
    fn pixels_from_elsewhere_must_fill_the_picture() {
        let r = Raster::from_rgb(2, 1, vec![1, 2, 3, 4, 5, 6]).unwrap();
        assert_eq!(r.pixel(1, 0), Some(Rgb(4, 5, 6)));
        let err = Raster::from_rgb(2, 2, vec![0; 6]).unwrap_err();
        assert_eq!(err.to_string(), "6 bytes for a 2x2 RGB picture");
    }
}
