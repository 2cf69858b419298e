//! Per topic, what recording and replay need: the wire type's schemas, a tap that turns each
//! received sample into its raw bytes and its JSON, and a player that publishes raw bytes back.
//! One table ([`ALL`]) for every topic of `mbot_runtime::topics`, in the same order.

use crate::error::RecordError;
use crate::json::Recordable;
use crate::layout::{as_bytes, copy_from_bytes, field_at, raw_schema};
use mbot_runtime::bus::{Bus, BusError, Publisher, Received, Subscriber};
use mbot_runtime::msg::*;
use mbot_runtime::topics;
use serde_json::Value;

/// A sample taken off a topic, in the tap's own buffers.
pub struct Captured<'a> {
    pub stamp_ns: u64,
    /// The `#[repr(C)]` bytes, exactly as in shared memory.
    pub raw: &'a [u8],
    /// The readable form, serialized.
    pub json: &'a [u8],
    /// `foxglove.FrameTransform` map -> base_link, serialized, for the topics that carry it.
    pub transform: Option<&'a [u8]>,
}

/// A sample's readable forms, made from its raw bytes (by a writer on the far side of a
/// queue from the tap that took it).
#[derive(Debug, Default)]
pub struct Encoded {
    pub json: Vec<u8>,
    pub transform: Vec<u8>,
    pub has_transform: bool,
}

/// Takes samples off one topic.
pub trait Tap {
    /// The oldest queued sample, if any.
    fn next(&mut self) -> Result<Option<Captured<'_>>, RecordError>;
    /// The newest queued sample, if any, dropping the older ones unencoded: for a viewer,
    /// which wants the present at its own pace.
    fn latest(&mut self) -> Result<Option<Captured<'_>>, RecordError>;
}

/// Publishes recorded raw samples on one topic.
pub trait Player {
    /// Publishes `raw` as the topic's type; false (nothing sent) when its length is wrong.
    fn publish(&self, raw: &[u8]) -> Result<bool, BusError>;
    /// Hands subscribers that attached since the last publish the topic's history.
    fn refresh(&self) -> Result<(), BusError>;
}

/// What recording and replay know of one topic.
pub struct TopicCodec {
    pub name: &'static str,
    /// The wire type's name, as iceoryx2 knows it (`mbot::LidarScan`).
    pub type_name: &'static str,
    pub payload_bytes: usize,
    /// Whether each sample also goes to `/tf` as map -> base_link (the `pose` topic).
    pub frame_transform: bool,
    /// Name and JSON schema of the readable channel.
    pub json_schema: fn() -> (&'static str, Value),
    /// Layout description of the raw channel.
    pub raw_schema: fn() -> Value,
    /// The field that the byte at an offset belongs to.
    pub field_at: fn(usize) -> Option<&'static str>,
    pub open_tap: fn(&Bus) -> Result<Box<dyn Tap>, BusError>,
    /// A tap that copies the raw bytes only (its `json` is empty): the cheap half of a
    /// recorder whose encoding runs on another thread ([`TopicCodec::encode_raw`]).
    pub open_raw_tap: fn(&Bus) -> Result<Box<dyn Tap>, BusError>,
    /// Makes the readable forms of raw bytes of this type; false when the length is wrong.
    pub encode_raw: fn(&[u8], &mut Encoded) -> Result<bool, RecordError>,
    pub open_player: fn(&Bus) -> Result<Box<dyn Player>, BusError>,
}

impl TopicCodec {
    /// Topic of the readable channel.
    pub fn json_topic(&self) -> String {
        format!("/{}", self.name)
    }

    /// Topic of the raw channel.
    pub fn raw_topic(&self) -> String {
        format!("/raw/{}", self.name)
    }
}

impl core::fmt::Debug for TopicCodec {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{} ({})", self.name, self.type_name)
    }
}

/// Topic of the `foxglove.FrameTransform` channel.
pub const TF_TOPIC: &str = "/tf";

struct TapOf<T: Recordable> {
    subscriber: Subscriber<T>,
    with_transform: bool,
    encode: bool,
    raw: Vec<u8>,
    json: Vec<u8>,
    transform: Vec<u8>,
}

impl<T: Recordable> TapOf<T> {
    fn boxed(subscriber: Subscriber<T>, with_transform: bool, encode: bool) -> Box<dyn Tap> {
        Box::new(Self {
            subscriber,
            with_transform,
            encode,
            raw: Vec::with_capacity(size_of::<T>()),
            json: Vec::new(),
            transform: Vec::new(),
        })
    }
}

