//! ROS map_server maps: a YAML file naming a greymap and saying how to read it.
//!
//! [`save`] writes what map_saver writes: a P5 PGM beside the YAML, occupied cells (log-odds
//! above 0) black (0), free cells (below 0) white (254), unknown grey (205), the top image
//! row being the highest y; and the YAML with `occupied_thresh: 0.65` and
//! `free_thresh: 0.196`, under which map_server reads those three shades back as occupied,
//! free and unknown. The origin is the world position of the image's lower-left corner,
//! written at full precision.
//!
//! [`load`] reads such a pair (P5 or P2, any maxval). The YAML is parsed by hand
//! (`yaml.rs`): one `key: value` per line, `#` comments, quoted or bare scalars, the origin
//! as `[x, y, yaw]` or a block list. Keys: `image` (relative to the YAML), `resolution`, `origin` (required);
//! `negate` (0), `occupied_thresh` (0.65), `free_thresh` (0.196), `mode` (trinary, scale or
//! raw; default trinary). Unknown keys and a rotated origin are refused. A pixel `p` (scaled
//! to 0..=255) has occupancy `(255 - p) / 255`, or `p / 255` when negated (raw mode: `p`
//! percent, unknown above 100); above `occupied_thresh` the cell gets log-odds
//! [`LOADED_OCCUPIED`], below `free_thresh` [`LOADED_FREE`], otherwise 0. An image holds three
//! shades, so the log-odds' magnitudes do not survive the trip: their signs do.

mod yaml;

pub use yaml::parse_yaml;

use crate::files::{self, MapFileError};
use crate::pgm::{self, Pgm};
use crate::Grid;
use std::path::Path;

/// Log-odds of a cell read as occupied.
pub const LOADED_OCCUPIED: i8 = 127;
/// Log-odds of a cell read as free.
pub const LOADED_FREE: i8 = -127;

/// How pixels become occupancy.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    Trinary,
    Scale,
    Raw,
}

/// A parsed map_server YAML file.
#[derive(Debug, Clone, PartialEq)]
pub struct MapYaml {
    pub image: String,
    pub resolution_m: f64,
    /// x, y of the image's lower-left corner, and yaw (always 0 here).
    pub origin: [f64; 3],
    pub negate: bool,
    pub occupied_thresh: f64,
    pub free_thresh: f64,
    pub mode: Mode,
}

/// What is wrong with a YAML file: 1-based line (if one is to blame) and key.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("line {line:?}: key {key:?}: {message}")]
pub struct YamlError {
    pub line: Option<usize>,
    pub key: Option<String>,
    pub message: String,
}
impl MapYaml {
    /// The log-odds map_server's reading of a pixel gives.
    pub fn log_odds(&self, pixel: u16, maxval: u16) -> i8 {
        let occ = if self.mode == Mode::Raw {
            if pixel > 100 {
                return 0;
            }
            f64::from(pixel) / 100.0
        } else {
            let p = (f64::from(pixel) * 255.0 / f64::from(maxval)).round();
            if self.negate {
                p / 255.0
            } else {
                (255.0 - p) / 255.0
            }
        };
        if occ > self.occupied_thresh {
            LOADED_OCCUPIED
        } else if occ < self.free_thresh {
            LOADED_FREE
        } else {
            0
        }
    }

    /// The grid this YAML and its decoded image describe.
    pub fn to_grid(&self, image: &Pgm) -> Grid {
        let (w, h) = (image.width, image.height);
        let mut cells = vec![0; w * h];
        // The image's top row is the grid's last (highest y) row.
        for (row, pixels) in image.pixels.chunks_exact(w).enumerate() {
            let y = h - 1 - row;
            for (cell, &p) in cells[y * w..(y + 1) * w].iter_mut().zip(pixels) {
                *cell = self.log_odds(p, image.maxval);
            }
        }
        let origin = [self.origin[0], self.origin[1]];
        Grid::from_cells(w, h, self.resolution_m, origin, cells)
            .expect("the image has w x h pixels")
    }
}

/// The shade map_saver gives a cell: occupied black, free white, unknown grey.
pub fn shade(log_odds: i8) -> u8 {
    match log_odds {
        v if v > 0 => 0,
        v if v < 0 => 254,
        _ => 205,
    }
}

/// The grid as a P5 PGM, top row = highest y.
pub fn to_pgm(grid: &Grid) -> Vec<u8> {
    let w = grid.width();
    let pixels: Vec<u8> = grid
        .cells()
        .chunks_exact(w)
        .rev()
        .flatten()
        .map(|&v| shade(v))
        .collect();
    let comment = format!("CREATOR: mbot mapping {:.3} m/pix", grid.resolution_m());
    pgm::write_raw(w, grid.height(), &comment, &pixels)
}

