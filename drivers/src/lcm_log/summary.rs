//! What a log holds: channels, their types, counts, rates and times (`mbot log info`).

use super::error::LogError;
use super::reader::LogReader;
use super::types::{decode_event_as, MessageType};

/// One channel of a log.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelSummary {
    pub channel: String,
    /// The type named by the channel, or found by its first message's fingerprint.
    pub ty: Option<MessageType>,
    pub count: u64,
    /// Mean rate over the channel's own span, `(count - 1) / (last - first)`; 0 for one message.
    pub rate_hz: f64,
    /// First and last message, seconds since the log's first event.
    pub first_s: f64,
    pub last_s: f64,
    /// Bytes of message data on this channel.
    pub data_bytes: u64,
}

impl ChannelSummary {
    /// The LCM type name, or "unknown".
    pub fn type_name(&self) -> &'static str {
        self.ty.map_or("unknown", MessageType::name)
    }
}

/// A whole log (or what could be read of it).
#[derive(Debug, Clone, PartialEq)]
pub struct LogSummary {
    pub events: u64,
    /// From the first event to the last, in seconds.
    pub duration_s: f64,
    /// Timestamp of the first event (microseconds on the logger's clock), 0 when empty.
    pub first_utime_us: i64,
    /// Bytes skipped for bad sync words.
    pub skipped_bytes: u64,
    /// In order of first appearance.
    pub channels: Vec<ChannelSummary>,
    /// Why reading stopped before the end of the file, if it did.
    pub error: Option<LogError>,
}

/// Reads a log, decoding (and so checking) every message of a known type: the channel's type
/// ([`MessageType::for_channel`]), or for other channels the type of the first message's
/// fingerprint. Reading stops at the first error, which the summary carries.
pub fn summarize(bytes: &[u8]) -> LogSummary {
    let mut summary = LogSummary {
        events: 0,
        duration_s: 0.0,
        first_utime_us: 0,
        skipped_bytes: 0,
        channels: Vec::new(),
        error: None,
    };
    let mut spans: Vec<(i64, i64)> = Vec::new();
    let mut reader = LogReader::new(bytes);
    let (mut first, mut last) = (None::<i64>, i64::MIN);
    for event in reader.by_ref() {
        let event = match event {
            Ok(e) => e,
            Err(e) => {
                summary.error = Some(e);
                break;
            }
        };
        let i = match summary
            .channels
            .iter()
            .position(|c| c.channel == event.channel)
        {
            Some(i) => i,
            None => {
                let ty = MessageType::for_channel(event.channel).or_else(|| {
                    event
                        .fingerprint()
                        .and_then(|fp| MessageType::identify(event.channel, fp))
                });
                summary.channels.push(ChannelSummary {
                    channel: event.channel.to_string(),
                    ty,
                    count: 0,
                    rate_hz: 0.0,
                    first_s: 0.0,
                    last_s: 0.0,
                    data_bytes: 0,
                });
                spans.push((event.utime_us, event.utime_us));
                summary.channels.len() - 1
            }
        };
        if let Some(ty) = summary.channels[i].ty {
            if let Err(e) = decode_event_as(&event, ty) {
                summary.error = Some(e);
                break;
            }
        }
        let c = &mut summary.channels[i];
        c.count += 1;
        c.data_bytes += event.data.len() as u64;
        spans[i].1 = event.utime_us;
        summary.events += 1;
        first.get_or_insert(event.utime_us);
        last = last.max(event.utime_us);
    }
    summary.skipped_bytes = reader.skipped_bytes();
    if summary.events == 0 && summary.error.is_none() {
        summary.error = Some(LogError::NoEvents {
            bytes: bytes.len() as u64,
            mcap: bytes.starts_with(b"\x89MCAP0\r\n"),
        });
    }
    let first = first.unwrap_or(0);
    summary.first_utime_us = first;
    summary.duration_s = if summary.events > 0 {
        secs_between(first, last)
    } else {
        0.0
    };
    for (c, &(t0, t1)) in summary.channels.iter_mut().zip(&spans) {
        c.first_s = secs_between(first, t0);
        c.last_s = secs_between(first, t1);
        c.rate_hz = if c.count > 1 && t1 > t0 {
            (c.count - 1) as f64 / secs_between(t0, t1)
        } else {
            0.0
        };
    }
    summary
}

/// Seconds from `from_us` to `to_us`, in floating point: a corrupt log's timestamps can be
/// any i64, and their difference must not overflow.
fn secs_between(from_us: i64, to_us: i64) -> f64 {
    (to_us as f64 - from_us as f64) * 1e-6
}

#[cfg(test)]
mod tests {
    use super::super::reader::write_event;
    use super::*;

    #[test]
    fn a_file_without_one_event_is_no_log_and_an_mcap_file_is_named_as_such() {
        // A seeded xorshift: bytes that hold no sync word run to run.
        let mut x = 0x2545_f491_4f6c_dd1du64;
        let noise: Vec<u8> = (0..4096)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                x as u8
            })
            .collect();
        for (bytes, mcap) in [
            (noise, false),
            (Vec::new(), false),
            // The MCAP magic (mcap.dev specification, "Magic"): 0x89 "MCAP0" \r \n.
            (b"\x89MCAP0\r\n\x01\x00".to_vec(), true),
        ] {
            let s = summarize(&bytes);
            assert_eq!(s.events, 0);
            assert_eq!(
                s.error,
                Some(LogError::NoEvents {
                    bytes: bytes.len() as u64,
                    mcap
                })
            );
        }
    }

    #[test]
    fn counts_rates_and_types_per_channel() {
        let mut log = Vec::new();
        let stamp = |u: i64| {
            let mut d = MessageType::Timestamp.fingerprint().to_be_bytes().to_vec();
            d.extend(u.to_be_bytes());
            d
        };
        for k in 0..11 {
            write_event(&mut log, k, 1_000_000 + k * 100_000, "CLOCK", &stamp(k));
        }
        write_event(&mut log, 11, 2_500_000, "LCM_SELF_TEST", b"lcm self test");
        let s = summarize(&log);
        assert_eq!(s.error, None);
        assert_eq!((s.events, s.duration_s), (12, 1.5));
        assert_eq!(s.channels.len(), 2);
        let c = &s.channels[0];
        assert_eq!(
            (c.type_name(), c.count, c.first_s, c.last_s),
            ("timestamp_t", 11, 0.0, 1.0)
        );
        assert!((c.rate_hz - 10.0).abs() < 1e-9);
        assert_eq!(s.channels[1].type_name(), "unknown");
        assert_eq!(s.channels[1].rate_hz, 0.0);
        // A truncated copy keeps what was read and says where it stopped.
        let cut = summarize(&log[..log.len() - 3]);
        assert_eq!(cut.events, 11);
        assert!(matches!(cut.error, Some(LogError::TruncatedEvent { .. })));
    }
}
