//! A recording opened for replay: read once from end to end when opened (so a damaged file is
//! refused before anything is published, with the byte offset of the damage, or with salvage
//! read past its damage, which is reported), then streamed again, raw channels only, in file
//! order.

use crate::codec::{self, TopicCodec};
use crate::error::RecordError;
use crate::layout::RAW_ENCODING;
use crate::reader::{ChannelInfo, Entry, McapReader};
use crate::salvage::SalvageReport;
use crate::writer::TOPIC_KEY;
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Metadata record with the recording's robot, clock and topics.
pub const RECORDING_METADATA: &str = "mbot.recording";
/// Metadata record with the robot config's path and text.
pub const ROBOT_CONFIG_METADATA: &str = "mbot.robot_config";
/// Metadata record with the schedule's path and text.
pub const SCHEDULE_METADATA: &str = "mbot.schedule";

/// What was recorded of one topic's raw channel.
#[derive(Debug, Clone)]
pub struct RawTopic {
    pub messages: u64,
    pub channel: ChannelInfo,
}

/// A recording checked from end to end.
#[derive(Debug)]
pub struct Recording {
    path: PathBuf,
    salvage: bool,
    metadata: BTreeMap<String, BTreeMap<String, String>>,
    raw: BTreeMap<String, RawTopic>,
    first_log_time: Option<u64>,
    last_log_time: Option<u64>,
    messages: u64,
    damage: Option<SalvageReport>,
}

fn raw_topic_of(channel: &ChannelInfo) -> Option<&str> {
    (channel.message_encoding == RAW_ENCODING)
        .then(|| channel.metadata.get(TOPIC_KEY).map(String::as_str))
        .flatten()
}