/// The YAML naming `image` for the grid.
pub fn to_yaml(grid: &Grid, image: &str) -> String {
    let [x, y] = grid.origin_m();
    let bare = !image.is_empty()
        && image
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "._-/".contains(c));
    let image = if bare {
        image.to_string()
    } else {
        format!("{image:?}")
    };
    format!(
        "image: {image}\nmode: trinary\nresolution: {:?}\norigin: [{x:?}, {y:?}, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n",
        grid.resolution_m()
    )
}

/// Writes `yaml_path` and its image (the same name with `.pgm`) atomically, image first.
pub fn save(grid: &Grid, yaml_path: &Path) -> Result<(), MapFileError> {
    let image_path = yaml_path.with_extension("pgm");
    let name = image_path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    files::write_atomically(&image_path, &to_pgm(grid))?;
    files::write_atomically(yaml_path, to_yaml(grid, &name).as_bytes())
}

/// Reads a map_server YAML file and its image.
pub fn load(yaml_path: &Path) -> Result<Grid, MapFileError> {
    let bytes = files::read(yaml_path)?;
    let yaml_error = |line, key, message| MapFileError::Yaml {
        path: yaml_path.to_path_buf(),
        line,
        key,
        message,
    };
    let text = std::str::from_utf8(&bytes).map_err(|e| {
        let line = bytes[..e.valid_up_to()]
            .iter()
            .filter(|&&b| b == b'\n')
            .count()
            + 1;
        yaml_error(
            Some(line),
            None,
            format!("not UTF-8 text (byte {})", e.valid_up_to()),
        )
    })?;
    let yaml = parse_yaml(text).map_err(|e| yaml_error(e.line, e.key, e.message))?;
    let image_path = yaml_path
        .parent()
        .unwrap_or(Path::new("."))
        .join(&yaml.image);
    let image = pgm::parse(&files::read_pgm(&image_path)?).map_err(|e| MapFileError::Pgm {
        path: image_path.clone(),
        offset: e.offset,
        message: e.message,
    })?;
    Ok(yaml.to_grid(&image))
}

#[cfg(test)]
mod tests {
    use super::*;

    const BASE: &str = "image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n";

    #[test]
    fn flow_and_block_origins_comments_and_defaults() {
        let y = parse_yaml(
            "# a map\nimage: \"my #1.pgm\"  # quoted\nresolution: 0.05\norigin: [-1.0, 2, 0.0]\n",
        )
        .unwrap();
        assert_eq!(
            (y.image.as_str(), y.origin),
            ("my #1.pgm", [-1.0, 2.0, 0.0])
        );
        assert_eq!(
            (y.negate, y.occupied_thresh, y.free_thresh, y.mode),
            (false, 0.65, 0.196, Mode::Trinary)
        );
        let y = parse_yaml(
            "image: m.pgm\nresolution: 0.1\norigin:\n  - 1\n  - 2\n  - 0\nnegate: 1\nmode: raw\n",
        )
        .unwrap();
        assert_eq!(
            (y.origin, y.negate, y.mode),
            ([1.0, 2.0, 0.0], true, Mode::Raw)
        );
    }

    #[test]
    fn errors_name_line_and_key() {
        let at = |text: &str| {
            let e = parse_yaml(text).unwrap_err();
            (e.line, e.key)
        };
        let k = |s: &str| Some(s.to_string());
        assert_eq!(
            at(&format!("{BASE}resolutoin: 3\n")),
            (Some(4), k("resolutoin"))
        );
        assert_eq!(
            at("image: m.pgm\nresolution: fine\norigin: [0, 0, 0]\n"),
            (Some(2), k("resolution"))
        );
        assert_eq!(
            at("image: m.pgm\nresolution: 1\norigin: [0, 0]\n"),
            (Some(3), k("origin"))
        );
        assert_eq!(
            at("image: m.pgm\nresolution: 1\norigin: [0, 0, 0.5]\n"),
            (Some(3), k("origin"))
        );
        assert_eq!(
            at("image: m.pgm\norigin: [0, 0, 0]\n"),
            (None, k("resolution"))
        );
        assert_eq!(
            at(&format!("{BASE}free_thresh: 0.9\n")),
            (Some(4), k("free_thresh"))
        );
        assert_eq!(at(&format!("{BASE}mode: fancy\n")), (Some(4), k("mode")));
        assert_eq!(at(&format!("{BASE}image: b.pgm\n")), (Some(4), k("image")));
        assert_eq!(at("image m.pgm\n"), (Some(1), None));
    }

    #[test]
    fn the_three_shades_read_back_as_they_were_written() {
        let y = parse_yaml(BASE).unwrap();
        assert_eq!([0, 205, 254].map(|p| y.log_odds(p, 255)), [127, 0, -127]);
        assert_eq!([-5, 0, 9].map(shade), [254, 205, 0]);
        let negated = MapYaml {
            negate: true,
            ..y.clone()
        };
        assert_eq!(negated.log_odds(254, 255), 127);
        let raw = MapYaml {
            mode: Mode::Raw,
            ..y
        };
        assert_eq!(
            [100, 0, 50, 101].map(|p| raw.log_odds(p, 255)),
            [127, -127, 0, 0]
        );
    }
}