impl<T: Recordable> TapOf<T> {
    // The sample is read in place and dropped at the end of this call, returning its slot:
    // the daemon's publisher never waits for the recorder.
    fn capture(&mut self, sample: Received<T>) -> Result<Captured<'_>, RecordError> {
        self.raw.clear();
        self.raw.extend_from_slice(as_bytes(&*sample));
        self.json.clear();
        if !self.encode {
            return Ok(Captured {
                stamp_ns: sample.stamp_ns(),
                raw: &self.raw,
                json: &self.json,
                transform: None,
            });
        }
        serde_json::to_writer(&mut self.json, &sample.to_json())?;
        let transform = match sample.frame_transform().filter(|_| self.with_transform) {
            Some(tf) => {
                self.transform.clear();
                serde_json::to_writer(&mut self.transform, &tf)?;
                Some(&self.transform[..])
            }
            None => None,
        };
        Ok(Captured {
            stamp_ns: sample.stamp_ns(),
            raw: &self.raw,
            json: &self.json,
            transform,
        })
    }
}

impl<T: Recordable> Tap for TapOf<T> {
    fn next(&mut self) -> Result<Option<Captured<'_>>, RecordError> {
        match self.subscriber.receive()? {
            Some(sample) => self.capture(sample).map(Some),
            None => Ok(None),
        }
    }

    fn latest(&mut self) -> Result<Option<Captured<'_>>, RecordError> {
        match self.subscriber.latest()? {
            Some(sample) => self.capture(sample).map(Some),
            None => Ok(None),
        }
    }
}

fn encode_raw<T: Recordable>(
    raw: &[u8],
    with_transform: bool,
    out: &mut Encoded,
) -> Result<bool, RecordError> {
    // On the heap: a map or a particle set is too large for a thread's stack.
    let layout = std::alloc::Layout::new::<T>();
    // SAFETY: `Message` types are never zero-sized, so the layout is valid for alloc_zeroed;
    // a null result is handled; `Message` promises that every bit pattern, all zeros too, is
    // a valid `T`, and the Box takes ownership of memory allocated with `T`'s layout.
    let mut value = unsafe {
        let ptr = std::alloc::alloc_zeroed(layout).cast::<T>();
        if ptr.is_null() {
            std::alloc::handle_alloc_error(layout);
        }
        Box::from_raw(ptr)
    };
    if !copy_from_bytes(&mut *value, raw) {
        return Ok(false);
    }
    out.json.clear();
    serde_json::to_writer(&mut out.json, &value.to_json())?;
    out.has_transform = false;
    if let Some(tf) = value.frame_transform().filter(|_| with_transform) {
        out.transform.clear();
        serde_json::to_writer(&mut out.transform, &tf)?;
        out.has_transform = true;
    }
    Ok(true)
}

struct PlayerOf<T: Message>(Publisher<T>);

impl<T: Message> Player for PlayerOf<T> {
    fn publish(&self, raw: &[u8]) -> Result<bool, BusError> {
        if raw.len() != size_of::<T>() {
            return Ok(false);
        }
        // Every byte of the slot is overwritten, so nothing of an older sample shows through.
        self.0.publish_with(|slot| {
            copy_from_bytes(slot, raw);
        })?;
        Ok(true)
    }

    fn refresh(&self) -> Result<(), BusError> {
        self.0.update_connections()
    }
}

macro_rules! codecs {
    ($( $konst:ident: $ty:ty, transform = $tf:expr; )*) => {
        /// Every topic of the stack, in the order of `mbot_runtime::topics::ALL`.
        pub const ALL: &[TopicCodec] = &[ $( TopicCodec {
            name: topics::$konst.name,
            type_name: concat!("mbot::", stringify!($ty)),
            payload_bytes: size_of::<$ty>(),
            frame_transform: $tf,
            json_schema: <$ty as Recordable>::json_schema,
            raw_schema: || raw_schema::<$ty>(concat!("mbot::", stringify!($ty))),
            field_at: field_at::<$ty>,
            open_tap: |bus| Ok(TapOf::boxed(bus.subscriber(topics::$konst)?, $tf, true)),
            open_raw_tap: |bus| Ok(TapOf::boxed(bus.subscriber(topics::$konst)?, $tf, false)),
            encode_raw: |raw, out| encode_raw::<$ty>(raw, $tf, out),
            open_player: |bus| {
                Ok(Box::new(PlayerOf(bus.publisher(topics::$konst)?)) as Box<dyn Player>)
            },
        }, )* ];
    };
}

