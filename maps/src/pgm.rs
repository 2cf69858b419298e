//! Netpbm greymaps: read plain (`P2`) and raw (`P5`, 8 or 16 bit), write raw 8 bit, as
//! map_server does. The reader never panics and never reserves more than the data can fill;
//! its errors name the byte offset where the file stops making sense.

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

/// The most pixels an image may have.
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
        let mut comment = false;
        while let Some(&b) = self.bytes.get(self.pos) {
            if b == b'\n' || b == b'\r' {
                comment = false;
            } else if b == b'#' {
                comment = true;
            } else if !comment && !b.is_ascii_whitespace() {
                return;
            }
            self.pos += 1;
        }
    }

    /// A decimal number after optional blanks, and where it started.
    fn number(&mut self, what: &str) -> Result<(u64, usize), PgmError> {
        self.skip_blank();
        let start = self.pos;
        let mut value: u64 = 0;
        while let Some(&b) = self.bytes.get(self.pos).filter(|b| b.is_ascii_digit()) {
            value = value
                .checked_mul(10)
                .and_then(|v| v.checked_add(u64::from(b - b'0')))
                .ok_or_else(|| err(start, format!("the {what} is too large")))?;
            self.pos += 1;
        }
        match self.bytes.get(self.pos) {
            _ if self.pos == start => Err(match self.bytes.get(start) {
                None => err(start, format!("the file ends where the {what} should be")),
                Some(&b) => err(start, format!("expected the {what}, found {:?}", b as char)),
            }),
            Some(&b) if !b.is_ascii_whitespace() && b != b'#' => Err(err(
                self.pos,
                format!(
                    "expected whitespace after the {what}, found {:?}",
                    b as char
                ),
            )),
            _ => Ok((value, start)),
        }
    }
}

/// What a greymap's header says: enough to know, before reading the pixels, how large the
/// image is and how many bytes it may take.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Header {
    /// `P2` (numbers in text) rather than `P5` (bytes).
    pub plain: bool,
    pub width: usize,
    pub height: usize,
    pub maxval: u16,
    /// Where the pixels start: after maxval (and, in `P5`, its one whitespace byte).
    pub data_start: usize,
}

/// The most bytes a plain (`P2`) pixel may take: five digits and three blanks.
const PLAIN_BYTES_PER_PIXEL_MAX: usize = 8;

impl Header {
    pub fn pixels(&self) -> usize {
        self.width * self.height
    }

    /// The largest file this header can begin: the exact size of a `P5` image, a generous
    /// bound for a `P2` one.
    pub fn max_file_bytes(&self) -> usize {
        let per_pixel = match (self.plain, self.maxval > 255) {
            (true, _) => PLAIN_BYTES_PER_PIXEL_MAX,
            (false, true) => 2,
            (false, false) => 1,
        };
        self.data_start + self.pixels() * per_pixel
    }
}

/// Reads a greymap's header from the file's first bytes (all of it is not needed).
pub fn parse_header(bytes: &[u8]) -> Result<Header, PgmError> {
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
    if !bytes
        .get(2)
        .is_some_and(|b| b.is_ascii_whitespace() || *b == b'#')
    {
        return Err(err(2, "expected whitespace after the magic number"));
    }
    let mut c = Cursor { bytes, pos: 2 };
    let (width, at) = c.number("width")?;
    if width == 0 {
        return Err(err(at, "the width must be positive"));
    }
    let (height, at) = c.number("height")?;
    if height == 0 {
        return Err(err(at, "the height must be positive"));
    }
    if width
        .checked_mul(height)
        .is_none_or(|n| n > MAX_PIXELS as u64)
    {
        return Err(err(
            at,
            format!("{width} x {height} is more than {MAX_PIXELS} pixels"),
        ));
    }
    let (maxval, at) = c.number("maxval")?;
    if !(1..=65535).contains(&maxval) {
        return Err(err(
            at,
            format!("maxval must be in 1..=65535, got {maxval}"),
        ));
    }
    let data_start = if plain {
        c.pos
    } else {
        // Exactly one whitespace byte separates maxval from the samples.
        if !bytes.get(c.pos).is_some_and(u8::is_ascii_whitespace) {
            return Err(err(c.pos, "expected one whitespace byte after maxval"));
        }
        c.pos + 1
    };
    Ok(Header {
        plain,
        width: width as usize,
        height: height as usize,
        maxval: maxval as u16,
        data_start,
    })
}

