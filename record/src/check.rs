//! Does a replay reproduce the recording? What a run publishes on a topic, compared sample by
//! sample and byte for byte with what was recorded on it.

use crate::codec::{Tap, TopicCodec};
use crate::error::RecordError;
use crate::replay::{Playback, Recording};
use mbot_runtime::Bus;

/// The first sample that was not reproduced.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Difference {
    /// Its position in the topic's stream, from 0.
    pub index: u64,
    /// The recorded sample's stamp, or None when the run published more than was recorded.
    pub recorded_stamp_ns: Option<u64>,
    pub replayed_stamp_ns: u64,
    /// The first byte that differs, and the field it belongs to.
    pub byte: Option<usize>,
    pub field: Option<&'static str>,
}

/// How one topic compared.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CheckReport {
    pub topic: &'static str,
    pub recorded: u64,
    pub replayed: u64,
    /// Samples equal to the recorded one at the same position, bit for bit.
    pub identical: u64,
    pub first_difference: Option<Difference>,
}

impl CheckReport {
    /// Every recorded sample, and nothing else, was published again bit for bit.
    pub fn passed(&self) -> bool {
        self.recorded == self.replayed && self.identical == self.recorded
    }
}

/// Compares one topic of a running replay with its recording.
pub struct TopicCheck {
    codec: &'static TopicCodec,
    expected: Playback,
    tap: Box<dyn Tap>,
    report: CheckReport,
}

impl TopicCheck {
    /// Subscribes to `codec`'s topic on `bus`; the recording must hold it.
    pub fn open(
        recording: &Recording,
        codec: &'static TopicCodec,
        bus: &Bus,
    ) -> Result<Self, RecordError> {
        let recorded = recording
            .raw_topics()
            .find(|(name, _)| *name == codec.name)
            .map_or(0, |(_, t)| t.messages);
        Ok(Self {
            codec,
            expected: recording.play(&[codec])?,
            tap: (codec.open_tap)(bus)?,
            report: CheckReport {
                topic: codec.name,
                recorded,
                replayed: 0,
                identical: 0,
                first_difference: None,
            },
        })
    }

    /// Compares every sample published since the last call.
    pub fn poll(&mut self) -> Result<(), RecordError> {
        while let Some(sample) = self.tap.next()? {
            let index = self.report.replayed;
            self.report.replayed += 1;
            let recorded = self.expected.next().transpose()?;
            if let Some(r) = &recorded {
                if r.data == sample.raw {
                    self.report.identical += 1;
                    continue;
                }
            }
            if self.report.first_difference.is_none() {
                let byte = recorded.as_ref().and_then(|r| {
                    r.data
                        .iter()
                        .zip(sample.raw)
                        .position(|(a, b)| a != b)
                        .or((r.data.len() != sample.raw.len()).then_some(r.data.len()))
                });
                self.report.first_difference = Some(Difference {
                    index,
                    recorded_stamp_ns: recorded.as_ref().map(|r| r.publish_time),
                    replayed_stamp_ns: sample.stamp_ns,
                    byte,
                    field: byte.and_then(self.codec.field_at),
                });
            }
        }
        Ok(())
    }

    pub fn report(&self) -> &CheckReport {
        &self.report
    }
}
