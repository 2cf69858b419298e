//! # mbot-viz
//!
//! Pictures of runs, for people who would rather look than read: trajectories in the plane
//! drawn over an optional occupancy map, and values over time ([`plot`]), written as PNG. A
//! small raster of its own (lines, markers, cells) and a tiny bitmap font for tick labels
//! ([`font`]) keep it free of font and system-library dependencies; legends and figures go
//! in the command's text output beside the file.
//!
//! Files are written atomically: to a temporary name first, then renamed, so a failure never
//! leaves half a picture behind.

pub mod font;
pub mod plot;
mod raster;
mod ticks;

pub use raster::Raster;
pub use ticks::Axis;

use std::io::BufWriter;
use std::path::Path;

/// An RGB colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rgb(pub u8, pub u8, pub u8);

impl From<[u8; 3]> for Rgb {
    fn from(c: [u8; 3]) -> Self {
        Rgb(c[0], c[1], c[2])
    }
}

pub const WHITE: Rgb = Rgb(255, 255, 255);
pub const BLACK: Rgb = Rgb(0, 0, 0);
pub const GREY: Rgb = Rgb(160, 160, 160);
pub const RED: Rgb = Rgb(220, 40, 40);
pub const GREEN: Rgb = Rgb(30, 160, 60);
pub const BLUE: Rgb = Rgb(40, 80, 220);
pub const ORANGE: Rgb = Rgb(240, 150, 20);

#[derive(Debug, thiserror::Error)]
pub enum VizError {
    #[error("{path}: cannot write picture: {reason}")]
    Write { path: String, reason: String },
    #[error("empty extent: nothing to draw")]
    Empty,
    #[error("'{0}': no finite point to plot")]
    EmptySeries(String),
    #[error("the font has no glyph for {0:?}")]
    NoGlyph(char),
    #[error("{bytes} bytes for a {width}x{height} RGB picture")]
    Size {
        width: usize,
        height: usize,
        bytes: usize,
    },
    #[error("a {width}x{height} picture is too small for {what}")]
    TooSmall {
        width: usize,
        height: usize,
        what: String,
    },
}

/// World bounds of a picture, in metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Extent {
    pub min_x: f64,
    pub min_y: f64,
    pub max_x: f64,
    pub max_y: f64,
}

impl Extent {
    /// The bounds of all points, grown by `margin_m` on every side.
    pub fn around<'a>(
        points: impl IntoIterator<Item = &'a [f64; 2]>,
        margin_m: f64,
    ) -> Result<Self, VizError> {
        let mut e = Extent {
            min_x: f64::INFINITY,
            min_y: f64::INFINITY,
            max_x: f64::NEG_INFINITY,
            max_y: f64::NEG_INFINITY,
        };
        for p in points {
            if p[0].is_finite() && p[1].is_finite() {
                e.min_x = e.min_x.min(p[0]);
                e.min_y = e.min_y.min(p[1]);
                e.max_x = e.max_x.max(p[0]);
                e.max_y = e.max_y.max(p[1]);
            }
        }
        if !e.min_x.is_finite() {
            return Err(VizError::Empty);
        }
        Ok(Extent {
            min_x: e.min_x - margin_m,
            min_y: e.min_y - margin_m,
            max_x: e.max_x + margin_m,
            max_y: e.max_y + margin_m,
        })
    }
}

/// A picture of the plane: x to the right, y up.
pub struct Canvas {
    raster: Raster,
    extent: Extent,
    scale_px_per_m: f64,
}

impl Canvas {
    /// A white canvas showing `extent` at the same scale on both axes, `max_side_px` on its
    /// longer side.
    pub fn new(extent: Extent, max_side_px: usize) -> Self {
        let span_x = (extent.max_x - extent.min_x).max(1e-6);
        let span_y = (extent.max_y - extent.min_y).max(1e-6);
        let scale = max_side_px as f64 / span_x.max(span_y);
        let width = ((span_x * scale).ceil() as usize).max(1);
        let height = ((span_y * scale).ceil() as usize).max(1);
        Self {
            raster: Raster::new(width, height, WHITE),
            extent,
            scale_px_per_m: scale,
        }
    }

    pub fn size(&self) -> (usize, usize) {
        self.raster.size()
    }

    /// Pixel column and row of a world point (row 0 at the top).
    pub fn to_px(&self, x: f64, y: f64) -> (f64, f64) {
        (
            (x - self.extent.min_x) * self.scale_px_per_m,
            (self.extent.max_y - y) * self.scale_px_per_m,
        )
    }

    pub fn pixel(&self, col: usize, row: usize) -> Option<Rgb> {
        self.raster.pixel(col, row)
    }

    /// Fills the world rectangle [x0, x1] x [y0, y1].
    pub fn fill_rect(&mut self, x0: f64, y0: f64, x1: f64, y1: f64, c: Rgb) {
        let (c0, r1) = self.to_px(x0.min(x1), y0.min(y1));
        let (c1, r0) = self.to_px(x0.max(x1), y0.max(y1));
        self.raster.fill(
            c0.floor() as i64,
            r0.floor() as i64,
            c1.ceil() as i64,
            r1.ceil() as i64,
            c,
        );
    }

