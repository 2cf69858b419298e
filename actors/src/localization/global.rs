//! Global localization: finding the robot on a known map from no idea of its pose, then
//! tracking it, and noticing when the track is wrong (the kidnapped robot).
//!
//! The seed team's version (a uniform grid of particles over the free space's bounding
//! rectangle, four headings each, plain MCL) collapsed onto a wrong region within three or
//! four scans. Plain MCL lets one scan's likelihood ratios, large between regions, keep
//! only the best few particles; and while the robot stands, nothing moves the survivors off
//! the grid's poses, so unless one of them happens to lie near the truth (four headings are
//! 90 degrees apart) the filter settles on the best wrong one. Many of its particles also
//! start inside walls and unknown space. Here:
//!
//! - **Initial particles over the free space only.** The cells where the robot's centre can
//!   be (free log-odds, at least `min_clearance_m` from any occupied cell; unknown cells are
//!   never candidates) are ordered along a Hilbert curve, and the positions are stratified
//!   along it: stratum j of P holds one uniform draw from the cells `j F / P ..
//!   (j + 1) F / P`, so every patch of the free space gets its share and no two positions
//!   crowd. Each position carries `headings` evenly spaced headings with a random common
//!   offset. The count is `particles_per_m2` times the free area, within
//!   `[min_particles, max_particles]`.
//! - **No collapse in one scan.** The scan's per-particle log-likelihoods (times the sensor's
//!   tempering scale) are further tempered by the largest exponent beta in (0, 1] that keeps
//!   the effective sample size at least `min_ess_ratio` of what it was before the scan, so
//!   one scan can at most halve (by default) the number of hypotheses that matter, however
//!   sharp it is; while tracking, beta is 1.
//! - **Refinement for a standing robot.** Odometry moves nothing when the robot stands, so
//!   after each resampling while searching the particles are roughened by a normal whose
//!   standard deviation follows the cloud's spread, within bounds: resampled copies explore
//!   the neighbourhood of each surviving hypothesis instead of freezing at the initial
//!   lattice.
//! - **Adaptive count (KLD sampling, Fox 2003).** At each resampling, the count becomes the
//!   number that bounds the Kullback-Leibler error of the sample by `epsilon` with
//!   probability given by `z_quantile`, for the number k of occupied (x, y, theta) bins:
//!   `(k - 1) / (2 eps) * (1 - 2 / (9 (k - 1)) + sqrt(2 / (9 (k - 1))) z)^3`, within
//!   `[min_particles, max_particles]`. Many while the belief is spread, few once converged.
//! - **Random injection (augmented MCL, Thrun et al. 2005, Table 8.3).** `w_slow` and
//!   `w_fast` are exponential averages (rates `alpha_slow` < `alpha_fast`) of the geometric
//!   mean beam likelihood under the prediction; at each resampling a fraction
//!   `max(0, 1 - w_fast / w_slow)` (at most `max_injection_fraction`) of the particles is
//!   replaced by uniform draws over the free space. Per beam rather than per scan, so the
//!   ratio does not depend on how many beams a scan has.
//! - **Convergence** is the weighted spread: RMS distance from the mean position at most
//!   `max_position_spread_m` and circular standard deviation of the heading at most
//!   `max_heading_spread_rad`, for `updates` scans in a row. Then the filter tracks.
//! - **Wrong convergence.** While converged, the short-term average `w_fast` falling below
//!   `min_likelihood_ratio` of the long-term one (restarted at convergence), or its log below
//!   `min_log_likelihood`, or the spread growing beyond `diverged_factor` times the
//!   convergence thresholds, for `updates` scans in a row, starts a relocalization: a full
//!   free-space set again, keeping `keep_fraction` of it from the current belief in case the
//!   track was right after all.
//!
//! `method = "seed"` is the seed's approach for comparison: an n x n grid over the free
//! space's bounding rectangle with four headings (north, south, east, west) per point,
//! `4 n^2` particles (n from `seed_grid_side`, or the nearest to the free-space count), and
//! the plain filter: a fixed count, no tempering beyond the sensor's scale, no roughening,
//! no injection and no relocalization. The sensor model and the convergence test are the
//! same, so a comparison measures the global strategy alone.
//!
//! Nothing is allocated per update: every buffer is sized at [`GlobalLocalizer::new`] for
//! `max_particles` (the KLD count moves within it), unless `threads > 1`.

use super::action::ActionConfig;
use super::field::{LikelihoodField, SensorConfig};
use super::filter::{FilterConfig, ParticleFilter};
use super::rng::Rng;
use super::ConfigError;
use crate::mapping::Grid;
use crate::odometry::wrap;
use mbot_runtime::msg::LidarScan;
use serde::Deserialize;
use std::f64::consts::{PI, TAU};

/// How the initial particles are placed (and, for `seed`, how the filter runs).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GlobalMethod {
    /// The seed team's: a grid over the bounding rectangle, four headings, plain MCL.
    Seed,
    /// Stratified over the free space, several headings, with the safeguards above.
    #[default]
    FreeSpace,
}

/// KLD sampling (`[kld]`).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct KldConfig {
    pub enabled: bool,
    /// Bound on the Kullback-Leibler error of the sample.
    pub epsilon: f64,
    /// Upper standard-normal quantile of the bound's confidence (2.326: 99 %).
    pub z_quantile: f64,
    /// Bin size in x and y (m).
    pub bin_xy_m: f64,
    /// Bin size in heading (rad).
    pub bin_theta_rad: f64,
}

