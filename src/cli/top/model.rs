//! What `mbot monitor top` knows of a daemon: plain data updated from samples, with the
//! times they arrived on CLOCK_MONOTONIC. Nothing here touches the bus or the terminal.

use super::minimap::MiniMap;
use super::rates::TopicRate;
use mbot_runtime::msg::{ExecutorStats, ExplorationStatus, LocalizationStatus, Pose2D};
use mbot_runtime::topics;
use std::collections::BTreeMap;

/// Coarse cells on the longer side of the map the model keeps: more than a terminal shows.
pub const MINI_MAP_MAX_SIDE: usize = 160;

/// A value and when it arrived.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Seen<T> {
    pub value: T,
    pub received_ns: u64,
}

impl<T> Seen<T> {
    pub fn age_s(&self, now_ns: u64) -> f64 {
        now_ns.saturating_sub(self.received_ns) as f64 / 1e9
    }
}

/// Whether the daemon's process runs, as discovery last said.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DaemonProcess {
    Running { pid: i32 },
    Gone,
}

/// Everything shown, updated from samples as they arrive.
#[derive(Debug, Clone)]
pub struct Model {
    pub robot: String,
    pub attached_ns: u64,
    /// Length of the sliding window rates are counted over.
    pub window_ns: u64,
    pub daemon: DaemonProcess,
    pub executors: BTreeMap<String, Seen<ExecutorStats>>,
    /// One per topic of [`topics::ALL`], in its order.
    pub topics: Vec<TopicRate>,
    pub pose: Option<Seen<Pose2D>>,
    pub localization: Option<Seen<LocalizationStatus>>,
    pub exploration: Option<Seen<ExplorationStatus>>,
    pub map: Option<Seen<MiniMap>>,
    /// Why the last map sample could not be shown.
    pub map_problem: Option<String>,
}

impl Model {
    pub fn new(robot: &str, daemon: DaemonProcess, attached_ns: u64, window_ns: u64) -> Self {
        Self {
            robot: robot.to_string(),
            attached_ns,
            window_ns: window_ns.max(1),
            daemon,
            executors: BTreeMap::new(),
            topics: topics::ALL.iter().map(|t| TopicRate::new(t.name)).collect(),
            pose: None,
            localization: None,
            exploration: None,
            map: None,
            map_problem: None,
        }
    }

    /// `count` samples of topic `index` (of [`topics::ALL`]) taken at `now_ns`.
    pub fn topic_samples(&mut self, index: usize, count: u32, now_ns: u64) {
        let window_ns = self.window_ns;
        if let Some(rate) = self.topics.get_mut(index) {
            rate.record(count, now_ns, window_ns);
        }
    }

    /// Samples found queued at attach: the topic was seen, but not at a rate.
    pub fn topic_history(&mut self, index: usize, count: u32, now_ns: u64) {
        if let Some(rate) = self.topics.get_mut(index) {
            rate.record_history(count, now_ns);
        }
    }

    /// An executor's report: it replaces the one before.
    pub fn executor_stats(&mut self, stats: &ExecutorStats, now_ns: u64) {
        let seen = Seen {
            value: *stats,
            received_ns: now_ns,
        };
        match self.executors.get_mut(stats.name()) {
            Some(slot) => *slot = seen,
            None => {
                self.executors.insert(stats.name().to_string(), seen);
            }
        }
    }

    pub fn pose(&mut self, pose: &Pose2D, now_ns: u64) {
        self.pose = Some(Seen {
            value: *pose,
            received_ns: now_ns,
        });
    }

    pub fn localization(&mut self, status: &LocalizationStatus, now_ns: u64) {
        self.localization = Some(Seen {
            value: *status,
            received_ns: now_ns,
        });
    }

    pub fn exploration(&mut self, status: &ExplorationStatus, now_ns: u64) {
        self.exploration = Some(Seen {
            value: *status,
            received_ns: now_ns,
        });
    }

    /// The map as assembled from its tiles, reduced at once.
    pub fn map(&mut self, grid: &mbot_maps::Grid, now_ns: u64) {
        let mut seen = self.map.take().unwrap_or(Seen {
            value: MiniMap::new(),
            received_ns: now_ns,
        });
        seen.value.update(grid, MINI_MAP_MAX_SIDE);
        seen.received_ns = now_ns;
        self.map = Some(seen);
        self.map_problem = None;
    }

    /// A map tile that could not be taken: the map stays as it was, and says why.
    pub fn map_refused(&mut self, why: String) {
        self.map_problem = Some(why);
    }

