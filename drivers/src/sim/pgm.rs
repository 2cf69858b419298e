//! Netpbm greymaps: plain (`P2`, decimal text) and raw (`P5`, binary) PGM.
//!
//! Errors name the byte offset where the file stops making sense. A parser that is fed random
//! bytes returns an error and never panics, and never allocates more than the data can fill.

/// A decoded greymap, top row first (as the file stores it).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Pgm {
    pub width: usize,
    pub height: usize,
    /// 1 ..= 65535.
    pub maxval: u16,
    /// `width * height` samples, row-major, top row first.
    pub pixels: Vec<u16>,
}

/// What is wrong with a PGM file, and at which byte.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("byte {offset}: {message}")]
pub struct PgmError {
    pub offset: usize,
    pub message: String,
}

/// The most pixels an image may have (a 4096 x 4096 world at 5 cm is 200 m across).
pub const MAX_PIXELS: usize = 4096 * 4096;

fn err(offset: usize, message: impl Into<String>) -> PgmError {
    PgmError {
        offset,
        message: message.into(),
    }
}

struct Cursor<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl Cursor<'_> {
    /// Skips whitespace and `#` comments (to the end of the line).
    fn skip_blank(&mut self) {
        while let Some(&b) = self.bytes.get(self.pos) {
            if b == b'#' {
                while self
                    .bytes
                    .get(self.pos)
                    .is_some_and(|&b| b != b'\n' && b != b'\r')
                {
                    self.pos += 1;
                }
            } else if b.is_ascii_whitespace() {
                self.pos += 1;
            } else {
                break;
            }
        }
    }

    /// A decimal number after optional blanks, returning it and where it started.
    fn number(&mut self, what: &str) -> Result<(u64, usize), PgmError> {
        self.skip_blank();
        let start = self.pos;
        let mut value: u64 = 0;
        while let Some(&b) = self.bytes.get(self.pos) {
            if !b.is_ascii_digit() {
                break;
            }
            value = value
                .checked_mul(10)
                .and_then(|v| v.checked_add(u64::from(b - b'0')))
                .ok_or_else(|| err(start, format!("{what} is too large")))?;
            self.pos += 1;
        }
        if self.pos == start {
            return Err(match self.bytes.get(start) {
                None => err(start, format!("file ends where the {what} should be")),
                Some(&b) => err(
                    start,
                    format!(
                        "expected the {what} (a decimal number), found {:?}",
                        b as char
                    ),
                ),
            });
        }
        if let Some(&b) = self.bytes.get(self.pos) {
            if !b.is_ascii_whitespace() && b != b'#' {
                return Err(err(
                    self.pos,
                    format!(
                        "expected whitespace after the {what}, found {:?}",
                        b as char
                    ),
                ));
            }
        }
        Ok((value, start))
    }
}

/// Decodes a P2 or P5 greymap.
pub fn parse(bytes: &[u8]) -> Result<Pgm, PgmError> {
    let plain = match bytes.get(..2) {
        Some(b"P2") => true,
        Some(b"P5") => false,
        _ => {
            return Err(err(
                0,
                "not a PGM file: expected the magic number 'P2' or 'P5'",
            ))
        }
    };
    let mut c = Cursor { bytes, pos: 2 };
    if !c
        .bytes
        .get(2)
        .is_some_and(|b| b.is_ascii_whitespace() || *b == b'#')
    {
        return Err(err(2, "expected whitespace after the magic number"));
    }
    let (width, at) = c.number("width")?;
    if width == 0 {
        return Err(err(at, "width must be positive"));
    }
    let (height, at) = c.number("height")?;
    if height == 0 {
        return Err(err(at, "height must be positive"));
    }
    let pixels = width
        .checked_mul(height)
        .filter(|&n| n <= MAX_PIXELS as u64)
        .ok_or_else(|| {
            err(
                at,
                format!("{width} x {height} is larger than {MAX_PIXELS} pixels"),
            )
        })? as usize;
    let (maxval, at) = c.number("maxval")?;
    if !(1..=65535).contains(&maxval) {
        return Err(err(
            at,
            format!("maxval must be in 1..=65535, got {maxval}"),
        ));
    }
    let maxval = maxval as u16;
    let (width, height) = (width as usize, height as usize);

    let data = if plain {
        let mut data = Vec::with_capacity(pixels.min((bytes.len() - c.pos) / 2 + 1));
        for i in 0..pixels {
            c.skip_blank();
            if c.pos >= bytes.len() {
                return Err(err(
                    c.pos,
                    format!("image data ends after {i} of {pixels} pixels"),
                ));
            }
            let (v, at) = c.number("pixel value")?;
            if v > u64::from(maxval) {
                return Err(err(at, format!("pixel value {v} exceeds maxval {maxval}")));
            }
            data.push(v as u16);
        }
        c.skip_blank();
        if c.pos < bytes.len() {
            return Err(err(c.pos, "unexpected data after the last pixel"));
        }
        data
    } else {
        // Exactly one whitespace byte separates maxval from the samples.
        match bytes.get(c.pos) {
            Some(b) if b.is_ascii_whitespace() => c.pos += 1,
            _ => return Err(err(c.pos, "expected one whitespace byte after maxval")),
        }
        let wide = maxval > 255;
        let sample_bytes = if wide { 2 } else { 1 };
        let available = (bytes.len() - c.pos) / sample_bytes;
        if available < pixels {
            return Err(err(
                c.pos + available * sample_bytes,
                format!("image data ends after {available} of {pixels} pixels"),
            ));
        }
        let body = &bytes[c.pos..c.pos + pixels * sample_bytes];
        let data: Vec<u16> = if wide {
            body.chunks_exact(2)
                .map(|p| u16::from_be_bytes([p[0], p[1]]))
                .collect()
        } else {
            body.iter().map(|&b| u16::from(b)).collect()
        };
        if let Some(i) = data.iter().position(|&v| v > maxval) {
            return Err(err(
                c.pos + i * sample_bytes,
                format!("pixel value {} exceeds maxval {maxval}", data[i]),
            ));
        }
        data
    };
    Ok(Pgm {
        width,
        height,
        maxval,
        pixels: data,
    })
}

