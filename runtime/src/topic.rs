//! Typed topic descriptors: a topic's name, payload type and buffering are declared once here,
//! so publishers and subscribers cannot disagree on them.

use crate::msg::*;
use core::marker::PhantomData;

/// Buffering and port limits of a topic's iceoryx2 service.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    /// Samples a late subscriber receives at once (state topics keep their latest value).
    pub history: usize,
    /// Samples a subscriber can queue before the oldest is dropped.
    pub buffer: usize,
    pub max_publishers: usize,
    pub max_subscribers: usize,
}

impl Qos {
    /// A stream at control rate: a monitor reading once a second still sees a recent window.
    pub const STREAM: Qos = Qos {
        history: 0,
        buffer: 64,
        max_publishers: 4,
        max_subscribers: 16,
    };
    /// A state whose latest value matters to anyone who attaches (pose, map, goal).
    pub const STATE: Qos = Qos {
        history: 1,
        buffer: 4,
        max_publishers: 4,
        max_subscribers: 16,
    };
    /// A large sample (map, particles): little buffering, memory is preallocated per slot.
    pub const BULK: Qos = Qos {
        history: 1,
        buffer: 2,
        max_publishers: 2,
        max_subscribers: 8,
    };
}

/// Where a topic's samples come from, so that a schedule whose on-message executor waits on
/// a topic nothing will ever send can be refused when it is built.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Origin {
    /// Actors publish it: an executor woken by it needs an actor of its schedule that does.
    Actors,
    /// Other processes publish it into the robot (operators, monitors, the bridge, test
    /// scenarios): an executor may wait on it with no actor of its own publishing it.
    External,
}

/// A topic carrying `T`, named `mbot/<robot>/<name>` on the bus.
pub struct Topic<T> {
    pub name: &'static str,
    pub qos: Qos,
    pub origin: Origin,
    _payload: PhantomData<fn() -> T>,
}

impl<T> Topic<T> {
    /// A topic that actors publish.
    pub const fn new(name: &'static str, qos: Qos) -> Self {
        Self::with_origin(name, qos, Origin::Actors)
    }

    /// A topic whose samples come from `origin`.
    pub const fn with_origin(name: &'static str, qos: Qos, origin: Origin) -> Self {
        Self {
            name,
            qos,
            origin,
            _payload: PhantomData,
        }
    }
}

impl<T> Clone for Topic<T> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T> Copy for Topic<T> {}

impl<T> core::fmt::Debug for Topic<T> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "Topic({})", self.name)
    }
}

/// What a monitor needs to know of a topic it finds by name.
#[derive(Clone, Copy)]
pub struct TopicInfo {
    pub name: &'static str,
    pub type_name: &'static str,
    pub payload_bytes: usize,
    pub qos: Qos,
    pub origin: Origin,
    /// Opens a subscriber of this topic with its payload type erased.
    pub open:
        fn(&crate::bus::Bus) -> Result<Box<dyn crate::bus::AnySubscriber>, crate::bus::BusError>,
    /// Opens a listener woken by this topic's publishers.
    pub open_listener: fn(&crate::bus::Bus) -> Result<crate::bus::Listener, crate::bus::BusError>,
}

impl core::fmt::Debug for TopicInfo {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "{} ({}, {} B)",
            self.name, self.type_name, self.payload_bytes
        )
    }
}

/// A topic's origin: [`Origin::Actors`] unless its entry names another.
macro_rules! origin {
    () => {
        Origin::Actors
    };
    ($origin:expr) => {
        $origin
    };
}

