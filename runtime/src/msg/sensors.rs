//! What the driver reads from the hardware.

use super::{assert_no_padding, describe_fmt, Message};
use iceoryx2::prelude::ZeroCopySend;

/// Most beams a scan carries (an RPLidar A1 gives about 360 per turn, a Sweep about 200).
pub const MAX_SCAN_BEAMS: usize = 2048;

/// Cumulative wheel encoder counts and the change since the previous reading.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("mbot::EncoderTicks")]
pub struct EncoderTicks {
    pub stamp_ns: u64,
    pub left_ticks: i64,
    pub right_ticks: i64,
    pub left_delta: i32,
    pub right_delta: i32,
    /// Time covered by the deltas.
    pub dt_ns: u64,
}
assert_no_padding!(EncoderTicks, 40);

/// One IMU reading in the robot frame (z up).
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("mbot::ImuSample")]
pub struct ImuSample {
    pub stamp_ns: u64,
    pub gyro_radps: [f32; 3],
    pub accel_mps2: [f32; 3],
    /// Integrated yaw (Tait-Bryan), as the course's firmware reports it.
    pub yaw_rad: f32,
    pub _reserved: u32,
}
assert_no_padding!(ImuSample, 40);

/// One revolution of a 2D LIDAR, each beam with its own time.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("mbot::LidarScan")]
pub struct LidarScan {
    /// Time of the first beam.
    pub stamp_ns: u64,
    pub beam_count: u32,
    pub _reserved: u32,
    pub range_m: [f32; MAX_SCAN_BEAMS],
    /// Beam angle in the robot frame, counter-clockwise from straight ahead.
    pub angle_rad: [f32; MAX_SCAN_BEAMS],
    /// Beam time relative to `stamp_ns`: a spinning LIDAR takes beams while the robot moves.
    pub time_offset_ns: [u32; MAX_SCAN_BEAMS],
    pub intensity: [f32; MAX_SCAN_BEAMS],
}
assert_no_padding!(LidarScan, 16 + 16 * MAX_SCAN_BEAMS);

impl LidarScan {
    /// An empty scan, on the heap (it is 32 KiB).
    pub fn boxed_empty() -> Box<Self> {
        Box::new(Self {
            stamp_ns: 0,
            beam_count: 0,
            _reserved: 0,
            range_m: [0.0; MAX_SCAN_BEAMS],
            angle_rad: [0.0; MAX_SCAN_BEAMS],
            time_offset_ns: [0; MAX_SCAN_BEAMS],
            intensity: [0.0; MAX_SCAN_BEAMS],
        })
    }

    /// The valid beams as (range, angle, time offset) triples.
    pub fn beams(&self) -> impl Iterator<Item = (f32, f32, u32)> + '_ {
        let n = (self.beam_count as usize).min(MAX_SCAN_BEAMS);
        (0..n).map(|i| (self.range_m[i], self.angle_rad[i], self.time_offset_ns[i]))
    }
}

unsafe impl Message for EncoderTicks {
    fn describe(&self, out: &mut String) {
        describe_fmt(
            out,
            format_args!(
                "t={} left={} right={} dleft={} dright={} dt_ns={}",
                self.stamp_ns,
                self.left_ticks,
                self.right_ticks,
                self.left_delta,
                self.right_delta,
                self.dt_ns
            ),
        );
    }
    fn stamp_ns(&self) -> u64 {
        self.stamp_ns
    }
}

unsafe impl Message for ImuSample {
    fn describe(&self, out: &mut String) {
        let [gx, gy, gz] = self.gyro_radps;
        let [ax, ay, az] = self.accel_mps2;
        describe_fmt(
            out,
            format_args!(
                "t={} gyro=[{gx:.4} {gy:.4} {gz:.4}] accel=[{ax:.3} {ay:.3} {az:.3}] yaw={:.4}",
                self.stamp_ns, self.yaw_rad
            ),
        );
    }
    fn stamp_ns(&self) -> u64 {
        self.stamp_ns
    }
}

unsafe impl Message for LidarScan {
    fn describe(&self, out: &mut String) {
        let (mut valid, mut min) = (0usize, f32::INFINITY);
        for (r, _, _) in self.beams() {
            if r.is_finite() && r > 0.0 {
                valid += 1;
                min = min.min(r);
            }
        }
        describe_fmt(
            out,
            format_args!(
                "t={} beams={} valid={} min_range_m={:.3}",
                self.stamp_ns, self.beam_count, valid, min
            ),
        );
    }
    fn stamp_ns(&self) -> u64 {
        self.stamp_ns
    }
}
