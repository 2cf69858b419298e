//! The course's `.map` text: line 1 is `origin_x origin_y width height meters_per_cell`, then
//! `height` lines, y = 0 first, of `width` int8 log-odds each, separated by spaces.
//!
//! [`format()`] writes the layout of the course's own files (every value followed by a space,
//! numbers at their shortest), so reading a course file and writing it back gives its bytes.

use crate::files::{self, MapFileError};
use crate::Grid;
use std::fmt::Write;
use std::path::Path;

/// What is wrong with `.map` text: 1-based line and byte offset.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("line {line}: byte {offset}: {message}")]
pub struct CourseMapError {
    pub line: usize,
    pub offset: usize,
    pub message: String,
}

/// The most cells a file may declare (a 4096 x 4096 grid at 5 cm is 200 m across).
pub const MAX_CELLS: usize = 4096 * 4096;

/// The whitespace-separated tokens of one line, with their byte offsets.
fn tokens(line: &[u8], start: usize) -> impl Iterator<Item = (&[u8], usize)> {
    line.split(|b| b.is_ascii_whitespace())
        .scan(start, |at, t| {
            let here = *at;
            *at += t.len() + 1;
            Some((t, here))
        })
        .filter(|(t, _)| !t.is_empty())
}

/// Decodes `.map` text.
pub fn parse(bytes: &[u8]) -> Result<Grid, CourseMapError> {
    let err = |line, offset, message: String| CourseMapError {
        line,
        offset,
        message,
    };
    let mut lines = bytes
        .split(|&b| b == b'\n')
        .scan(0usize, |at, line| {
            let start = *at;
            *at += line.len() + 1;
            Some((line, start))
        })
        .zip(1..);

    let ((header, _), _) = lines.next().expect("split yields at least one line");
    let fields: Vec<_> = tokens(header, 0).collect();
    const NAMES: [&str; 5] = ["origin_x", "origin_y", "width", "height", "meters_per_cell"];
    if fields.len() != 5 {
        return Err(err(
            1,
            0,
            format!(
                "the header needs 5 fields ({}), found {}",
                NAMES.join(" "),
                fields.len()
            ),
        ));
    }
    let text = |i: usize| String::from_utf8_lossy(fields[i].0).into_owned();
    let real = |i: usize| {
        text(i)
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| {
                err(
                    1,
                    fields[i].1,
                    format!("{} is not a number: '{}'", NAMES[i], text(i)),
                )
            })
    };
    let count = |i: usize| {
        text(i)
            .parse::<usize>()
            .ok()
            .filter(|&v| v > 0)
            .ok_or_else(|| {
                err(
                    1,
                    fields[i].1,
                    format!("{} is not a positive integer: '{}'", NAMES[i], text(i)),
                )
            })
    };
    let origin = [real(0)?, real(1)?];
    let (width, height) = (count(2)?, count(3)?);
    let resolution = real(4)?;
    if let Some(why) = crate::grid::resolution_refusal(resolution) {
        return Err(err(1, fields[4].1, format!("meters_per_cell {why}")));
    }
    let n = width
        .checked_mul(height)
        .filter(|&n| n <= MAX_CELLS)
        .ok_or_else(|| {
            err(
                1,
                fields[3].1,
                format!("{width} x {height} is more than {MAX_CELLS} cells"),
            )
        })?;

    // Never reserve more than the bytes can fill: two bytes at least per value.
    let mut cells = Vec::with_capacity(n.min(bytes.len() / 2 + 1));
    for row in 0..height {
        // The empty piece after a final newline is the end of the file, not a row.
        let next = lines
            .next()
            .filter(|((l, at), _)| !(l.is_empty() && *at == bytes.len()));
        let Some(((line, start), line_no)) = next else {
            return Err(err(
                row + 2,
                bytes.len(),
                format!("the file ends after {row} of {height} rows"),
            ));
        };
        let mut count = 0;
        for (token, at) in tokens(line, start) {
            if count == width {
                return Err(err(
                    line_no,
                    at,
                    format!("row {row} has more than {width} values"),
                ));
            }
            let value = std::str::from_utf8(token)
                .ok()
                .and_then(|t| t.parse::<i8>().ok());
            let Some(value) = value else {
                let shown = String::from_utf8_lossy(token);
                return Err(err(
                    line_no,
                    at,
                    format!("'{shown}' is not an int8 log-odds value"),
                ));
            };
            cells.push(value);
            count += 1;
        }
        if count < width {
            return Err(err(
                line_no,
                start + line.len(),
                format!("row {row} has {count} of {width} values"),
            ));
        }
    }
    for ((line, start), line_no) in lines {
        if let Some((_, at)) = tokens(line, start).next() {
            return Err(err(
                line_no,
                at,
                format!("more than the {height} rows the header declares"),
            ));
        }
    }
    Ok(Grid::from_cells(width, height, resolution, origin, cells).expect("sizes were checked"))
}

