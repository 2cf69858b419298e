//! The Zenoh bridge between processes over the loopback: a monitor "on another machine"
//! (`--zenoh`) sees what a local one sees, two robots share one monitor and stay apart, and
//! commands reach the robot only when its operator let them in.

#![cfg(feature = "zenoh")]

mod bridging;
mod common;
mod live;

use bridging::{loopback_endpoint, BridgeProcess};
use live::{fails, ok, one_daemon_at_a_time, robot, run, text, Daemon};
use std::time::Duration;

/// Runs a command that must succeed; returns all it printed.
fn printed(args: &[&str]) -> String {
    let out = run(args);
    assert!(
        out.status.success(),
        "mbot {args:?} failed: {}",
        text(&out.stderr)
    );
    text(&out.stdout)
}

#[test]
fn a_remote_monitor_lists_echoes_stats_tops_and_records_what_a_local_one_does() {
    let _one = one_daemon_at_a_time();
    let name = robot("zmon");
    let daemon = Daemon::start("schedules/slam.toml", &name);
    let at = loopback_endpoint();
    let bridge = BridgeProcess::start(&name, &["--listen", &at]);
    assert!(
        bridge.banner.contains("commands in: none (read-only)"),
        "{}",
        bridge.banner
    );

    let list = printed(&["monitor", "--zenoh", &at, "list"]);
    assert!(
        list.contains(&format!(
            "daemon {name} (pid {} on the robot), via zenoh",
            daemon.pid()
        )),
        "{list}"
    );
    assert!(list.contains("commands let in: none (read-only)"), "{list}");

    let echo = printed(&["monitor", "--zenoh", &at, "echo", "pose", "--count", "10"]);
    let poses: Vec<&str> = echo.lines().collect();
    assert_eq!(poses.len(), 10, "{echo}");
    assert!(
        poses
            .iter()
            .all(|l| l.starts_with("t=") && l.contains("x_m=")),
        "{echo}"
    );

    let stats = printed(&["monitor", "--zenoh", &at, "stats", "--json", "--count", "4"]);
    let executors: Vec<serde_json::Value> = stats
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert!(executors
        .iter()
        .any(|e| e["executor"] == "control" && e["period_ns"] == 20_000_000));

    let top = printed(&[
        "monitor",
        "top",
        "--zenoh",
        &at,
        "--frames",
        "1",
        "--refresh-ms",
        "2000",
    ]);
    assert!(
        top.contains(&format!("robot {name}  daemon pid {}", daemon.pid())),
        "{top}"
    );
    let encoders_hz: f64 = top
        .lines()
        .find_map(|l| l.trim_start_matches('│').strip_prefix("encoders"))
        .and_then(|rest| rest.split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no encoders rate in {top}"));
    assert!(
        (35.0..=55.0).contains(&encoders_hz),
        "encoders at {encoders_hz} Hz through the bridge"
    );

    let file = std::env::temp_dir().join(format!("{name}.mcap"));
    let recorded = printed(&[
        "record",
        "--zenoh",
        &at,
        "--topics",
        "encoders,pose",
        "--duration-s",
        "2",
        "--out",
        file.to_str().unwrap(),
    ]);
    let encoders: u64 = recorded
        .lines()
        .find_map(|l| l.trim().strip_prefix("encoders"))
        .and_then(|n| n.trim().parse().ok())
        .unwrap_or_else(|| panic!("{recorded}"));
    assert!(
        (70..=110).contains(&encoders),
        "{encoders} encoder samples in 2 s: {recorded}"
    );
    let _ = std::fs::remove_file(&file);

    // A remote top sees the daemon go, as a local one does.
    let watching = live::mbot()
        .args([
            "monitor",
            "top",
            "--zenoh",
            &at,
            "--frames",
            "5",
            "--refresh-ms",
            "1000",
        ])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    drop(daemon);
    let frames = watching.wait_with_output().unwrap();
    let last = text(&frames.stdout);
    let last = last.rsplit("mbot top").next().unwrap();
    assert!(last.contains("DAEMON GONE"), "{last}");
    let t0 = std::time::Instant::now();
    loop {
        let list = printed(&["monitor", "--zenoh", &at, "list"]);
        if list.contains(&format!("robot {name}: bridge running, no daemon")) {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(10), "{list}");
    }
    let summary = bridge.stop();
    assert!(
        summary.contains(" dropped) in ") && summary.contains("(0 dropped)"),
        "{summary}"
    );
}

#[test]
fn two_robots_bridged_to_one_monitor_show_both_apart() {
    let _one = one_daemon_at_a_time();
    let (one, two) = (robot("zfa"), robot("zfb"));
    let d1 = Daemon::start("schedules/control.toml", &one);
    let d2 = Daemon::start("schedules/control.toml", &two);
    let at = loopback_endpoint();
    let _b1 = BridgeProcess::start(&one, &["--listen", &at]);
    // The second robot reaches the monitor through the first one's bridge (a router).
    let _b2 = BridgeProcess::start(&two, &["--listen", &loopback_endpoint(), "--connect", &at]);

    let t0 = std::time::Instant::now();
    let list = loop {
        let list = printed(&["monitor", "--zenoh", &at, "list"]);
        // The second bridge shows before the daemon behind it does: wait for the daemon.
        if list.contains(&format!("daemon {two} (pid")) || t0.elapsed() > Duration::from_secs(10) {
            break list;
        }
    };
    assert!(
        list.contains(&format!("daemon {one} (pid {} on the robot)", d1.pid())),
        "{list}"
    );
    assert!(
        list.contains(&format!("daemon {two} (pid {} on the robot)", d2.pid())),
        "{list}"
    );
    for name in [&one, &two] {
        let echo = printed(&[
            "monitor", "--zenoh", &at, "echo", "encoders", "--robot", name, "--count", "3",
        ]);
        assert_eq!(echo.lines().count(), 3, "{echo}");
    }
    let err = fails(&["monitor", "--zenoh", &at, "echo", "pose", "--count", "1"]);
    assert!(
        err.contains("several robots") && err.contains("--robot"),
        "{err}"
    );
}

#[test]
fn commands_through_the_bridge_reach_the_robot_only_when_let_in() {
    let _one = one_daemon_at_a_time();
    let name = robot("zcmd");
    let _daemon = Daemon::start("schedules/navigate.toml", &name);
    let at = loopback_endpoint();
    let bridge = BridgeProcess::start(&name, &["--listen", &at, "--allow-commands", "stop"]);

    let line = ok(&["stop", "--zenoh", &at]);
    assert_eq!(line, format!("robot '{name}' stopped (by motion_control)"));
    for refused in [
        &["explore", "stop", "--zenoh", &at][..],
        &["goal", "1", "0", "--zenoh", &at],
        &["drive", "0.1", "0", "--zenoh", &at],
    ] {
        let err = fails(refused);
        assert!(
            err.contains("does not let '") && err.contains("allowed: stop"),
            "{err}"
        );
    }
    let summary = bridge.stop();
    assert!(
        summary.contains("commands let in 1, refused 3"),
        "{summary}"
    );
}

#[test]
fn the_bridge_benchmark_measures_latency_and_throughput() {
    let _one = one_daemon_at_a_time();
    let out = printed(&[
        "bench",
        "bridge",
        "--json",
        "--rounds",
        "1",
        "--seconds",
        "1",
        "--scan-seconds",
        "1",
        "--scan-rate-hz",
        "100",
    ]);
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    let f = |k: &str| v[k].as_f64().unwrap_or_else(|| panic!("no {k} in {v}"));
    assert!(f("p50_us") > 0.0 && f("p50_us") <= f("p99_us"), "{v}");
    assert!(f("local_p50_us") > 0.0, "{v}");
    // A pose topic keeps 4 samples per subscriber: a stall of this machine longer than 40 ms
    // at 100 Hz costs the bridge's tap the oldest, as it would any monitor.
    assert!(f("poses_lost") <= 5.0, "{v}");
    assert!(f("scans_per_s") > 50.0, "{v}");
    assert!(f("dropped") <= 10.0, "{v}");
}
