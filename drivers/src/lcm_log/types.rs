//! The course's message types (`TYPES.md`): fingerprints, fixed-size messages, and decoding
//! of any of them from an event's data, fingerprint first.

use super::error::{DecodeError, LogError};
use super::reader::Event;
use super::views::{GridView, LidarView, ParticlesView, PathView};
use super::wire::Cursor;

/// A message type of the course's logs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum MessageType {
    Lidar,
    PoseXyt,
    /// Same layout and fingerprint as [`MessageType::PoseXyt`].
    Odometry,
    MbotImu,
    MbotEncoder,
    MbotMotorCommand,
    MbotWheelCtrl,
    Timestamp,
    OccupancyGrid,
    Particles,
    RobotPath,
    MessageReceived,
    ExplorationStatus,
}

impl MessageType {
    pub const ALL: [MessageType; 13] = [
        MessageType::Lidar,
        MessageType::PoseXyt,
        MessageType::Odometry,
        MessageType::MbotImu,
        MessageType::MbotEncoder,
        MessageType::MbotMotorCommand,
        MessageType::MbotWheelCtrl,
        MessageType::Timestamp,
        MessageType::OccupancyGrid,
        MessageType::Particles,
        MessageType::RobotPath,
        MessageType::MessageReceived,
        MessageType::ExplorationStatus,
    ];

    /// The LCM type name.
    pub fn name(self) -> &'static str {
        match self {
            MessageType::Lidar => "lidar_t",
            MessageType::PoseXyt => "pose_xyt_t",
            MessageType::Odometry => "odometry_t",
            MessageType::MbotImu => "mbot_imu_t",
            MessageType::MbotEncoder => "mbot_encoder_t",
            MessageType::MbotMotorCommand => "mbot_motor_command_t",
            MessageType::MbotWheelCtrl => "mbot_wheel_ctrl_t",
            MessageType::Timestamp => "timestamp_t",
            MessageType::OccupancyGrid => "occupancy_grid_t",
            MessageType::Particles => "particles_t",
            MessageType::RobotPath => "robot_path_t",
            MessageType::MessageReceived => "message_received_t",
            MessageType::ExplorationStatus => "exploration_status_t",
        }
    }

    /// The 8-byte value before the fields of every message of this type.
    pub fn fingerprint(self) -> u64 {
        match self {
            MessageType::Lidar => 0x89dc_5b87_9a50_56cf,
            MessageType::PoseXyt | MessageType::Odometry => 0x1f31_7af1_2462_76ac,
            MessageType::MbotImu => 0x5d3f_1ec7_4214_2382,
            MessageType::MbotEncoder => 0xa8b0_4e85_ffa9_d1d1,
            MessageType::MbotMotorCommand => 0xe817_386d_f0c4_05a3,
            MessageType::MbotWheelCtrl => 0xd88a_1e90_0e51_1606,
            MessageType::Timestamp => 0x4d0d_41c1_f105_b12f,
            MessageType::OccupancyGrid => 0xd544_7e49_4a66_cc92,
            MessageType::Particles => 0xe2a7_67ec_6d2a_b420,
            MessageType::RobotPath => 0xefad_f583_af37_4079,
            MessageType::MessageReceived => 0x1eae_5c60_80a6_edc7,
            MessageType::ExplorationStatus => 0x8d98_0c01_2cd8_57c6,
        }
    }

    /// The type with this fingerprint (`pose_xyt_t` for the one odometry shares).
    pub fn from_fingerprint(fingerprint: u64) -> Option<Self> {
        Self::ALL
            .into_iter()
            .find(|t| t.fingerprint() == fingerprint)
    }

    /// The type the course publishes on `channel`, if it is one of the known channels.
    pub fn for_channel(channel: &str) -> Option<Self> {
        Some(match channel {
            "LIDAR" => MessageType::Lidar,
            "ODOMETRY" => MessageType::Odometry,
            "TRUE_POSE" | "SLAM_POSE" => MessageType::PoseXyt,
            "MBOT_IMU" => MessageType::MbotImu,
            "MBOT_ENCODERS" => MessageType::MbotEncoder,
            "MBOT_MOTOR_COMMAND" => MessageType::MbotMotorCommand,
            "MBOT_WHEEL_CTRL" => MessageType::MbotWheelCtrl,
            "MBOT_TIMESYNC" => MessageType::Timestamp,
            "SLAM_MAP" => MessageType::OccupancyGrid,
            "SLAM_PARTICLES" => MessageType::Particles,
            "CONTROLLER_PATH" => MessageType::RobotPath,
            "PATH_RECIEVED" | "MSG_CONFIRM" => MessageType::MessageReceived,
            "EXPLORATION_STATUS" => MessageType::ExplorationStatus,
            _ => return None,
        })
    }

    /// The type of a message seen on `channel` with `fingerprint`: the channel's own type
    /// when the fingerprint is its, else whichever type has that fingerprint.
    pub fn identify(channel: &str, fingerprint: u64) -> Option<Self> {
        Self::for_channel(channel)
            .filter(|t| t.fingerprint() == fingerprint)
            .or_else(|| Self::from_fingerprint(fingerprint))
    }
}

