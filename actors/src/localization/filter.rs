//! The particle filter: particles, log weights and the preallocated buffers around the
//! action model, the sensor model and the resampler.

use super::action::{motion_std, sample_motion, ActionConfig, Motion};
use super::field::{Beams, LikelihoodField, SensorConfig};
use super::resample::{
    circular_mean, effective_sample_size, normalize_log_weights, systematic_resample,
};
use super::rng::Rng;
use mbot_runtime::config::check::within;
use mbot_runtime::config::{Invalid, Validate};
use mbot_runtime::msg::{LidarScan, Particle, Particles, MAX_PARTICLES};
use serde::Deserialize;

/// Everything the filter is configured with (serde: unknown keys refused, all defaulted).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FilterConfig {
    /// Particles the filter holds.
    pub particles: usize,
    /// Capacity the buffers are allocated for (`set_particle_count` may go up to it);
    /// absent means `particles`.
    pub max_particles: Option<usize>,
    pub action: ActionConfig,
    /// Beam selection and tempering here; build the field from the same section.
    pub sensor: SensorConfig,
    /// Resample when the effective sample size falls below this fraction of the count.
    pub resample_ess_fraction: f64,
    /// Threads for the sensor model (1: none spawned). Results do not depend on it.
    pub threads: usize,
    /// Fewer particles than this are scored on the calling thread alone.
    pub parallel_min_particles: usize,
}

impl Default for FilterConfig {
    fn default() -> Self {
        Self {
            particles: 1000,
            max_particles: None,
            action: ActionConfig::default(),
            sensor: SensorConfig::default(),
            resample_ess_fraction: 0.5,
            threads: 1,
            parallel_min_particles: 2000,
        }
    }
}

impl FilterConfig {
    /// The buffer capacity: `max_particles`, or `particles` when absent.
    pub fn capacity(&self) -> usize {
        self.max_particles.unwrap_or(self.particles)
    }
}

/// The most particles a filter may hold. Each costs about 60 bytes of state, and an update
/// scores every one against the scan: at this many an update takes seconds, which no
/// robot waits for. A larger filter needs this constant raised and a rebuild.
pub const MAX_FILTER_PARTICLES: usize = 1_000_000;

impl Validate for FilterConfig {
    fn validate(&self) -> Result<(), Invalid> {
        if self.capacity() > MAX_FILTER_PARTICLES {
            let message = format!(
                "at most {MAX_FILTER_PARTICLES} particles (MAX_FILTER_PARTICLES), got {}",
                self.capacity()
            );
            let key = if self.max_particles.is_some() {
                "max_particles"
            } else {
                "particles"
            };
            return Err(Invalid::new(key, message));
        }
        if self.particles == 0 || self.capacity() < self.particles {
            let message = format!(
                "must be at least 1 and at most max_particles ({}), got {}",
                self.capacity(),
                self.particles
            );
            return Err(Invalid::new("particles", message));
        }
        within(
            "resample_ess_fraction",
            self.resample_ess_fraction,
            0.0,
            1.0,
        )?;
        if self.threads == 0 {
            return Err(Invalid::new("threads", "must be at least 1"));
        }
        self.action.validate().map_err(|e| e.within("action"))?;
        self.sensor.validate().map_err(|e| e.within("sensor"))
    }
}

/// What one [`ParticleFilter::update`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpdateReport {
    /// Beams scored per particle (after range checks, stride and `max_beams`).
    pub beams_used: usize,
    /// Effective sample size after the update.
    pub effective_sample_size: f64,
}

/// Adds `scale * scan log-likelihood` of each particle to `out`, on `config.threads`
/// threads for large sets.
fn accumulate_scores(
    config: &FilterConfig,
    particles: &[[f64; 3]],
    beams: &Beams,
    field: &LikelihoodField,
    scale: f64,
    out: &mut [f64],
) {
    let n = particles.len();
    let threads = config.threads.min(n);
    if threads <= 1 || n < config.parallel_min_particles {
        field.accumulate(particles, beams, scale, out);
        return;
    }
    // Fixed chunks; each particle's score is computed alone, so the result is the same
    // for any thread count.
    let chunk = n.div_ceil(threads);
    std::thread::scope(|s| {
        let mut parts = particles.chunks(chunk).zip(out.chunks_mut(chunk));
        let first = parts.next();
        for (p, lw) in parts {
            s.spawn(move || field.accumulate(p, beams, scale, lw));
        }
        if let Some((p, lw)) = first {
            field.accumulate(p, beams, scale, lw);
        }
    });
}

/// Monte-Carlo localization over an occupancy grid's likelihood field.
#[derive(Debug, Clone)]
pub struct ParticleFilter {
    config: FilterConfig,
    rng: Rng,
    particles: Vec<[f64; 3]>,
    next: Vec<[f64; 3]>,
    log_w: Vec<f64>,
    w: Vec<f64>,
    idx: Vec<usize>,
    beams: Beams,
    beams_used: usize,
}

