//! Timing statistics of an executor, recorded without allocating, and the one percentile
//! rule every benchmark and scenario report uses.
//!
//! The executor's histograms answer percentiles to 1% within fixed memory; [`percentile`]
//! answers them exactly over a sorted set of samples, for benchmarks and reports that keep
//! every sample anyway.

use crate::msg::{write_name, ExecutorStats, TriggerKind};
use hdrhistogram::Histogram;

/// Highest value a histogram holds; larger ones saturate (10 s).
const MAX_TRACKED_NS: u64 = 10_000_000_000;

/// Run time and lateness of one executor over a reporting window, plus running totals.
pub struct ExecutorTimer {
    stats: ExecutorStats,
    run_ns: Histogram<u64>,
    late_ns: Histogram<u64>,
    window_start_ns: u64,
}

impl ExecutorTimer {
    pub fn new(name: &str, trigger: TriggerKind, period_ns: u64, actor_count: usize) -> Self {
        let mut stats = ExecutorStats {
            trigger: trigger as u32,
            period_ns,
            actor_count: actor_count as u32,
            core: -1,
            ..ExecutorStats::default()
        };
        write_name(&mut stats.name, name);
        // Two significant digits: 1% resolution, a few kB of counters allocated here, once.
        let hist = || Histogram::new_with_bounds(1, MAX_TRACKED_NS, 2).expect("valid bounds");
        Self {
            stats,
            run_ns: hist(),
            late_ns: hist(),
            window_start_ns: 0,
        }
    }

    pub fn set_rt(&mut self, fifo: bool, core: Option<usize>) {
        self.stats.fifo = u32::from(fifo);
        self.stats.core = core.map_or(-1, |c| c as i32);
    }

    pub fn start_window(&mut self, now_ns: u64) {
        self.window_start_ns = now_ns;
    }

    /// Records one run.
    pub fn record(&mut self, late_ns: u64, run_ns: u64) {
        self.run_ns.saturating_record(run_ns.max(1));
        self.late_ns.saturating_record(late_ns.max(1));
        self.stats.total_ticks += 1;
        self.stats.window_ticks += 1;
        self.stats.late_max_total_ns = self.stats.late_max_total_ns.max(late_ns);
        self.stats.run_total_ns += run_ns;
    }

    pub fn record_missed(&mut self, deadlines: u64) {
        self.stats.total_missed += deadlines;
    }

    pub fn record_failure(&mut self) {
        self.stats.total_failures += 1;
    }

    pub fn record_restart(&mut self) {
        self.stats.total_restarts += 1;
    }

    pub fn totals(&self) -> &ExecutorStats {
        &self.stats
    }

    /// Fills `out` with the window's figures and starts a new window.
    pub fn finish_window(&mut self, now_ns: u64, out: &mut ExecutorStats) {
        let s = &mut self.stats;
        s.stamp_ns = now_ns;
        s.window_ns = now_ns.saturating_sub(self.window_start_ns);
        let any = s.window_ticks > 0;
        let q = |h: &Histogram<u64>, q: f64| if any { h.value_at_quantile(q) } else { 0 };
        s.run_p50_ns = q(&self.run_ns, 0.5);
        s.run_p99_ns = q(&self.run_ns, 0.99);
        s.run_max_ns = if any { self.run_ns.max() } else { 0 };
        s.late_p50_ns = q(&self.late_ns, 0.5);
        s.late_p99_ns = q(&self.late_ns, 0.99);
        s.late_max_ns = if any { self.late_ns.max() } else { 0 };
        *out = *s;
        s.window_ticks = 0;
        self.run_ns.reset();
        self.late_ns.reset();
        self.window_start_ns = now_ns;
    }
}

/// The nearest-rank percentile `q` (0..=1) of `sorted` (ascending): the smallest sample
/// with at least a fraction `q` of the samples at or below it. No interpolation, so it is
/// always a measured value; `None` for an empty set. The median of an even count is the
/// lower middle sample.
pub fn percentile<T: Copy>(sorted: &[T], q: f64) -> Option<T> {
    if sorted.is_empty() {
        return None;
    }
    let rank = (q * sorted.len() as f64).ceil() as usize;
    Some(sorted[rank.clamp(1, sorted.len()) - 1])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn window_percentiles_and_totals() {
        let mut t = ExecutorTimer::new("control", TriggerKind::FixedRate, 20_000_000, 3);
        t.start_window(0);
        for i in 1..=100u64 {
            t.record(i * 1_000, 50_000);
        }
        t.record_missed(2);
        let mut out = ExecutorStats::default();
        t.finish_window(1_000_000_000, &mut out);
        assert_eq!(out.name(), "control");
        assert_eq!(out.window_ticks, 100);
        assert_eq!(out.total_ticks, 100);
        assert_eq!(out.total_missed, 2);
        assert_eq!(out.window_ns, 1_000_000_000);
        // 1% resolution: p50 of 1..=100 us is 50 us, p99 is 99 us.
        assert!(
            (49_500..=50_500).contains(&out.late_p50_ns),
            "{}",
            out.late_p50_ns
        );
        assert!(
            (98_000..=100_000).contains(&out.late_p99_ns),
            "{}",
            out.late_p99_ns
        );
        assert!((99_000..=101_000).contains(&out.late_max_ns));
        // The next window starts empty, the totals carry on.
        t.finish_window(2_000_000_000, &mut out);
        assert_eq!(out.window_ticks, 0);
        assert_eq!(out.late_p99_ns, 0);
        assert_eq!(out.total_ticks, 100);
        assert_eq!(out.late_max_total_ns, 100_000);
    }

    #[test]
    fn nearest_rank_percentiles_are_measured_values() {
        let v: Vec<u64> = (1..=1000).collect();
        let at = |q| percentile(&v, q).unwrap();
        assert_eq!(
            (at(0.0), at(0.5), at(0.99), at(0.999), at(1.0)),
            (1, 500, 990, 999, 1000)
        );
        let ten = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0];
        assert_eq!(percentile(&ten, 0.5), Some(5.0));
        assert_eq!(percentile(&ten, 0.95), Some(10.0));
        assert_eq!(percentile(&[7u64], 0.99), Some(7));
        assert_eq!(percentile::<f64>(&[], 0.5), None);
    }
}