impl Default for KldConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            epsilon: 0.05,
            z_quantile: 2.326,
            bin_xy_m: 0.2,
            bin_theta_rad: 0.2,
        }
    }
}

/// Random injection (`[augmented]`).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AugmentedConfig {
    /// Rate of the long-term average of the mean beam likelihood, per scan.
    pub alpha_slow: f64,
    /// Rate of the short-term average, per scan; above `alpha_slow`.
    pub alpha_fast: f64,
    /// At most this fraction of the particles is replaced at one resampling (0: never).
    pub max_injection_fraction: f64,
}

impl Default for AugmentedConfig {
    fn default() -> Self {
        Self {
            alpha_slow: 0.02,
            alpha_fast: 0.3,
            max_injection_fraction: 0.2,
        }
    }
}

/// Roughening after a resampling while searching (`[roughening]`).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RougheningConfig {
    /// Standard deviation as a fraction of the cloud's spread, then bounded below.
    pub fraction: f64,
    pub min_xy_m: f64,
    pub max_xy_m: f64,
    pub min_theta_rad: f64,
    pub max_theta_rad: f64,
}

impl Default for RougheningConfig {
    fn default() -> Self {
        Self {
            fraction: 0.25,
            min_xy_m: 0.005,
            max_xy_m: 0.05,
            min_theta_rad: 0.005,
            max_theta_rad: 0.05,
        }
    }
}

/// When the belief counts as converged (`[convergence]`).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ConvergenceConfig {
    /// RMS distance of the particles from their mean (m), at most.
    pub max_position_spread_m: f64,
    /// Circular standard deviation of the headings (rad), at most.
    pub max_heading_spread_rad: f64,
    /// For this many scans in a row.
    pub updates: u32,
}

impl Default for ConvergenceConfig {
    fn default() -> Self {
        Self {
            max_position_spread_m: 0.1,
            max_heading_spread_rad: 0.1,
            updates: 3,
        }
    }
}

/// When a converged track counts as wrong (`[lost]`).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LostConfig {
    pub enabled: bool,
    /// The short-term mean beam log-likelihood below this is a poor match.
    pub min_log_likelihood: f64,
    /// The short-term average below this fraction of the long-term one is a poor match.
    pub min_likelihood_ratio: f64,
    /// The spread beyond this factor of the convergence thresholds is no longer converged.
    pub diverged_factor: f64,
    /// For this many scans in a row.
    pub updates: u32,
    /// Fraction of the new set drawn from the current belief when relocalizing.
    pub keep_fraction: f64,
}

impl Default for LostConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            min_log_likelihood: -1.5,
            min_likelihood_ratio: 0.6,
            diverged_factor: 3.0,
            updates: 4,
            keep_fraction: 0.1,
        }
    }
}

/// Global localization settings (serde: unknown keys refused, all defaulted).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GlobalConfig {
    pub method: GlobalMethod,
    /// Initial particles per m^2 of free space (positions times headings).
    pub particles_per_m2: f64,
    /// Headings per initial position (the seed method always uses 4).
    pub headings: usize,
    pub min_particles: usize,
    /// Also the capacity every buffer is allocated for.
    pub max_particles: usize,
    /// Cells closer than this to an occupied cell (centre to centre) cannot hold the
    /// robot's centre (m).
    pub min_clearance_m: f64,
    /// The seed method's grid points per side (absent: the side whose `4 n^2` is nearest
    /// the free-space method's count).
    pub seed_grid_side: Option<usize>,
    /// Each scan may lower the effective sample size to no less than this fraction of its
    /// value before the scan (tempering); 0 turns it off.
    pub min_ess_ratio: f64,
    /// Resample when the effective sample size falls below this fraction of the count.
    pub resample_ess_fraction: f64,
    pub kld: KldConfig,
    pub augmented: AugmentedConfig,
    pub roughening: RougheningConfig,
    pub convergence: ConvergenceConfig,
    pub lost: LostConfig,
    pub action: ActionConfig,
    pub sensor: SensorConfig,
    /// Threads for the sensor model (1: none spawned).
    pub threads: usize,
    pub parallel_min_particles: usize,
}

impl Default for GlobalConfig {
    fn default() -> Self {
        Self {
            method: GlobalMethod::FreeSpace,
            // 20 headings (18 degrees apart) at 100 positions per m^2 (10 cm apart): the
            // nearest particle starts within about 5 cm and 9 degrees of any pose, inside
            // the likelihood field's reach.
            particles_per_m2: 2000.0,
            headings: 20,
            min_particles: 500,
            max_particles: 100_000,
            min_clearance_m: 0.1,
            seed_grid_side: None,
            min_ess_ratio: 0.5,
            resample_ess_fraction: 0.5,
            kld: KldConfig::default(),
            augmented: AugmentedConfig::default(),
            roughening: RougheningConfig::default(),
            convergence: ConvergenceConfig::default(),
            lost: LostConfig::default(),
            action: ActionConfig::default(),
            sensor: SensorConfig::default(),
            threads: 1,
            parallel_min_particles: 2000,
        }
    }
}

/// A global localization that cannot start, naming what is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GlobalError {
    #[error("global localization config: key '{key}': {reason}")]
    Config {
        key: &'static str,
        reason: &'static str,
    },
    #[error("global localization config: {0}")]
    Filter(#[from] ConfigError),
    #[error(
        "the map has no free cell at least {clearance_m} m from an occupied one: nowhere to \
         look for the robot"
    )]
    NoFreeSpace { clearance_m: f64 },
}

