//! `mbot daemon --record FILE`: the daemon records its own topics, in real time behind a
//! bounded queue on low-priority threads, in lockstep after each step.

use std::collections::BTreeMap;

mod common;
use common::{mbot, text};
use mbot_testkit::temp_dir;

/// Messages per channel topic.
fn counts(file: &std::path::Path) -> BTreeMap<String, u64> {
    let bytes = std::fs::read(file).unwrap();
    let mut counts = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        *counts.entry(m.unwrap().channel.topic.clone()).or_insert(0) += 1;
    }
    counts
}

/// The number in `line` after `word` ("recorded 2068 samples (0 dropped)").
fn number_after(out: &str, word: &str) -> Option<u64> {
    out.split_whitespace()
        .skip_while(|w| *w != word)
        .nth(1)
        .and_then(|w| w.trim_start_matches('(').parse().ok())
}

/// The `runs` column of the daemon's summary for `executor`.
fn runs_of(out: &str, executor: &str) -> u64 {
    out.lines()
        .find_map(|l| {
            let mut w = l.split_whitespace();
            (w.next() == Some(executor)).then(|| w.next()?.parse().ok())?
        })
        .unwrap_or_else(|| panic!("no summary row for {executor} in:\n{out}"))
}

#[test]
fn a_real_time_daemon_records_every_control_tick_and_drops_nothing() {
    let dir = temp_dir("rt");
    let file = dir.join("run.mcap");
    let robot = format!("drec{}", std::process::id());
    let out = mbot(&[
        "daemon",
        "--schedule",
        "schedules/slam.toml",
        "--robot-name",
        &robot,
        "--duration-s",
        "4",
        "--record",
        file.to_str().unwrap(),
    ]);
    let stdout = text(&out.stdout);
    assert!(out.status.success(), "{stdout}{}", text(&out.stderr));
    let line = stdout
        .lines()
        .find(|l| l.starts_with("recorded "))
        .unwrap_or_else(|| panic!("no recording line in:\n{stdout}"));
    assert!(line.contains("(0 dropped)"), "{line}");
    let counts = counts(&file);
    // The driver publishes the encoders once per control tick: each tick is in the file.
    let ticks = runs_of(&stdout, "control");
    assert!(ticks > 100, "{stdout}");
    assert_eq!(counts["/raw/encoders"], ticks, "{counts:?}\n{stdout}");
    assert_eq!(counts["/encoders"], ticks);
    for topic in [
        "/raw/scan",
        "/scan",
        "/pose",
        "/tf",
        "/map",
        "/executor_stats",
    ] {
        assert!(
            counts.get(topic).copied().unwrap_or(0) > 0,
            "{topic}: {counts:?}"
        );
    }
    let total: u64 = counts
        .iter()
        .filter(|(t, _)| t.starts_with("/raw/"))
        .map(|(_, n)| n)
        .sum();
    assert_eq!(number_after(line, "recorded"), Some(total), "{line}");
}

#[test]
fn a_lockstep_daemon_recording_replays_through_slam_bit_for_bit() {
    let dir = temp_dir("ls");
    let file = dir.join("run.mcap");
    let robot = format!("dls{}", std::process::id());
    let recorded = mbot(&[
        "daemon",
        "--lockstep",
        "--schedule",
        "schedules/slam.toml",
        "--robot-name",
        &robot,
        "--duration-s",
        "12",
        "--seed",
        "3",
        "--record",
        file.to_str().unwrap(),
    ]);
    let stdout = text(&recorded.stdout);
    assert!(
        recorded.status.success(),
        "{stdout}{}",
        text(&recorded.stderr)
    );
    assert!(stdout.contains("(0 dropped)"), "{stdout}");
    let counts = counts(&file);
    assert_eq!(counts["/raw/encoders"], 600, "12 s at 50 Hz: {counts:?}");
    let replay = mbot(&[
        "replay",
        file.to_str().unwrap(),
        "--lockstep",
        "--executors",
        "slam",
        "--check",
        "pose,map,particles",
    ]);
    let replayed = text(&replay.stdout);
    assert!(
        replay.status.success(),
        "{replayed}{}",
        text(&replay.stderr)
    );
    for topic in ["pose", "map", "particles"] {
        let n = counts[&format!("/raw/{topic}")];
        assert!(n > 0, "{topic}: {counts:?}");
        let want = format!(" {n} of {n} recorded samples reproduced bit for bit");
        let line = replayed
            .lines()
            .find(|l| l.trim_start().starts_with(&format!("check {topic} ")))
            .unwrap_or_else(|| panic!("no check of {topic}:\n{replayed}"));
        assert!(line.contains(&want), "{want}\n{replayed}");
    }
}

#[test]
fn an_unknown_topic_to_record_is_refused_before_anything_runs_or_is_written() {
    let dir = temp_dir("bad");
    let file = dir.join("never.mcap");
    let out = mbot(&[
        "daemon",
        "--lockstep",
        "--duration-s",
        "1",
        "--robot-name",
        &format!("dbad{}", std::process::id()),
        "--record",
        file.to_str().unwrap(),
        "--record-topics",
        "scan,posee",
    ]);
    assert!(!out.status.success());
    let err = text(&out.stderr);
    assert!(err.contains("unknown topic 'posee'"), "{err}");
    assert!(!file.exists());
}