/// `pose_xyt_t` and `odometry_t`: a pose in the plane.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PoseXyt {
    pub utime: i64,
    pub x: f32,
    pub y: f32,
    pub theta: f32,
}

/// `mbot_imu_t`. The course's firmware reports the gyro in degrees per second, the
/// acceleration in m/s^2 and the Tait-Bryan angles (roll, pitch, yaw) in radians.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MbotImu {
    pub utime: i64,
    pub gyro: [f32; 3],
    pub accel: [f32; 3],
    pub mag: [f32; 3],
    pub tb_angles: [f32; 3],
    pub temp: f32,
}

/// `mbot_encoder_t`: cumulative ticks and the change since the previous message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct MbotEncoder {
    pub utime: i64,
    pub left_ticks: i64,
    pub right_ticks: i64,
    pub left_delta: i16,
    pub right_delta: i16,
}

/// `mbot_motor_command_t`: a velocity command.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MotorCommand {
    pub utime: i64,
    pub trans_v: f32,
    pub angular_v: f32,
}

/// `mbot_wheel_ctrl_t`: the wheel controller's commands and measurements.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelCtrl {
    pub utime: i64,
    pub left_motor_pwm_cmd: f32,
    pub right_motor_pwm_cmd: f32,
    pub left_motor_vel_cmd: f32,
    pub right_motor_vel_cmd: f32,
    pub left_motor_vel: f32,
    pub right_motor_vel: f32,
}

/// `message_received_t`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MessageReceived<'a> {
    pub utime: i64,
    pub creation_time: i64,
    pub channel: &'a str,
}

/// `exploration_status_t`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ExplorationStatus {
    pub utime: i64,
    pub team_number: i32,
    pub state: i8,
    pub status: i8,
}

