//! Variable-length messages as views over the log's bytes: the array length is checked
//! against the data when the view is made, and elements are read (big-endian) on demand.

use super::error::DecodeError;
use super::types::{pose_fields, PoseXyt};
use super::wire::{be_f32, be_f64, be_i64, Cursor};

/// `lidar_t`: one scan. `thetas` are as recorded (see the module docs for their convention).
/// The per-beam accessors panic for `i >= len()`, like slice indexing.
#[derive(Debug, Clone, Copy)]
pub struct LidarView<'a> {
    pub utime: i64,
    len: usize,
    /// ranges[n] f32, thetas[n] f32, times[n] i64, intensities[n] f32.
    arrays: &'a [u8],
}

impl<'a> LidarView<'a> {
    const BYTES_PER_BEAM: usize = 4 + 4 + 8 + 4;

    pub(crate) fn decode(c: &mut Cursor<'a>) -> Result<Self, DecodeError> {
        let utime = c.i64("utime")?;
        let len = c.len_i32("num_ranges", Self::BYTES_PER_BEAM)?;
        let arrays = c.take("ranges", len * Self::BYTES_PER_BEAM)?;
        Ok(Self { utime, len, arrays })
    }

    /// `num_ranges`.
    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Range of beam `i` in metres.
    pub fn range(&self, i: usize) -> f32 {
        assert!(i < self.len, "beam {i} of {}", self.len);
        be_f32(self.arrays, 4 * i)
    }

    /// Recorded angle of beam `i` in radians.
    pub fn theta(&self, i: usize) -> f32 {
        assert!(i < self.len, "beam {i} of {}", self.len);
        be_f32(self.arrays, 4 * (self.len + i))
    }

    /// Recorded time of beam `i` in microseconds.
    pub fn time_us(&self, i: usize) -> i64 {
        assert!(i < self.len, "beam {i} of {}", self.len);
        be_i64(self.arrays, 8 * (self.len + i))
    }

    pub fn intensity(&self, i: usize) -> f32 {
        assert!(i < self.len, "beam {i} of {}", self.len);
        be_f32(self.arrays, 4 * (4 * self.len + i))
    }
}

/// `occupancy_grid_t`: cells row by row, `width` per row, log-odds as i8.
#[derive(Debug, Clone, Copy)]
pub struct GridView<'a> {
    pub utime: i64,
    pub origin_x: f32,
    pub origin_y: f32,
    pub meters_per_cell: f32,
    pub width: usize,
    pub height: usize,
    cells: &'a [u8],
}

impl<'a> GridView<'a> {
    pub(crate) fn decode(c: &mut Cursor<'a>) -> Result<Self, DecodeError> {
        let utime = c.i64("utime")?;
        let origin_x = c.finite_f32("origin_x")?;
        let origin_y = c.finite_f32("origin_y")?;
        let meters_per_cell = c.finite_f32("meters_per_cell")?;
        let (width_pos, width) = (c.pos(), c.i32("width")?);
        let (height_pos, height) = (c.pos(), c.i32("height")?);
        let num_cells = c.len_i32("num_cells", 1)?;
        let width = usize::try_from(width).map_err(|_| DecodeError::Length {
            field: "width",
            value: width.into(),
            pos: width_pos,
        })?;
        let height = usize::try_from(height).map_err(|_| DecodeError::Length {
            field: "height",
            value: height.into(),
            pos: height_pos,
        })?;
        if width.checked_mul(height) != Some(num_cells) {
            return Err(DecodeError::Length {
                field: "num_cells (not width * height)",
                value: num_cells as i64,
                pos: height_pos + 4,
            });
        }
        let cells = c.take("cells", num_cells)?;
        Ok(Self {
            utime,
            origin_x,
            origin_y,
            meters_per_cell,
            width,
            height,
            cells,
        })
    }

    /// Log-odds of cell (x, y), `None` outside the grid.
    pub fn cell(&self, x: usize, y: usize) -> Option<i8> {
        (x < self.width && y < self.height).then(|| self.cells[y * self.width + x] as i8)
    }

    /// All cells, row by row.
    pub fn cells(&self) -> impl Iterator<Item = i8> + 'a {
        self.cells.iter().map(|&b| b as i8)
    }
}

