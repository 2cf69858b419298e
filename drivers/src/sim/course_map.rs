//! The course's `.map` grids (ROB 550 botlab): line 1 is
//! `origin_x origin_y width height meters_per_cell`, then `height` lines, y = 0 first, of
//! `width` int8 log-odds each (> 0 occupied, 0 unknown, < 0 free).

use super::world::{World, WorldError};
use std::path::Path;

/// What is wrong with a `.map` file: 1-based line and byte offset.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("line {line}: byte {offset}: {message}")]
pub struct MapError {
    pub line: usize,
    pub offset: usize,
    pub message: String,
}

/// A decoded `.map` grid.
#[derive(Debug, Clone, PartialEq)]
pub struct CourseMap {
    pub origin_x_m: f64,
    pub origin_y_m: f64,
    pub width: usize,
    pub height: usize,
    pub meters_per_cell: f64,
    /// Row-major, y = 0 first.
    pub log_odds: Vec<i8>,
}

impl CourseMap {
    /// Occupied where the log-odds are positive.
    pub fn to_world(&self) -> World {
        World::new(
            self.width,
            self.height,
            self.meters_per_cell,
            [self.origin_x_m, self.origin_y_m, 0.0],
            self.log_odds.iter().map(|&v| v > 0).collect(),
        )
    }
}

/// The most cells a grid may declare.
pub const MAX_CELLS: usize = 4096 * 4096;

