//! Reading and writing sysfs attribute files, with errors that name the file and the value.
//!
//! Writes open the file each time, truncating it: one `write` is one store in sysfs, and a
//! fake tree of plain files (the tests') then holds exactly the last value written. Opening
//! takes no allocation (the path is made a C string on the stack), so the per-tick duty
//! writes can use it too. Reads of values that change every tick keep the file open and
//! read it again from offset 0, the way sysfs is meant to be polled.

use super::error::BbbError;
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};

/// Formats `v` into `buf` without allocating; returns the digits.
pub fn format_u64(v: u64, buf: &mut [u8; 20]) -> &[u8] {
    let mut i = buf.len();
    let mut v = v;
    loop {
        i -= 1;
        buf[i] = b'0' + (v % 10) as u8;
        v /= 10;
        if v == 0 {
            break;
        }
    }
    &buf[i..]
}

/// Writes `value` into the attribute at `path` in one write.
pub fn write_bytes(path: &Path, value: &[u8]) -> Result<(), BbbError> {
    let shown = || String::from_utf8_lossy(value).into_owned();
    let mut file = OpenOptions::new()
        .write(true)
        .truncate(true)
        .open(path)
        .map_err(|e| BbbError::io(path, format!("cannot open to write '{}'", shown()), e))?;
    match file.write(value) {
        Ok(n) if n == value.len() => Ok(()),
        Ok(n) => Err(BbbError::device(
            path,
            format!("took {n} of the {} bytes of '{}'", value.len(), shown()),
        )),
        Err(e) => Err(BbbError::io(path, format!("cannot write '{}'", shown()), e)),
    }
}

pub fn write_u64(path: &Path, value: u64) -> Result<(), BbbError> {
    let mut buf = [0u8; 20];
    write_bytes(path, format_u64(value, &mut buf))
}

/// The attribute's text, without the trailing newline.
pub fn read_trimmed(path: &Path) -> Result<String, BbbError> {
    let text = std::fs::read_to_string(path).map_err(|e| BbbError::io(path, "cannot read", e))?;
    Ok(text.trim().to_string())
}

/// Parses an attribute's text as a decimal integer.
pub fn parse_i64(path: &Path, bytes: &[u8]) -> Result<i64, BbbError> {
    let text = std::str::from_utf8(bytes)
        .map_err(|_| BbbError::device(path, format!("read {bytes:?}, which is not text")))?;
    text.trim().parse::<i64>().map_err(|_| {
        BbbError::device(
            path,
            format!("read '{}', which is not an integer", text.trim()),
        )
    })
}

pub fn read_i64(path: &Path) -> Result<i64, BbbError> {
    let text = read_trimmed(path)?;
    parse_i64(path, text.as_bytes())
}

/// An attribute kept open and read again each time (a counter's position).
#[derive(Debug)]
pub struct PolledAttr {
    file: File,
    path: PathBuf,
    buf: [u8; 32],
}

impl PolledAttr {
    pub fn open(path: &Path) -> Result<Self, BbbError> {
        let file = File::open(path).map_err(|e| BbbError::io(path, "cannot open to read", e))?;
        Ok(Self {
            file,
            path: path.to_path_buf(),
            buf: [0; 32],
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The attribute's integer now.
    pub fn read_i64(&mut self) -> Result<i64, BbbError> {
        let n = self
            .file
            .read_at(&mut self.buf, 0)
            .map_err(|e| BbbError::io(&self.path, "cannot read", e))?;
        if n == self.buf.len() {
            return Err(BbbError::device(
                &self.path,
                format!("holds {n} bytes or more, too long for a counter value"),
            ));
        }
        parse_i64(&self.path, &self.buf[..n])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_format_without_allocating() {
        let mut buf = [0u8; 20];
        assert_eq!(format_u64(0, &mut buf), b"0");
        assert_eq!(format_u64(40_000, &mut buf), b"40000");
        assert_eq!(format_u64(u64::MAX, &mut buf), b"18446744073709551615");
    }

    #[test]
    fn bad_values_say_what_was_read_and_where() {
        let e = parse_i64(Path::new("/x/count"), b"12a\n").unwrap_err();
        assert_eq!(
            e.to_string(),
            "/x/count: read '12a', which is not an integer"
        );
        let e = read_i64(Path::new("/nonexistent/mbot/count")).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("/nonexistent/mbot/count: cannot read: "),
            "{e}"
        );
    }
}
