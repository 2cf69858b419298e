//! A topic's sample rate over a sliding window of arrival times.

use std::collections::VecDeque;

/// Samples of one topic as they arrived at the monitor, counted per poll.
#[derive(Debug, Clone)]
pub struct TopicRate {
    pub name: &'static str,
    /// (arrival time, samples taken at that poll), oldest first, none older than the window.
    arrivals: VecDeque<(u64, u32)>,
    /// When the last sample arrived (a sample held for late joiners counts as arriving at
    /// attach time: it was published before, no one knows when).
    last_ns: Option<u64>,
}

impl TopicRate {
    pub fn new(name: &'static str) -> Self {
        Self {
            name,
            arrivals: VecDeque::new(),
            last_ns: None,
        }
    }

    /// `count` samples taken from the queue at `now_ns`.
    pub fn record(&mut self, count: u32, now_ns: u64, window_ns: u64) {
        if count == 0 {
            return;
        }
        self.arrivals.push_back((now_ns, count));
        self.last_ns = Some(now_ns);
        self.forget_before(now_ns.saturating_sub(window_ns));
    }

    /// Samples found queued when the monitor attached (a topic's history): seen, but not
    /// published within the window.
    pub fn record_history(&mut self, count: u32, now_ns: u64) {
        if count > 0 {
            self.last_ns = Some(now_ns);
        }
    }

    fn forget_before(&mut self, oldest_ns: u64) {
        while self.arrivals.front().is_some_and(|&(t, _)| t <= oldest_ns) {
            self.arrivals.pop_front();
        }
    }

    /// Samples per second over the window ending at `now_ns`, or over the time since
    /// `attached_ns` while the monitor has watched for less than a window.
    pub fn rate_hz(&self, now_ns: u64, attached_ns: u64, window_ns: u64) -> f64 {
        let span_ns = window_ns.min(now_ns.saturating_sub(attached_ns));
        if span_ns == 0 {
            return 0.0;
        }
        let oldest_ns = now_ns - span_ns;
        let count: u64 = self
            .arrivals
            .iter()
            .filter(|&&(t, _)| t > oldest_ns && t <= now_ns)
            .map(|&(_, n)| u64::from(n))
            .sum();
        count as f64 * 1e9 / span_ns as f64
    }

    /// Seconds since the last sample, if one was ever seen.
    pub fn age_s(&self, now_ns: u64) -> Option<f64> {
        self.last_ns.map(|t| now_ns.saturating_sub(t) as f64 / 1e9)
    }

    /// A topic that published once but nothing within the window.
    pub fn is_quiet(&self, now_ns: u64, window_ns: u64) -> bool {
        self.last_ns
            .is_some_and(|t| now_ns.saturating_sub(t) >= window_ns)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: u64 = 1_000_000_000;
    const MS: u64 = 1_000_000;

    #[test]
    fn the_rate_counts_the_samples_inside_the_window() {
        let mut r = TopicRate::new("scan");
        let window = 2 * S;
        // 50 Hz polled every 100 ms: 5 samples per poll, from attach (t = 0) to 3 s.
        for poll in 1..=30 {
            r.record(5, poll * 100 * MS, window);
        }
        assert!((r.rate_hz(3 * S, 0, window) - 50.0).abs() < 1e-9);
        // Less than a window since attach: over the time watched.
        let mut young = TopicRate::new("scan");
        young.record(4, 500 * MS, window);
        assert!((young.rate_hz(500 * MS, 0, window) - 8.0).abs() < 1e-9);
        // The polls older than the window were forgotten: 20 polls are kept.
        assert_eq!(r.arrivals.len(), 20);
    }

    #[test]
    fn a_topic_gone_quiet_shows_zero_and_quiet() {
        let mut r = TopicRate::new("pose");
        let window = 2 * S;
        r.record(10, S, window);
        assert!(!r.is_quiet(S + 100 * MS, window));
        assert!(r.rate_hz(2 * S, 0, window) > 0.0);
        let later = 5 * S;
        assert_eq!(r.rate_hz(later, 0, window), 0.0);
        assert!(r.is_quiet(later, window));
        assert!((r.age_s(later).unwrap() - 4.0).abs() < 1e-9);
    }

    #[test]
    fn history_is_seen_but_not_a_rate() {
        let mut r = TopicRate::new("map");
        assert_eq!(r.age_s(0), None);
        assert!(!r.is_quiet(10 * S, S));
        r.record_history(1, 0);
        assert_eq!(r.rate_hz(S, 0, 2 * S), 0.0);
        assert_eq!(r.age_s(S), Some(1.0));
    }
}