/// Decodes a P2 or P5 greymap.
pub fn parse(bytes: &[u8]) -> Result<Pgm, PgmError> {
    let Header {
        plain,
        width,
        height,
        maxval,
        data_start,
    } = parse_header(bytes)?;
    let count = width * height;
    let mut c = Cursor {
        bytes,
        pos: data_start,
    };
    let too_bright =
        |v: u64, at: usize| err(at, format!("pixel value {v} exceeds maxval {maxval}"));
    let mut pixels = Vec::with_capacity(count.min(bytes.len().saturating_sub(c.pos)));
    if plain {
        for i in 0..count {
            c.skip_blank();
            if c.pos >= bytes.len() {
                return Err(err(
                    c.pos,
                    format!("the image ends after {i} of {count} pixels"),
                ));
            }
            let (v, at) = c.number("pixel value")?;
            if v > u64::from(maxval) {
                return Err(too_bright(v, at));
            }
            pixels.push(v as u16);
        }
        c.skip_blank();
        if c.pos < bytes.len() {
            return Err(err(c.pos, "unexpected data after the last pixel"));
        }
    } else {
        let start = data_start;
        let size = if maxval > 255 { 2 } else { 1 };
        let body = &bytes[start..];
        let available = body.len() / size;
        if available < count {
            return Err(err(
                start + available * size,
                format!("the image ends after {available} of {count} pixels"),
            ));
        }
        for (i, s) in body.chunks_exact(size).take(count).enumerate() {
            let v = if size == 2 {
                u16::from_be_bytes([s[0], s[1]])
            } else {
                u16::from(s[0])
            };
            if v > maxval {
                return Err(too_bright(u64::from(v), start + i * size));
            }
            pixels.push(v);
        }
        let end = start + count * size;
        if end < bytes.len() {
            // Netpbm allows images one after another; a map is one image, so more is a
            // width or height that does not match the data.
            return Err(err(
                end,
                format!(
                    "{} bytes after the last of the {width} x {height} pixels",
                    bytes.len() - end
                ),
            ));
        }
    }
    Ok(Pgm {
        width,
        height,
        maxval,
        pixels,
    })
}

/// A raw (P5) greymap with maxval 255; `pixels` are row-major, top row first.
pub fn write_raw(width: usize, height: usize, comment: &str, pixels: &[u8]) -> Vec<u8> {
    assert_eq!(pixels.len(), width * height, "one byte per pixel");
    let mut out = b"P5\n".to_vec();
    for line in comment.lines() {
        out.extend_from_slice(b"# ");
        out.extend_from_slice(line.as_bytes());
        out.push(b'\n');
    }
    out.extend_from_slice(format!("{width} {height}\n255\n").as_bytes());
    out.extend_from_slice(pixels);
    out
}

/// A plain (P2) greymap with maxval 255, one image row per line: reviewable text, for the
/// maps the project ships.
pub fn write_plain(width: usize, height: usize, comment: &str, pixels: &[u8]) -> String {
    assert_eq!(pixels.len(), width * height, "one byte per pixel");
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
    fn a_plain_image_reads_back_as_written() {
        let text = write_plain(3, 2, "two\nlines", &[0, 1, 2, 253, 254, 255]);
        assert!(text.starts_with("P2\n# two\n# lines\n3 2\n255\n0 1 2\n"));
        let image = parse(text.as_bytes()).unwrap();
        assert_eq!(image.pixels, vec![0, 1, 2, 253, 254, 255]);
    }

    #[test]
    fn plain_and_raw_decode_alike_and_raw_round_trips() {
        let plain = parse(b"P2\n# a comment\n3 2\n255\n0 1 2\n253 254 255\n").unwrap();
        let raw = parse(&write_raw(
            3,
            2,
            "made\nby a test",
            &[0, 1, 2, 253, 254, 255],
        ))
        .unwrap();
        assert_eq!(plain, raw);
        assert_eq!(parse(b"P5 1 1 1000 \x03\xe8").unwrap().pixels, vec![1000]);
    }

    #[test]
    fn errors_name_the_byte_offset() {
        let at = |b: &[u8]| parse(b).unwrap_err().offset;
        assert_eq!(at(b"P3 1 1 255 0"), 0);
        assert_eq!(at(b"P2 0 1 255 0"), 3);
        assert_eq!(at(b"P2 2 1 255\n0 x"), 13);
        assert_eq!(at(b"P2 2 1 255\n0 256"), 13);
        assert_eq!(at(b"P2 2 1 255\n0"), 12);
        assert_eq!(at(b"P5 2 2 255\n\x00\x01\x02"), 14);
        assert_eq!(at(b"P5 1 1 7\n\x08"), 9);
        assert!(parse(b"P5 99999 99999 255\n")
            .unwrap_err()
            .message
            .contains("more than"));
    }
}