impl Recording {
    /// Reads `path` through. A damaged or unfinished file is an error; with `salvage`, each
    /// damaged region is skipped up to the next chunk that reads whole, every message of the
    /// chunks that read is kept, and what was skipped is reported by [`Recording::damage`].
    pub fn open(path: &Path, salvage: bool) -> Result<Self, RecordError> {
        let mut rec = Self {
            path: path.to_path_buf(),
            salvage,
            metadata: BTreeMap::new(),
            raw: BTreeMap::new(),
            first_log_time: None,
            last_log_time: None,
            messages: 0,
            damage: None,
        };
        let mut reader = open_reader(path, salvage)?;
        for entry in &mut reader {
            match entry {
                Ok(Entry::Metadata { name, entries }) => {
                    rec.metadata.insert(name, entries);
                }
                Ok(Entry::Message(m)) => {
                    rec.messages += 1;
                    rec.first_log_time.get_or_insert(m.log_time);
                    rec.last_log_time = Some(m.log_time);
                    if let Some(topic) = raw_topic_of(&m.channel) {
                        rec.raw
                            .entry(topic.to_string())
                            .or_insert_with(|| RawTopic {
                                messages: 0,
                                channel: (*m.channel).clone(),
                            })
                            .messages += 1;
                    }
                }
                Err(e) => return Err(e),
            }
        }
        rec.damage = reader
            .into_salvage_report()
            .filter(|r| !r.regions.is_empty());
        Ok(rec)
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// What was skipped, when opened with `salvage` and the file is damaged: each region's
    /// byte offsets, the log times and number of the messages lost where known, and the
    /// messages read.
    pub fn damage(&self) -> Option<&SalvageReport> {
        self.damage.as_ref()
    }

    /// A metadata record by name.
    pub fn metadata(&self, name: &str) -> Option<&BTreeMap<String, String>> {
        self.metadata.get(name)
    }

    /// The topics with a raw channel, and their message counts.
    pub fn raw_topics(&self) -> impl Iterator<Item = (&str, &RawTopic)> {
        self.raw.iter().map(|(k, v)| (k.as_str(), v))
    }

    /// Messages on every channel.
    pub fn messages(&self) -> u64 {
        self.messages
    }

    /// Log time of the first message of the file: the replay's time zero.
    pub fn first_log_time(&self) -> Option<u64> {
        self.first_log_time
    }

    /// Time from the first message to the last, by their log times.
    pub fn duration_ns(&self) -> u64 {
        match (self.first_log_time, self.last_log_time) {
            (Some(a), Some(b)) => b.saturating_sub(a),
            _ => 0,
        }
    }

    /// Checks that each topic has a raw channel written with this build's layout of its type.
    pub fn check_topics(&self, topics: &[&'static TopicCodec]) -> Result<(), RecordError> {
        for codec in topics {
            let Some(raw) = self.raw.get(codec.name) else {
                return Err(RecordError::NotRecorded {
                    path: self.path.clone(),
                    topic: codec.name.to_string(),
                    recorded: self.raw.keys().cloned().collect::<Vec<_>>().join(", "),
                });
            };
            let current = (codec.raw_schema)();
            let schema = raw.channel.schema.as_deref();
            let recorded: Option<Value> = schema
                .filter(|s| s.name == codec.type_name)
                .and_then(|s| serde_json::from_slice(&s.data).ok());
            if recorded.as_ref() != Some(&current) {
                return Err(RecordError::Layout {
                    path: self.path.clone(),
                    topic: codec.name.to_string(),
                    type_name: codec.type_name.to_string(),
                    recorded: schema.map_or("no schema".into(), |s| {
                        describe_layout(&s.name, serde_json::from_slice(&s.data).ok())
                    }),
                    current: describe_layout(codec.type_name, Some(current)),
                });
            }
        }
        Ok(())
    }

    /// Streams the raw samples of `topics` (checked with [`Recording::check_topics`]).
    pub fn play(&self, topics: &[&'static TopicCodec]) -> Result<Playback, RecordError> {
        self.check_topics(topics)?;
        Ok(Playback {
            reader: open_reader(&self.path, self.salvage)?,
            topics: topics.to_vec(),
        })
    }
}

fn open_reader(path: &Path, salvage: bool) -> Result<McapReader, RecordError> {
    if salvage {
        McapReader::open_salvaging(path)
    } else {
        McapReader::open(path)
    }
}

fn describe_layout(name: &str, layout: Option<Value>) -> String {
    match layout {
        Some(l) => {
            let fields: Vec<&str> = l["fields"]
                .as_array()
                .map(|f| f.iter().filter_map(|f| f["name"].as_str()).collect())
                .unwrap_or_default();
            format!(
                "{name}: {} bytes, {} byte order, layout version {}, fields {}",
                l["size"],
                l["byte_order"].as_str().unwrap_or("?"),
                l["layout_version"],
                fields.join(" ")
            )
        }
        None => format!("{name}: unreadable layout"),
    }
}

/// One recorded raw sample.
#[derive(Debug, Clone)]
pub struct Replayed {
    pub codec: &'static TopicCodec,
    pub log_time: u64,
    pub publish_time: u64,
    pub data: Vec<u8>,
}

/// The raw samples of some topics, in the order they were recorded.
pub struct Playback {
    reader: McapReader,
    topics: Vec<&'static TopicCodec>,
}

impl Iterator for Playback {
    type Item = Result<Replayed, RecordError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            let m = match self.reader.next()? {
                Ok(Entry::Message(m)) => m,
                Ok(Entry::Metadata { .. }) => continue,
                Err(e) => return Some(Err(e)),
            };
            let Some(topic) = raw_topic_of(&m.channel) else {
                continue;
            };
            let Some(&codec) = self.topics.iter().find(|c| c.name == topic) else {
                continue;
            };
            if m.data.len() != codec.payload_bytes {
                return Some(Err(RecordError::SampleSize {
                    path: self.reader.path().to_path_buf(),
                    topic: codec.name.to_string(),
                    type_name: codec.type_name.to_string(),
                    offset: m.offset,
                    got: m.data.len(),
                    expected: codec.payload_bytes,
                }));
            }
            return Some(Ok(Replayed {
                codec,
                log_time: m.log_time,
                publish_time: m.publish_time,
                data: m.data,
            }));
        }
    }
}

/// The topics to replay: those named, or [`codec::DEFAULT_REPLAY_TOPICS`].
pub fn replay_topics(named: &[String]) -> Result<Vec<&'static TopicCodec>, RecordError> {
    if named.is_empty() {
        codec::find_all(codec::DEFAULT_REPLAY_TOPICS)
    } else {
        codec::find_all(named)
    }
}