/// Writes a plain (P2) greymap with maxval 255, one image row per line.
pub fn write_plain(width: usize, height: usize, comment: &str, pixels: &[u8]) -> String {
    assert_eq!(pixels.len(), width * height);
    let mut out = String::with_capacity(pixels.len() * 4 + 64);
    out.push_str("P2\n");
    for line in comment.lines() {
        out.push_str("# ");
        out.push_str(line);
        out.push('\n');
    }
    out.push_str(&format!("{width} {height}\n255\n"));
    for row in pixels.chunks(width.max(1)) {
        for (i, v) in row.iter().enumerate() {
            if i > 0 {
                out.push(' ');
            }
            out.push_str(&v.to_string());
        }
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plain_and_raw_decode_alike() {
        let plain = parse(b"P2\n# a comment\n3 2\n255\n0 1 2\n253 254 255\n").unwrap();
        let mut raw = b"P5 3 2 255\n".to_vec();
        raw.extend([0, 1, 2, 253, 254, 255]);
        let raw = parse(&raw).unwrap();
        assert_eq!(plain, raw);
        assert_eq!(plain.pixels, vec![0, 1, 2, 253, 254, 255]);
        let wide = parse(b"P5 1 1 1000 \x03\xe8").unwrap();
        assert_eq!(wide.pixels, vec![1000]);
    }

    #[test]
    fn errors_name_the_byte_offset() {
        assert_eq!(parse(b"P3 1 1 255 0").unwrap_err().offset, 0);
        assert_eq!(parse(b"P2 0 1 255 0").unwrap_err().offset, 3);
        let e = parse(b"P2 2 1 255\n0 x").unwrap_err();
        assert_eq!(e.offset, 13, "{e}");
        let e = parse(b"P2 2 1 255\n0 256").unwrap_err();
        assert_eq!((e.offset, e.message.contains("exceeds")), (13, true));
        let e = parse(b"P2 2 1 255\n0").unwrap_err();
        assert_eq!(e.offset, 12, "{e}");
        let e = parse(b"P5 2 2 255\n\x00\x01\x02").unwrap_err();
        assert_eq!(e.offset, 14, "{e}");
        let e = parse(b"P2 1 1 255\n0 7").unwrap_err();
        assert_eq!(e.offset, 13, "{e}");
        let e = parse(b"P5 99999 99999 255\n").unwrap_err();
        assert!(e.message.contains("larger"), "{e}");
    }

    #[test]
    fn writing_then_reading_gives_the_pixels_back() {
        let text = write_plain(2, 2, "two\nlines", &[0, 205, 254, 255]);
        assert!(text.starts_with("P2\n# two\n# lines\n2 2\n255\n"));
        assert_eq!(
            parse(text.as_bytes()).unwrap().pixels,
            vec![0, 205, 254, 255]
        );
    }
}
