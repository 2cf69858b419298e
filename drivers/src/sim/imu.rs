//! The gyro and the bumps that kick the heading.

use super::config::{BumpConfig, GyroConfig};
use mbot_runtime::duration::saturating_ns_from_s;
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, Exp, Normal};

/// A z gyro sampled every physics step, and the firmware's yaw that integrates it.
#[derive(Debug)]
pub(crate) struct Gyro {
    bias_radps: f64,
    noise: Option<Normal<f64>>,
    rng: StdRng,
    /// The latest sample.
    pub rate_radps: f64,
    /// The integrated samples, wrapped to (-pi, pi].
    pub yaw_rad: f64,
}

impl Gyro {
    pub fn new(config: &GyroConfig, seed: u64) -> Self {
        Self {
            bias_radps: config.bias_radps,
            noise: (config.noise_radps > 0.0)
                .then(|| Normal::new(0.0, config.noise_radps).expect("checked std dev")),
            rng: StdRng::seed_from_u64(seed),
            rate_radps: 0.0,
            yaw_rad: 0.0,
        }
    }

    /// Samples the true yaw rate and integrates the sample over `dt_s`.
    pub fn sample(&mut self, true_rate_radps: f64, dt_s: f64) {
        let noise = match &self.noise {
            Some(n) => n.sample(&mut self.rng),
            None => 0.0,
        };
        self.rate_radps = true_rate_radps + self.bias_radps + noise;
        self.yaw_rad = mbot_runtime::geometry::wrap_angle(self.yaw_rad + self.rate_radps * dt_s);
    }
}

/// Scheduled and random bumps: each turns the body at `kick / duration` for `duration`.
#[derive(Debug)]
pub(crate) struct Bumps {
    times_ns: Vec<u64>,
    next_given: usize,
    next_random_ns: u64,
    random: Option<Exp<f64>>,
    kick_rad: f64,
    duration_ns: u64,
    rng: StdRng,
    active_until_ns: u64,
    rate_radps: f64,
    count: u64,
}

impl Bumps {
    pub fn new(config: &BumpConfig, seed: u64) -> Self {
        let mut times_ns: Vec<u64> = config
            .times_s
            .iter()
            .map(|&t| saturating_ns_from_s(t))
            .collect();
        times_ns.sort_unstable();
        let mut bumps = Self {
            times_ns,
            next_given: 0,
            next_random_ns: u64::MAX,
            random: (config.rate_hz > 0.0).then(|| Exp::new(config.rate_hz).expect("checked rate")),
            kick_rad: config.kick_rad,
            duration_ns: saturating_ns_from_s(config.duration_s).max(1),
            rng: StdRng::seed_from_u64(seed),
            active_until_ns: 0,
            rate_radps: 0.0,
            count: 0,
        };
        bumps.next_random_ns = bumps.draw_gap(0);
        bumps
    }

    fn draw_gap(&mut self, from_ns: u64) -> u64 {
        match &self.random {
            Some(exp) => {
                from_ns.saturating_add(saturating_ns_from_s(exp.sample(&mut self.rng)) + 1)
            }
            None => u64::MAX,
        }
    }

    /// How many bumps have started.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// The extra yaw rate during the step that ends `elapsed_ns` after the start.
    pub fn rate_at(&mut self, elapsed_ns: u64) -> f64 {
        let mut start = None;
        while self
            .times_ns
            .get(self.next_given)
            .is_some_and(|&t| t < elapsed_ns)
        {
            start = Some(self.times_ns[self.next_given]);
            self.next_given += 1;
        }
        while self.next_random_ns < elapsed_ns {
            start = Some(self.next_random_ns);
            self.next_random_ns = self.draw_gap(self.next_random_ns);
        }
        if let Some(t) = start {
            // A new bump replaces one still going.
            let sign = if self.rng.random::<bool>() { 1.0 } else { -1.0 };
            self.rate_radps = sign * self.kick_rad / (self.duration_ns as f64 * 1e-9);
            self.active_until_ns = t + self.duration_ns;
            self.count += 1;
        }
        if elapsed_ns <= self.active_until_ns && self.rate_radps != 0.0 {
            self.rate_radps
        } else {
            0.0
        }
    }
}
