//! One scan's update: scoring it, tempering its weight so no single scan collapses the
//! belief, and the weighted mean and spread the state follows.

use super::super::crossing::wall_crossings;
use super::{GlobalLocalizer, GlobalMethod, GlobalReport, GlobalState};
use mbot_runtime::msg::LidarScan;

impl GlobalLocalizer {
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
    pub(super) fn moments(&self) -> ([f64; 3], (f64, f64)) {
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
}
