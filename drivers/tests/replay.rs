//! The replay module on the course's real logs (from `$MBOT_DATA/lcm/logs`, default
//! `../shared/data` from the workspace root; every test skips with a note when absent):
//! exact counts and rates per channel, every fingerprint checked, the LIDAR angle convention,
//! truncated and corrupted copies, and the `replay` actor in lockstep.

use mbot_drivers::replay::{
    self, ccw_angle, fill_scan_timed, scan_period_and_span_ns, summarize, LogError, LogReader,
    Message, MessageType, ReplaySource,
};
use mbot_runtime::bus::{Bus, Transport};
use mbot_runtime::clock::{Clock, SimClock};
use mbot_runtime::executor::lockstep::Lockstep;
use mbot_runtime::executor::RunContext;
use mbot_runtime::msg::LidarScan;
use mbot_runtime::safety::MotorSafety;
use mbot_runtime::{topics, ActorRegistry, RobotConfig, Schedule};
use std::path::{Path, PathBuf};

/// The recorded logs; the tests fail without them rather than pass having tested nothing.
fn logs_dir() -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let data = std::env::var_os("MBOT_DATA")
        .map_or_else(|| PathBuf::from("../shared/data"), PathBuf::from);
    let dir = root.join(data).join("lcm/logs");
    assert!(
        dir.is_dir(),
        "no LCM logs at {}: set MBOT_DATA to the shared data folder",
        dir.display()
    );
    dir
}

fn log(name: &str) -> PathBuf {
    let path = logs_dir().join(name);
    assert!(path.is_file(), "{} is missing", path.display());
    path
}

const SQUARE: &str = "sweep_drive_square_10mx10m_5cm.log";
const CONVEX: &str = "sweep_convex_10mx10m_5cm.log";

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
            let message = replay::decode_event_as(&event, ty).unwrap();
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
        // The replay source keeps exactly those messages.
        let src = ReplaySource::from_bytes(bytes).unwrap();
        assert_eq!(src.len() as u64, checked);
        assert_eq!(src.events() as u64, want.events);
    }
}

