//! Percentiles of a set of samples, exact (the sets are small enough to sort).

use mbot_runtime::stats::percentile;

/// Percentiles of one pooled set of nanosecond samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Summary {
    pub samples: usize,
    pub p50_ns: u64,
    pub p99_ns: u64,
    pub p999_ns: u64,
    pub max_ns: u64,
}

impl Summary {
    /// Summarizes `values_ns` (sorted in place); all zero when there are none.
    pub fn of(values_ns: &mut [u64]) -> Self {
        values_ns.sort_unstable();
        Self {
            samples: values_ns.len(),
            p50_ns: percentile(values_ns, 0.5).unwrap_or(0),
            p99_ns: percentile(values_ns, 0.99).unwrap_or(0),
            p999_ns: percentile(values_ns, 0.999).unwrap_or(0),
            max_ns: values_ns.last().copied().unwrap_or(0),
        }
    }
}

/// `a / b`, or `None` when `b` is zero (no samples).
pub fn ratio(a: u64, b: u64) -> Option<f64> {
    (b > 0).then(|| a as f64 / b as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_of_one_to_a_thousand() {
        let mut values: Vec<u64> = (1..=1000).rev().collect();
        let s = Summary::of(&mut values);
        assert_eq!(
            s,
            Summary {
                samples: 1000,
                p50_ns: 500,
                p99_ns: 990,
                p999_ns: 999,
                max_ns: 1000
            }
        );
    }

    #[test]
    fn small_and_empty_sets() {
        assert_eq!(Summary::of(&mut []), Summary::default());
        let s = Summary::of(&mut [7]);
        assert_eq!((s.p50_ns, s.p99_ns, s.p999_ns, s.max_ns), (7, 7, 7, 7));
        // With ten samples p99 and p99.9 are the largest one.
        let s = Summary::of(&mut [10, 1, 9, 2, 8, 3, 7, 4, 6, 5]);
        assert_eq!((s.p50_ns, s.p99_ns, s.p999_ns), (5, 10, 10));
    }

    #[test]
    fn ratio_guards_zero() {
        assert_eq!(ratio(3, 2), Some(1.5));
        assert_eq!(ratio(3, 0), None);
    }
}
