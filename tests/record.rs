//! `mbot record` and `mbot replay` as processes beside a real daemon: the file read back with
//! the mcap crate's own readers (channels, schemas, counts, metadata); a replay recorded again
//! by a second recorder carries the original bytes; SIGTERM finishes the file, SIGKILL leaves
//! one that reads up to its last flush and that `mbot replay` refuses with its byte offset.

use mcap::read::Options;
use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Stdio};
use std::time::Duration;

mod common;
mod live;
use common::{mbot_command as mbot, signal, text, wait_exit};
use mbot_testkit::temp_dir;

fn robot(tag: &str) -> String {
    format!("r{}-{tag}", std::process::id())
}

/// Starts `mbot record` and waits until it says it is recording.
fn start_recorder(args: &[&str]) -> Child {
    let mut child = mbot()
        .arg("record")
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("recorder starts");
    let mut line = String::new();
    let stdout = child.stdout.as_mut().unwrap();
    BufReader::new(stdout).read_line(&mut line).unwrap();
    assert!(line.starts_with("recording "), "recorder said: {line:?}");
    child
}

/// Messages per channel topic, read from the start with the mcap crate's streaming reader
/// (no summary needed); stops at the first error, which it returns.
fn stream_counts(bytes: &[u8]) -> (BTreeMap<String, u64>, Option<String>) {
    let mut counts = BTreeMap::new();
    let stream = mcap::MessageStream::new_with_options(bytes, Options::IgnoreEndMagic.into());
    for m in stream.expect("starts with the MCAP magic") {
        match m {
            Ok(m) => *counts.entry(m.channel.topic.clone()).or_insert(0) += 1,
            Err(e) => return (counts, Some(e.to_string())),
        }
    }
    (counts, None)
}

/// Raw samples of one topic, in order, with their log times.
fn raw_samples(bytes: &[u8], topic: &str) -> Vec<(u64, Vec<u8>)> {
    let stream = mcap::MessageStream::new_with_options(bytes, Options::IgnoreEndMagic.into());
    stream
        .unwrap()
        .map_while(Result::ok)
        .filter(|m| m.channel.topic == format!("/raw/{topic}"))
        .map(|m| (m.log_time, m.data.into_owned()))
        .collect()
}

fn metadata(bytes: &[u8], summary: &mcap::Summary, name: &str) -> BTreeMap<String, String> {
    let index = summary
        .metadata_indexes
        .iter()
        .find(|i| i.name == name)
        .unwrap_or_else(|| panic!("no metadata record {name}"));
    mcap::read::metadata(bytes, index).unwrap().metadata
}

const DEMO_TOPICS: [&str; 8] = [
    "encoders",
    "imu",
    "scan",
    "motor_pwm",
    "cmd_vel",
    "odometry",
    "pose",
    "true_pose",
];

