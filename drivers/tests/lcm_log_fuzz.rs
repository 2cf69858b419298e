//! The LCM log reader and decoders on hostile input: random bytes, and random mutations of a
//! small valid log built here. Nothing may panic, loop forever, or read past the end (every
//! event and array it hands out lies inside the input).

use mbot_drivers::lcm_log::reader::write_event;
use mbot_drivers::lcm_log::{
    decode, decode_event, fill_scan, summarize, LogReader, LogSource, Message, MessageType,
};
use mbot_runtime::msg::LidarScan;
use proptest::prelude::*;

fn fp(ty: MessageType) -> Vec<u8> {
    ty.fingerprint().to_be_bytes().to_vec()
}

fn put(out: &mut Vec<u8>, bytes: impl IntoIterator<Item = u8>) {
    out.extend(bytes);
}

fn pose_fields(out: &mut Vec<u8>, utime: i64, x: f32, y: f32, theta: f32) {
    put(out, utime.to_be_bytes());
    for v in [x, y, theta] {
        put(out, v.to_be_bytes());
    }
}

/// A valid log with one message of every type and an unknown channel.
fn synthetic_log() -> Vec<u8> {
    let mut log = Vec::new();
    let mut t = 1_000_000i64;
    let mut event = |log: &mut Vec<u8>, channel: &str, data: &[u8]| {
        t += 10_000;
        write_event(log, t / 10_000, t, channel, data);
    };
    // lidar_t with 3 beams
    let mut d = fp(MessageType::Lidar);
    put(&mut d, 5i64.to_be_bytes());
    put(&mut d, 3i32.to_be_bytes());
    for v in [1.0f32, 2.0, 3.0, 6.2, 3.1, 0.1] {
        put(&mut d, v.to_be_bytes());
    }
    for v in [10i64, 11, 12] {
        put(&mut d, v.to_be_bytes());
    }
    for v in [1.0f32, 2.0, 3.0] {
        put(&mut d, v.to_be_bytes());
    }
    event(&mut log, "LIDAR", &d);
    for channel in ["ODOMETRY", "TRUE_POSE"] {
        let mut d = fp(MessageType::PoseXyt);
        pose_fields(&mut d, 6, 0.5, -0.5, 1.0);
        event(&mut log, channel, &d);
    }
    let mut d = fp(MessageType::MbotImu);
    put(&mut d, 7i64.to_be_bytes());
    for i in 0..13 {
        put(&mut d, (i as f32).to_be_bytes());
    }
    event(&mut log, "MBOT_IMU", &d);
    let mut d = fp(MessageType::MbotEncoder);
    for v in [8i64, 100, -100] {
        put(&mut d, v.to_be_bytes());
    }
    put(&mut d, 3i16.to_be_bytes());
    put(&mut d, (-3i16).to_be_bytes());
    event(&mut log, "MBOT_ENCODERS", &d);
    let mut d = fp(MessageType::MbotMotorCommand);
    put(&mut d, 9i64.to_be_bytes());
    put(&mut d, 0.2f32.to_be_bytes());
    put(&mut d, 0.1f32.to_be_bytes());
    event(&mut log, "MBOT_MOTOR_COMMAND", &d);
    let mut d = fp(MessageType::MbotWheelCtrl);
    put(&mut d, 10i64.to_be_bytes());
    for i in 0..6 {
        put(&mut d, (i as f32).to_be_bytes());
    }
    event(&mut log, "MBOT_WHEEL_CTRL", &d);
    let mut d = fp(MessageType::Timestamp);
    put(&mut d, 11i64.to_be_bytes());
    event(&mut log, "MBOT_TIMESYNC", &d);
    // occupancy_grid_t 3 x 2
    let mut d = fp(MessageType::OccupancyGrid);
    put(&mut d, 12i64.to_be_bytes());
    for v in [-1.0f32, -1.0, 0.05] {
        put(&mut d, v.to_be_bytes());
    }
    for v in [3i32, 2, 6] {
        put(&mut d, v.to_be_bytes());
    }
    put(&mut d, [0, 1, 2, 0x7f, 0x80, 0xff]);
    event(&mut log, "SLAM_MAP", &d);
    // particles_t with 2
    let mut d = fp(MessageType::Particles);
    put(&mut d, 13i64.to_be_bytes());
    put(&mut d, 2i32.to_be_bytes());
    for k in 0..2 {
        pose_fields(&mut d, k, 1.0, 2.0, 3.0);
        pose_fields(&mut d, k, 1.5, 2.5, 3.5);
        put(&mut d, 0.5f64.to_be_bytes());
    }
    event(&mut log, "SLAM_PARTICLES", &d);
    // robot_path_t with 2
    let mut d = fp(MessageType::RobotPath);
    put(&mut d, 14i64.to_be_bytes());
    put(&mut d, 2i32.to_be_bytes());
    pose_fields(&mut d, 0, 0.0, 0.0, 0.0);
    pose_fields(&mut d, 0, 1.0, 0.0, 0.0);
    event(&mut log, "CONTROLLER_PATH", &d);
    let mut d = fp(MessageType::MessageReceived);
    put(&mut d, 15i64.to_be_bytes());
    put(&mut d, 16i64.to_be_bytes());
    put(&mut d, 16i32.to_be_bytes());
    put(&mut d, *b"CONTROLLER_PATH\0");
    event(&mut log, "PATH_RECIEVED", &d);
    let mut d = fp(MessageType::ExplorationStatus);
    put(&mut d, 17i64.to_be_bytes());
    put(&mut d, 3i32.to_be_bytes());
    put(&mut d, [1, 0]);
    event(&mut log, "EXPLORATION_STATUS", &d);
    event(&mut log, "LCM_SELF_TEST", b"lcm self test");
    log
}