macro_rules! topics {
    ($( $(#[$doc:meta])* $konst:ident: $ty:ty = $name:literal, $qos:expr $(, $origin:expr)?; )*) => {
        $( $(#[$doc])* pub const $konst: Topic<$ty> =
            Topic::with_origin($name, $qos, origin!($($origin)?)); )*

        /// Every topic of the stack, for monitors that find topics by name.
        pub const ALL: &[TopicInfo] = &[
            $( TopicInfo {
                name: $name,
                type_name: stringify!($ty),
                payload_bytes: core::mem::size_of::<$ty>(),
                qos: $konst.qos,
                origin: $konst.origin,
                open: |bus| bus.any_subscriber($konst),
                open_listener: |bus| bus.listener($konst),
            }, )*
        ];
    };
}

/// The stack's topics.
pub mod topics {
    use super::*;

    topics! {
        /// Encoder counts, read by the driver every control period.
        ENCODERS: EncoderTicks = "encoders", Qos::STREAM;
        /// IMU readings.
        IMU: ImuSample = "imu", Qos::STREAM;
        /// LIDAR scans, one per revolution.
        SCAN: LidarScan = "scan", Qos { history: 1, buffer: 4, max_publishers: 2, max_subscribers: 16 };
        /// Duty cycles the driver writes to the motors.
        MOTOR_PWM: MotorPwm = "motor_pwm", Qos::STREAM;
        /// Measured wheel speeds.
        WHEEL_SPEEDS: WheelSpeeds = "wheel_speeds", Qos::STREAM;
        /// Wheel speed set points.
        WHEEL_SPEED_CMD: WheelSpeeds = "wheel_speed_cmd", Qos::STREAM;
        /// Robot-frame velocity commands.
        CMD_VEL: Twist = "cmd_vel", Qos::STREAM;
        /// Pose from wheel odometry (and gyro).
        ODOMETRY: Pose2D = "odometry", Qos::STATE;
        /// The best pose estimate (SLAM when it runs, odometry otherwise).
        POSE: Pose2D = "pose", Qos::STATE;
        /// Ground truth, where a simulator or motion capture provides it.
        TRUE_POSE: Pose2D = "true_pose", Qos::STATE;
        /// Where the robot should go (from `mbot goal`, the live view or the bridge, or from
        /// the explorer).
        GOAL: Pose2D = "goal", Qos::STATE, Origin::External;
        /// Waypoints for the motion controller.
        PATH: Path = "path", Qos::STATE;
        /// The occupancy map, tile by tile: each publication sends the tiles that changed
        /// and a few more in turn, so a subscriber that drains its queue at least as often
        /// as the map is published holds the whole map ([`crate::msg::MapTile`]).
        MAP: MapTile = "map", Qos { history: 0, buffer: 128, max_publishers: 2, max_subscribers: 8 };
        /// What the explorer is doing, and where it is heading.
        EXPLORATION: ExplorationStatus = "exploration", Qos::STATE;
        /// How global localization is doing.
        LOCALIZATION: LocalizationStatus = "localization", Qos::STATE;
        /// Where to put a simulated robot (tests of localization: a kidnapping). Real
        /// hardware refuses it.
        SIM_TELEPORT: Pose2D = "sim_teleport", Qos::STATE, Origin::External;
        /// Localization particles for display.
        PARTICLES: Particles = "particles", Qos::BULK;
        /// SLAM's nodes for its loop-closing back end. A deep queue: a node lost breaks the
        /// graph's chain, so a back end busy optimizing must find every one when it is back.
        SLAM_NODE: SlamNode = "slam_node", Qos { history: 0, buffer: 256, max_publishers: 2, max_subscribers: 8 };
        /// The back end's optimized graph, for the front end's corrections.
        SLAM_GRAPH: SlamGraph = "slam_graph", Qos::BULK;
        /// How far SLAM's map can be trusted (`map_trusted`), once a scan.
        SLAM_HEALTH: SlamHealth = "slam_health", Qos::STATE;
        /// Executor telemetry, one sample per executor per reporting window.
        EXECUTOR_STATS: ExecutorStats = "executor_stats", Qos { history: 0, buffer: 16, max_publishers: 8, max_subscribers: 16 };
        /// Supervision events: failures, restarts, motor stops.
        EVENTS: RuntimeEvent = "events", Qos { history: 4, buffer: 16, max_publishers: 8, max_subscribers: 16 };
        /// Velocity commands from an operator (`mbot drive`), obeyed only while fresh. No
        /// history: a robot that starts after a drive ended must not replay it.
        TELEOP: TeleopTwist = "teleop", Qos { history: 0, buffer: 8, max_publishers: 4, max_subscribers: 8 }, Origin::External;
        /// Commands from another process (`mbot stop`, `mbot explore`, `mbot localize`). No
        /// history: a daemon started after a command was sent must not obey it.
        COMMAND: Command = "command", Qos { history: 0, buffer: 8, max_publishers: 8, max_subscribers: 8 }, Origin::External;
        /// Every command reader's answer to each command.
        COMMAND_ACK: CommandAck = "command_ack", Qos { history: 0, buffer: 16, max_publishers: 8, max_subscribers: 8 };
    }

    /// Finds a topic by its short name.
    pub fn find(name: &str) -> Option<&'static TopicInfo> {
        ALL.iter().find(|t| t.name == name)
    }
}

#[cfg(test)]
mod tests {
    use super::topics;

    #[test]
    fn topic_names_are_unique_and_findable() {
        for (i, a) in topics::ALL.iter().enumerate() {
            for b in &topics::ALL[i + 1..] {
                assert_ne!(a.name, b.name);
            }
            assert_eq!(topics::find(a.name).unwrap().name, a.name);
        }
        assert!(topics::find("no_such_topic").is_none());
        assert_eq!(topics::find("scan").unwrap().payload_bytes, 16 + 16 * 2048);
        let external: Vec<_> = topics::ALL
            .iter()
            .filter(|t| t.origin == super::Origin::External)
            .map(|t| t.name)
            .collect();
        assert_eq!(external, ["goal", "sim_teleport", "teleop", "command"]);
    }
}