fn bad(key: &'static str, reason: &'static str) -> GlobalError {
    GlobalError::Config { key, reason }
}

impl GlobalConfig {
    pub fn check(&self) -> Result<(), GlobalError> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        let unit = |v: f64| (0.0..=1.0).contains(&v);
        let checks: [(bool, &'static str, &'static str); 24] = [
            (
                pos(self.particles_per_m2),
                "particles_per_m2",
                "must be > 0",
            ),
            (self.headings >= 1, "headings", "must be >= 1"),
            (self.min_particles >= 1, "min_particles", "must be >= 1"),
            (
                self.max_particles >= self.min_particles.max(self.headings).max(4),
                "max_particles",
                "must be >= min_particles, headings and 4",
            ),
            (
                self.min_clearance_m.is_finite() && self.min_clearance_m >= 0.0,
                "min_clearance_m",
                "must be >= 0",
            ),
            (
                self.seed_grid_side.is_none_or(|n| n >= 1),
                "seed_grid_side",
                "must be >= 1",
            ),
            (
                self.min_ess_ratio >= 0.0 && self.min_ess_ratio < 1.0,
                "min_ess_ratio",
                "must be in [0, 1)",
            ),
            (
                unit(self.resample_ess_fraction),
                "resample_ess_fraction",
                "must be in [0, 1]",
            ),
            (
                self.kld.epsilon > 0.0 && self.kld.epsilon < 1.0,
                "kld.epsilon",
                "must be in (0, 1)",
            ),
            (pos(self.kld.z_quantile), "kld.z_quantile", "must be > 0"),
            (pos(self.kld.bin_xy_m), "kld.bin_xy_m", "must be > 0"),
            (
                pos(self.kld.bin_theta_rad),
                "kld.bin_theta_rad",
                "must be > 0",
            ),
            (
                self.augmented.alpha_slow > 0.0 && self.augmented.alpha_slow <= 1.0,
                "augmented.alpha_slow",
                "must be in (0, 1]",
            ),
            (
                self.augmented.alpha_fast > self.augmented.alpha_slow
                    && self.augmented.alpha_fast <= 1.0,
                "augmented.alpha_fast",
                "must be in (alpha_slow, 1]",
            ),
            (
                unit(self.augmented.max_injection_fraction),
                "augmented.max_injection_fraction",
                "must be in [0, 1]",
            ),
            (
                self.roughening.fraction.is_finite() && self.roughening.fraction >= 0.0,
                "roughening.fraction",
                "must be >= 0",
            ),
            (
                self.roughening.min_xy_m >= 0.0
                    && self.roughening.max_xy_m >= self.roughening.min_xy_m,
                "roughening.max_xy_m",
                "must be >= min_xy_m >= 0",
            ),
            (
                self.roughening.min_theta_rad >= 0.0
                    && self.roughening.max_theta_rad >= self.roughening.min_theta_rad,
                "roughening.max_theta_rad",
                "must be >= min_theta_rad >= 0",
            ),
            (
                pos(self.convergence.max_position_spread_m),
                "convergence.max_position_spread_m",
                "must be > 0",
            ),
            (
                pos(self.convergence.max_heading_spread_rad),
                "convergence.max_heading_spread_rad",
                "must be > 0",
            ),
            (
                self.convergence.updates >= 1,
                "convergence.updates",
                "must be >= 1",
            ),
            (
                unit(self.lost.min_likelihood_ratio) && !self.lost.min_log_likelihood.is_nan(),
                "lost.min_likelihood_ratio",
                "must be in [0, 1] (and min_log_likelihood a number)",
            ),
            (
                self.lost.diverged_factor >= 1.0 && self.lost.updates >= 1,
                "lost.diverged_factor",
                "must be >= 1 (and lost.updates >= 1)",
            ),
            (
                unit(self.lost.keep_fraction) && self.threads >= 1,
                "lost.keep_fraction",
                "must be in [0, 1] (and threads >= 1)",
            ),
        ];
        for (ok, key, reason) in checks {
            if !ok {
                return Err(bad(key, reason));
            }
        }
        Ok(())
    }

    fn filter_config(&self, particles: usize) -> FilterConfig {
        FilterConfig {
            particles,
            max_particles: Some(self.max_particles),
            action: self.action,
            sensor: self.sensor,
            resample_ess_fraction: self.resample_ess_fraction,
            threads: self.threads,
            parallel_min_particles: self.parallel_min_particles,
        }
    }
}

/// Where the localizer is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GlobalState {
    /// Looking for the robot from no knowledge of its pose.
    Searching,
    /// The belief is one tight cluster: tracking.
    Converged,
    /// A converged track went wrong; looking again.
    Relocalizing,
}

/// What one [`GlobalLocalizer::update`] found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GlobalReport {
    pub converged: bool,
    /// Weighted mean pose after the scan: x m, y m, theta rad.
    pub estimate: [f64; 3],
    /// RMS distance from the mean (m), circular standard deviation of the heading (rad).
    pub spread: (f64, f64),
    /// Particles that scored the scan.
    pub particles: usize,
    /// Mean over the beams and (prior-weighted) particles of a beam's log-likelihood: 0 for
    /// a perfect match, `ln(z_rand)` for none.
    pub mean_log_likelihood: f64,
    pub relocalizing: bool,
    /// Beams scored per particle (0: the scan had none usable and changed nothing).
    pub beams_used: usize,
    /// The tempering exponent applied on top of the sensor's scale.
    pub tempering: f64,
    /// Particles replaced by random ones at this update's resampling.
    pub injected: usize,
}