#[test]
fn scans_have_about_208_beams_at_5_hz() {
    let path = log(SQUARE);
    let src = ReplaySource::open(&path).unwrap();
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
fn map_agreement(src: &ReplaySource, angle: impl Fn(f32) -> f32) -> f64 {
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
    let src = ReplaySource::open(&path).unwrap();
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

/// Offset, end, channel and channel length of every event of a file.
fn event_spans(bytes: &[u8]) -> Vec<(u64, u64, String, usize)> {
    LogReader::new(bytes)
        .map(|e| {
            let e = e.unwrap();
            let end = e.data_offset() + e.data.len() as u64;
            (e.offset, end, e.channel.to_string(), e.channel.len())
        })
        .collect()
}

fn temp_dir() -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mbot-replay-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn truncated_copies_fail_at_the_offset_of_the_cut_event() {
    let path = log(SQUARE);
    let bytes = std::fs::read(&path).unwrap();
    let spans = event_spans(&bytes);
    let dir = temp_dir();
    // Cuts inside a header, a channel name and data, of small and large events.
    let slam_map = spans.iter().position(|s| s.2 == "SLAM_MAP").unwrap();
    let lidar = spans.iter().position(|s| s.2 == "LIDAR").unwrap();
    let mut cuts = vec![
        10,
        spans[1].0 + 3,
        spans[100].0 + 28 + 2,
        spans[lidar].0 + 28 + 5 + 1000,
        spans[slam_map].0 + 20_000,
        bytes.len() as u64 - 1,
    ];
    cuts.extend((1..40).map(|k| k * 69_997));
    for cut in cuts {
        let (offset, _, channel, channel_len) = spans
            .iter()
            .find(|s| s.0 < cut && cut < s.1)
            .cloned()
            .unwrap();
        let file = dir.join(format!("cut-{cut}.log"));
        std::fs::write(&file, &bytes[..cut as usize]).unwrap();
        let err = ReplaySource::open(&file).unwrap_err();
        assert_eq!(err.offset(), offset, "cut at {cut}: {err}");
        let header_end = offset + 28;
        match &err {
            LogError::TruncatedHeader { available, .. } => {
                assert!(cut < header_end);
                assert_eq!(*available, cut - offset);
            }
            LogError::TruncatedEvent { channel: c, .. } => {
                assert!(cut >= header_end);
                let whole_channel = cut >= header_end + channel_len as u64;
                assert_eq!(c.as_deref(), whole_channel.then_some(channel.as_str()));
            }
            other => panic!("cut at {cut}: unexpected {other}"),
        }
        assert!(err.to_string().contains(&format!("byte {offset}")), "{err}");
        // The summary keeps what came before the cut.
        let s = summarize(&bytes[..cut as usize]);
        assert_eq!(s.error.as_ref().map(LogError::offset), Some(offset));
        assert_eq!(
            s.events as usize,
            spans.iter().filter(|s| s.1 <= cut).count()
        );
        std::fs::remove_file(&file).unwrap();
    }
    // A cut at an event boundary is a shorter, valid log.
    let boundary = spans[500].1 as usize;
    assert_eq!(summarize(&bytes[..boundary]).events, 501);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_flipped_fingerprint_byte_names_the_offset_and_channel() {
    let path = log(SQUARE);
    let bytes = std::fs::read(&path).unwrap();
    let events: Vec<_> = LogReader::new(&bytes).map(Result::unwrap).collect();
    for (channel, nth, byte) in [
        ("LIDAR", 60, 0),
        ("TRUE_POSE", 1000, 7),
        ("MBOT_ENCODERS", 3, 4),
    ] {
        let e = events
            .iter()
            .filter(|e| e.channel == channel)
            .nth(nth)
            .unwrap();
        let mut copy = bytes.clone();
        copy[e.data_offset() as usize + byte] ^= 0x10;
        let err = ReplaySource::from_bytes(copy.clone()).unwrap_err();
        match &err {
            LogError::Fingerprint {
                offset,
                channel: c,
                expected,
                found,
                ..
            } => {
                assert_eq!((*offset, c.as_str()), (e.offset, channel));
                assert_eq!(*expected ^ *found, 0x10 << (8 * (7 - byte)));
            }
            other => panic!("{other}"),
        }
        let text = err.to_string();
        assert!(
            text.contains(&format!("byte {}", e.offset)) && text.contains(channel),
            "{text}"
        );
        assert_eq!(summarize(&copy).error, Some(err));
    }
}

#[test]
fn a_corrupt_beam_count_is_refused_with_its_offset() {
    let path = log(SQUARE);
    let mut bytes = std::fs::read(&path).unwrap();
    let e = LogReader::new(&bytes)
        .map(Result::unwrap)
        .find(|e| e.channel == "LIDAR")
        .unwrap();
    let (offset, at) = (e.offset, e.data_offset() + 16);
    bytes[at as usize..at as usize + 4].copy_from_slice(&(1i32 << 30).to_be_bytes());
    let err = ReplaySource::from_bytes(bytes).unwrap_err();
    assert!(
        matches!(&err, LogError::Decode { offset: o, at: a, channel, .. }
            if *o == offset && *a == at && channel == "LIDAR"),
        "{err}"
    );
}

#[test]
fn garbage_between_events_is_skipped_and_counted() {
    let path = log(CONVEX);
    let bytes = std::fs::read(&path).unwrap();
    let spans = event_spans(&bytes);
    let at = spans[2000].0 as usize;
    let mut copy = bytes[..at].to_vec();
    copy.extend([0xED, 0xA1, 0x00, 0x42, 0x13]);
    copy.extend(&bytes[at..]);
    let src = ReplaySource::from_bytes(copy).unwrap();
    let clean = ReplaySource::from_bytes(bytes).unwrap();
    assert_eq!((src.skipped_bytes(), src.events()), (5, clean.events()));
    assert_eq!(src.len(), clean.len());
}

const REPLAY_SCHEDULE: &str = r#"
name = "replay"
[[executor]]
name = "replay"
trigger = { fixed_rate = { rate_hz = 1000.0 } }
actors = ["replay"]
"#;

#[test]
fn the_replay_actor_publishes_the_logs_first_seconds_in_lockstep() {
    let path = log(SQUARE);
    let mut registry = ActorRegistry::default();
    replay::register(&mut registry);
    let text = format!(
        "{REPLAY_SCHEDULE}[params.replay]\nlog = {}\n",
        toml::Value::String(path.display().to_string())
    );
    let schedule = Schedule::parse(Path::new("replay.toml"), &text, &registry).unwrap();
    let robot = RobotConfig::with_name(&format!("rp{}-lockstep", std::process::id()));
    let (bus, mut lockstep) =
        Lockstep::start_local(&schedule, &robot, &registry, MotorSafety::new(), 1).unwrap();
    let scans = bus.subscriber(topics::SCAN).unwrap();
    let truth = bus.subscriber(topics::TRUE_POSE).unwrap();
    let encoders = bus.subscriber(topics::ENCODERS).unwrap();
    let imu = bus.subscriber(topics::IMU).unwrap();
    let odometry = bus.subscriber(topics::ODOMETRY).unwrap();

    // The first tick is at 1 ms: the replay clock starts there. Run 3 s of log time, at
    // 1 kHz so that no subscriber buffer overflows (robot messages reached the logger in
    // bursts of up to 10 odometry messages in a millisecond; those are not all counted).
    let (t0, span_ns) = (1_000_000u64, 3_000_000_000u64);
    let mut first_scan: Option<Box<LidarScan>> = None;
    let (mut n_scans, mut n_truth, mut n_enc, mut n_imu) = (0, 0, 0, 0);
    let mut last_stamp = 0;
    while lockstep
        .next_deadline_ns()
        .is_some_and(|t| t <= t0 + span_ns)
    {
        lockstep.step().unwrap();
        while let Some(s) = scans.receive().unwrap() {
            assert!(s.stamp_ns >= last_stamp && s.stamp_ns <= lockstep.clock().now_ns());
            last_stamp = s.stamp_ns;
            if first_scan.is_none() {
                first_scan = Some(Box::new(*s));
            }
            n_scans += 1;
        }
        while truth.receive().unwrap().is_some() {
            n_truth += 1;
        }
        while encoders.receive().unwrap().is_some() {
            n_enc += 1;
        }
        while imu.receive().unwrap().is_some() {
            n_imu += 1;
        }
    }
    let last_odometry = *odometry.latest().unwrap().unwrap();
    lockstep.stop();

    let src = ReplaySource::open(&path).unwrap();
    let in_span = |channel: &str| {
        src.iter()
            .filter(|m| m.channel == channel && m.offset_ns <= span_ns)
            .count()
    };
    assert_eq!(
        (n_scans, n_truth, n_enc, n_imu),
        (
            in_span("LIDAR"),
            in_span("TRUE_POSE"),
            in_span("MBOT_ENCODERS"),
            in_span("MBOT_IMU")
        )
    );
    // Measured: 15 scans, 311 true poses, 75 encoder and IMU messages in the first 3 s.
    assert_eq!((n_scans, n_truth, n_enc, n_imu), (15, 311, 75, 75));

    // The scan is the log's, angles converted, stamped t0 + its log offset.
    let logged = src.iter().find(|m| m.channel == "LIDAR").unwrap();
    let Message::Lidar(view) = logged.message else {
        unreachable!()
    };
    let mut expected = LidarScan::boxed_empty();
    // Stamped with the scan's own time counted from the log's first event (clamped at 0: the
    // robot's clock runs behind the logger's). The recorder stamped each rotation at once
    // when it ended (its beam times span 0.2 ms of a 203 ms period), so the beams are
    // spread over the period before that stamp.
    let own_ns = (view.utime - src.first_utime_us()).max(0) as u64 * 1000;
    let (period_ns, beam_span_ns) = scan_period_and_span_ns(&src).unwrap();
    assert_eq!((period_ns, beam_span_ns), (202_954_000, 200_000));
    fill_scan_timed(&view, t0 + own_ns, Some(period_ns), &mut expected);
    let got = first_scan.unwrap();
    let last_beam_ns = u64::from(got.time_offset_ns[207]);
    // The last beam at the scan's stamp (the first scan's start clamps at the clock's 0).
    assert_eq!(got.stamp_ns, (t0 + own_ns).saturating_sub(last_beam_ns));
    assert_eq!(got.stamp_ns, expected.stamp_ns);
    assert!((last_beam_ns as f64 - 202.954e6 * 207.0 / 208.0).abs() < 1e4);
    assert_eq!(got.beam_count, 208);
    assert!(got.beams().eq(expected.beams()));
    // The latest odometry is the last one logged in the span.
    let last = src
        .iter()
        .filter(|m| m.channel == "ODOMETRY" && m.offset_ns <= span_ns)
        .last()
        .unwrap();
    let Message::Pose(p) = last.message else {
        unreachable!()
    };
    let own_ns = (p.utime - src.first_utime_us()).max(0) as u64 * 1000;
    assert_eq!(last_odometry.stamp_ns, t0 + own_ns);
    assert_eq!(
        (last_odometry.x_m, last_odometry.theta_rad),
        (p.x.into(), p.theta.into())
    );
}

#[test]
fn a_bad_log_parameter_is_refused_when_the_actor_is_built() {
    let mut registry = ActorRegistry::default();
    replay::register(&mut registry);
    for (params, needle) in [
        ("log = \"/nonexistent/x.log\"", "/nonexistent/x.log"),
        ("log = \"a.log\"\nspeed = 2.0", "speed"),
        ("", "log"),
    ] {
        let text = format!("{REPLAY_SCHEDULE}[params.replay]\n{params}\n");
        let schedule = Schedule::parse(Path::new("replay.toml"), &text, &registry).unwrap();
        let robot = RobotConfig::with_name(&format!("rp{}-bad", std::process::id()));
        let run = RunContext {
            schedule: &schedule,
            robot: &robot,
            registry: &registry,
            clock: Clock::Simulated(SimClock::new(0)),
            safety: MotorSafety::new(),
            seed: 1,
        };
        let bus = Bus::new(Transport::Local, &robot.name, "test").unwrap();
        let err = Lockstep::start(&run, &bus).err().unwrap().to_string();
        assert!(err.contains(needle), "{err}");
    }
}
