//! The lcm_log module on the course's real logs (see `course_logs`; every test fails,
//! naming the folder, when they are absent): exact counts and rates per channel, every
//! fingerprint checked, and the LIDAR angle convention.

mod course_logs;

use course_logs::{log, logs_dir, CONVEX, SQUARE};
use mbot_drivers::lcm_log::{
    self, ccw_angle, summarize, LogReader, LogSource, Message, MessageType,
};

struct Expected {
    file: &'static str,
    bytes: usize,
    events: u64,
    duration_s: f64,
    /// channel, type, count, rate (Hz, to 0.01)
    channels: &'static [(&'static str, &'static str, u64, f64)],
}

/// Measured from the logs (rates are `(count - 1) / (last - first)` of each channel).
const LOGS: &[Expected] = &[
    Expected {
        file: SQUARE,
        bytes: 2_795_430,
        events: 6703,
        duration_s: 24.829814,
        channels: &[
            ("ODOMETRY", "odometry_t", 1240, 49.90),
            ("MBOT_IMU", "mbot_imu_t", 620, 24.93),
            ("MBOT_ENCODERS", "mbot_encoder_t", 620, 24.93),
            ("MBOT_MOTOR_COMMAND", "mbot_motor_command_t", 1383, 55.66),
            ("TRUE_POSE", "pose_xyt_t", 2428, 97.85),
            ("LIDAR", "lidar_t", 125, 5.02),
            ("MBOT_TIMESYNC", "timestamp_t", 25, 1.00),
            ("LCM_SELF_TEST", "unknown", 1, 0.0),
            ("SLAM_MAP", "occupancy_grid_t", 24, 1.01),
            ("SLAM_POSE", "pose_xyt_t", 118, 5.05),
            ("SLAM_PARTICLES", "particles_t", 117, 5.06),
            ("CONTROLLER_PATH", "robot_path_t", 1, 0.0),
            ("PATH_RECIEVED", "message_received_t", 1, 0.0),
        ],
    },
    Expected {
        file: CONVEX,
        bytes: 3_050_499,
        events: 8573,
        duration_s: 26.553374,
        channels: &[
            ("TRUE_POSE", "pose_xyt_t", 2543, 95.73),
            ("ODOMETRY", "odometry_t", 1324, 49.90),
            ("MBOT_IMU", "mbot_imu_t", 662, 24.93),
            ("MBOT_MOTOR_COMMAND", "mbot_motor_command_t", 2948, 111.15),
            ("MBOT_ENCODERS", "mbot_encoder_t", 662, 24.93),
            ("LIDAR", "lidar_t", 133, 5.01),
            ("MBOT_TIMESYNC", "timestamp_t", 26, 1.00),
            ("LCM_SELF_TEST", "unknown", 1, 0.0),
            ("SLAM_MAP", "occupancy_grid_t", 25, 1.01),
            ("SLAM_POSE", "pose_xyt_t", 124, 5.05),
            ("SLAM_PARTICLES", "particles_t", 124, 5.05),
            ("LCM_TUNNEL_INTROSPECT", "unknown", 1, 0.0),
        ],
    },
    Expected {
        file: "drive_square_odometry.log",
        bytes: 3_596_135,
        events: 45246,
        duration_s: 179.638600,
        channels: &[
            ("MBOT_IMU", "mbot_imu_t", 8977, 49.97),
            ("MBOT_ENCODERS", "mbot_encoder_t", 8977, 49.97),
            ("MBOT_WHEEL_CTRL", "mbot_wheel_ctrl_t", 8977, 49.97),
            ("ODOMETRY", "odometry_t", 8977, 49.97),
            ("MBOT_MOTOR_COMMAND", "mbot_motor_command_t", 9157, 50.97),
            ("MBOT_TIMESYNC", "timestamp_t", 179, 1.00),
            ("CONTROLLER_PATH", "robot_path_t", 1, 0.0),
            ("MSG_CONFIRM", "message_received_t", 1, 0.0),
        ],
    },
    Expected {
        file: "openloop_50.log",
        bytes: 183_620,
        events: 2087,
        duration_s: 13.891601,
        channels: &[
            ("MBOT_IMU", "mbot_imu_t", 695, 49.96),
            ("MBOT_ENCODERS", "mbot_encoder_t", 695, 49.96),
            ("MBOT_WHEEL_CTRL", "mbot_wheel_ctrl_t", 695, 49.96),
            ("MBOT_MOTOR_COMMAND", "mbot_motor_command_t", 2, 0.25),
        ],
    },
    Expected {
        file: "pid_50.log",
        bytes: 354_164,
        events: 4025,
        duration_s: 26.821982,
        channels: &[
            ("MBOT_IMU", "mbot_imu_t", 1341, 49.96),
            ("MBOT_ENCODERS", "mbot_encoder_t", 1341, 49.96),
            ("MBOT_WHEEL_CTRL", "mbot_wheel_ctrl_t", 1341, 49.96),
            ("MBOT_MOTOR_COMMAND", "mbot_motor_command_t", 2, 0.25),
        ],
    },
];