impl ParticleFilter {
    /// A filter with every buffer allocated; all particles at the origin until
    /// [`Self::init_at`].
    pub fn new(config: FilterConfig, seed: u64) -> Result<Self, Invalid> {
        config.validate()?;
        let (n, cap) = (config.particles, config.capacity());
        let buf = |fill: [f64; 3]| {
            let mut v = Vec::with_capacity(cap);
            v.resize(n, fill);
            v
        };
        let (particles, next) = (buf([0.0; 3]), buf([0.0; 3]));
        let mut log_w = Vec::with_capacity(cap);
        log_w.resize(n, -(n as f64).ln());
        let mut w = Vec::with_capacity(cap);
        w.resize(n, 1.0 / n as f64);
        let mut idx = Vec::with_capacity(cap);
        idx.resize(n, 0);
        Ok(Self {
            config,
            rng: Rng::new(seed),
            particles,
            next,
            log_w,
            w,
            idx,
            beams: Beams::new(),
            beams_used: 0,
        })
    }

    /// Draws the particles around `pose` with per-axis standard deviations `spread`
    /// ([m, m, rad]), equally weighted.
    pub fn init_at(&mut self, pose: [f64; 3], spread: [f64; 3]) {
        for p in &mut self.particles {
            *p = [
                pose[0] + spread[0] * self.rng.normal(),
                pose[1] + spread[1] * self.rng.normal(),
                mbot_runtime::geometry::wrap_angle(pose[2] + spread[2] * self.rng.normal()),
            ];
        }
        self.set_uniform();
    }

    fn set_uniform(&mut self) {
        let n = self.particles.len();
        self.log_w.fill(-(n as f64).ln());
        self.w.fill(1.0 / n as f64);
    }

    /// Moves every particle by the motion between two odometry poses, sampled from the
    /// action model.
    pub fn predict(&mut self, odometry_before: [f64; 3], odometry_after: [f64; 3]) {
        let m = Motion::between(odometry_before, odometry_after);
        let std = motion_std(&self.config.action, &m);
        for p in &mut self.particles {
            *p = sample_motion(*p, &m, &std, &mut self.rng);
        }
    }

    /// Weighs the particles by a scan (beams in the robot frame, LIDAR at the robot's
    /// centre) against `field`, which should be built from the same `sensor` config.
    pub fn update(&mut self, scan: &LidarScan, field: &LikelihoodField) -> UpdateReport {
        self.update_moving(scan, field, [0.0; 3])
    }

    /// [`Self::update`] for a scan taken while the robot moved by `motion` (x m, y m,
    /// theta rad, in the frame of the scan's first beam; the odometry's change over the
    /// scan): the particles stay poses at the first beam.
    pub fn update_moving(
        &mut self,
        scan: &LidarScan,
        field: &LikelihoodField,
        motion: [f64; 3],
    ) -> UpdateReport {
        self.beams_used = self.beams.load_moving(scan, &self.config.sensor, motion);
        if self.beams_used > 0 {
            self.score(field);
            normalize_log_weights(&mut self.log_w, &mut self.w);
        }
        UpdateReport {
            beams_used: self.beams_used,
            effective_sample_size: self.effective_sample_size(),
        }
    }

    fn score(&mut self, field: &LikelihoodField) {
        let scale = self.config.sensor.log_likelihood_scale;
        accumulate_scores(
            &self.config,
            &self.particles,
            &self.beams,
            field,
            scale,
            &mut self.log_w,
        );
    }

    /// Scores the particles against a scan without touching their weights: `out[i]`
    /// becomes particle i's unscaled scan log-likelihood (the sum over the beams used; 0
    /// when no beam is usable). `out` needs at least [`Self::len`] entries. Returns the beams
    /// used. With [`Self::reweight`], a caller can temper or cap the scores first.
    pub fn score_scan(
        &mut self,
        scan: &LidarScan,
        field: &LikelihoodField,
        motion: [f64; 3],
        out: &mut [f64],
    ) -> usize {
        self.beams_used = self.beams.load_moving(scan, &self.config.sensor, motion);
        let out = &mut out[..self.particles.len()];
        out.fill(0.0);
        if self.beams_used > 0 {
            accumulate_scores(&self.config, &self.particles, &self.beams, field, 1.0, out);
        }
        self.beams_used
    }

    /// Adds `increments[i]` to particle i's log weight and normalizes. Returns the log of
    /// the previous weights' mean of `exp(increments)`: the log-likelihood of the
    /// observation under the filter's prediction (NaN when every weight became zero, after
    /// which they are uniform).
    pub fn reweight(&mut self, increments: &[f64]) -> f64 {
        for (lw, &d) in self.log_w.iter_mut().zip(increments) {
            *lw += d;
        }
        normalize_log_weights(&mut self.log_w, &mut self.w)
    }

