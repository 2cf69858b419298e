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

mod config;
mod free_space;
mod rivals;
#[cfg(test)]
mod tests;

pub use config::{
    AmbiguityConfig, AugmentedConfig, ConvergenceConfig, GlobalConfig, GlobalError, GlobalMethod,
    KldConfig, LostConfig, RougheningConfig,
};
pub use rivals::{refine, Rival};

use super::crossing::wall_crossings;
use super::field::LikelihoodField;
use super::filter::ParticleFilter;
use super::rng::Rng;
use crate::mapping::Grid;
use crate::odometry::wrap;
use free_space::{seed_pose, FreeSpace, StratifiedPoses};
use mbot_runtime::msg::LidarScan;
use rivals::{Judge, Rivals, Verdict};
use std::f64::consts::PI;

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
        let crossing = wall_crossings(
            &self.field,
            moments.0,
            self.filter.beams(),
            self.config.wall_crossing_margin_m,
            self.config.wall_crossing_depth_m,
        )
        .fraction();
        self.advance(moments, crossing, plain);
        let injected = self.prepare_next(moments.1, plain);
        let report = GlobalReport {
            particles: n,
            wall_crossing_fraction: crossing,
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
            wall_crossing_fraction: 0.0,
            rivals: self.rivals.rivals().len(),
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

    fn judge(&self) -> Judge {
        Judge {
            config: self.config.ambiguity,
            scale: self.config.sensor.log_likelihood_scale,
            crossing_margin_m: self.config.wall_crossing_margin_m,
            crossing_depth_m: self.config.wall_crossing_depth_m,
            max_crossing_fraction: self.config.convergence.max_wall_crossing_fraction,
        }
    }

    /// Whether no other place fits as well as the tight cluster at `estimate`: looks for
    /// rivals the first time, then lets each scan weigh them (see `rivals`).
    fn unambiguous(&mut self, estimate: [f64; 3], plain: bool, due: bool) -> bool {
        if plain || !self.config.ambiguity.enabled {
            return due;
        }
        let judge = self.judge();
        let (field, beams) = (&self.field, self.filter.beams());
        let verdict = if self.state == GlobalState::Ambiguous {
            self.rivals.weigh(&judge, field, beams, estimate)
        } else {
            Verdict::Jumped
        };
        match verdict {
            Verdict::Jumped => {
                if !due || self.rivals.search(&judge, field, beams, estimate) == 0 {
                    return due;
                }
                self.state = GlobalState::Ambiguous;
                false
            }
            Verdict::Resolved => due,
            Verdict::Pending => false,
            Verdict::MoveTo(pose) => {
                let c = &self.config.convergence;
                let (sxy, st) = (c.max_position_spread_m, c.max_heading_spread_rad);
                self.filter.init_at(pose, [0.3 * sxy, 0.3 * sxy, 0.3 * st]);
                false
            }
        }
    }

    fn advance_convergence(
        &mut self,
        (estimate, spread): ([f64; 3], (f64, f64)),
        crossing: f64,
        plain: bool,
    ) {
        let tight = self.within(spread, 1.0);
        let consistent = crossing <= self.config.convergence.max_wall_crossing_fraction;
        if tight && consistent {
            self.converged_streak += 1;
        } else {
            self.converged_streak = 0;
        }
        if self.state == GlobalState::Ambiguous && !tight {
            self.state = GlobalState::Searching;
            self.rivals.clear();
        }
        let due = self.converged_streak >= self.config.convergence.updates;
        if (due || self.state == GlobalState::Ambiguous) && self.unambiguous(estimate, plain, due) {
            self.state = GlobalState::Converged;
            self.rivals.clear();
            self.lost_streak = 0;
            // From here the long-term average is the converged match's level.
            self.w_slow = self.w_fast;
            return;
        }
        // One tight cluster whose scans run through walls: a look-alike place won, and
        // its likelihood, as good as the truth's would be, gives injection no reason to
        // start. It is a wrong convergence that was never declared; start over.
        let lost = &self.config.lost;
        if plain || !lost.enabled {
            return;
        }
        let wrong = tight && self.crossing_inconsistent();
        self.lost_streak = if wrong { self.lost_streak + 1 } else { 0 };
        if self.lost_streak >= lost.updates {
            self.relocalize();
        }
    }

    fn advance(&mut self, moments: ([f64; 3], (f64, f64)), crossing: f64, plain: bool) {
        let spread = moments.1;
        let rate = self.config.lost.wall_crossing_rate;
        let tracking = self.state == GlobalState::Converged || self.within(spread, 1.0);
        self.crossing_average = tracking.then(|| {
            self.crossing_average
                .map_or(crossing, |a| a + rate * (crossing - a))
        });
        if self.state != GlobalState::Converged {
            self.advance_convergence(moments, crossing, plain);
            return;
        }
        let lost = &self.config.lost;
        if plain || !lost.enabled {
            return;
        }
        let (fast, slow) = (self.w_fast.unwrap_or(1.0), self.w_slow.unwrap_or(1.0));
        let poor = fast.ln() < lost.min_log_likelihood
            || fast < lost.min_likelihood_ratio * slow
            || self.crossing_inconsistent();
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

    fn crossing_inconsistent(&self) -> bool {
        self.crossing_average
            .is_some_and(|a| a > self.config.lost.max_wall_crossing_fraction)
    }

    /// Spreads a fresh set over the free space, keeping a sample of the current belief
    /// unless it is known to be wrong (its scans run through walls): kept, a look-alike's
    /// dense cluster would win again over the sparse fresh set at once.
    fn relocalize(&mut self) {
        let fraction = if self.crossing_inconsistent() {
            0.0
        } else {
            self.config.lost.keep_fraction
        };
        let keep = (fraction * self.initial_particles as f64) as usize;
        let keep = keep.min(self.initial_particles);
        if keep > 0 {
            // Systematic resampling: the kept ones are a fair sample of the belief.
            let _ = self.filter.set_particle_count(keep);
        }
        self.scatter(keep);
        self.rivals.clear();
        self.state = GlobalState::Relocalizing;
        self.converged_streak = 0;
        self.lost_streak = 0;
        self.relocalizations += 1;
        self.crossing_average = None;
        self.w_slow = None;
        self.w_fast = None;
    }

    /// Forgets everything and searches again from an unknown start, as when it was made:
    /// a fresh set over the free space, nothing kept of the belief (`mbot localize`).
    pub fn restart(&mut self) {
        self.scatter(0);
        self.rivals.clear();
        self.state = GlobalState::Searching;
        self.converged_streak = 0;
        self.lost_streak = 0;
        self.crossing_average = None;
        self.w_slow = None;
        self.w_fast = None;
        self.last = None;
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
