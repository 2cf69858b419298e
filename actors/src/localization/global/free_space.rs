//! Where the robot's centre can be on a map, and the initial particles placed over it:
//! stratified along a Hilbert curve (ours) or on the seed team's grid.

use super::super::field::LikelihoodField;
use super::super::rng::Rng;
use mbot_maps::Grid;
use std::f64::consts::{PI, TAU};

/// The cells the robot's centre may occupy, in Hilbert-curve order.
#[derive(Debug, Clone)]
pub(super) struct FreeSpace {
    pub(super) cells: Vec<u32>,
    width: usize,
    origin_m: [f64; 2],
    resolution_m: f64,
    /// Bounding rectangle of the cells: x min, y min, x max, y max (m).
    pub(super) bounds_m: [f64; 4],
}

/// Distance of (x, y) along a Hilbert curve over a 2^bits square.
pub(super) fn hilbert_index(bits: u32, mut x: u64, mut y: u64) -> u64 {
    let n = 1u64 << bits;
    let mut d = 0;
    let mut s = n / 2;
    while s > 0 {
        let rx = u64::from(x & s > 0);
        let ry = u64::from(y & s > 0);
        d += s * s * ((3 * rx) ^ ry);
        if ry == 0 {
            if rx == 1 {
                x = n - 1 - x;
                y = n - 1 - y;
            }
            std::mem::swap(&mut x, &mut y);
        }
        s /= 2;
    }
    d
}

impl FreeSpace {
    pub(super) fn new(grid: &Grid, field: &LikelihoodField, clearance_m: f64) -> Self {
        let (w, h) = (grid.width(), grid.height());
        let bits = (w.max(h).max(2) as u64)
            .next_power_of_two()
            .trailing_zeros();
        let mut keyed: Vec<(u64, u32)> = Vec::new();
        let (mut x0, mut y0) = (f64::INFINITY, f64::INFINITY);
        let (mut x1, mut y1) = (f64::NEG_INFINITY, f64::NEG_INFINITY);
        for (i, &c) in grid.cells().iter().enumerate() {
            let (cx, cy) = ((i % w) as i64, (i / w) as i64);
            // A map with no occupied cell has infinite clearance everywhere.
            let clear = field.distance_m(cx, cy).is_some_and(|d| d >= clearance_m);
            if c < 0 && clear {
                keyed.push((hilbert_index(bits, cx as u64, cy as u64), i as u32));
                let [ax, ay] = grid.center_of(cx, cy);
                let half = 0.5 * grid.resolution_m();
                x0 = x0.min(ax - half);
                y0 = y0.min(ay - half);
                x1 = x1.max(ax + half);
                y1 = y1.max(ay + half);
            }
        }
        keyed.sort_unstable();
        Self {
            cells: keyed.into_iter().map(|(_, i)| i).collect(),
            width: w,
            origin_m: grid.origin_m(),
            resolution_m: grid.resolution_m(),
            bounds_m: [x0, y0, x1, y1],
        }
    }

    /// Centres of the free cells on a lattice about `step_m` apart.
    pub(super) fn lattice(&self, step_m: f64) -> Vec<[f64; 2]> {
        let k = ((step_m / self.resolution_m).round() as usize).max(1);
        let mut points: Vec<[f64; 2]> = self
            .cells
            .iter()
            .map(|&i| (i as usize % self.width, i as usize / self.width))
            .filter(|(cx, cy)| cx % k == 0 && cy % k == 0)
            .map(|(cx, cy)| {
                [
                    self.origin_m[0] + (cx as f64 + 0.5) * self.resolution_m,
                    self.origin_m[1] + (cy as f64 + 0.5) * self.resolution_m,
                ]
            })
            .collect();
        points.shrink_to_fit();
        points
    }

    pub(super) fn area_m2(&self) -> f64 {
        self.cells.len() as f64 * self.resolution_m * self.resolution_m
    }

    /// A uniform point in the k-th cell (k in Hilbert order).
    fn point_in(&self, k: usize, rng: &mut Rng) -> [f64; 2] {
        let i = self.cells[k] as usize;
        let (cx, cy) = ((i % self.width) as f64, (i / self.width) as f64);
        [
            self.origin_m[0] + (cx + rng.uniform()) * self.resolution_m,
            self.origin_m[1] + (cy + rng.uniform()) * self.resolution_m,
        ]
    }

    /// A uniform pose over the free space.
    pub(super) fn uniform_pose(&self, rng: &mut Rng) -> [f64; 3] {
        let k = ((rng.uniform() * self.cells.len() as f64) as usize).min(self.cells.len() - 1);
        let [x, y] = self.point_in(k, rng);
        [x, y, TAU * rng.uniform() - PI]
    }

    /// The j-th of `strata` stratified positions.
    fn stratified_point(&self, j: usize, strata: usize, rng: &mut Rng) -> [f64; 2] {
        let f = self.cells.len() as f64;
        let u = (j as f64 + rng.uniform()) / strata as f64 * f;
        self.point_in((u as usize).min(self.cells.len() - 1), rng)
    }
}

/// Stratified positions with `headings` evenly spaced headings each, as a pose per index.
pub(super) struct StratifiedPoses<'a> {
    pub(super) free: &'a FreeSpace,
    pub(super) strata: usize,
    pub(super) headings: usize,
    pub(super) first: usize,
    pub(super) point: [f64; 2],
    pub(super) phase_rad: f64,
}

impl StratifiedPoses<'_> {
    pub(super) fn pose(&mut self, i: usize, rng: &mut Rng) -> [f64; 3] {
        let i = i - self.first;
        let (j, k) = (i / self.headings, i % self.headings);
        let step = TAU / self.headings as f64;
        if k == 0 {
            self.point = self.free.stratified_point(j, self.strata, rng);
            self.phase_rad = step * rng.uniform();
        }
        [
            self.point[0],
            self.point[1],
            self.phase_rad + step * k as f64,
        ]
    }
}

/// The seed's grid: `side x side` points over the bounding rectangle, four headings each.
pub(super) fn seed_pose(bounds_m: [f64; 4], side: usize, i: usize) -> [f64; 3] {
    let (point, k) = (i / 4, i % 4);
    let (gx, gy) = (point % side, point / side);
    let [x0, y0, x1, y1] = bounds_m;
    [
        x0 + (gx as f64 + 0.5) * (x1 - x0) / side as f64,
        y0 + (gy as f64 + 0.5) * (y1 - y0) / side as f64,
        std::f64::consts::FRAC_PI_2 * k as f64,
    ]
}