#[test]
fn a_recorded_daemon_reads_back_and_replays_onto_the_topics_bit_for_bit() {
    let dir = temp_dir("daemon");
    let (name, echo_name) = (robot("rec"), robot("echo"));
    let daemon = live::Daemon::start("schedules/demo.toml", &name);
    let file = dir.join("demo.mcap");
    let topics = DEMO_TOPICS.join(",");
    let out = mbot()
        .args([
            "record",
            "--robot-name",
            &name,
            "--topics",
            &topics,
            "--duration-s",
            "3",
        ])
        .args([
            "--robot-config",
            "configs/robots/sim.toml",
            "--schedule",
            "schedules/demo.toml",
        ])
        .args(["--seed", "1", "--out", file.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(
        text(&out.stdout).contains("duration reached"),
        "{}",
        text(&out.stdout)
    );
    drop(daemon);

    let bytes = std::fs::read(&file).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a finished file has a summary");
    let schema_of = |topic: &str| {
        let ch = summary.channels.values().find(|c| c.topic == topic);
        let ch = ch.unwrap_or_else(|| panic!("no channel {topic}"));
        let s = ch.schema.as_ref().expect("every channel has a schema");
        (
            ch.message_encoding.clone(),
            s.name.clone(),
            s.encoding.clone(),
        )
    };
    let json = |s: &str| ("json".to_string(), s.to_string(), "jsonschema".to_string());
    assert_eq!(schema_of("/scan"), json("foxglove.LaserScan"));
    for t in ["/odometry", "/pose", "/true_pose"] {
        assert_eq!(schema_of(t), json("foxglove.PoseInFrame"));
    }
    assert_eq!(schema_of("/tf"), json("foxglove.FrameTransform"));
    assert_eq!(schema_of("/encoders"), json("mbot.EncoderTicks"));
    let raw = schema_of("/raw/scan");
    assert_eq!(
        (raw.0.as_str(), raw.1.as_str()),
        ("mbot-raw", "mbot::LidarScan")
    );
    // Two channels per topic and /tf, nothing else.
    assert_eq!(summary.channels.len(), 2 * DEMO_TOPICS.len() + 1);

    let (counts, error) = stream_counts(&bytes);
    assert_eq!(error, None);
    let stats = summary.stats.as_ref().unwrap();
    assert_eq!(stats.message_count, counts.values().sum::<u64>());
    for t in DEMO_TOPICS {
        let (j, r) = (counts[&format!("/{t}")], counts[&format!("/raw/{t}")]);
        assert_eq!(j, r, "{t}: as many readable as raw samples");
        assert!(r > 0, "{t}: no sample");
    }
    // 3 s of a 50 Hz chain (a loaded machine may run late, never ahead).
    assert!((100..=160).contains(&counts["/raw/encoders"]), "{counts:?}");
    assert!(counts["/raw/scan"] >= 12, "{counts:?}"); // 8 Hz
    assert_eq!(counts["/tf"], counts["/raw/pose"]);

    let meta = metadata(&bytes, &summary, "mbot.recording");
    assert_eq!(meta["robot"], name);
    assert_eq!(meta["log_clock"], "CLOCK_MONOTONIC");
    assert_eq!(meta["seed"], "1");
    let config = metadata(&bytes, &summary, "mbot.robot_config");
    assert_eq!(config["path"], "configs/robots/sim.toml");
    let on_disk = std::fs::read_to_string("configs/robots/sim.toml").unwrap();
    assert_eq!(config["text"], on_disk);
    let schedule = metadata(&bytes, &summary, "mbot.schedule");
    assert!(schedule["text"].contains("name = \"demo\""));

    // Replay it onto another robot's topics, recorded again by a second recorder.
    let again = dir.join("again.mcap");
    let mut recorder = start_recorder(&[
        "--robot-name",
        &echo_name,
        "--topics",
        "encoders,scan,odometry",
        "--out",
        again.to_str().unwrap(),
    ]);
    let replay = mbot()
        .args([
            "replay",
            file.to_str().unwrap(),
            "--robot-name",
            &echo_name,
            "--speed",
            "2",
        ])
        .arg("--json")
        .output()
        .unwrap();
    assert!(replay.status.success(), "{}", text(&replay.stderr));
    let report: serde_json::Value = serde_json::from_slice(&replay.stdout).unwrap();
    assert_eq!(report["published"]["scan"], counts["/raw/scan"]);
    assert_eq!(report["published"]["true_pose"], counts["/raw/true_pose"]);
    // Twice as fast: about 1.5 s for 3 s.
    let wall = report["wall_s"].as_f64().unwrap();
    assert!((1.0..2.5).contains(&wall), "{report}");
    signal(&recorder, libc::SIGTERM);
    assert!(wait_exit(&mut recorder, Duration::from_secs(10)).success());

    let replayed = std::fs::read(&again).unwrap();
    for topic in ["encoders", "scan", "odometry"] {
        let original = raw_samples(&bytes, topic);
        let echoed = raw_samples(&replayed, topic);
        // Each echoed sample is an original one, byte for byte, in order. The stream
        // topics (64 queued) lose none; the state topics queue 4 and may drop under load.
        let mut rest = original.iter();
        for (i, (_, e)) in echoed.iter().enumerate() {
            assert!(
                rest.any(|(_, o)| o == e),
                "{topic}: echoed sample {i} is no original"
            );
        }
        assert!(
            echoed.len() * 10 >= original.len() * 9,
            "{topic}: {} of {}",
            echoed.len(),
            original.len()
        );
        if topic == "encoders" {
            assert_eq!(echoed.len(), original.len());
            // Paced at twice the speed: the log times shrink by half.
            let span = |s: &[(u64, Vec<u8>)]| (s[s.len() - 1].0 - s[0].0) as f64;
            let ratio = span(&echoed) / span(&original);
            assert!((0.4..0.6).contains(&ratio), "{ratio}");
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn sigterm_finishes_the_file_and_a_sigkilled_one_reads_up_to_its_last_flush() {
    let dir = temp_dir("signals");
    let name = robot("sig");
    let daemon = live::Daemon::start("schedules/demo.toml", &name);
    let (clean, killed) = (dir.join("clean.mcap"), dir.join("killed.mcap"));
    let args =
        |file: &Path| ["--robot-name", &name, "--out", file.to_str().unwrap()].map(String::from);
    let mut a = start_recorder(&args(&clean).each_ref().map(String::as_str));
    let mut b = start_recorder(&args(&killed).each_ref().map(String::as_str));
    std::thread::sleep(Duration::from_secs(3));
    signal(&b, libc::SIGKILL);
    b.wait().unwrap();
    signal(&a, libc::SIGTERM);
    let status = wait_exit(&mut a, Duration::from_secs(10));
    assert!(status.success(), "SIGTERM is a clean stop: {status}");
    drop(daemon);

    let bytes = std::fs::read(&clean).unwrap();
    assert!(
        mcap::Summary::read(&bytes).unwrap().is_some(),
        "summary written"
    );
    let (counts, error) = stream_counts(&bytes);
    assert_eq!(error, None);
    assert!(counts["/raw/encoders"] >= 100, "{counts:?}");

    // Killed: no summary, no footer; the mcap crate reads it from the start up to the chunk
    // that was being written.
    let bytes = std::fs::read(&killed).unwrap();
    assert!(matches!(mcap::Summary::read(&bytes), Ok(None) | Err(_)));
    let (counts, _) = stream_counts(&bytes);
    let encoders = raw_samples(&bytes, "encoders");
    assert_eq!(encoders.len() as u64, counts["/raw/encoders"]);
    // It ran 3 s and flushes every second: at least the first ~2 s are there.
    let span_s = (encoders[encoders.len() - 1].0 - encoders[0].0) as f64 * 1e-9;
    assert!(span_s >= 1.5, "recovered {span_s:.2} s");
    assert!(
        encoders.len() >= 75,
        "recovered {} encoder samples",
        encoders.len()
    );
    assert!(counts.keys().any(|k| k == "/raw/scan"), "{counts:?}");

    // `mbot replay` refuses it, naming the file and where it ends...
    let out = mbot()
        .args([
            "replay",
            killed.to_str().unwrap(),
            "--robot-name",
            &robot("void"),
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = text(&out.stderr);
    assert!(
        err.contains(killed.to_str().unwrap()) && err.contains("truncated at byte "),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    let offset: u64 = err
        .split("truncated at byte ")
        .nth(1)
        .and_then(|s| s.split(':').next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no offset in {err}"));
    assert!(
        offset > 0 && offset <= bytes.len() as u64,
        "{offset} of {}",
        bytes.len()
    );
    // ...and with --salvage replays what comes before: the same samples the mcap crate read.
    let out = mbot()
        .args([
            "replay",
            killed.to_str().unwrap(),
            "--salvage",
            "--speed",
            "20",
        ])
        .args(["--robot-name", &robot("void"), "--json"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(
        text(&out.stderr).contains("truncated at byte"),
        "{}",
        text(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["published"]["encoders"], encoders.len() as u64);
    std::fs::remove_dir_all(&dir).unwrap();
}