codecs! {
    ENCODERS: EncoderTicks, transform = false;
    IMU: ImuSample, transform = false;
    SCAN: LidarScan, transform = false;
    MOTOR_PWM: MotorPwm, transform = false;
    WHEEL_SPEEDS: WheelSpeeds, transform = false;
    WHEEL_SPEED_CMD: WheelSpeeds, transform = false;
    CMD_VEL: Twist, transform = false;
    ODOMETRY: Pose2D, transform = false;
    POSE: Pose2D, transform = true;
    TRUE_POSE: Pose2D, transform = false;
    GOAL: Pose2D, transform = false;
    PATH: Path, transform = false;
    MAP: MapTile, transform = false;
    EXPLORATION: ExplorationStatus, transform = false;
    LOCALIZATION: LocalizationStatus, transform = false;
    SIM_TELEPORT: Pose2D, transform = false;
    PARTICLES: Particles, transform = false;
    SLAM_NODE: SlamNode, transform = false;
    SLAM_GRAPH: SlamGraph, transform = false;
    SLAM_HEALTH: SlamHealth, transform = false;
    EXECUTOR_STATS: ExecutorStats, transform = false;
    EVENTS: RuntimeEvent, transform = false;
    TELEOP: TeleopTwist, transform = false;
    COMMAND: Command, transform = false;
    COMMAND_ACK: CommandAck, transform = false;
}

/// What `mbot replay` publishes unless told otherwise: what the driver reads (encoders, IMU,
/// scans, the simulator's ground truth) and the odometry, so SLAM, localization and the
/// planners can run again on a recording. Leave `odometry` out to recompute it from the
/// encoders and IMU too.
pub const DEFAULT_REPLAY_TOPICS: &[&str] = &["encoders", "imu", "scan", "odometry", "true_pose"];

/// The topic named `name`.
pub fn find(name: &str) -> Result<&'static TopicCodec, RecordError> {
    ALL.iter()
        .find(|c| c.name == name)
        .ok_or_else(|| RecordError::UnknownTopic {
            topic: name.to_string(),
            known: ALL.iter().map(|c| c.name).collect::<Vec<_>>().join(", "),
        })
}

/// The topics of a list of names (each once, in the order given).
pub fn find_all<S: AsRef<str>>(names: &[S]) -> Result<Vec<&'static TopicCodec>, RecordError> {
    let mut out: Vec<&'static TopicCodec> = Vec::new();
    for name in names {
        let codec = find(name.as_ref().trim())?;
        if !out.iter().any(|c| c.name == codec.name) {
            out.push(codec);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_topic_of_the_stack_has_a_codec_of_its_type() {
        assert_eq!(ALL.len(), topics::ALL.len());
        for (codec, info) in ALL.iter().zip(topics::ALL) {
            assert_eq!(codec.name, info.name);
            assert_eq!(codec.type_name, format!("mbot::{}", info.type_name));
            assert_eq!(codec.payload_bytes, info.payload_bytes);
            let raw = (codec.raw_schema)();
            assert_eq!(raw["type"], codec.type_name);
            assert_eq!(raw["size"], codec.payload_bytes);
        }
        assert_eq!(find("pose").unwrap().json_topic(), "/pose");
        assert_eq!(find("pose").unwrap().raw_topic(), "/raw/pose");
        assert!(ALL.iter().filter(|c| c.frame_transform).count() == 1);
    }

    #[test]
    fn lists_keep_their_order_and_unknown_names_are_refused() {
        let list = find_all(&["scan", " odometry", "scan"]).unwrap();
        let names: Vec<_> = list.iter().map(|c| c.name).collect();
        assert_eq!(names, ["scan", "odometry"]);
        let err = find_all(&["scna"]).unwrap_err().to_string();
        assert!(
            err.contains("unknown topic 'scna'") && err.contains("scan"),
            "{err}"
        );
        find_all(DEFAULT_REPLAY_TOPICS).unwrap();
    }

    #[test]
    fn type_names_are_the_ones_iceoryx2_knows() {
        use iceoryx2::prelude::ZeroCopySend;
        // SAFETY: `type_name` only returns the string given to `#[type_name]`.
        let scan = unsafe { <LidarScan as ZeroCopySend>::type_name() };
        assert_eq!(find("scan").unwrap().type_name, scan);
        let pose = unsafe { <Pose2D as ZeroCopySend>::type_name() };
        assert_eq!(find("true_pose").unwrap().type_name, pose);
    }
}
