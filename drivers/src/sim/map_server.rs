//! ROS map_server maps: a small YAML file naming a PGM image and saying how to read it.
//!
//! The YAML is parsed by hand: one `key: value` per line, `#` comments, scalars (numbers,
//! bare or quoted strings, `true`/`false`) and the origin as a flow list `[x, y, yaw]` or a
//! block list of `- value` lines. Keys: `image` (relative to the YAML file), `resolution`,
//! `origin` (required); `negate` (0), `occupied_thresh` (0.65), `free_thresh` (0.196) and
//! `mode` (`trinary`, `scale` or `raw`; default `trinary`). Unknown keys are refused.
//!
//! A pixel `p` (scaled to 0..=255) has occupancy `(255 - p) / 255`, or `p / 255` when
//! negated; it is occupied above `occupied_thresh` (trinary and scale alike). In raw mode
//! the pixel is the occupancy in percent: occupied when `p <= 100` and
//! `p >= 100 * occupied_thresh`. The image's top row is the world's highest y.

use super::pgm;
use super::world::{World, WorldError};
use std::path::{Path, PathBuf};

/// How pixels become occupancy.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    Trinary,
    Scale,
    Raw,
}

/// The contents of a map_server YAML file.
#[derive(Debug, Clone, PartialEq)]
pub struct MapYaml {
    pub image: String,
    pub resolution: f64,
    pub origin: [f64; 3],
    pub negate: bool,
    pub occupied_thresh: f64,
    pub free_thresh: f64,
    pub mode: Mode,
}

/// A YAML error: the 1-based line (none when a key is missing) and the key.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}{}: {message}", line.map(|l| format!("line {l}")).unwrap_or_else(|| "file".into()),
    key.as_deref().map(|k| format!(": key '{k}'")).unwrap_or_default())]
pub struct YamlError {
    pub line: Option<usize>,
    pub key: Option<String>,
    pub message: String,
}

const KEYS: [&str; 7] = [
    "image",
    "resolution",
    "origin",
    "negate",
    "occupied_thresh",
    "free_thresh",
    "mode",
];

/// Removes a `#` comment that is not inside quotes.
fn strip_comment(line: &str) -> &str {
    let mut quote = None;
    for (i, c) in line.char_indices() {
        match (quote, c) {
            (None, '"' | '\'') => quote = Some(c),
            (Some(q), c) if c == q => quote = None,
            (None, '#') if i == 0 || line[..i].ends_with([' ', '\t']) => return &line[..i],
            _ => {}
        }
    }
    line
}

fn unquote(s: &str) -> &str {
    let s = s.trim();
    for q in ['"', '\''] {
        if s.len() >= 2 && s.starts_with(q) && s.ends_with(q) {
            return &s[1..s.len() - 1];
        }
    }
    s
}

