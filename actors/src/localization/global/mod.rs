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
//!   `max_heading_spread_rad`, and at most `max_wall_crossing_fraction` of the scan's beams,
//!   cast from the mean, running through a mapped wall (see [`super::crossing`]), for
//!   `updates` scans in a row. Then the filter tracks. The crossing test is what tells a
//!   look-alike place from the right one: the likelihood field scores only where beams end,
//!   and in a maze a twin corridor puts walls wherever the scan's end points are, while the
//!   scan saw down corridors the twin's map closes off.
//! - **Places that fit as well.** A filter collapsed onto one cluster knows nothing of the
//!   places it lost; in a symmetric room its cluster sits on a twin by chance. When the
//!   convergence test first passes, the scan is scored over a lattice of the whole free
//!   space and the places that fit as well become rivals (see `rivals.rs`); the state is
//!   [`GlobalState::Ambiguous`] until the scans to come have outweighed every one of them
//!   (or moved the cluster to the one that won).
//! - **A tight cluster in the wrong place.** While searching, a tight cluster whose scans
//!   keep crossing walls (the average fraction since it became tight above
//!   `lost.max_wall_crossing_fraction`, for `lost.updates` scans) is a wrong convergence that
//!   was never declared; its likelihood is as good as the truth's would be, so injection
//!   never starts. The search starts over, keeping nothing of it.
//! - **Wrong convergence.** While converged, the short-term average `w_fast` falling below
//!   `min_likelihood_ratio` of the long-term one (restarted at convergence), or its log below
//!   `min_log_likelihood`, or the average wall-crossing fraction above its bound, or the
//!   spread growing beyond `diverged_factor` times the convergence thresholds, for `updates`
//!   scans in a row, starts a relocalization: a full free-space set again, keeping
//!   `keep_fraction` of it from the current belief in case the track was right after all
//!   (none when its scans cross walls: kept, the look-alike's dense cluster would win again
//!   over the sparse fresh set at once).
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

mod check;
mod config;
mod free_space;
mod resampling;
mod rivals;
mod states;
#[cfg(test)]
mod tests;
mod update;

pub use check::GlobalError;
pub use config::{
    AmbiguityConfig, AugmentedConfig, ConvergenceConfig, GlobalConfig, GlobalMethod, KldConfig,
    LostConfig, RougheningConfig,
};
pub use resampling::kld_particles;
pub use rivals::{refine, Rival};

use super::field::LikelihoodField;
use super::filter::ParticleFilter;
use super::rng::Rng;
use free_space::{seed_pose, FreeSpace, StratifiedPoses};
use mbot_maps::Grid;
use mbot_runtime::config::Validate;
use rivals::Rivals;

/// Where the localizer is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GlobalState {
    /// Looking for the robot from no knowledge of its pose.
    Searching,
    /// The belief is one tight cluster, but other places fit the scans as well; the scans
    /// to come decide between them (see `rivals`).
    Ambiguous,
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
    /// Fraction of the beams that, cast from the estimate, pass through a mapped wall.
    pub wall_crossing_fraction: f64,
    /// Other places that fit as well as the cluster (while ambiguous).
    pub rivals: usize,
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
    /// Average wall-crossing fraction since the cloud was last tight.
    crossing_average: Option<f64>,
    relocalizations: u32,
    updates: u64,
    last: Option<GlobalReport>,
    rivals: Rivals,
}

impl GlobalLocalizer {
    /// A localizer on `grid` with its initial particles placed; the whole run follows `seed`.
    pub fn new(config: GlobalConfig, grid: &Grid, seed: u64) -> Result<Self, GlobalError> {
        config.validate()?;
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
        let lattice = if config.method == GlobalMethod::Seed || !config.ambiguity.enabled {
            Vec::new()
        } else {
            free.lattice(config.ambiguity.grid_m)
        };
        let rivals = Rivals::new(lattice, &config.ambiguity);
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
            crossing_average: None,
            relocalizations: 0,
            updates: 0,
            last: None,
            rivals,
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
        self.rivals.predict(odometry_before, odometry_after);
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