/// Reads every element a decoded message offers.
fn touch(message: &Message, scan: &mut LidarScan) {
    match message {
        Message::Lidar(s) => {
            for i in 0..s.len() {
                let _ = (s.range(i), s.theta(i), s.time_us(i), s.intensity(i));
            }
            fill_scan(s, 0, scan);
            assert!(scan.beams().count() <= s.len());
        }
        Message::OccupancyGrid(g) => {
            assert_eq!(g.cells().count(), g.width * g.height);
            if g.width > 0 && g.height > 0 {
                assert!(g.cell(g.width - 1, g.height - 1).is_some());
            }
            assert!(g.cell(g.width, 0).is_none());
        }
        Message::Particles(p) => assert_eq!(p.iter().count(), p.len()),
        Message::Path(p) => assert_eq!(p.iter().count(), p.len()),
        _ => {}
    }
}

fn empty_scan() -> Box<LidarScan> {
    LidarScan::boxed_empty()
}

/// Everything a reader of `bytes` can do, with the invariants that must hold.
fn exercise(bytes: &[u8]) {
    let len = bytes.len() as u64;
    let mut scan = empty_scan();
    let mut reader = LogReader::new(bytes);
    let mut items = 0usize;
    for item in reader.by_ref() {
        items += 1;
        assert!(items <= bytes.len() + 1, "the reader does not terminate");
        match item {
            Ok(e) => {
                assert!(e.data_offset() + e.data.len() as u64 <= len);
                assert!(e.offset + 28 <= len);
                if let Ok(Some((_, m))) = decode_event(&e) {
                    touch(&m, &mut scan);
                }
                for ty in MessageType::ALL {
                    if let Ok(m) = decode(ty, e.data) {
                        touch(&m, &mut scan);
                    }
                }
            }
            Err(e) => {
                assert!(e.offset() < len, "{e}");
                let _ = e.to_string();
            }
        }
    }
    assert!(reader.position() as u64 <= len);
    assert!(reader.skipped_bytes() <= len);
    let summary = summarize(bytes);
    assert!(summary.skipped_bytes <= len);
    assert!(summary.channels.iter().map(|c| c.count).sum::<u64>() == summary.events);
    if let Ok(mut src) = LogSource::from_bytes(bytes.to_vec()) {
        for m in src.iter() {
            touch(&m.message, &mut scan);
        }
        let mut replayed = 0;
        while src.next_due(u64::MAX).is_some() {
            replayed += 1;
        }
        assert_eq!(replayed, src.len());
    }
}

#[test]
fn the_synthetic_log_is_valid_and_fully_decoded() {
    let log = synthetic_log();
    let src = LogSource::from_bytes(log.clone()).unwrap();
    assert_eq!((src.events(), src.len(), src.skipped_bytes()), (14, 13, 0));
    let s = summarize(&log);
    assert_eq!(s.error, None);
    let types: Vec<_> = s.channels.iter().map(|c| c.type_name()).collect();
    assert_eq!(types.len(), 14);
    assert_eq!(types.iter().filter(|&&t| t == "unknown").count(), 1);
    exercise(&log);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, rng_seed: proptest::test_runner::RngSeed::Fixed(0x6d62_6f74), failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..800)) {
        exercise(&bytes);
    }

    #[test]
    fn random_bytes_after_a_sync_word_never_panic(
        tail in prop::collection::vec(any::<u8>(), 0..400),
    ) {
        let mut bytes = 0xEDA1_DA01u32.to_be_bytes().to_vec();
        bytes.extend(tail);
        exercise(&bytes);
    }

    #[test]
    fn mutated_logs_never_panic(
        writes in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 0..8),
        words in prop::collection::vec((any::<prop::sample::Index>(), any::<i32>()), 0..3),
        insert in prop::option::of((any::<prop::sample::Index>(), prop::collection::vec(any::<u8>(), 1..40))),
        cut in any::<prop::sample::Index>(),
        truncate in any::<bool>(),
    ) {
        let mut log = synthetic_log();
        for (at, byte) in writes {
            let i = at.index(log.len());
            log[i] = byte;
        }
        // Whole 32-bit words: lengths (num_ranges, data length, ...) set to anything.
        for (at, word) in words {
            let i = at.index(log.len() - 3);
            log[i..i + 4].copy_from_slice(&word.to_be_bytes());
        }
        if let Some((at, bytes)) = insert {
            let i = at.index(log.len() + 1);
            log.splice(i..i, bytes);
        }
        if truncate {
            log.truncate(cut.index(log.len() + 1));
        }
        exercise(&log);
    }
}

#[test]
fn summary_of_a_log_with_extreme_timestamps_does_not_overflow() {
    // Found by the mutation fuzzer: corrupt timestamps far apart overflowed i64 differences.
    let mut log = Vec::new();
    write_event(&mut log, 0, i64::MAX, "SOMETHING", &[0; 4]);
    write_event(&mut log, 1, i64::MIN, "SOMETHING", &[0; 4]);
    write_event(&mut log, 2, 0, "OTHER", &[1, 2, 3]);
    let s = summarize(&log);
    assert_eq!(s.events, 3);
    assert!(s.duration_s.is_finite());
    assert!(s
        .channels
        .iter()
        .all(|c| c.first_s.is_finite() && c.rate_hz.is_finite()));
}