#[test]
fn every_log_has_the_measured_channels_counts_rates_and_duration() {
    let dir = logs_dir();
    for want in LOGS {
        let bytes = std::fs::read(dir.join(want.file)).unwrap();
        assert_eq!(bytes.len(), want.bytes, "{}", want.file);
        let s = summarize(&bytes);
        assert_eq!(s.error, None, "{}", want.file);
        assert_eq!(
            (s.events, s.skipped_bytes),
            (want.events, 0),
            "{}",
            want.file
        );
        assert!(
            (s.duration_s - want.duration_s).abs() < 1e-6,
            "{}: {}",
            want.file,
            s.duration_s
        );
        let got: Vec<_> = s
            .channels
            .iter()
            .map(|c| (c.channel.as_str(), c.type_name(), c.count))
            .collect();
        let expected: Vec<_> = want
            .channels
            .iter()
            .map(|&(c, t, n, _)| (c, t, n))
            .collect();
        assert_eq!(got, expected, "{}", want.file);
        for (c, &(_, _, _, rate)) in s.channels.iter().zip(want.channels) {
            assert!(
                (c.rate_hz - rate).abs() < 0.01,
                "{} {}: {} Hz",
                want.file,
                c.channel,
                c.rate_hz
            );
            assert!(c.first_s >= 0.0 && c.first_s <= c.last_s && c.last_s <= s.duration_s);
        }
        assert_eq!(s.channels.iter().map(|c| c.count).sum::<u64>(), want.events);
    }
}

#[test]
fn every_message_decodes_with_its_fingerprint_checked() {
    let dir = logs_dir();
    for want in LOGS {
        let bytes = std::fs::read(dir.join(want.file)).unwrap();
        let mut checked = 0u64;
        let mut reader = LogReader::new(&bytes);
        for event in reader.by_ref() {
            let event = event.unwrap();
            let Some(ty) = MessageType::for_channel(event.channel) else {
                // LCM_SELF_TEST and LCM_TUNNEL_INTROSPECT: no course type.
                assert!(event.channel.starts_with("LCM_"), "{}", event.channel);
                continue;
            };
            assert_eq!(event.fingerprint(), Some(ty.fingerprint()));
            let message = lcm_log::decode_event_as(&event, ty).unwrap();
            checked += 1;
            // Touch every element of the variable-length messages.
            match message {
                Message::Lidar(s) => {
                    for i in 0..s.len() {
                        let r = s.range(i);
                        assert!(r.is_finite() && (0.0..=40.0).contains(&r), "range {r}");
                        let th = s.theta(i);
                        assert!((-1e-6..=std::f32::consts::TAU).contains(&th), "theta {th}");
                        assert!(s.time_us(i) >= s.time_us(0));
                    }
                }
                Message::OccupancyGrid(g) => {
                    assert_eq!((g.width, g.height, g.meters_per_cell), (200, 200, 0.05));
                    assert_eq!(g.cells().count(), 40_000);
                }
                Message::Particles(p) => {
                    assert_eq!(p.len(), 150);
                    let total: f64 = p.iter().map(|q| q.weight).sum();
                    assert!(total.is_finite());
                }
                Message::Path(p) => assert!(p.iter().count() >= 2),
                Message::MessageReceived(m) => assert_eq!(m.channel, "CONTROLLER_PATH"),
                _ => {}
            }
        }
        let unknown = want.channels.iter().filter(|c| c.1 == "unknown").count() as u64;
        assert_eq!(checked, want.events - unknown, "{}", want.file);
        assert_eq!(reader.position(), bytes.len());
        // The log source keeps exactly those messages.
        let src = LogSource::from_bytes(bytes).unwrap();
        assert_eq!(src.len() as u64, checked);
        assert_eq!(src.events() as u64, want.events);
    }
}

