//! Why a global localizer cannot start: [`GlobalError`], and the check of every setting
//! before one does, so a bad value is named at start-up rather than misbehaving later.

use super::config::GlobalConfig;
use mbot_runtime::config::{Invalid, Validate};

/// A global localization that cannot start, naming what is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GlobalError {
    #[error("global localization config: {0}")]
    Config(#[from] Invalid),
    #[error(
        "the map has no free cell at least {clearance_m} m from an occupied one: nowhere to \
         look for the robot"
    )]
    NoFreeSpace { clearance_m: f64 },
}

impl Validate for GlobalConfig {
    fn validate(&self) -> Result<(), Invalid> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        let unit = |v: f64| (0.0..=1.0).contains(&v);
        let a = &self.ambiguity;
        let checks: [(bool, &'static str, &'static str); 30] = [
            (
                pos(a.grid_m) && a.headings >= 1 && a.coarse_beam_stride >= 1,
                "ambiguity.grid_m",
                "must be > 0 (and ambiguity.headings, coarse_beam_stride >= 1)",
            ),
            (
                a.candidates >= 1 && pos(a.min_separation_m) && pos(a.min_separation_rad),
                "ambiguity.candidates",
                "must be >= 1 (and min_separation_m, min_separation_rad > 0)",
            ),
            (
                a.margin_per_beam.is_finite()
                    && a.margin_per_beam >= 0.0
                    && a.tolerance_per_beam.is_finite()
                    && a.tolerance_per_beam >= 0.0
                    && pos(a.decide_log_ratio),
                "ambiguity.margin_per_beam",
                "must be >= 0 (and tolerance_per_beam >= 0, decide_log_ratio > 0)",
            ),
            (
                unit(self.convergence.max_wall_crossing_fraction),
                "convergence.max_wall_crossing_fraction",
                "must be in [0, 1]",
            ),
            (
                unit(self.lost.max_wall_crossing_fraction)
                    && self.lost.wall_crossing_rate > 0.0
                    && self.lost.wall_crossing_rate <= 1.0,
                "lost.max_wall_crossing_fraction",
                "must be in [0, 1] (and lost.wall_crossing_rate in (0, 1])",
            ),
            (
                self.wall_crossing_margin_m.is_finite()
                    && self.wall_crossing_margin_m >= 0.0
                    && self.wall_crossing_depth_m.is_finite()
                    && self.wall_crossing_depth_m >= 0.0,
                "wall_crossing_margin_m",
                "must be >= 0 (and wall_crossing_depth_m too)",
            ),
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
                return Err(Invalid::new(key, reason));
            }
        }
        Ok(())
    }
}
