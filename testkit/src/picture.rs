//! PNG pictures read back for tests: size and pixel colours.

use std::path::Path;

/// An 8-bit RGB picture, rows top first.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Picture {
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<u8>,
}

impl Picture {
    /// Reads `path`, which must be a valid 8-bit RGB PNG (what the project writes); anything
    /// else fails the test with the file's name.
    pub fn read(path: &Path) -> Picture {
        let file = std::fs::File::open(path)
            .unwrap_or_else(|e| panic!("{}: no picture: {e}", path.display()));
        let decoder = png::Decoder::new(std::io::BufReader::new(file));
        let mut reader = decoder
            .read_info()
            .unwrap_or_else(|e| panic!("{}: not a PNG: {e}", path.display()));
        let mut buf = vec![0; reader.output_buffer_size().expect("a picture of sane size")];
        let info = reader
            .next_frame(&mut buf)
            .unwrap_or_else(|e| panic!("{}: a broken PNG: {e}", path.display()));
        assert_eq!(
            (info.color_type, info.bit_depth),
            (png::ColorType::Rgb, png::BitDepth::Eight),
            "{}",
            path.display()
        );
        buf.truncate(info.buffer_size());
        Picture {
            width: info.width,
            height: info.height,
            rgb: buf,
        }
    }

    /// How many pixels have exactly this colour.
    pub fn count(&self, rgb: [u8; 3]) -> usize {
        self.rgb.chunks_exact(3).filter(|p| *p == rgb).count()
    }

    /// How many pixels of rows [from, to) have exactly this colour.
    pub fn count_in_rows(&self, rgb: [u8; 3], rows: std::ops::Range<u32>) -> usize {
        let row_bytes = self.width as usize * 3;
        let (from, to) = (rows.start.min(self.height), rows.end.min(self.height));
        self.rgb[from as usize * row_bytes..to as usize * row_bytes]
            .chunks_exact(3)
            .filter(|p| *p == rgb)
            .count()
    }

    pub fn pixel(&self, col: u32, row: u32) -> Option<[u8; 3]> {
        (col < self.width && row < self.height).then(|| {
            let i = (row as usize * self.width as usize + col as usize) * 3;
            [self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]]
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_written_png_reads_back_pixel_for_pixel() {
        let dir = std::env::temp_dir().join(format!("mbot-testkit-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("p.png");
        let pixels = [255, 0, 0, 0, 0, 255, 0, 0, 255, 9, 9, 9];
        let mut encoder = png::Encoder::new(std::fs::File::create(&path).unwrap(), 2, 2);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        encoder
            .write_header()
            .unwrap()
            .write_image_data(&pixels)
            .unwrap();
        let p = Picture::read(&path);
        assert_eq!((p.width, p.height), (2, 2));
        assert_eq!(p.count([0, 0, 255]), 2);
        assert_eq!(p.count_in_rows([0, 0, 255], 1..2), 1);
        assert_eq!(p.count_in_rows([0, 0, 255], 1..9), 1);
        assert_eq!(p.pixel(1, 1), Some([9, 9, 9]));
        assert_eq!(p.pixel(2, 0), None);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