/// The cells the robot's centre may occupy, in Hilbert-curve order.
#[derive(Debug, Clone)]
struct FreeSpace {
    cells: Vec<u32>,
    width: usize,
    origin_m: [f64; 2],
    resolution_m: f64,
    /// Bounding rectangle of the cells: x min, y min, x max, y max (m).
    bounds_m: [f64; 4],
}

/// Distance of (x, y) along a Hilbert curve over a 2^bits square.
fn hilbert_index(bits: u32, mut x: u64, mut y: u64) -> u64 {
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
    fn new(grid: &Grid, field: &LikelihoodField, clearance_m: f64) -> Self {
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

    fn area_m2(&self) -> f64 {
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
    fn uniform_pose(&self, rng: &mut Rng) -> [f64; 3] {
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
struct StratifiedPoses<'a> {
    free: &'a FreeSpace,
    strata: usize,
    headings: usize,
    first: usize,
    point: [f64; 2],
    phase_rad: f64,
}

impl StratifiedPoses<'_> {
    fn pose(&mut self, i: usize, rng: &mut Rng) -> [f64; 3] {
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
fn seed_pose(bounds_m: [f64; 4], side: usize, i: usize) -> [f64; 3] {
    let (point, k) = (i / 4, i % 4);
    let (gx, gy) = (point % side, point / side);
    let [x0, y0, x1, y1] = bounds_m;
    [
        x0 + (gx as f64 + 0.5) * (x1 - x0) / side as f64,
        y0 + (gy as f64 + 0.5) * (y1 - y0) / side as f64,
        std::f64::consts::FRAC_PI_2 * k as f64,
    ]
}

/// Particles the KLD bound asks for, for k occupied bins.
pub fn kld_particles(k: usize, epsilon: f64, z_quantile: f64) -> f64 {
    if k < 2 {
        return 1.0;
    }
    let k1 = (k - 1) as f64;
    let a = 2.0 / (9.0 * k1);
    k1 / (2.0 * epsilon) * (1.0 - a + a.sqrt() * z_quantile).powi(3)
}

/// Global localization on a known map: a particle filter with the safeguards above.
pub struct GlobalLocalizer {
    config: GlobalConfig,
    filter: ParticleFilter,
    field: LikelihoodField,
    free: FreeSpace,
    rng: Rng,
    /// Unscaled scan log-likelihood per particle.
    scores: Vec<f64>,
    /// What the last scan added to each log weight.
    increments: Vec<f64>,
    /// KLD bin keys of the resampled particles.
    keys: Vec<u64>,
    state: GlobalState,
    initial_particles: usize,
    seed_side: usize,
    w_slow: Option<f64>,
    w_fast: Option<f64>,
    converged_streak: u32,
    lost_streak: u32,
    relocalizations: u32,
    updates: u64,
    last: Option<GlobalReport>,
}

impl GlobalLocalizer {
    /// A localizer on `grid` with its initial particles placed; the whole run follows `seed`.
    pub fn new(config: GlobalConfig, grid: &Grid, seed: u64) -> Result<Self, GlobalError> {
        config.check()?;
        let field = LikelihoodField::from_grid(&config.sensor, grid)?;
        let free = FreeSpace::new(grid, &field, config.min_clearance_m);
        if free.cells.is_empty() {
            return Err(GlobalError::NoFreeSpace {
                clearance_m: config.min_clearance_m,
            });
        }
        let cap = config.max_particles;
        let target = (free.area_m2() * config.particles_per_m2).round() as usize;
        let target = target.clamp(config.min_particles, cap);
        let (initial, seed_side) = match config.method {
            GlobalMethod::FreeSpace => {
                let k = config.headings;
                let positions = target.div_ceil(k).min(cap / k).max(1);
                (positions * k, 0)
            }
            GlobalMethod::Seed => {
                let side = config
                    .seed_grid_side
                    .unwrap_or_else(|| ((target as f64 / 4.0).sqrt().round() as usize).max(1));
                let side = side.min(((cap / 4) as f64).sqrt() as usize).max(1);
                (4 * side * side, side)
            }
        };
        let filter = ParticleFilter::new(config.filter_config(initial), seed)?;
        let mut me = Self {
            filter,
            field,
            free,
            rng: Rng::new(seed ^ 0x9E37_79B9_7F4A_7C15),
            scores: vec![0.0; cap],
            increments: vec![0.0; cap],
            keys: Vec::with_capacity(cap),
            state: GlobalState::Searching,
            initial_particles: initial,
            seed_side,
            w_slow: None,
            w_fast: None,
            converged_streak: 0,
            lost_streak: 0,
            relocalizations: 0,
            updates: 0,
            last: None,
            config,
        };
        me.scatter(0);
        Ok(me)
    }

    /// Places `initial_particles` over the map; the first `keep` (a resampled sample of the
    /// current belief) stay.
    fn scatter(&mut self, keep: usize) {
        let n = self.initial_particles;
        match self.config.method {
            GlobalMethod::FreeSpace => {
                let keep = keep.min(self.filter.len()).min(n);
                let mut poses = StratifiedPoses {
                    free: &self.free,
                    strata: ((n - keep) / self.config.headings).max(1),
                    headings: self.config.headings,
                    first: keep,
                    point: [0.0; 2],
                    phase_rad: 0.0,
                };
                self.filter
                    .replace_tail(keep, n, |i, rng| poses.pose(i, rng));
            }
            GlobalMethod::Seed => {
                let (bounds, side) = (self.free.bounds_m, self.seed_side);
                self.filter
                    .replace_tail(0, n, |i, _| seed_pose(bounds, side, i));
            }
        }
    }

    /// Moves the particles by the odometry's change from `odometry_before` to
    /// `odometry_after` (poses at consecutive scans' first beams).
    pub fn predict(&mut self, odometry_before: [f64; 3], odometry_after: [f64; 3]) {
        self.filter.predict(odometry_before, odometry_after);
    }

    /// Weighs the particles by a scan (taken while the robot moved by `motion`: x m, y m,
    /// theta rad in the frame of its first beam), updates the state, and resamples for the
    /// next scan when due.
    pub fn update(&mut self, scan: &LidarScan, motion: [f64; 3]) -> GlobalReport {
        let n = self.filter.len();
        let beams = self
            .filter
            .score_scan(scan, &self.field, motion, &mut self.scores);
        if beams == 0 {
            return self.last.map_or_else(
                || self.report(self.moments(), f64::NAN, 1.0, 0, 0),
                |last| GlobalReport {
                    beams_used: 0,
                    injected: 0,
                    ..last
                },
            );
        }
        self.updates += 1;
        let prior_weighted: f64 = self
            .filter
            .weights()
            .iter()
            .zip(&self.scores[..n])
            .map(|(w, s)| w * s)
            .sum();
        let mean_log_lik = prior_weighted / beams as f64;
        self.average(mean_log_lik);

        let plain = self.config.method == GlobalMethod::Seed;
        let scale = self.config.sensor.log_likelihood_scale;
        let beta = if plain || self.config.min_ess_ratio == 0.0 {
            1.0
        } else {
            self.tempering(n, scale)
        };
        for (inc, s) in self.increments[..n].iter_mut().zip(&self.scores[..n]) {
            *inc = beta * scale * s;
        }
        self.filter.reweight(&self.increments[..n]);
        let moments = self.moments();
        self.advance(moments.1, plain);
        let injected = self.prepare_next(moments.1, plain);
        let report = GlobalReport {
            particles: n,
            ..self.report(moments, mean_log_lik, beta, beams, injected)
        };
        self.last = Some(report);
        report
    }

    fn report(
        &self,
        (estimate, spread): ([f64; 3], (f64, f64)),
        mean_log_lik: f64,
        beta: f64,
        beams: usize,
        injected: usize,
    ) -> GlobalReport {
        GlobalReport {
            converged: self.state == GlobalState::Converged,
            estimate,
            spread,
            particles: self.filter.len(),
            mean_log_likelihood: mean_log_lik,
            relocalizing: self.state == GlobalState::Relocalizing,
            beams_used: beams,
            tempering: beta,
            injected,
        }
    }

    fn average(&mut self, mean_log_lik: f64) {
        let w = mean_log_lik.exp();
        let a = &self.config.augmented;
        self.w_slow = Some(self.w_slow.map_or(w, |s| s + a.alpha_slow * (w - s)));
        self.w_fast = Some(self.w_fast.map_or(w, |f| f + a.alpha_fast * (w - f)));
    }

    /// The largest beta in (0, 1] for which adding `beta * scale * score` keeps the
    /// effective sample size at least `min_ess_ratio` of its value now (bisection: the
    /// effective sample size falls as beta grows).
    fn tempering(&self, n: usize, scale: f64) -> f64 {
        let lw = &self.filter.log_weights()[..n];
        let scores = &self.scores[..n];
        let ess = |beta: f64| {
            let max = lw
                .iter()
                .zip(scores)
                .map(|(l, s)| l + beta * scale * s)
                .fold(f64::NEG_INFINITY, f64::max);
            let (mut s1, mut s2) = (0.0, 0.0);
            for (l, s) in lw.iter().zip(scores) {
                let e = (l + beta * scale * s - max).exp();
                s1 += e;
                s2 += e * e;
            }
            s1 * s1 / s2
        };
        let target = self.config.min_ess_ratio * ess(0.0);
        if ess(1.0) >= target {
            return 1.0;
        }
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..16 {
            let mid = 0.5 * (lo + hi);
            if ess(mid) >= target {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        // A floor keeps every scan counting for something, however ambiguous the start.
        lo.max(1e-6)
    }

    /// The weighted mean pose and spread.
    fn moments(&self) -> ([f64; 3], (f64, f64)) {
        let (p, w) = (self.filter.particles(), self.filter.weights());
        let (mut x, mut y, mut s, mut c) = (0.0, 0.0, 0.0, 0.0);
        for (p, &w) in p.iter().zip(w) {
            x += w * p[0];
            y += w * p[1];
            let (sn, cs) = p[2].sin_cos();
            s += w * sn;
            c += w * cs;
        }
        let var: f64 = p
            .iter()
            .zip(w)
            .map(|(p, &w)| w * ((p[0] - x).powi(2) + (p[1] - y).powi(2)))
            .sum();
        let r = s.hypot(c).clamp(1e-300, 1.0);
        ([x, y, s.atan2(c)], (var.sqrt(), (-2.0 * r.ln()).sqrt()))
    }

    fn within(&self, spread: (f64, f64), factor: f64) -> bool {
        let c = &self.config.convergence;
        spread.0 <= factor * c.max_position_spread_m
            && spread.1 <= factor * c.max_heading_spread_rad
    }

    fn advance_convergence(&mut self, spread: (f64, f64)) {
        if self.within(spread, 1.0) {
            self.converged_streak += 1;
        } else {
            self.converged_streak = 0;
        }
        if self.converged_streak >= self.config.convergence.updates {
            self.state = GlobalState::Converged;
            self.lost_streak = 0;
            // From here the long-term average is the converged match's level.
            self.w_slow = self.w_fast;
        }
    }

    fn advance(&mut self, spread: (f64, f64), plain: bool) {
        if self.state != GlobalState::Converged {
            self.advance_convergence(spread);
            return;
        }
        let lost = &self.config.lost;
        if plain || !lost.enabled {
            return;
        }
        let (fast, slow) = (self.w_fast.unwrap_or(1.0), self.w_slow.unwrap_or(1.0));
        let poor = fast.ln() < lost.min_log_likelihood || fast < lost.min_likelihood_ratio * slow;
        let diverged = !self.within(spread, lost.diverged_factor);
        if poor || diverged {
            self.lost_streak += 1;
        } else {
            self.lost_streak = 0;
        }
        if self.lost_streak >= lost.updates {
            self.relocalize();
        }
    }

    /// Spreads a fresh set over the free space, keeping a sample of the current belief.
    fn relocalize(&mut self) {
        let keep = (self.config.lost.keep_fraction * self.initial_particles as f64) as usize;
        let keep = keep.min(self.initial_particles);
        if keep > 0 {
            // Systematic resampling: the kept ones are a fair sample of the belief.
            let _ = self.filter.set_particle_count(keep);
        }
        self.scatter(keep);
        self.state = GlobalState::Relocalizing;
        self.converged_streak = 0;
        self.lost_streak = 0;
        self.relocalizations += 1;
        self.w_slow = None;
        self.w_fast = None;
    }

    /// Resamples (to the KLD count), injects and roughens when due; returns how many
    /// particles were injected.
    fn prepare_next(&mut self, spread: (f64, f64), plain: bool) -> usize {
        let n = self.filter.len();
        let fraction = match (plain, self.w_fast, self.w_slow) {
            (false, Some(f), Some(s)) if s > 0.0 => {
                (1.0 - f / s).clamp(0.0, self.config.augmented.max_injection_fraction)
            }
            _ => 0.0,
        };
        let ess_low =
            self.filter.effective_sample_size() < self.config.resample_ess_fraction * n as f64;
        let inject_due = (fraction * n as f64).round() >= 1.0;
        if !(ess_low || inject_due) {
            return 0;
        }
        let _ = self.filter.set_particle_count(n);
        let mut m = n;
        if !plain && self.config.kld.enabled {
            m = self.kld_count();
            if m != n {
                let _ = self.filter.set_particle_count(m);
            }
        }
        let injected = (fraction * m as f64).round() as usize;
        if injected > 0 {
            // Evenly spaced slots: the resampled set is ordered by parent, so a block would
            // wipe out whole hypotheses.
            let offset = self.rng.uniform();
            let (free, rng) = (&self.free, &mut self.rng);
            let particles = self.filter.particles_mut();
            for j in 0..injected {
                let slot = (((j as f64 + offset) * m as f64 / injected as f64) as usize).min(m - 1);
                particles[slot] = free.uniform_pose(rng);
            }
        }
        if !plain && self.state != GlobalState::Converged {
            self.roughen(spread);
        }
        injected
    }

    /// Particles the KLD bound asks for, from the (just resampled, equally weighted)
    /// particles' occupied bins.
    fn kld_count(&mut self) -> usize {
        let kld = self.config.kld;
        let (ix, it) = (1.0 / kld.bin_xy_m, 1.0 / kld.bin_theta_rad);
        self.keys.clear();
        self.keys.extend(self.filter.particles().iter().map(|p| {
            let bx = ((p[0] * ix).floor() as i64 & 0x1F_FFFF) as u64;
            let by = ((p[1] * ix).floor() as i64 & 0x1F_FFFF) as u64;
            let bt = (((p[2] + PI) * it).floor() as i64 & 0x1F_FFFF) as u64;
            (bx << 42) | (by << 21) | bt
        }));
        self.keys.sort_unstable();
        let k = 1 + self.keys.windows(2).filter(|w| w[0] != w[1]).count();
        let want = kld_particles(k, kld.epsilon, kld.z_quantile).ceil() as usize;
        want.clamp(self.config.min_particles, self.config.max_particles)
    }

    fn roughen(&mut self, spread: (f64, f64)) {
        let r = self.config.roughening;
        let sxy = (r.fraction * spread.0).clamp(r.min_xy_m, r.max_xy_m);
        let st = (r.fraction * spread.1).clamp(r.min_theta_rad, r.max_theta_rad);
        if sxy == 0.0 && st == 0.0 {
            return;
        }
        let rng = &mut self.rng;
        for p in self.filter.particles_mut() {
            p[0] += sxy * rng.normal();
            p[1] += sxy * rng.normal();
            p[2] = wrap(p[2] + st * rng.normal());
        }
    }

    pub fn state(&self) -> GlobalState {
        self.state
    }

    pub fn filter(&self) -> &ParticleFilter {
        &self.filter
    }

    pub fn field(&self) -> &LikelihoodField {
        &self.field
    }

    pub fn config(&self) -> &GlobalConfig {
        &self.config
    }

    /// The weighted mean pose.
    pub fn estimate(&self) -> [f64; 3] {
        self.moments().0
    }

    /// Area the initial particles were spread over (m^2).
    pub fn free_area_m2(&self) -> f64 {
        self.free.area_m2()
    }

    /// Particles placed at the start and at each relocalization.
    pub fn initial_particles(&self) -> usize {
        self.initial_particles
    }

    /// Times a converged track was found wrong and the search restarted.
    pub fn relocalizations(&self) -> u32 {
        self.relocalizations
    }

    /// Scans that updated the filter.
    pub fn updates(&self) -> u64 {
        self.updates
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 3 m x 2 m room with a box off-centre, free inside, unknown outside, 5 cm cells.
    fn room(width_m: f64) -> Grid {
        let mut g = Grid::new(100, 80, 0.05, [-0.5, -0.5]);
        let fill = |g: &mut Grid, x0: f64, y0: f64, x1: f64, y1: f64, v: i8| {
            let ((ax, ay), (bx, by)) = (g.cell_of(x0, y0), g.cell_of(x1 - 1e-9, y1 - 1e-9));
            for cy in ay..=by {
                for cx in ax..=bx {
                    g.set(cx, cy, v);
                }
            }
        };
        fill(&mut g, 0.0, 0.0, width_m, 2.0, -100);
        for (x0, y0, x1, y1) in [
            (-0.1, -0.1, width_m + 0.1, 0.0),
            (-0.1, 2.0, width_m + 0.1, 2.1),
            (-0.1, -0.1, 0.0, 2.1),
            (width_m, -0.1, width_m + 0.1, 2.1),
            (0.6, 1.2, 1.0, 1.5),
        ] {
            fill(&mut g, x0, y0, x1, y1, 100);
        }
        g
    }

    /// A 180-beam scan from `pose` by marching each ray in 5 mm steps.
    fn scan(g: &Grid, pose: [f64; 3]) -> Box<LidarScan> {
        let mut scan = LidarScan::boxed_empty();
        scan.beam_count = 180;
        for i in 0..180 {
            let a = wrap(f64::from(i as u32 * 2).to_radians());
            let (s, c) = (pose[2] + a).sin_cos();
            let mut r = 0.0;
            let range = loop {
                r += 0.005;
                let (cx, cy) = g.cell_of(pose[0] + r * c, pose[1] + r * s);
                match g.get(cx, cy) {
                    Some(v) if v > 0 => break r,
                    None => break 0.0,
                    _ if r > 8.0 => break 0.0,
                    _ => {}
                }
            };
            scan.range_m[i] = range as f32;
            scan.angle_rad[i] = a as f32;
        }
        scan
    }

    fn config() -> GlobalConfig {
        GlobalConfig {
            particles_per_m2: 1000.0,
            headings: 12,
            ..GlobalConfig::default()
        }
    }

    #[test]
    fn initial_particles_lie_in_free_cells_clear_of_walls_only() {
        let g = room(3.0);
        let loc = GlobalLocalizer::new(config(), &g, 1).unwrap();
        assert!(loc.filter().len() > 1000);
        for p in loc.filter().particles() {
            let (cx, cy) = g.cell_of(p[0], p[1]);
            assert!(g.get(cx, cy).unwrap() < 0, "{p:?} not in a free cell");
            let d = loc.field().distance_m(cx, cy).unwrap();
            assert!(
                d >= loc.config().min_clearance_m,
                "{p:?}: {d} m from a wall"
            );
        }
        // Stratified: every 25 cm square of the room's clear interior holds particles.
        for ix in 1..11 {
            for iy in 1..7 {
                let (x, y) = (0.25 * f64::from(ix), 0.25 * f64::from(iy));
                let inside_box =
                    (0.5..1.1).contains(&(x + 0.125)) && (1.1..1.6).contains(&(y + 0.125));
                let n = loc
                    .filter()
                    .particles()
                    .iter()
                    .filter(|p| (x..x + 0.25).contains(&p[0]) && (y..y + 0.25).contains(&p[1]))
                    .count();
                assert!(inside_box || n > 0, "no particle in [{x}, {y}] + 0.25");
            }
        }
    }

    #[test]
    fn the_seed_grid_spans_the_bounding_rectangle_with_four_headings() {
        let g = room(3.0);
        let c = GlobalConfig {
            method: GlobalMethod::Seed,
            seed_grid_side: Some(10),
            ..config()
        };
        let loc = GlobalLocalizer::new(c, &g, 1).unwrap();
        assert_eq!(loc.filter().len(), 400);
        let in_walls = loc
            .filter()
            .particles()
            .iter()
            .filter(|p| {
                let (cx, cy) = g.cell_of(p[0], p[1]);
                g.get(cx, cy).unwrap() > 0
            })
            .count();
        // The box: the grid does not know it is there.
        assert!(in_walls > 0);
        for p in loc.filter().particles() {
            let k = p[2] / std::f64::consts::FRAC_PI_2;
            assert!((k - k.round()).abs() < 1e-9, "{p:?}");
        }
    }

    #[test]
    fn the_count_scales_with_the_free_area() {
        let (small, large) = (room(2.0), room(4.0));
        let c = GlobalConfig {
            min_particles: 10,
            ..config()
        };
        let a = GlobalLocalizer::new(c.clone(), &small, 1).unwrap();
        let b = GlobalLocalizer::new(c.clone(), &large, 1).unwrap();
        let per_m2 = |l: &GlobalLocalizer| l.initial_particles() as f64 / l.free_area_m2();
        for l in [&a, &b] {
            assert!((per_m2(l) - c.particles_per_m2).abs() < 0.01 * c.particles_per_m2);
        }
        let ratio = b.initial_particles() as f64 / a.initial_particles() as f64;
        let area_ratio = b.free_area_m2() / a.free_area_m2();
        assert!(area_ratio > 2.0, "{area_ratio}");
        assert!(
            (ratio - area_ratio).abs() < 0.01 * area_ratio,
            "{ratio} {area_ratio}"
        );
        // Bounded by max_particles.
        let capped = GlobalConfig {
            max_particles: 2000,
            ..c
        };
        let l = GlobalLocalizer::new(capped, &large, 1).unwrap();
        assert!(l.initial_particles() <= 2000 && l.initial_particles() > 1900);
    }

    #[test]
    fn convergence_is_declared_once_the_spread_is_small_for_long_enough() {
        let g = room(3.0);
        let truth = [2.1, 0.6, 2.0];
        let mut loc = GlobalLocalizer::new(config(), &g, 4).unwrap();
        let s = scan(&g, truth);
        let mut first = None;
        for i in 0..40 {
            let r = loc.update(&s, [0.0; 3]);
            let small = r.spread.0 <= 0.1 && r.spread.1 <= 0.1;
            if i == 0 {
                assert!(!r.converged && !small, "{r:?}");
                // One scan can at most halve the effective sample size.
                assert!(r.tempering < 1.0, "{r:?}");
            }
            if r.converged {
                assert!(small, "{r:?}");
                first.get_or_insert((i, r));
            }
        }
        let (i, r) = first.expect("never converged");
        assert_eq!(loc.state(), GlobalState::Converged);
        assert!(i >= 3, "converged after {i} scans");
        let e = (r.estimate[0] - truth[0]).hypot(r.estimate[1] - truth[1]);
        assert!(
            e < 0.1 && wrap(r.estimate[2] - truth[2]).abs() < 0.1,
            "{r:?}"
        );
        // Tracking needs far fewer particles than searching.
        assert!(loc.filter().len() < loc.initial_particles() / 4);
    }

    #[test]
    fn particles_are_injected_when_the_likelihood_drops() {
        let g = room(3.0);
        let truth = [2.1, 0.6, 2.0];
        let mut loc = GlobalLocalizer::new(config(), &g, 4).unwrap();
        let s = scan(&g, truth);
        for _ in 0..30 {
            let r = loc.update(&s, [0.0; 3]);
            assert_eq!(r.injected, 0, "{r:?}");
        }
        assert!(loc.state() == GlobalState::Converged);
        // The robot is elsewhere now: the match gets worse, random particles come in.
        let elsewhere = scan(&g, [0.5, 0.5, -1.0]);
        let reports: Vec<_> = (0..3).map(|_| loc.update(&elsewhere, [0.0; 3])).collect();
        assert!(reports[0].mean_log_likelihood < -1.0, "{reports:?}");
        assert!(reports.iter().any(|r| r.injected > 0), "{reports:?}");
    }

    #[test]
    fn a_bad_key_is_named() {
        let c = GlobalConfig {
            kld: KldConfig {
                epsilon: 0.0,
                ..KldConfig::default()
            },
            ..GlobalConfig::default()
        };
        let e = GlobalLocalizer::new(c, &room(3.0), 1).err().unwrap();
        assert!(e.to_string().contains("'kld.epsilon'"), "{e}");
        let all_unknown = Grid::new(10, 10, 0.05, [0.0, 0.0]);
        let e = GlobalLocalizer::new(GlobalConfig::default(), &all_unknown, 1)
            .err()
            .unwrap();
        assert!(matches!(e, GlobalError::NoFreeSpace { .. }), "{e}");
    }

    #[test]
    fn the_kld_bound_grows_with_the_bins() {
        assert_eq!(kld_particles(1, 0.05, 2.326), 1.0);
        // (k - 1) / (2 eps) (1 - 2/(9(k-1)) + sqrt(2/(9(k-1))) z)^3 at k = 100.
        assert!((kld_particles(100, 0.05, 2.326) - 1346.5).abs() < 1.0);
        let mut last = 0.0;
        for k in 2..500 {
            let n = kld_particles(k, 0.05, 2.326);
            assert!(n > last);
            last = n;
        }
    }

    #[test]
    fn the_hilbert_order_visits_every_cell_once_stepping_to_neighbours() {
        let bits = 4;
        let n = 1u64 << bits;
        let mut by_index = vec![None; (n * n) as usize];
        for x in 0..n {
            for y in 0..n {
                let d = hilbert_index(bits, x, y) as usize;
                assert!(by_index[d].is_none());
                by_index[d] = Some((x as i64, y as i64));
            }
        }
        for w in by_index.windows(2) {
            let ((ax, ay), (bx, by)) = (w[0].unwrap(), w[1].unwrap());
            assert_eq!((ax - bx).abs() + (ay - by).abs(), 1);
        }
    }
}
