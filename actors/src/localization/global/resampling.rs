//! Preparing the next scan's particles: resampling to the KLD count, random injection
//! when the match gets worse, and roughening while searching.

use super::{GlobalLocalizer, GlobalState};
use mbot_runtime::geometry::wrap_angle;
use std::f64::consts::PI;

/// Particles the KLD bound asks for, for k occupied bins.
pub fn kld_particles(k: usize, epsilon: f64, z_quantile: f64) -> f64 {
    if k < 2 {
        return 1.0;
    }
    let k1 = (k - 1) as f64;
    let a = 2.0 / (9.0 * k1);
    k1 / (2.0 * epsilon) * (1.0 - a + a.sqrt() * z_quantile).powi(3)
}

impl GlobalLocalizer {
    /// Resamples (to the KLD count), injects and roughens when due; returns how many
    /// particles were injected.
    pub(super) fn prepare_next(&mut self, spread: (f64, f64), plain: bool) -> usize {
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
            p[2] = wrap_angle(p[2] + st * rng.normal());
        }
    }
}