/// Parses the YAML text of a map_server map.
pub fn parse_yaml(text: &str) -> Result<MapYaml, YamlError> {
    let err = |line: Option<usize>, key: &str, message: String| YamlError {
        line,
        key: (!key.is_empty()).then(|| key.to_string()),
        message,
    };
    // (key, value, line, list items with their lines)
    type Entry = (String, String, usize, Vec<(String, usize)>);
    let mut entries: Vec<Entry> = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line_no = i + 1;
        let line = strip_comment(raw).trim_end();
        if line.trim().is_empty() || line.trim() == "---" {
            continue;
        }
        let indented = line.starts_with([' ', '\t']);
        let body = line.trim();
        if indented || body.starts_with("- ") || body == "-" {
            let Some(item) = body.strip_prefix('-') else {
                return Err(err(
                    Some(line_no),
                    "",
                    "nested mappings are not supported (expected 'key: value' at the start of the line, or a '- item' of a list)".into(),
                ));
            };
            match entries.last_mut() {
                Some((_, value, _, items)) if value.is_empty() => {
                    items.push((item.trim().to_string(), line_no));
                }
                _ => {
                    return Err(err(
                        Some(line_no),
                        "",
                        "a list item must follow a key with no value".into(),
                    ))
                }
            }
            continue;
        }
        let Some((key, value)) = body.split_once(':') else {
            return Err(err(
                Some(line_no),
                "",
                format!("expected 'key: value', found '{body}'"),
            ));
        };
        let key = unquote(key).to_string();
        if !KEYS.contains(&key.as_str()) {
            return Err(err(
                Some(line_no),
                &key,
                format!("unknown key (known: {})", KEYS.join(", ")),
            ));
        }
        if entries.iter().any(|(k, ..)| *k == key) {
            return Err(err(Some(line_no), &key, "set twice".into()));
        }
        entries.push((key, value.trim().to_string(), line_no, Vec::new()));
    }

    let find = |key: &str| entries.iter().find(|(k, ..)| k == key);
    let required = |key: &str| {
        find(key).ok_or_else(|| err(None, key, "missing (required by map_server)".into()))
    };
    let number = |key: &str, s: &str, line: usize| -> Result<f64, YamlError> {
        unquote(s)
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| err(Some(line), key, format!("expected a number, found '{s}'")))
    };
    let optional_number = |key: &str, default: f64| -> Result<(f64, usize), YamlError> {
        match find(key) {
            Some((_, v, line, _)) => Ok((number(key, v, *line)?, *line)),
            None => Ok((default, 0)),
        }
    };

    let (_, image, line, _) = required("image")?;
    let image = unquote(image).to_string();
    if image.is_empty() {
        return Err(err(Some(*line), "image", "must name an image file".into()));
    }
    let (_, v, line, _) = required("resolution")?;
    let resolution = number("resolution", v, *line)?;
    if resolution <= 0.0 {
        return Err(err(Some(*line), "resolution", "must be positive".into()));
    }

    let (_, v, line, items) = required("origin")?;
    let values: Vec<(String, usize)> = if v.is_empty() {
        items.clone()
    } else {
        let inner = v
            .strip_prefix('[')
            .and_then(|s| s.strip_suffix(']'))
            .ok_or_else(|| {
                err(
                    Some(*line),
                    "origin",
                    format!("expected a list [x, y, yaw], found '{v}'"),
                )
            })?;
        inner
            .split(',')
            .map(|s| (s.trim().to_string(), *line))
            .filter(|(s, _)| !s.is_empty())
            .collect()
    };
    if values.len() != 3 {
        return Err(err(
            Some(*line),
            "origin",
            format!("expected 3 values [x, y, yaw], found {}", values.len()),
        ));
    }
    let mut origin = [0.0; 3];
    for (o, (s, l)) in origin.iter_mut().zip(&values) {
        *o = number("origin", s, *l)?;
    }

    let negate = match find("negate") {
        None => false,
        Some((_, v, line, _)) => match unquote(v) {
            "0" | "false" | "False" => false,
            "1" | "true" | "True" => true,
            other => {
                return Err(err(
                    Some(*line),
                    "negate",
                    format!("expected 0 or 1, found '{other}'"),
                ))
            }
        },
    };
    let (occupied_thresh, occ_line) = optional_number("occupied_thresh", 0.65)?;
    let (free_thresh, free_line) = optional_number("free_thresh", 0.196)?;
    for (key, v, l) in [
        ("occupied_thresh", occupied_thresh, occ_line),
        ("free_thresh", free_thresh, free_line),
    ] {
        if !(0.0..=1.0).contains(&v) {
            return Err(err(
                (l > 0).then_some(l),
                key,
                format!("must be in [0, 1], got {v}"),
            ));
        }
    }
    if free_thresh > occupied_thresh {
        return Err(err(
            (free_line > 0).then_some(free_line),
            "free_thresh",
            format!("{free_thresh} is above occupied_thresh {occupied_thresh}"),
        ));
    }
    let mode = match find("mode") {
        None => Mode::Trinary,
        Some((_, v, line, _)) => match unquote(v) {
            "trinary" => Mode::Trinary,
            "scale" => Mode::Scale,
            "raw" => Mode::Raw,
            other => {
                return Err(err(
                    Some(*line),
                    "mode",
                    format!("expected trinary, scale or raw, found '{other}'"),
                ))
            }
        },
    };
    Ok(MapYaml {
        image,
        resolution,
        origin,
        negate,
        occupied_thresh,
        free_thresh,
        mode,
    })
}

impl MapYaml {
    /// Whether a pixel of a greymap with this `maxval` is occupied.
    pub fn occupied(&self, pixel: u16, maxval: u16) -> bool {
        let p = if maxval == 255 {
            f64::from(pixel)
        } else {
            (f64::from(pixel) * 255.0 / f64::from(maxval)).round()
        };
        match self.mode {
            Mode::Raw => p <= 100.0 && p >= 100.0 * self.occupied_thresh,
            Mode::Trinary | Mode::Scale => {
                let occ = if self.negate {
                    p / 255.0
                } else {
                    (255.0 - p) / 255.0
                };
                occ > self.occupied_thresh
            }
        }
    }

    /// The world this map and its decoded image describe.
    pub fn to_world(&self, image: &pgm::Pgm) -> World {
        let (w, h) = (image.width, image.height);
        let mut cells = vec![false; w * h];
        // The image's top row is the grid's last (highest y) row.
        for (row, pixels) in image.pixels.chunks_exact(w).enumerate() {
            let y = h - 1 - row;
            for (x, &p) in pixels.iter().enumerate() {
                cells[y * w + x] = self.occupied(p, image.maxval);
            }
        }
        World::new(w, h, self.resolution, self.origin, cells)
    }
}

