//! The bus side of `mbot monitor top`: one subscriber per topic, drained into the model.
//!
//! The topics whose values are shown (executor stats, pose, statuses, map) are read through
//! their typed subscriber, which also counts their rate; every other topic has a type-erased
//! one that only counts. One subscriber per topic and monitor: the map and particles allow
//! 8 subscribers in all, and several monitors may attach at once.

use super::model::Model;
use mbot_actors::mapping::MapInbox;
use mbot_runtime::bus::{AnySubscriber, Bus, BusError, Subscriber};
use mbot_runtime::msg::{
    ExecutorStats, ExplorationStatus, LocalizationStatus, MapTile, Message, Pose2D,
};
use mbot_runtime::topic::Topic;
use mbot_runtime::topics;

/// A typed subscriber and its topic's place in [`topics::ALL`].
struct Shown<T: Message> {
    index: usize,
    subscriber: Subscriber<T>,
}

impl<T: Message> Shown<T> {
    fn open(bus: &Bus, topic: Topic<T>) -> Result<Self, BusError> {
        Ok(Self {
            index: index_of(topic.name),
            subscriber: bus.subscriber(topic)?,
        })
    }

    /// Takes every queued sample, hands each to `each`, and returns how many there were.
    fn take_each(&self, mut each: impl FnMut(&T)) -> Result<u32, BusError> {
        let mut count = 0u32;
        while let Some(sample) = self.subscriber.receive()? {
            count += 1;
            each(&sample);
        }
        Ok(count)
    }
}

fn index_of(name: &str) -> usize {
    topics::ALL
        .iter()
        .position(|t| t.name == name)
        .expect("a shown topic is one of topics::ALL")
}

/// Every topic of one robot, subscribed.
pub struct Source {
    stats: Shown<ExecutorStats>,
    pose: Shown<Pose2D>,
    localization: Shown<LocalizationStatus>,
    exploration: Shown<ExplorationStatus>,
    map: Shown<MapTile>,
    /// The map's tiles, put together.
    inbox: MapInbox,
    /// The other topics: (index in [`topics::ALL`], subscriber).
    counted: Vec<(usize, Box<dyn AnySubscriber>)>,
}

impl Source {
    /// Subscribes to every topic and takes what they hold for late joiners: values are
    /// shown at once, but not counted in rates.
    pub fn attach(bus: &Bus, model: &mut Model, now_ns: u64) -> Result<Self, BusError> {
        let mut source = Self {
            stats: Shown::open(bus, topics::EXECUTOR_STATS)?,
            pose: Shown::open(bus, topics::POSE)?,
            localization: Shown::open(bus, topics::LOCALIZATION)?,
            exploration: Shown::open(bus, topics::EXPLORATION)?,
            map: Shown::open(bus, topics::MAP)?,
            inbox: MapInbox::new(),
            counted: Vec::new(),
        };
        let shown = [
            source.stats.index,
            source.pose.index,
            source.localization.index,
            source.exploration.index,
            source.map.index,
        ];
        for (index, info) in topics::ALL.iter().enumerate() {
            if !shown.contains(&index) {
                source.counted.push((index, (info.open)(bus)?));
            }
        }
        source.take_into(model, now_ns, false)?;
        Ok(source)
    }

    /// Takes every queued sample of every topic into `model`; returns how many.
    pub fn poll(&mut self, model: &mut Model, now_ns: u64) -> Result<u32, BusError> {
        self.take_into(model, now_ns, true)
    }

    /// Takes every queued map tile; shows the map when a cell changed (a tile that cannot
    /// be taken is named, and the map stays as it was).
    fn take_map(&mut self, model: &mut Model, now_ns: u64) -> Result<u32, BusError> {
        let inbox = &mut self.inbox;
        let count = self.map.take_each(|tile| {
            if let Err(e) = inbox.take(tile) {
                model.map_refused(e.to_string());
            }
        })?;
        if let Some(grid) = self
            .inbox
            .take_changed()
            .then(|| self.inbox.partial())
            .flatten()
        {
            model.map(grid, now_ns);
        }
        Ok(count)
    }

    fn take_into(&mut self, model: &mut Model, now_ns: u64, rated: bool) -> Result<u32, BusError> {
        let counts = [
            (
                self.stats.index,
                self.stats.take_each(|s| model.executor_stats(s, now_ns))?,
            ),
            (
                self.pose.index,
                self.pose.take_each(|p| model.pose(p, now_ns))?,
            ),
            (
                self.localization.index,
                self.localization
                    .take_each(|s| model.localization(s, now_ns))?,
            ),
            (
                self.exploration.index,
                self.exploration
                    .take_each(|s| model.exploration(s, now_ns))?,
            ),
            (self.map.index, self.take_map(model, now_ns)?),
        ];
        let mut total = 0;
        let mut record = |model: &mut Model, index: usize, count: u32| {
            total += count;
            if rated {
                model.topic_samples(index, count, now_ns);
            } else {
                model.topic_history(index, count, now_ns);
            }
        };
        for (index, count) in counts {
            record(model, index, count);
        }
        for (index, subscriber) in &mut self.counted {
            let count = u32::try_from(subscriber.drain()?).unwrap_or(u32::MAX);
            record(model, *index, count);
        }
        Ok(total)
    }
}
