//! Axis ranges with nice tick steps (1, 2 or 5 x 10^k), widened to whole steps so every
//! point lies inside, and their labels.

/// An axis from `min` to `max` with a tick every `step`; `min` and `max` are whole steps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Axis {
    pub min: f64,
    pub max: f64,
    pub step: f64,
}

impl Axis {
    /// The axis over [lo, hi] with about `target_ticks` intervals. A single value gets room
    /// around it (up to 1 when it is 0). The bounds must be finite.
    pub fn nice(lo: f64, hi: f64, target_ticks: usize) -> Axis {
        let (mut lo, mut hi) = (lo.min(hi), lo.max(hi));
        if hi - lo <= f64::EPSILON * hi.abs().max(lo.abs()) {
            if lo == 0.0 {
                hi = 1.0;
            } else {
                let pad = 0.1 * lo.abs();
                (lo, hi) = (lo - pad, hi + pad);
            }
        }
        let step = nice_step((hi - lo) / target_ticks.max(1) as f64);
        Axis {
            min: (lo / step).floor() * step,
            max: (hi / step).ceil() * step,
            step,
        }
    }

    /// The tick values from `min` to `max`.
    pub fn ticks(&self) -> Vec<f64> {
        let first = (self.min / self.step).round();
        let n = ((self.max - self.min) / self.step).round() as i64;
        (0..=n)
            .map(|i| {
                let v = (first + i as f64) * self.step;
                // No "-0": a tick at zero computed as -1e-17.
                if v.abs() < self.step * 1e-6 {
                    0.0
                } else {
                    v
                }
            })
            .collect()
    }

    /// A tick's label, with as many decimals as the step needs.
    pub fn label(&self, v: f64) -> String {
        let decimals = (-self.step.log10().floor()).max(0.0) as usize;
        let v = if v.abs() < self.step * 1e-6 { 0.0 } else { v };
        format!("{v:.decimals$}")
    }

    /// Where `v` falls between `min` (0) and `max` (1).
    pub fn fraction(&self, v: f64) -> f64 {
        (v - self.min) / (self.max - self.min)
    }
}

/// The smallest 1, 2 or 5 x 10^k at least `raw`.
fn nice_step(raw: f64) -> f64 {
    let magnitude = 10f64.powf(raw.log10().floor());
    let mantissa = raw / magnitude;
    let nice = if mantissa <= 1.0 + 1e-9 {
        1.0
    } else if mantissa <= 2.0 + 1e-9 {
        2.0
    } else if mantissa <= 5.0 + 1e-9 {
        5.0
    } else {
        10.0
    };
    nice * magnitude
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_are_one_two_or_five_times_a_power_of_ten() {
        assert_eq!(nice_step(0.8), 1.0);
        assert_eq!(nice_step(1.3), 2.0);
        assert_eq!(nice_step(3.0), 5.0);
        assert_eq!(nice_step(7.0), 10.0);
        assert!((nice_step(0.013) - 0.02).abs() < 1e-15);
        assert_eq!(nice_step(420.0), 500.0);
    }

    #[test]
    fn the_axis_covers_every_value_in_whole_steps() {
        let a = Axis::nice(0.013, 0.087, 5);
        assert!((a.step - 0.02).abs() < 1e-15);
        assert!(a.min <= 0.013 && a.max >= 0.087, "{a:?}");
        assert!(
            (a.min - 0.0).abs() < 1e-12 && (a.max - 0.1).abs() < 1e-12,
            "{a:?}"
        );
        let labels: Vec<String> = a.ticks().iter().map(|&v| a.label(v)).collect();
        assert_eq!(labels, ["0.00", "0.02", "0.04", "0.06", "0.08", "0.10"]);
        let b = Axis::nice(-3.2, 118.0, 8);
        assert_eq!((b.min, b.max, b.step), (-20.0, 120.0, 20.0));
        assert_eq!(b.label(-20.0), "-20");
        assert_eq!(b.ticks().len(), 8);
    }

    #[test]
    fn a_single_value_gets_room_and_zero_is_never_negative() {
        let a = Axis::nice(0.0, 0.0, 5);
        assert_eq!((a.min, a.max), (0.0, 1.0));
        let b = Axis::nice(2.0, 2.0, 4);
        assert!(b.min < 2.0 && b.max > 2.0, "{b:?}");
        let c = Axis::nice(-0.3, 0.3, 6);
        assert!(c.ticks().contains(&0.0));
        assert!(c.ticks().iter().all(|&v| c.label(v) != "-0.0"));
    }
}