/// `particle_t`, nested in `particles_t`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LogParticle {
    pub pose: PoseXyt,
    pub parent_pose: PoseXyt,
    pub weight: f64,
}

/// `particles_t`.
#[derive(Debug, Clone, Copy)]
pub struct ParticlesView<'a> {
    pub utime: i64,
    len: usize,
    items: &'a [u8],
}

const POSE_BYTES: usize = 8 + 3 * 4;
const PARTICLE_BYTES: usize = 2 * POSE_BYTES + 8;

fn pose_at(items: &[u8], pos: usize) -> PoseXyt {
    pose_fields(&mut Cursor::new(&items[pos..pos + POSE_BYTES])).expect("length checked")
}

impl<'a> ParticlesView<'a> {
    pub(crate) fn decode(c: &mut Cursor<'a>) -> Result<Self, DecodeError> {
        let utime = c.i64("utime")?;
        let len = c.len_i32("num_particles", PARTICLE_BYTES)?;
        let items = c.take("particles", len * PARTICLE_BYTES)?;
        Ok(Self { utime, len, items })
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    pub fn get(&self, i: usize) -> Option<LogParticle> {
        (i < self.len).then(|| {
            let at = i * PARTICLE_BYTES;
            LogParticle {
                pose: pose_at(self.items, at),
                parent_pose: pose_at(self.items, at + POSE_BYTES),
                weight: be_f64(self.items, at + 2 * POSE_BYTES),
            }
        })
    }

    pub fn iter(&self) -> impl Iterator<Item = LogParticle> + '_ {
        (0..self.len).filter_map(|i| self.get(i))
    }
}

/// `robot_path_t`.
#[derive(Debug, Clone, Copy)]
pub struct PathView<'a> {
    pub utime: i64,
    len: usize,
    items: &'a [u8],
}

impl<'a> PathView<'a> {
    pub(crate) fn decode(c: &mut Cursor<'a>) -> Result<Self, DecodeError> {
        let utime = c.i64("utime")?;
        let len = c.len_i32("path_length", POSE_BYTES)?;
        let items = c.take("path", len * POSE_BYTES)?;
        Ok(Self { utime, len, items })
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    pub fn get(&self, i: usize) -> Option<PoseXyt> {
        (i < self.len).then(|| pose_at(self.items, i * POSE_BYTES))
    }

    pub fn iter(&self) -> impl Iterator<Item = PoseXyt> + '_ {
        (0..self.len).filter_map(|i| self.get(i))
    }
}

#[cfg(test)]
mod tests {
    use super::super::types::{decode, Message, MessageType};
    use super::*;

    fn lidar(n: i32, beams: usize) -> Vec<u8> {
        let mut d = MessageType::Lidar.fingerprint().to_be_bytes().to_vec();
        d.extend(5i64.to_be_bytes());
        d.extend(n.to_be_bytes());
        for i in 0..beams {
            d.extend((i as f32).to_be_bytes());
        }
        for i in 0..beams {
            d.extend((0.5 * i as f32).to_be_bytes());
        }
        for i in 0..beams {
            d.extend((100 + i as i64).to_be_bytes());
        }
        for _ in 0..beams {
            d.extend(9f32.to_be_bytes());
        }
        d
    }

    #[test]
    fn a_scan_reads_each_array_from_its_place() {
        let data = lidar(3, 3);
        let Message::Lidar(s) = decode(MessageType::Lidar, &data).unwrap() else {
            panic!()
        };
        assert_eq!(s.len(), 3);
        assert_eq!((s.range(2), s.theta(2), s.time_us(2)), (2.0, 1.0, 102));
        assert_eq!(s.intensity(1), 9.0);
    }

    #[test]
    fn a_corrupt_beam_count_is_an_error_not_an_allocation() {
        for n in [i32::MIN, -1, 4, 1 << 30, i32::MAX] {
            let data = lidar(n, 3);
            assert!(
                matches!(
                    decode(MessageType::Lidar, &data),
                    Err(DecodeError::Length {
                        field: "num_ranges",
                        pos: 16,
                        ..
                    })
                ),
                "n = {n}"
            );
        }
        // Fewer beams than the data holds leaves bytes over.
        assert!(matches!(
            decode(MessageType::Lidar, &lidar(2, 3)),
            Err(DecodeError::Trailing { .. })
        ));
    }
}