    /// Resamples (systematic) when the effective sample size is below
    /// `resample_ess_fraction` of the count; true if it did.
    pub fn resample_if_needed(&mut self) -> bool {
        let n = self.particles.len();
        let due = self.effective_sample_size() < self.config.resample_ess_fraction * n as f64;
        if due {
            self.resample_to(n);
        }
        due
    }

    /// Systematic resampling to `m` particles (m <= capacity), weights uniform after.
    fn resample_to(&mut self, m: usize) {
        let u = self.rng.uniform();
        self.idx.resize(m, 0);
        systematic_resample(&self.w, u, &mut self.idx);
        self.next.clear();
        let particles = &self.particles;
        self.next.extend(self.idx.iter().map(|&i| particles[i]));
        std::mem::swap(&mut self.particles, &mut self.next);
        self.log_w.resize(m, 0.0);
        self.w.resize(m, 0.0);
        self.set_uniform();
    }

    /// Changes the particle count (1..=capacity) by resampling to it now.
    pub fn set_particle_count(&mut self, m: usize) -> Result<(), Invalid> {
        if m == 0 || m > self.config.capacity() {
            return Err(Invalid::new(
                "particles",
                format!("must be in 1..={}, got {m}", self.capacity()),
            ));
        }
        self.resample_to(m);
        Ok(())
    }

    /// Keeps the first `keep` particles (after a resampling they are a fair sample of the
    /// filter's belief) and appends `m - keep` new ones from `pose(i, rng)`; all equally
    /// weighted after. `keep` is clamped to the current count, `m` to 1..=capacity.
    pub fn replace_tail(
        &mut self,
        keep: usize,
        m: usize,
        mut pose: impl FnMut(usize, &mut Rng) -> [f64; 3],
    ) {
        let m = m.clamp(1, self.config.capacity());
        let keep = keep.min(self.particles.len()).min(m);
        self.particles.truncate(keep);
        for i in keep..m {
            let p = pose(i, &mut self.rng);
            self.particles
                .push([p[0], p[1], mbot_runtime::geometry::wrap_angle(p[2])]);
        }
        self.log_w.resize(m, 0.0);
        self.w.resize(m, 0.0);
        self.set_uniform();
    }

    /// The particles, to move them in place (roughening, injection); the weights stay.
    pub fn particles_mut(&mut self) -> &mut [[f64; 3]] {
        &mut self.particles
    }

    /// Particles held now.
    pub fn len(&self) -> usize {
        self.particles.len()
    }

    /// Never true: a filter holds at least one particle.
    pub fn is_empty(&self) -> bool {
        self.particles.is_empty()
    }

    /// The most particles the buffers hold without allocating.
    pub fn capacity(&self) -> usize {
        self.config.capacity()
    }

    /// The weighted mean pose, theta by circular mean.
    pub fn estimate(&self) -> [f64; 3] {
        let (mut x, mut y) = (0.0, 0.0);
        for (p, &w) in self.particles.iter().zip(&self.w) {
            x += w * p[0];
            y += w * p[1];
        }
        [
            x,
            y,
            circular_mean(self.particles.iter().map(|p| p[2]), &self.w),
        ]
    }

    /// Kish's effective sample size of the current weights.
    pub fn effective_sample_size(&self) -> f64 {
        effective_sample_size(&self.w)
    }

    /// The particles as [x, y, theta].
    pub fn particles(&self) -> &[[f64; 3]] {
        &self.particles
    }

    /// Normalized weights, one per particle.
    pub fn weights(&self) -> &[f64] {
        &self.w
    }

    /// Normalized log weights, one per particle.
    pub fn log_weights(&self) -> &[f64] {
        &self.log_w
    }

    /// Beams the last update scored per particle.
    pub fn beams_used(&self) -> usize {
        self.beams_used
    }

    /// The beams of the last update, robot frame.
    pub fn beams(&self) -> &Beams {
        &self.beams
    }

    pub fn config(&self) -> &FilterConfig {
        &self.config
    }

    /// Writes the particles (every k-th if there are more than the message holds) to the
    /// wire type, in place.
    pub fn write_particles(&self, stamp_ns: u64, out: &mut Particles) {
        let n = self.particles.len();
        let stride = n.div_ceil(MAX_PARTICLES);
        let mut count = 0;
        for (slot, (p, &w)) in out
            .particles
            .iter_mut()
            .zip(self.particles.iter().zip(&self.w).step_by(stride))
        {
            *slot = Particle {
                x_m: p[0] as f32,
                y_m: p[1] as f32,
                theta_rad: p[2] as f32,
                weight: w as f32,
            };
            count += 1;
        }
        out.stamp_ns = stamp_ns;
        out.particle_count = count;
        out.filter_count = n as u32;
    }
}