/// Loads a map_server YAML file and its image.
pub fn load(path: &Path) -> Result<World, WorldError> {
    let io = |path: &Path| {
        let path: PathBuf = path.to_path_buf();
        move |source| WorldError::Io { path, source }
    };
    let text = std::fs::read_to_string(path).map_err(io(path))?;
    let yaml = parse_yaml(&text).map_err(|e| WorldError::Yaml {
        path: path.to_path_buf(),
        line: e.line,
        key: e.key,
        message: e.message,
    })?;
    let image_path = path
        .parent()
        .unwrap_or_else(|| Path::new("."))
        .join(&yaml.image);
    let bytes = std::fs::read(&image_path).map_err(io(&image_path))?;
    let image = pgm::parse(&bytes).map_err(|e| WorldError::Pgm {
        path: image_path.clone(),
        offset: e.offset,
        message: e.message,
    })?;
    Ok(yaml.to_world(&image))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flow_and_block_origins_and_defaults() {
        let y = parse_yaml(
            "# a map\nimage: \"my map.pgm\"  # quoted\nresolution: 0.05\norigin: [-1.0, 2, 0.0]\n",
        )
        .unwrap();
        assert_eq!(y.image, "my map.pgm");
        assert_eq!(y.origin, [-1.0, 2.0, 0.0]);
        assert_eq!(
            (y.negate, y.occupied_thresh, y.free_thresh),
            (false, 0.65, 0.196)
        );
        assert_eq!(y.mode, Mode::Trinary);
        let y = parse_yaml(
            "image: m.pgm\nresolution: 0.1\norigin:\n  - 1\n  - 2\n  - 0.5\nnegate: 1\nmode: raw\n",
        )
        .unwrap();
        assert_eq!(y.origin, [1.0, 2.0, 0.5]);
        assert!(y.negate);
        assert_eq!(y.mode, Mode::Raw);
    }

    #[test]
    fn errors_name_line_and_key() {
        let base = "image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n";
        let e = parse_yaml(&format!("{base}resolutoin: 3\n")).unwrap_err();
        assert_eq!((e.line, e.key.as_deref()), (Some(4), Some("resolutoin")));
        let e = parse_yaml("image: m.pgm\nresolution: fine\norigin: [0, 0, 0]\n").unwrap_err();
        assert_eq!((e.line, e.key.as_deref()), (Some(2), Some("resolution")));
        let e = parse_yaml("image: m.pgm\nresolution: 0.05\norigin: [0, 0]\n").unwrap_err();
        assert_eq!((e.line, e.key.as_deref()), (Some(3), Some("origin")));
        let e = parse_yaml("image: m.pgm\norigin: [0, 0, 0]\n").unwrap_err();
        assert_eq!((e.line, e.key.as_deref()), (None, Some("resolution")));
        let e = parse_yaml(&format!("{base}occupied_thresh: 1.5\n")).unwrap_err();
        assert_eq!(
            (e.line, e.key.as_deref()),
            (Some(4), Some("occupied_thresh"))
        );
        let e = parse_yaml(&format!("{base}mode: fancy\n")).unwrap_err();
        assert_eq!((e.line, e.key.as_deref()), (Some(4), Some("mode")));
        let e = parse_yaml(&format!("{base}image: b.pgm\n")).unwrap_err();
        assert_eq!((e.line, e.key.as_deref()), (Some(4), Some("image")));
        let e = parse_yaml("image m.pgm\n").unwrap_err();
        assert_eq!(e.line, Some(1));
    }

    #[test]
    fn pixels_become_occupancy_by_threshold_and_negation() {
        let mut y = parse_yaml("image: m.pgm\nresolution: 1\norigin: [0, 0, 0]\n").unwrap();
        assert!(y.occupied(0, 255));
        assert!(!y.occupied(205, 255));
        assert!(!y.occupied(254, 255));
        assert!(y.occupied(0, 1));
        assert!(!y.occupied(1, 1));
        y.negate = true;
        assert!(y.occupied(254, 255));
        assert!(!y.occupied(0, 255));
        // The top image row is the highest y.
        let image = pgm::parse(b"P2 1 2 255 0 254").unwrap();
        let w = parse_yaml("image: m.pgm\nresolution: 1\norigin: [0, 0, 0]\n")
            .unwrap()
            .to_world(&image);
        assert!(w.is_occupied(0.5, 1.5));
        assert!(!w.is_occupied(0.5, 0.5));
    }
}
