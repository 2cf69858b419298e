//! Big-endian reads over a byte slice, every one bounds-checked.

use super::error::DecodeError;

/// A read position in one message's data.
#[derive(Debug, Clone)]
pub struct Cursor<'a> {
    data: &'a [u8],
    pos: usize,
}

macro_rules! read_be {
    ($($name:ident: $t:ty),* $(,)?) => {
        $(
            pub fn $name(&mut self, field: &'static str) -> Result<$t, DecodeError> {
                const N: usize = core::mem::size_of::<$t>();
                let bytes = self.take(field, N)?;
                let mut raw = [0u8; N];
                raw.copy_from_slice(bytes);
                Ok(<$t>::from_be_bytes(raw))
            }
        )*
    };
}

impl<'a> Cursor<'a> {
    pub fn new(data: &'a [u8]) -> Self {
        Self { data, pos: 0 }
    }

    pub fn pos(&self) -> usize {
        self.pos
    }

    pub fn remaining(&self) -> usize {
        self.data.len() - self.pos
    }

    /// The next `n` bytes.
    pub fn take(&mut self, field: &'static str, n: usize) -> Result<&'a [u8], DecodeError> {
        if n > self.remaining() {
            return Err(DecodeError::Short {
                field,
                needed: n as u64,
                available: self.remaining() as u64,
                pos: self.pos,
            });
        }
        let bytes = &self.data[self.pos..self.pos + n];
        self.pos += n;
        Ok(bytes)
    }

    read_be!(u64: u64, i64: i64, i32: i32, i16: i16, i8: i8, f32: f32);

    /// An f32 that must be a number: a pose, rate or size that is NaN or infinite is a
    /// broken recording, refused where it is read rather than carried into an estimate.
    pub fn finite_f32(&mut self, field: &'static str) -> Result<f32, DecodeError> {
        let pos = self.pos;
        let value = self.f32(field)?;
        let text = match value {
            v if v.is_finite() => return Ok(v),
            v if v.is_nan() => "NaN",
            v if v > 0.0 => "inf",
            _ => "-inf",
        };
        Err(DecodeError::NotFinite {
            field,
            value: text,
            pos,
        })
    }

    /// An array length read as i32, checked against the bytes left: `elem_size` bytes per
    /// element times the length must fit, so a corrupt length never allocates or overreads.
    pub fn len_i32(&mut self, field: &'static str, elem_size: usize) -> Result<usize, DecodeError> {
        let pos = self.pos;
        let value = self.i32(field)?;
        self.check_len(field, i64::from(value), elem_size, pos)
    }

    /// Checks that `value` elements of `elem_size` bytes fit in what is left.
    pub fn check_len(
        &self,
        field: &'static str,
        value: i64,
        elem_size: usize,
        pos: usize,
    ) -> Result<usize, DecodeError> {
        let fits = usize::try_from(value)
            .ok()
            .and_then(|n| n.checked_mul(elem_size).map(|bytes| (n, bytes)))
            .filter(|&(_, bytes)| bytes <= self.remaining());
        match fits {
            Some((n, _)) => Ok(n),
            None => Err(DecodeError::Length { field, value, pos }),
        }
    }

    /// Checks the 8-byte fingerprint that starts every message.
    pub fn fingerprint(&mut self, expected: u64) -> Result<(), DecodeError> {
        let found = self.u64("fingerprint")?;
        if found != expected {
            return Err(DecodeError::Fingerprint { expected, found });
        }
        Ok(())
    }

    /// An LCM string: i32 length counting the NUL, the bytes, the NUL.
    pub fn string(&mut self, field: &'static str) -> Result<&'a str, DecodeError> {
        let pos = self.pos;
        let n = self.len_i32(field, 1)?;
        let bytes = self.take(field, n)?;
        match bytes.split_last() {
            Some((0, text)) if !text.contains(&0) => {
                core::str::from_utf8(text).map_err(|_| DecodeError::Text { field, pos })
            }
            _ => Err(DecodeError::Text { field, pos }),
        }
    }

    /// Fails when bytes are left over after the last field.
    pub fn finish(&self) -> Result<(), DecodeError> {
        match self.remaining() {
            0 => Ok(()),
            extra => Err(DecodeError::Trailing {
                extra,
                pos: self.pos,
            }),
        }
    }
}

/// Reads a big-endian value at `pos` of a slice already checked to hold it.
pub(crate) fn be_f32(data: &[u8], pos: usize) -> f32 {
    let mut raw = [0u8; 4];
    raw.copy_from_slice(&data[pos..pos + 4]);
    f32::from_be_bytes(raw)
}

pub(crate) fn be_i64(data: &[u8], pos: usize) -> i64 {
    let mut raw = [0u8; 8];
    raw.copy_from_slice(&data[pos..pos + 8]);
    i64::from_be_bytes(raw)
}

pub(crate) fn be_f64(data: &[u8], pos: usize) -> f64 {
    let mut raw = [0u8; 8];
    raw.copy_from_slice(&data[pos..pos + 8]);
    f64::from_be_bytes(raw)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_big_endian_and_stops_at_the_end() {
        let data = [0x00, 0x00, 0x01, 0x02, 0xff];
        let mut c = Cursor::new(&data);
        assert_eq!(c.i32("a").unwrap(), 0x0102);
        assert_eq!(c.i8("b").unwrap(), -1);
        assert!(matches!(
            c.i16("c"),
            Err(DecodeError::Short {
                needed: 2,
                available: 0,
                pos: 5,
                ..
            })
        ));
    }

    #[test]
    fn huge_or_negative_lengths_are_refused_without_allocating() {
        let mut data = 0x7fff_ffffi32.to_be_bytes().to_vec();
        data.extend([0u8; 16]);
        assert!(matches!(
            Cursor::new(&data).len_i32("num_ranges", 20),
            Err(DecodeError::Length {
                value: 0x7fff_ffff,
                ..
            })
        ));
        let data = (-1i32).to_be_bytes();
        assert!(Cursor::new(&data).len_i32("n", 1).is_err());
        let mut data = 2i32.to_be_bytes().to_vec();
        data.extend([0u8; 40]);
        assert_eq!(Cursor::new(&data).len_i32("n", 20).unwrap(), 2);
    }

    #[test]
    fn strings_count_their_nul() {
        let mut data = 4i32.to_be_bytes().to_vec();
        data.extend(b"abc\0");
        assert_eq!(Cursor::new(&data).string("s").unwrap(), "abc");
        let mut bad = 3i32.to_be_bytes().to_vec();
        bad.extend(b"abc");
        assert!(Cursor::new(&bad).string("s").is_err());
        let zero = 0i32.to_be_bytes();
        assert!(Cursor::new(&zero).string("s").is_err());
    }
}
