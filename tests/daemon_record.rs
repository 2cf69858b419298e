//! `mbot daemon --record FILE`: the daemon records its own topics, in real time behind a
//! bounded queue on low-priority threads, in lockstep after each step.

use std::collections::BTreeMap;

mod common;
use common::{mbot, text};
use mbot_testkit::temp_dir;

/// A real-time SLAM daemon of `robot` for `seconds`, recording itself into `file`.
fn record_slam(robot: &str, seconds: &str, file: &str) -> std::process::Output {
    mbot(&[
        "daemon",
        "--schedule",
        "schedules/slam.toml",
        "--robot-name",
        robot,
        "--duration-s",
        seconds,
        "--record",
        file,
    ])
}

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
    let out = record_slam(&robot, "4", file.to_str().unwrap());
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

/// A real-time daemon recording onto a disk that fills (a 1 MiB tmpfs; see
/// `mbot_testkit::disk`): it warns at once, keeps controlling to the end of its run, prints
/// its summary, and exits 2 saying the recording stopped early. Without root to mount the
/// disk, the recording fails as it starts, on /dev/full, and the daemon refuses to run.
#[test]
fn a_daemon_whose_disk_fills_warns_keeps_controlling_and_still_prints_its_summary() {
    let robot = format!("dfull{}", std::process::id());
    let Some(disk) = mbot_testkit::disk::SmallDisk::mount("daemon", "1m") else {
        let out = record_slam(&robot, "2", "/dev/full");
        assert_eq!(out.status.code(), Some(2));
        assert!(
            text(&out.stderr).contains("/dev/full"),
            "{}",
            text(&out.stderr)
        );
        return;
    };
    let file = disk.path().join("run.mcap");
    let out = common::mbot_command()
        .env("MBOT_LOG", "warn")
        .args([
            "daemon",
            "--schedule",
            "schedules/slam.toml",
            "--robot-name",
            &robot,
            "--duration-s",
            "8",
            "--record",
        ])
        .arg(&file)
        .output()
        .unwrap();
    let (stdout, stderr) = (text(&out.stdout), text(&out.stderr));
    assert_eq!(out.status.code(), Some(2), "{stdout}{stderr}");
    assert!(
        stderr.contains("recording stopped: ") && stderr.contains("No space left"),
        "{stderr}"
    );
    assert!(stderr.contains("the recording stopped early"), "{stderr}");
    // The control chain ran the whole 8 s at 50 Hz (within a few ticks of the edges).
    let control = runs_of(&stdout, "control");
    assert!(
        (390..=410).contains(&control),
        "{control} control runs:\n{stdout}"
    );
    let recorded = number_after(&stdout, "recorded").expect("the recording line");
    let dropped = stdout
        .split("samples (")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .and_then(|n| n.parse::<u64>().ok())
        .expect("the dropped count");
    assert!(recorded > 0 && dropped > 0, "{stdout}");
    // What it holds reads back with --salvage.
    let replay = salvaged(&file);
    assert!(
        replay["replayed"]["odometry"].as_u64() > Some(0),
        "{replay}"
    );
}

/// A `daemon --record` killed with SIGKILL leaves an unfinished file; `--salvage` reads
/// every complete chunk of it and says where it ends.
#[test]
fn a_recording_daemon_killed_outright_leaves_a_file_that_salvage_reads() {
    let dir = temp_dir("kill9");
    let file = dir.join("run.mcap");
    let robot = format!("dkill{}", std::process::id());
    let mut daemon = common::daemon_command("schedules/slam.toml", &robot)
        .arg("--record")
        .arg(&file)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    common::wait_until_listed(&robot);
    // Long enough for the writer to flush chunks (it does every second).
    std::thread::sleep(std::time::Duration::from_secs(4));
    common::signal(&daemon, libc::SIGKILL);
    daemon.wait().unwrap();
    let path = file.to_str().unwrap();
    let refused = mbot(&[
        "replay",
        path,
        "--lockstep",
        "--executors",
        "slam",
        "--json",
    ]);
    assert_eq!(
        refused.status.code(),
        Some(2),
        "an unfinished file is refused"
    );
    assert!(text(&refused.stderr).contains("still being written"));
    let r = salvaged(&file);
    // Of ~4 s at 50 Hz, every chunk flushed before the kill (at least 2 s of them).
    let odometry = r["replayed"]["odometry"].as_u64().unwrap_or(0);
    assert!(odometry >= 100, "{r}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `mbot replay FILE --salvage` in lockstep with the recorded SLAM: its JSON summary.
fn salvaged(file: &std::path::Path) -> serde_json::Value {
    let path = file.to_str().unwrap();
    let out = mbot(&[
        "replay",
        path,
        "--salvage",
        "--lockstep",
        "--executors",
        "slam",
        "--json",
    ]);
    let err = text(&out.stderr);
    assert!(err.contains("replaying past damage"), "{err}");
    common::json_of(&out)
}