#[test]
fn scans_have_about_208_beams_at_5_hz() {
    let path = log(SQUARE);
    let src = LogSource::open(&path).unwrap();
    let mut beams = Vec::new();
    for m in src.iter() {
        if let Message::Lidar(s) = m.message {
            beams.push(s.len());
            // The course's per-beam times span well under a millisecond.
            let span = s.time_us(s.len() - 1) - s.time_us(0);
            assert!((100..1000).contains(&span), "{span} us");
        }
    }
    assert_eq!(beams.len(), 125);
    assert_eq!(
        (beams.iter().min(), beams.iter().max()),
        (Some(&207), Some(&210))
    );
    assert_eq!(beams.iter().filter(|&&n| n == 209).count(), 70);
    assert_eq!(beams.iter().filter(|&&n| n == 208).count(), 44);
    let mean = beams.iter().sum::<usize>() as f64 / beams.len() as f64;
    assert!((208.0..209.0).contains(&mean), "{mean}");
}

/// Fraction of beam ends (0.1-5 m) within one cell of an occupied cell of the course's final
/// SLAM map, each scan projected from the next SLAM pose, at `heading + angle(theta)`.
fn map_agreement(src: &LogSource, angle: impl Fn(f32) -> f32) -> f64 {
    let grid = src
        .iter()
        .filter_map(|m| match m.message {
            Message::OccupancyGrid(g) => Some(g),
            _ => None,
        })
        .last()
        .unwrap();
    let slam: Vec<_> = src
        .iter()
        .filter(|m| m.channel == "SLAM_POSE")
        .map(|m| match m.message {
            Message::Pose(p) => (m.offset_ns, p),
            _ => unreachable!(),
        })
        .collect();
    let occupied = |x: f32, y: f32| {
        let cx = ((x - grid.origin_x) / grid.meters_per_cell).floor() as i64;
        let cy = ((y - grid.origin_y) / grid.meters_per_cell).floor() as i64;
        (-1..=1).any(|dy| {
            (-1..=1).any(|dx| {
                let (i, j) = (cx + dx, cy + dy);
                i >= 0 && j >= 0 && grid.cell(i as usize, j as usize).is_some_and(|c| c > 0)
            })
        })
    };
    let (mut hits, mut total) = (0u64, 0u64);
    for m in src.iter() {
        let Message::Lidar(s) = m.message else {
            continue;
        };
        let Some((_, pose)) = slam.iter().find(|(t, _)| *t >= m.offset_ns) else {
            continue;
        };
        for i in 0..s.len() {
            let r = s.range(i);
            if !(0.1..=5.0).contains(&r) {
                continue;
            }
            let a = pose.theta + angle(s.theta(i));
            hits += u64::from(occupied(pose.x + r * a.cos(), pose.y + r * a.sin()));
            total += 1;
        }
    }
    hits as f64 / total as f64
}

#[test]
fn lidar_thetas_are_clockwise_and_the_converted_angles_fit_the_courses_map() {
    let path = log(SQUARE);
    let src = LogSource::open(&path).unwrap();
    let converted = map_agreement(&src, ccw_angle);
    let as_recorded = map_agreement(&src, |th| th);
    println!("beam ends on the map: converted {converted:.3}, as recorded {as_recorded:.3}");
    assert!(converted > 0.95, "{converted}");
    assert!(as_recorded < 0.7, "{as_recorded}");
    // The first beam is straight ahead, and a scan turns counter-clockwise in time.
    let s = src
        .iter()
        .find_map(|m| match m.message {
            Message::Lidar(s) => Some(s),
            _ => None,
        })
        .unwrap();
    assert!(ccw_angle(s.theta(0)).abs() < 0.05);
    assert!(ccw_angle(s.theta(10)) > ccw_angle(s.theta(0)));
}