    /// A line `thickness_px` wide between two world points.
    pub fn line(&mut self, a: [f64; 2], b: [f64; 2], thickness_px: i64, c: Rgb) {
        let from = self.to_px(a[0], a[1]);
        let to = self.to_px(b[0], b[1]);
        self.raster.line(from, to, thickness_px, c);
    }

    /// A polyline through world points.
    pub fn polyline(&mut self, points: &[[f64; 2]], thickness_px: i64, c: Rgb) {
        for pair in points.windows(2) {
            self.line(pair[0], pair[1], thickness_px, c);
        }
    }

    /// A filled square marker centred on a world point.
    pub fn marker(&mut self, p: [f64; 2], size_px: i64, c: Rgb) {
        let (x, y) = self.to_px(p[0], p[1]);
        self.raster
            .dot(x.round() as i64, y.round() as i64, size_px, c);
    }

    /// Writes the picture as PNG, atomically.
    pub fn save_png(&self, path: &Path) -> Result<(), VizError> {
        self.raster.save_png(path)
    }
}

/// Writes RGB8 pixels (rows top first) as PNG, atomically: to a temporary name, then renamed.
pub fn save_rgb_png(
    path: &Path,
    width: usize,
    height: usize,
    pixels: &[u8],
) -> Result<(), VizError> {
    let err = |reason: String| VizError::Write {
        path: path.display().to_string(),
        reason,
    };
    if pixels.len() != width * height * 3 {
        return Err(err(format!(
            "{} bytes for a {width}x{height} RGB picture",
            pixels.len()
        )));
    }
    let tmp = path.with_extension("png.partial");
    let write = || -> Result<(), String> {
        let file = std::fs::File::create(&tmp).map_err(|e| e.to_string())?;
        let mut encoder = png::Encoder::new(BufWriter::new(file), width as u32, height as u32);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder.write_header().map_err(|e| e.to_string())?;
        writer.write_image_data(pixels).map_err(|e| e.to_string())?;
        writer.finish().map_err(|e| e.to_string())?;
        std::fs::rename(&tmp, path).map_err(|e| e.to_string())
    };
    write().map_err(|reason| {
        let _ = std::fs::remove_file(&tmp);
        err(reason)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn extent() -> Extent {
        Extent {
            min_x: 0.0,
            min_y: 0.0,
            max_x: 2.0,
            max_y: 1.0,
        }
    }

    #[test]
    fn the_scale_is_equal_on_both_axes_and_y_points_up() {
        let c = Canvas::new(extent(), 200);
        assert_eq!(c.size(), (200, 100));
        assert_eq!(c.to_px(0.0, 1.0), (0.0, 0.0));
        assert_eq!(c.to_px(2.0, 0.0), (200.0, 100.0));
    }

    #[test]
    fn lines_and_markers_colour_the_pixels_they_cover() {
        let mut c = Canvas::new(extent(), 200);
        c.line([0.0, 0.5], [2.0, 0.5], 1, RED);
        assert_eq!(c.pixel(100, 50), Some(RED));
        assert_eq!(c.pixel(100, 10), Some(WHITE));
        c.marker([1.0, 0.9], 3, BLUE);
        assert_eq!(c.pixel(100, 10), Some(BLUE));
        c.fill_rect(0.0, 0.0, 0.1, 0.1, BLACK);
        assert_eq!(c.pixel(5, 95), Some(BLACK));
    }

    #[test]
    fn a_saved_png_decodes_to_the_same_pixels() {
        let mut c = Canvas::new(extent(), 64);
        c.polyline(&[[0.0, 0.0], [2.0, 1.0]], 1, GREEN);
        let dir = std::env::temp_dir().join(format!("mbot-viz-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("t.png");
        c.save_png(&path).unwrap();
        let decoder =
            png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&path).unwrap()));
        let mut reader = decoder.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (64, 32));
        assert_eq!(&buf[..info.buffer_size()], c.raster.pixels());
        assert!(!dir.join("t.png.partial").exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn an_unwritable_path_is_an_error_and_leaves_nothing() {
        let c = Canvas::new(extent(), 16);
        let err = c.save_png(Path::new("/nonexistent-dir/x.png")).unwrap_err();
        assert!(err.to_string().contains("/nonexistent-dir/x.png"));
    }

    #[test]
    fn extents_grow_by_their_margin_and_refuse_nothing() {
        let e = Extent::around(&[[0.0, 0.0], [1.0, 2.0]], 0.5).unwrap();
        assert_eq!((e.min_x, e.min_y, e.max_x, e.max_y), (-0.5, -0.5, 1.5, 2.5));
        assert!(Extent::around(&[], 0.1).is_err());
    }
}
