//! A spinning 2D LIDAR by ray casting.
//!
//! One revolution takes `1 / rate_hz`; beam `i` of `n` is taken `i / n` of a revolution after
//! the first, at angle `2 pi i / n` counter-clockwise from straight ahead, from the pose the
//! robot has at that instant (interpolated between physics steps). A moving robot's scan is
//! therefore skewed, as a real one's is. A finished revolution waits in a second buffer until
//! the driver reads it; a revolution that finishes before the previous one was read
//! replaces it.

use super::config::LidarConfig;
use super::world::World;
use mbot_runtime::duration::period_ns_from_hz;
use mbot_runtime::msg::{LidarScan, MAX_SCAN_BEAMS};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, Normal};

#[derive(Debug)]
pub(crate) struct LidarModel {
    beams: usize,
    period_ns: u64,
    max_range_m: f64,
    min_range_m: f64,
    dropout: f64,
    noise: Option<Normal<f64>>,
    rng: StdRng,
    angles: Vec<f32>,
    offsets_ns: Vec<u32>,
    /// The revolution being taken: ranges and intensities.
    filling: (Vec<f32>, Vec<f32>),
    /// The last finished revolution and its first beam's time.
    ready: (Vec<f32>, Vec<f32>),
    ready_stamp_ns: u64,
    fresh: bool,
    revolution_start_ns: Option<u64>,
    next_beam: usize,
    revolutions: u64,
}

impl LidarModel {
    pub fn new(config: &LidarConfig, seed: u64) -> Self {
        let beams = config.beams as usize;
        // The config refused rates outside its range: this never falls back.
        let period_ns = period_ns_from_hz("lidar.rate_hz", config.rate_hz).unwrap_or(u64::MAX);
        Self {
            beams,
            period_ns,
            max_range_m: config.max_range_m,
            min_range_m: config.min_range_m,
            dropout: config.dropout_probability,
            noise: (config.range_noise_m > 0.0)
                .then(|| Normal::new(0.0, config.range_noise_m).expect("checked std dev")),
            rng: StdRng::seed_from_u64(seed),
            angles: (0..beams)
                .map(|i| (i as f64 * core::f64::consts::TAU / beams as f64) as f32)
                .collect(),
            offsets_ns: (0..beams as u64)
                .map(|i| (i * period_ns / beams as u64) as u32)
                .collect(),
            filling: (vec![0.0; beams], vec![0.0; beams]),
            ready: (vec![0.0; beams], vec![0.0; beams]),
            ready_stamp_ns: 0,
            fresh: false,
            revolution_start_ns: None,
            next_beam: 0,
            revolutions: 0,
        }
    }

    /// Revolutions finished so far.
    pub fn revolutions(&self) -> u64 {
        self.revolutions
    }

    /// Takes every beam due by `t1`, the robot having moved from `pose0` at `t0` to `pose1`.
    pub fn take_beams(
        &mut self,
        world: &World,
        t0: u64,
        pose0: [f64; 3],
        t1: u64,
        pose1: [f64; 3],
    ) {
        let start = *self.revolution_start_ns.get_or_insert(t0);
        let mut start = start;
        let turn = mbot_runtime::geometry::wrap_angle(pose1[2] - pose0[2]);
        loop {
            let t = start + u64::from(self.offsets_ns[self.next_beam]);
            if t > t1 {
                break;
            }
            let a = if t1 > t0 && t > t0 {
                (t - t0) as f64 / (t1 - t0) as f64
            } else {
                0.0
            };
            let x = pose0[0] + a * (pose1[0] - pose0[0]);
            let y = pose0[1] + a * (pose1[1] - pose0[1]);
            let theta = pose0[2] + a * turn;
            let i = self.next_beam;
            let range = self.beam(world, x, y, theta + f64::from(self.angles[i]));
            self.filling.0[i] = range;
            self.filling.1[i] = if range > 0.0 { 1.0 } else { 0.0 };
            self.next_beam += 1;
            if self.next_beam == self.beams {
                std::mem::swap(&mut self.filling, &mut self.ready);
                self.ready_stamp_ns = start;
                self.fresh = true;
                self.revolutions += 1;
                self.next_beam = 0;
                start += self.period_ns;
            }
        }
        self.revolution_start_ns = Some(start);
    }

    /// One beam's reported range: 0 for a dropout, nothing within range, or too near.
    fn beam(&mut self, world: &World, x: f64, y: f64, angle: f64) -> f32 {
        if self.dropout > 0.0 && self.rng.random::<f64>() < self.dropout {
            return 0.0;
        }
        match world.cast_ray(x, y, angle, self.max_range_m) {
            Some(r) if r >= self.min_range_m => {
                let noisy = match &self.noise {
                    Some(n) => r + n.sample(&mut self.rng),
                    None => r,
                };
                noisy.clamp(self.min_range_m, self.max_range_m) as f32
            }
            _ => 0.0,
        }
    }

    /// Copies the last finished revolution into `out`, once.
    pub fn read(&mut self, out: &mut LidarScan) -> bool {
        if !self.fresh {
            return false;
        }
        self.fresh = false;
        let n = self.beams;
        out.stamp_ns = self.ready_stamp_ns;
        out.beam_count = n as u32;
        out._reserved = 0;
        out.range_m[..n].copy_from_slice(&self.ready.0);
        out.intensity[..n].copy_from_slice(&self.ready.1);
        out.angle_rad[..n].copy_from_slice(&self.angles);
        out.time_offset_ns[..n].copy_from_slice(&self.offsets_ns);
        if n < MAX_SCAN_BEAMS {
            out.range_m[n..].fill(0.0);
            out.intensity[n..].fill(0.0);
            out.angle_rad[n..].fill(0.0);
            out.time_offset_ns[n..].fill(0);
        }
        true
    }
}
