//! Recording inside a lockstep run: a recorder subscribed to every topic, polled after each
//! step and stamping samples with simulated time. A recorder in another process cannot keep
//! up with a lockstep daemon (it runs as fast as the CPU allows and never waits for a
//! monitor), so this is how a lockstep run is recorded. The replay then runs in another
//! process, `mbot replay --lockstep`, through the real SLAM actor.

use mbot_drivers::DriverKind;
use mbot_record::reader::{Entry, McapReader};
use mbot_record::replay::{RECORDING_METADATA, ROBOT_CONFIG_METADATA, SCHEDULE_METADATA};
use mbot_record::writer::{recording_metadata, Counts};
use mbot_record::{codec, McapWriter, Recorder};
use mbot_runtime::executor::lockstep::Lockstep;
use mbot_runtime::safety::MotorSafety;
use mbot_runtime::{ActorRegistry, RobotConfig, Schedule};
use std::path::Path;
use std::time::Duration;

mod common;
use common::{mbot, text};
use mbot_testkit::temp_dir;

fn registry() -> ActorRegistry {
    let mut r = ActorRegistry::default();
    mbot_actors::register(&mut r);
    mbot_drivers::register(&mut r, DriverKind::Sim);
    r
}

/// Runs `schedule` for `seconds` of simulated time with every topic recorded into `out`,
/// a chunk closed every simulated second.
fn record_lockstep(schedule_file: &str, seconds: u64, seed: u64, out: &Path) -> Counts {
    let registry = registry();
    let schedule = Schedule::load(Path::new(schedule_file), &registry).unwrap();
    let robot_file = Path::new("configs/robots/sim.toml");
    let mut robot = RobotConfig::load(robot_file).unwrap();
    robot.name = format!("rl{}-{}", std::process::id(), schedule.name);
    let (bus, mut lockstep) =
        Lockstep::start_local(&schedule, &robot, &registry, MotorSafety::new(), seed).unwrap();
    let topics: Vec<_> = codec::ALL.iter().collect();
    let mut file = McapWriter::create(out, Duration::from_secs(3600)).unwrap();
    let meta = recording_metadata(
        &robot.name,
        &topics,
        "simulated",
        "lockstep test",
        Some(seed),
    );
    file.add_metadata(RECORDING_METADATA, meta).unwrap();
    file.add_file_metadata(ROBOT_CONFIG_METADATA, robot_file)
        .unwrap();
    file.add_file_metadata(SCHEDULE_METADATA, Path::new(schedule_file))
        .unwrap();
    let mut recorder = Recorder::attach(&bus, &topics, file).unwrap();
    while lockstep
        .next_deadline_ns()
        .is_some_and(|t| t <= seconds * 1_000_000_000)
    {
        let t = lockstep.step().unwrap();
        recorder.poll(t).unwrap();
        if t % 1_000_000_000 == 0 {
            recorder.writer().flush().unwrap();
        }
    }
    lockstep.stop();
    recorder.finish().unwrap()
}

fn count(counts: &Counts, topic: &str) -> u64 {
    counts
        .iter()
        .find(|(t, _)| *t == topic)
        .map_or(0, |(_, n)| *n)
}

/// The first message of a channel, read with the mcap crate.
fn first_message(file: &Path, topic: &str) -> Vec<u8> {
    let bytes = std::fs::read(file).unwrap();
    let m = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(Result::unwrap)
        .find(|m| m.channel.topic == topic)
        .unwrap_or_else(|| panic!("no message on {topic}"));
    m.data.into_owned()
}

/// The first message of a readable channel, as JSON.
fn first_json(file: &Path, topic: &str) -> serde_json::Value {
    serde_json::from_slice(&first_message(file, topic)).unwrap()
}