    /// How long no executor has reported, when that is longer than three of its reporting
    /// windows (the daemon runs but its executors stopped, or it was suspended).
    pub fn daemon_quiet_s(&self, now_ns: u64) -> Option<f64> {
        let newest = self.executors.values().max_by_key(|s| s.received_ns);
        let (since_ns, window_ns) = match newest {
            Some(s) => (s.received_ns, s.value.window_ns),
            // Nothing yet: quiet once a rate window has passed since attach.
            None => (self.attached_ns, 0),
        };
        let quiet_after_ns = (3 * window_ns).max(self.window_ns);
        let silent_ns = now_ns.saturating_sub(since_ns);
        (silent_ns >= quiet_after_ns).then_some(silent_ns as f64 / 1e9)
    }

    /// Whether an executor's last report is older than three of its windows.
    pub fn executor_quiet(&self, stats: &Seen<ExecutorStats>, now_ns: u64) -> bool {
        let quiet_after_ns = (3 * stats.value.window_ns).max(self.window_ns);
        now_ns.saturating_sub(stats.received_ns) >= quiet_after_ns
    }
}

/// An executor's tick rate over its last reporting window.
pub fn executor_rate_hz(stats: &ExecutorStats) -> f64 {
    if stats.window_ns == 0 {
        return 0.0;
    }
    stats.window_ticks as f64 * 1e9 / stats.window_ns as f64
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use mbot_runtime::msg::write_name;

    const S: u64 = 1_000_000_000;

    pub(crate) fn stats(name: &str, window_ticks: u64, missed: u64) -> ExecutorStats {
        let mut s = ExecutorStats {
            window_ticks,
            window_ns: S,
            total_missed: missed,
            period_ns: 20_000_000,
            ..Default::default()
        };
        write_name(&mut s.name, name);
        s
    }

    fn model() -> Model {
        Model::new("bot", DaemonProcess::Running { pid: 7 }, 0, 2 * S)
    }

    #[test]
    fn an_executors_latest_stats_replace_older_ones() {
        let mut m = model();
        m.executor_stats(&stats("control", 50, 0), S);
        m.executor_stats(&stats("slam", 8, 0), S);
        m.executor_stats(&stats("control", 49, 3), 2 * S);
        assert_eq!(m.executors.len(), 2);
        let control = &m.executors["control"];
        assert_eq!(control.value.total_missed, 3);
        assert_eq!(control.received_ns, 2 * S);
        assert!((executor_rate_hz(&control.value) - 49.0).abs() < 1e-9);
    }

    #[test]
    fn topic_rates_are_counted_by_topic() {
        let mut m = model();
        let scan = topics::ALL.iter().position(|t| t.name == "scan").unwrap();
        m.topic_history(scan, 1, 0);
        for i in 1..=10 {
            m.topic_samples(scan, 1, i * S / 10);
        }
        let rate_hz = |m: &Model, i: usize| m.topics[i].rate_hz(S, m.attached_ns, m.window_ns);
        // The history sample at attach is not in the rate.
        assert!((rate_hz(&m, scan) - 10.0).abs() < 1e-9);
        let pose = topics::ALL.iter().position(|t| t.name == "pose").unwrap();
        assert_eq!(rate_hz(&m, pose), 0.0);
        assert_eq!(m.topics[pose].age_s(S), None);
        // Out-of-range indexes are ignored.
        m.topic_samples(topics::ALL.len(), 1, S);
    }

    #[test]
    fn the_daemon_goes_quiet_when_no_executor_reports() {
        let mut m = model();
        assert_eq!(m.daemon_quiet_s(S), None);
        assert!(m.daemon_quiet_s(3 * S).is_some(), "nothing since attach");
        m.executor_stats(&stats("control", 50, 0), 3 * S);
        assert_eq!(m.daemon_quiet_s(5 * S), None);
        let quiet = m.daemon_quiet_s(7 * S).expect("4 s after 1 s reports");
        assert!((quiet - 4.0).abs() < 1e-9);
        assert!(m.executor_quiet(&m.executors["control"], 7 * S));
        assert!(!m.executor_quiet(&m.executors["control"], 4 * S));
    }

    #[test]
    fn a_bad_map_tile_keeps_the_last_good_map_and_says_why() {
        use super::super::minimap::tests::grid;
        let mut m = model();
        m.map(&grid(40, 20, 0.1, -5), S);
        assert_eq!(m.map.as_ref().unwrap().value.width, 40);
        assert!(m.map_problem.is_none());
        m.map_refused("map tile: tile (3, 0) is outside the map".into());
        assert_eq!(m.map.as_ref().unwrap().value.width, 40);
        assert_eq!(m.map.as_ref().unwrap().received_ns, S);
        assert!(m.map_problem.as_deref().unwrap().contains("(3, 0)"));
        m.map(&grid(40, 20, 0.1, -5), 3 * S);
        assert!(m.map_problem.is_none());
    }
}
