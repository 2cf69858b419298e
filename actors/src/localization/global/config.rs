//! Global localization's settings: every key defaulted, unknown keys refused (the check of
//! their values before a localizer starts is in `check.rs`).

use crate::localization::action::ActionConfig;
use crate::localization::field::SensorConfig;
use crate::localization::filter::FilterConfig;
use serde::Deserialize;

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
    /// At most this fraction of the beams, cast from the estimate, may pass through a
    /// mapped wall (see `crossing`).
    pub max_wall_crossing_fraction: f64,
    /// For this many scans in a row.
    pub updates: u32,
}

impl Default for ConvergenceConfig {
    fn default() -> Self {
        Self {
            max_position_spread_m: 0.1,
            max_heading_spread_rad: 0.1,
            max_wall_crossing_fraction: 0.02,
            updates: 3,
        }
    }
}

/// The check for other places that fit as well, before convergence (`[ambiguity]`, see
/// `rivals`).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AmbiguityConfig {
    pub enabled: bool,
    /// Spacing of the positions the scan is scored at over the free space (m).
    pub grid_m: f64,
    /// Headings scored at each position.
    pub headings: usize,
    /// Every k-th beam scores the lattice (all of them score the refined poses).
    pub coarse_beam_stride: usize,
    /// The best this many distinct poses of the lattice are refined.
    pub candidates: usize,
    /// Poses at least this far apart in position, or in heading, are distinct places.
    pub min_separation_m: f64,
    pub min_separation_rad: f64,
    /// A place whose refined fit is within this of the cluster's (mean beam
    /// log-likelihood) fits as well: a rival.
    pub margin_per_beam: f64,
    /// Evidence (the filter's tempered log-likelihood ratio, summed over scans) that drops
    /// a rival or, against the cluster, moves the cluster to it.
    pub decide_log_ratio: f64,
    /// A scan's difference in fit (mean beam log-likelihood) within this is no evidence.
    pub tolerance_per_beam: f64,
}

impl Default for AmbiguityConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            grid_m: 0.2,
            headings: 72,
            coarse_beam_stride: 4,
            candidates: 16,
            min_separation_m: 0.3,
            min_separation_rad: 0.3,
            margin_per_beam: 0.05,
            decide_log_ratio: 5.0,
            tolerance_per_beam: 0.005,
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
    /// More than this fraction of the beams passing through mapped walls, on average over
    /// the scans since the cloud was last tight (rate `wall_crossing_rate` per scan), is a
    /// poor match. A look-alike place shows a few such beams most of the time; the right
    /// one shows them only now and then.
    pub max_wall_crossing_fraction: f64,
    pub wall_crossing_rate: f64,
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
            max_wall_crossing_fraction: 0.015,
            wall_crossing_rate: 0.2,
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
    pub ambiguity: AmbiguityConfig,
    pub action: ActionConfig,
    pub sensor: SensorConfig,
    /// A beam passing through a wall closer than this to its end point does not count as
    /// crossing it (the estimate's own error, grazing beams) (m).
    pub wall_crossing_margin_m: f64,
    /// A beam crosses a wall only when it runs this far through occupied cells (m).
    pub wall_crossing_depth_m: f64,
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
            ambiguity: AmbiguityConfig::default(),
            action: ActionConfig::default(),
            sensor: SensorConfig::default(),
            wall_crossing_margin_m: 0.2,
            wall_crossing_depth_m: 0.05,
            threads: 1,
            parallel_min_particles: 2000,
        }
    }
}

impl GlobalConfig {
    pub(super) fn filter_config(&self, particles: usize) -> FilterConfig {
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