/// Loads a `.map` file as a world.
pub fn load(path: &Path) -> Result<World, WorldError> {
    let bytes = std::fs::read(path).map_err(|source| WorldError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse(&bytes)
        .map(|m| m.to_world())
        .map_err(|e| WorldError::CourseMap {
            path: path.to_path_buf(),
            line: e.line,
            offset: e.offset,
            message: e.message,
        })
}

/// The whitespace-separated tokens of one line, with their byte offsets.
fn tokens(line: &[u8], start: usize) -> impl Iterator<Item = (&[u8], usize)> {
    let mut pos = 0;
    std::iter::from_fn(move || {
        while pos < line.len() && line[pos].is_ascii_whitespace() {
            pos += 1;
        }
        if pos >= line.len() {
            return None;
        }
        let begin = pos;
        while pos < line.len() && !line[pos].is_ascii_whitespace() {
            pos += 1;
        }
        Some((&line[begin..pos], start + begin))
    })
}

/// Decodes a `.map` file.
pub fn parse(bytes: &[u8]) -> Result<CourseMap, MapError> {
    let mut lines = bytes
        .split(|&b| b == b'\n')
        .scan(0usize, |offset, line| {
            let start = *offset;
            *offset += line.len() + 1;
            Some((line, start))
        })
        .enumerate()
        .map(|(i, (line, start))| (i + 1, line, start));
    let err = |line, offset, message: String| MapError {
        line,
        offset,
        message,
    };

    let (_, header, header_start) = lines.next().expect("split yields at least one line");
    let fields: Vec<_> = tokens(header, header_start).collect();
    let names = ["origin_x", "origin_y", "width", "height", "meters_per_cell"];
    if fields.len() != names.len() {
        return Err(err(
            1,
            header_start,
            format!(
                "the header needs 5 fields (origin_x origin_y width height meters_per_cell), found {}",
                fields.len()
            ),
        ));
    }
    let text = |i: usize| String::from_utf8_lossy(fields[i].0).into_owned();
    let real = |i: usize| -> Result<f64, MapError> {
        text(i)
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| {
                err(
                    1,
                    fields[i].1,
                    format!("{} is not a number: '{}'", names[i], text(i)),
                )
            })
    };
    let count = |i: usize| -> Result<usize, MapError> {
        text(i)
            .parse::<usize>()
            .ok()
            .filter(|&v| v > 0)
            .ok_or_else(|| {
                err(
                    1,
                    fields[i].1,
                    format!("{} must be a positive integer, got '{}'", names[i], text(i)),
                )
            })
    };
    let (origin_x_m, origin_y_m) = (real(0)?, real(1)?);
    let (width, height) = (count(2)?, count(3)?);
    let meters_per_cell = real(4)?;
    if meters_per_cell <= 0.0 {
        return Err(err(
            1,
            fields[4].1,
            "meters_per_cell must be positive".into(),
        ));
    }
    let cells = width
        .checked_mul(height)
        .filter(|&n| n <= MAX_CELLS)
        .ok_or_else(|| {
            err(
                1,
                fields[3].1,
                format!("{width} x {height} is larger than {MAX_CELLS} cells"),
            )
        })?;

    let mut log_odds = Vec::with_capacity(cells.min(bytes.len() / 2 + 1));
    for row in 0..height {
        let Some((line_no, line, start)) = lines.next() else {
            return Err(err(
                row + 2,
                bytes.len(),
                format!("the file ends after {row} of {height} rows"),
            ));
        };
        let mut n = 0;
        for (token, at) in tokens(line, start) {
            if n == width {
                return Err(err(
                    line_no,
                    at,
                    format!("row {row} has more than {width} values"),
                ));
            }
            let value = std::str::from_utf8(token)
                .ok()
                .and_then(|t| t.parse::<i8>().ok())
                .ok_or_else(|| {
                    err(
                        line_no,
                        at,
                        format!(
                            "'{}' is not an int8 log-odds value",
                            String::from_utf8_lossy(token)
                        ),
                    )
                })?;
            log_odds.push(value);
            n += 1;
        }
        if n < width {
            return Err(err(
                line_no,
                start + line.len(),
                format!("row {row} has {n} of {width} values"),
            ));
        }
    }
    for (line_no, line, start) in lines {
        if let Some((_, at)) = tokens(line, start).next() {
            return Err(err(
                line_no,
                at,
                format!("unexpected data after the {height} rows"),
            ));
        }
    }
    Ok(CourseMap {
        origin_x_m,
        origin_y_m,
        width,
        height,
        meters_per_cell,
        log_odds,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_small_grid_decodes_with_y_zero_first() {
        let m = parse(b"-1 -0.5 3 2 0.5\n0 -5 7 \n127 -128 0\n").unwrap();
        assert_eq!((m.width, m.height, m.meters_per_cell), (3, 2, 0.5));
        assert_eq!(m.log_odds, vec![0, -5, 7, 127, -128, 0]);
        let w = m.to_world();
        // Cell (2, 0) holds 7: x in [0, 0.5], y in [-0.5, 0].
        assert!(w.is_occupied(0.25, -0.25));
        assert!(w.is_occupied(-0.75, 0.25));
        assert!(!w.is_occupied(-0.25, -0.25));
    }

    #[test]
    fn errors_name_line_and_byte() {
        let e = parse(b"0 0 2 1\n0 0\n").unwrap_err();
        assert_eq!((e.line, e.offset), (1, 0), "{e}");
        let e = parse(b"0 0 2 x 0.1\n0 0\n").unwrap_err();
        assert_eq!((e.line, e.offset), (1, 6), "{e}");
        let e = parse(b"0 0 2 2 0.1\n0 0\n0 300\n").unwrap_err();
        assert_eq!((e.line, e.offset), (3, 18), "{e}");
        let e = parse(b"0 0 2 2 0.1\n0 0\n0\n").unwrap_err();
        assert_eq!((e.line, e.offset), (3, 17), "{e}");
        let e = parse(b"0 0 2 2 0.1\n0 0\n").unwrap_err();
        assert_eq!(e.line, 3, "{e}");
        let e = parse(b"0 0 1 1 0.1\n0\n5\n").unwrap_err();
        assert_eq!((e.line, e.offset), (3, 14), "{e}");
        let e = parse(b"0 0 1 1 0.1\n0 1\n").unwrap_err();
        assert_eq!((e.line, e.offset), (2, 14), "{e}");
    }
}