/// A decoded message. Variable-length messages are views that read their arrays from the
/// log's bytes on demand, so decoding never allocates.
#[derive(Debug, Clone, Copy)]
pub enum Message<'a> {
    Lidar(LidarView<'a>),
    /// `pose_xyt_t` or `odometry_t`.
    Pose(PoseXyt),
    Imu(MbotImu),
    Encoder(MbotEncoder),
    MotorCommand(MotorCommand),
    WheelCtrl(WheelCtrl),
    Timestamp(i64),
    OccupancyGrid(GridView<'a>),
    Particles(ParticlesView<'a>),
    Path(PathView<'a>),
    MessageReceived(MessageReceived<'a>),
    ExplorationStatus(ExplorationStatus),
}

impl Message<'_> {
    /// The message's own `utime` field (microseconds on its sender's clock).
    pub fn utime(&self) -> i64 {
        match self {
            Message::Lidar(m) => m.utime,
            Message::Pose(m) => m.utime,
            Message::Imu(m) => m.utime,
            Message::Encoder(m) => m.utime,
            Message::MotorCommand(m) => m.utime,
            Message::WheelCtrl(m) => m.utime,
            Message::Timestamp(t) => *t,
            Message::OccupancyGrid(m) => m.utime,
            Message::Particles(m) => m.utime,
            Message::Path(m) => m.utime,
            Message::MessageReceived(m) => m.utime,
            Message::ExplorationStatus(m) => m.utime,
        }
    }
}

fn f32x3(c: &mut Cursor, field: &'static str) -> Result<[f32; 3], DecodeError> {
    Ok([
        c.finite_f32(field)?,
        c.finite_f32(field)?,
        c.finite_f32(field)?,
    ])
}

/// Reads a nested `pose_xyt_t` (no fingerprint).
pub(crate) fn pose_fields(c: &mut Cursor) -> Result<PoseXyt, DecodeError> {
    Ok(PoseXyt {
        utime: c.i64("utime")?,
        x: c.finite_f32("x")?,
        y: c.finite_f32("y")?,
        theta: c.finite_f32("theta")?,
    })
}

/// Decodes `data` (fingerprint, then fields) as a message of type `ty`; the data must end
/// exactly after the last field.
pub fn decode(ty: MessageType, data: &[u8]) -> Result<Message<'_>, DecodeError> {
    let mut c = Cursor::new(data);
    c.fingerprint(ty.fingerprint())?;
    let message = match ty {
        MessageType::Lidar => Message::Lidar(LidarView::decode(&mut c)?),
        MessageType::PoseXyt | MessageType::Odometry => Message::Pose(pose_fields(&mut c)?),
        MessageType::MbotImu => Message::Imu(MbotImu {
            utime: c.i64("utime")?,
            gyro: f32x3(&mut c, "gyro")?,
            accel: f32x3(&mut c, "accel")?,
            mag: f32x3(&mut c, "mag")?,
            tb_angles: f32x3(&mut c, "tb_angles")?,
            temp: c.f32("temp")?,
        }),
        MessageType::MbotEncoder => Message::Encoder(MbotEncoder {
            utime: c.i64("utime")?,
            left_ticks: c.i64("leftticks")?,
            right_ticks: c.i64("rightticks")?,
            left_delta: c.i16("left_delta")?,
            right_delta: c.i16("right_delta")?,
        }),
        MessageType::MbotMotorCommand => Message::MotorCommand(MotorCommand {
            utime: c.i64("utime")?,
            trans_v: c.f32("trans_v")?,
            angular_v: c.f32("angular_v")?,
        }),
        MessageType::MbotWheelCtrl => Message::WheelCtrl(WheelCtrl {
            utime: c.i64("utime")?,
            left_motor_pwm_cmd: c.f32("left_motor_pwm_cmd")?,
            right_motor_pwm_cmd: c.f32("right_motor_pwm_cmd")?,
            left_motor_vel_cmd: c.f32("left_motor_vel_cmd")?,
            right_motor_vel_cmd: c.f32("right_motor_vel_cmd")?,
            left_motor_vel: c.f32("left_motor_vel")?,
            right_motor_vel: c.f32("right_motor_vel")?,
        }),
        MessageType::Timestamp => Message::Timestamp(c.i64("utime")?),
        MessageType::OccupancyGrid => Message::OccupancyGrid(GridView::decode(&mut c)?),
        MessageType::Particles => Message::Particles(ParticlesView::decode(&mut c)?),
        MessageType::RobotPath => Message::Path(PathView::decode(&mut c)?),
        MessageType::MessageReceived => Message::MessageReceived(MessageReceived {
            utime: c.i64("utime")?,
            creation_time: c.i64("creation_time")?,
            channel: c.string("channel")?,
        }),
        MessageType::ExplorationStatus => Message::ExplorationStatus(ExplorationStatus {
            utime: c.i64("utime")?,
            team_number: c.i32("team_number")?,
            state: c.i8("state")?,
            status: c.i8("status")?,
        }),
    };
    c.finish()?;
    Ok(message)
}

/// Decodes an event as its channel's type ([`MessageType::for_channel`]); `Ok(None)` for
/// channels of no known type. Errors name the event's offset and channel.
pub fn decode_event<'a>(event: &Event<'a>) -> Result<Option<(MessageType, Message<'a>)>, LogError> {
    let Some(ty) = MessageType::for_channel(event.channel) else {
        return Ok(None);
    };
    decode_event_as(event, ty).map(|m| Some((ty, m)))
}

/// Decodes an event as `ty`, turning a decoding failure into a [`LogError`] with offsets.
pub fn decode_event_as<'a>(event: &Event<'a>, ty: MessageType) -> Result<Message<'a>, LogError> {
    decode(ty, event.data).map_err(|reason| match reason {
        DecodeError::Fingerprint { expected, found } => LogError::Fingerprint {
            offset: event.offset,
            channel: event.channel.to_string(),
            type_name: ty.name(),
            expected,
            found,
        },
        reason => LogError::Decode {
            offset: event.offset,
            channel: event.channel.to_string(),
            type_name: ty.name(),
            at: event.data_offset() + reason.pos() as u64,
            reason,
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fingerprints_identify_types_and_channels_disambiguate_shared_ones() {
        for t in MessageType::ALL {
            let found = MessageType::from_fingerprint(t.fingerprint()).unwrap();
            assert_eq!(found.fingerprint(), t.fingerprint());
        }
        let fp = MessageType::Odometry.fingerprint();
        assert_eq!(
            MessageType::identify("ODOMETRY", fp),
            Some(MessageType::Odometry)
        );
        assert_eq!(
            MessageType::identify("TRUE_POSE", fp),
            Some(MessageType::PoseXyt)
        );
        assert_eq!(
            MessageType::identify("LIDAR", fp),
            Some(MessageType::PoseXyt)
        );
        assert_eq!(MessageType::identify("LCM_SELF_TEST", 0x6c63_6d20), None);
    }

    #[test]
    fn decodes_a_pose_and_refuses_a_wrong_fingerprint_or_extra_bytes() {
        let mut data = MessageType::PoseXyt.fingerprint().to_be_bytes().to_vec();
        data.extend(7i64.to_be_bytes());
        for v in [1.5f32, -2.0, 0.25] {
            data.extend(v.to_be_bytes());
        }
        let Message::Pose(p) = decode(MessageType::PoseXyt, &data).unwrap() else {
            panic!("not a pose");
        };
        assert_eq!((p.utime, p.x, p.y, p.theta), (7, 1.5, -2.0, 0.25));
        assert!(matches!(
            decode(MessageType::MbotImu, &data),
            Err(DecodeError::Fingerprint { .. })
        ));
        data.push(0);
        assert!(matches!(
            decode(MessageType::PoseXyt, &data),
            Err(DecodeError::Trailing { extra: 1, .. })
        ));
        data.truncate(20);
        assert!(matches!(
            decode(MessageType::PoseXyt, &data),
            Err(DecodeError::Short { field: "y", .. })
        ));
    }

    #[test]
    fn a_pose_or_odometry_that_is_not_a_number_is_refused_at_its_field() {
        for (x, text) in [
            (f32::NAN, "NaN"),
            (f32::INFINITY, "inf"),
            (f32::NEG_INFINITY, "-inf"),
        ] {
            let mut data = MessageType::Odometry.fingerprint().to_be_bytes().to_vec();
            data.extend(7i64.to_be_bytes());
            for v in [0.5f32, x, 0.25] {
                data.extend(v.to_be_bytes());
            }
            // 8 fingerprint + 8 utime + 4 x: y starts at byte 20 of the data.
            assert_eq!(
                decode(MessageType::Odometry, &data).err(),
                Some(DecodeError::NotFinite {
                    field: "y",
                    value: text,
                    pos: 20
                })
            );
        }
    }
}