/// The grid as `.map` text, in the layout of the course's files.
pub fn format(grid: &Grid) -> String {
    let [ox, oy] = grid.origin_m();
    let (w, h) = (grid.width(), grid.height());
    let mut out = String::with_capacity(w * h * 3 + 64);
    let _ = writeln!(out, "{ox} {oy} {w} {h} {}", grid.resolution_m());
    for row in grid.cells().chunks_exact(w) {
        for v in row {
            let _ = write!(out, "{v} ");
        }
        out.push('\n');
    }
    out
}

/// Reads a `.map` file.
pub fn load(path: &Path) -> Result<Grid, MapFileError> {
    parse(&files::read(path)?).map_err(|e| MapFileError::CourseMap {
        path: path.to_path_buf(),
        line: e.line,
        offset: e.offset,
        message: e.message,
    })
}

/// Writes a `.map` file atomically.
pub fn save(grid: &Grid, path: &Path) -> Result<(), MapFileError> {
    files::write_atomically(path, format(grid).as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_round_trips_and_matches_the_course_layout() {
        let text = "-7.5 -5 3 2 0.05\n0 -1 127 \n-128 5 0 \n";
        let g = parse(text.as_bytes()).unwrap();
        assert_eq!((g.width(), g.height(), g.origin_m()), (3, 2, [-7.5, -5.0]));
        assert_eq!(g.get(2, 0), Some(127));
        assert_eq!(g.get(0, 1), Some(-128));
        assert_eq!(format(&g), text);
    }

    #[test]
    fn errors_name_the_line_and_byte() {
        let e = parse(b"0 0 2 2\n").unwrap_err();
        assert_eq!((e.line, e.offset), (1, 0));
        let e = parse(b"0 0 2 2 0.05\n1 2\n3 x\n").unwrap_err();
        assert_eq!((e.line, e.offset), (3, 19), "{e}");
        let e = parse(b"0 0 2 2 0.05\n1 2\n3\n").unwrap_err();
        assert_eq!((e.line, e.offset), (3, 18), "{e}");
        let e = parse(b"0 0 2 1 0.05\n1 200\n").unwrap_err();
        assert_eq!((e.line, e.offset), (2, 15), "{e}");
        let e = parse(b"0 0 2 1 0.05\n1 2\n\n9\n").unwrap_err();
        assert_eq!(e.line, 4, "{e}");
        let e = parse(b"0 0 2 2 0.05\n1 2\n").unwrap_err();
        assert!(e.message.contains("1 of 2 rows"), "{e}");
        let e = parse(b"0 0 99999 99999 0.05\n").unwrap_err();
        assert!(e.message.contains("more than"), "{e}");
        let e = parse(b"0 0 1 1 -0.05\n0\n").unwrap_err();
        assert_eq!((e.line, e.offset), (1, 8), "{e}");
    }
}