#[test]
fn a_lockstep_slam_run_replayed_through_slam_gives_the_recorded_slam_output_bit_for_bit() {
    let dir = temp_dir("slam");
    let file = dir.join("slam.mcap");
    let counts = record_lockstep("schedules/slam.toml", 20, 1, &file);
    assert_eq!(count(&counts, "encoders"), 1000, "20 s at 50 Hz");
    let scans = count(&counts, "scan");
    assert!((158..=160).contains(&scans), "20 s at 8 Hz: {scans}");
    let poses = count(&counts, "pose");
    assert!(poses >= 150, "SLAM published {poses} poses");
    assert!(count(&counts, "map") >= 30, "{counts:?}");

    // The readable channels are what their Foxglove schemas say.
    let scan = first_json(&file, "/scan");
    assert_eq!(scan["frame_id"], "base_link");
    assert_eq!(scan["ranges"].as_array().unwrap().len(), 360);
    let map = first_json(&file, "/map");
    let raw = first_message(&file, "/raw/map");
    // The raw tile: a 56-byte header (width and height at bytes 36 and 40), 64 x 64 cells.
    let field = |at: usize| u64::from(u32::from_le_bytes(raw[at..at + 4].try_into().unwrap()));
    assert!(field(36) > 0 && field(40) > 0, "the map's size");
    assert_eq!(raw.len(), 56 + 64 * 64);
    assert_eq!(map["column_count"], 64);
    let cells = 64 * 64u64;
    let data = map["data"].as_str().unwrap();
    assert_eq!(
        data.len() as u64,
        cells.div_ceil(3) * 4,
        "base64 of one byte per cell"
    );
    assert_eq!(map["fields"][0]["type"], 2, "INT8 log-odds");
    assert!(first_json(&file, "/tf")["transform"]["rotation"]["w"].is_number());

    // SLAM again, in another process, on the recorded scans and odometry, with the recorded
    // schedule's SLAM parameters and seed.
    let path = file.to_str().unwrap();
    let args = [
        "replay",
        path,
        "--lockstep",
        "--executors",
        "slam",
        "--json",
    ];
    let out = mbot(&[&args[..], &["--check", "pose,map,particles"]].concat());
    assert!(
        out.status.success(),
        "{}\n{}",
        text(&out.stdout),
        text(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["seed"], 1);
    assert_eq!(
        report["executor_runs"]["slam"], scans,
        "one run a scan: {report}"
    );
    for check in report["checks"].as_array().unwrap() {
        let topic = check["topic"].as_str().unwrap();
        let recorded = count(&counts, topic);
        assert!(recorded > 0);
        assert_eq!(check["recorded"], recorded, "{check}");
        assert_eq!(check["replayed"], recorded, "{check}");
        assert_eq!(check["identical"], recorded, "{check}");
        assert_eq!(check["first_difference"], serde_json::Value::Null);
    }
    assert_eq!(report["checks"].as_array().unwrap().len(), 3);

    // The check has teeth: another seed draws other particles, and other poses.
    let out = mbot(&[&args[..], &["--check", "pose", "--seed", "2"]].concat());
    assert_eq!(out.status.code(), Some(2));
    assert!(
        text(&out.stderr).contains("not reproduced bit for bit: pose"),
        "{}",
        text(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let check = &report["checks"][0];
    assert!(check["identical"].as_u64().unwrap() < poses, "{check}");
    assert!(check["first_difference"]["field"].is_string(), "{check}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn replaying_a_damaged_file_fails_naming_the_file_and_the_byte_offset() {
    let dir = temp_dir("damage");
    let file = dir.join("demo.mcap");
    let counts = record_lockstep("schedules/demo.toml", 4, 1, &file);
    let bytes = std::fs::read(&file).unwrap();
    // The chunks' offsets, as the reader gives them with their messages.
    let mut chunks: Vec<u64> = Vec::new();
    for entry in McapReader::open(&file).unwrap() {
        if let Entry::Message(m) = entry.unwrap() {
            if chunks.last() != Some(&m.offset) {
                chunks.push(m.offset);
            }
        }
    }
    assert!(
        chunks.len() >= 4,
        "one chunk a simulated second: {chunks:?}"
    );
    let chunk = chunks[1] as usize;
    assert_eq!(bytes[chunk], 0x06, "a chunk record starts there");
    let len = u64::from_le_bytes(bytes[chunk + 1..chunk + 9].try_into().unwrap()) as usize;
    let middle = chunk + 9 + len / 2;

    let replay = |damaged: &[u8], tag: &str| {
        let path = dir.join(format!("{tag}.mcap"));
        std::fs::write(&path, damaged).unwrap();
        let out = mbot(&["replay", path.to_str().unwrap(), "--robot-name", "void"]);
        assert_eq!(out.status.code(), Some(2), "{tag}: {}", text(&out.stderr));
        let err = text(&out.stderr);
        assert!(!err.contains("panicked"), "{err}");
        assert!(err.contains(path.to_str().unwrap()), "{err}");
        err
    };
    let err = replay(&bytes[..middle], "cut");
    assert!(
        err.contains(&format!("truncated at byte {chunk}: ")),
        "{err}"
    );
    let mut flipped = bytes.clone();
    flipped[middle] ^= 0x5a;
    let err = replay(&flipped, "flipped");
    assert!(
        err.contains(&format!("corrupt record at byte {chunk}: chunk: ")),
        "{err}"
    );
    let err = replay(b"name = \"demo\"\n", "text");
    assert!(err.contains("not an MCAP file"), "{err}");
    let err = replay(&bytes[..5], "short");
    assert!(err.contains("not an MCAP file"), "{err}");

    // The intact file replays every recorded sample.
    let out = mbot(&[
        "replay",
        file.to_str().unwrap(),
        "--speed",
        "50",
        "--robot-name",
        &format!("rl{}-ok", std::process::id()),
        "--json",
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for topic in mbot_record::DEFAULT_REPLAY_TOPICS {
        assert_eq!(report["published"][topic], count(&counts, topic), "{topic}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
