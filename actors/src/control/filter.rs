//! First-order low-pass filter, discretized for a fixed step.

/// y += alpha (x - y), alpha = dt / (tau + dt): the seed's filters with time step `dt_s` and
/// time constant `tau_s`. A time constant of 0 passes the input through.
#[derive(Debug, Clone, PartialEq)]
pub struct LowPass {
    alpha: f64,
    value: f64,
}

impl LowPass {
    pub fn new(tau_s: f64, dt_s: f64) -> Self {
        let alpha = if tau_s <= 0.0 {
            1.0
        } else {
            dt_s / (tau_s + dt_s)
        };
        Self { alpha, value: 0.0 }
    }

    pub fn filter(&mut self, x: f64) -> f64 {
        self.value += self.alpha * (x - self.value);
        self.value
    }

    pub fn value(&self) -> f64 {
        self.value
    }

    /// Jumps the output to `value` (a bypass or a reset).
    pub fn reset(&mut self, value: f64) {
        self.value = value;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn step_response_reaches_63_percent_after_one_time_constant() {
        let mut f = LowPass::new(0.5, 0.02);
        let mut y = 0.0;
        for _ in 0..25 {
            y = f.filter(1.0);
        }
        // Discrete: 1 - (1 - 0.02/0.52)^25 = 0.6249; the continuous filter gives 0.632.
        assert!((y - 0.6249).abs() < 1e-3, "{y}");
        for _ in 0..500 {
            y = f.filter(1.0);
        }
        assert!((y - 1.0).abs() < 1e-6);
    }

    #[test]
    fn zero_time_constant_passes_through() {
        let mut f = LowPass::new(0.0, 0.02);
        assert_eq!(f.filter(3.5), 3.5);
    }
}
