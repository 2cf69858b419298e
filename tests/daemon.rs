//! The daemon as a real process: monitors attach from other processes, read its telemetry and
//! topics, and detach; after a kill -9 the next daemon cleans up and starts; SIGTERM stops it
//! cleanly; a bad schedule is refused with its file, line and key; of two daemons started
//! at once for one robot, one runs.

use std::path::PathBuf;
use std::process::{Child, Output, Stdio};
use std::time::Duration;

mod common;
use common::{daemon_command, mbot_command as mbot, signal, text, wait_exit};

fn robot(tag: &str) -> String {
    format!("d{}-{tag}", std::process::id())
}

fn start_daemon(robot: &str) -> Child {
    daemon_command("schedules/demo.toml", robot)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("daemon starts")
}

fn monitor(args: &[&str]) -> Output {
    mbot()
        .arg("monitor")
        .args(args)
        .output()
        .expect("monitor runs")
}

/// Executor stats read by a monitor process, one JSON object per line.
fn read_stats(robot: &str, count: u32) -> Vec<serde_json::Value> {
    let out = monitor(&[
        "stats",
        "--robot",
        robot,
        "--count",
        &count.to_string(),
        "--json",
        "--timeout-s",
        "15",
    ]);
    assert!(
        out.status.success(),
        "monitor stats failed: {}",
        text(&out.stderr)
    );
    text(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("one JSON object per line"))
        .collect()
}

#[test]
fn monitors_attach_read_telemetry_and_the_daemon_survives_kill_9() {
    let name = robot("life");
    let mut daemon = start_daemon(&name);

    let stats = read_stats(&name, 6);
    assert_eq!(stats.len(), 6);
    let control = stats
        .iter()
        .find(|s| s["executor"] == "control")
        .expect("control reports");
    assert_eq!(control["period_ns"], 20_000_000);
    assert_eq!(control["trigger"], "fixed_rate");
    assert!(control["total_ticks"].as_u64().unwrap() > 0);
    // A report covers a window of at least the stats period (1 s) with ticks in it; how
    // many depends on the machine (that is the latency benchmark's business, not a test's).
    assert!(control["window_ticks"].as_u64().unwrap() >= 1, "{control}");
    assert!(
        control["window_ns"].as_u64().unwrap() >= 990_000_000,
        "{control}"
    );
    assert!(stats
        .iter()
        .any(|s| s["executor"] == "watch" && s["trigger"] == "on_message"));

    let echo = monitor(&["echo", "odometry", "--robot", &name, "--count", "5"]);
    assert!(echo.status.success(), "{}", text(&echo.stderr));
    let lines: Vec<_> = text(&echo.stdout).lines().map(String::from).collect();
    assert_eq!(lines.len(), 5);
    assert!(
        lines
            .iter()
            .all(|l| l.starts_with("t=") && l.contains("x_m=")),
        "{lines:?}"
    );

    let list = monitor(&["list"]);
    let listing = text(&list.stdout);
    assert!(
        listing.contains(&format!("daemon {name} (pid {})", daemon.id())),
        "{listing}"
    );
    assert!(
        listing.contains(&format!("mbot/{name}/odometry")),
        "{listing}"
    );

    // A second daemon for the same robot is refused while the first runs.
    let second = mbot()
        .args(["daemon", "--robot-name", &name, "--duration-s", "1"])
        .output()
        .unwrap();
    assert_eq!(second.status.code(), Some(2));
    assert!(
        text(&second.stderr).contains("already running"),
        "{}",
        text(&second.stderr)
    );

    // The monitors detached; the daemon still runs and still ticks.
    let later = read_stats(&name, 3);
    let ticks = |v: &[serde_json::Value]| {
        v.iter()
            .filter(|s| s["executor"] == "control")
            .map(|s| s["total_ticks"].as_u64().unwrap())
            .max()
            .unwrap_or(0)
    };
    assert!(ticks(&later) > ticks(&stats));

    // kill -9: no cleanup runs. Reap it so it is not taken for alive.
    signal(&daemon, libc::SIGKILL);
    daemon.wait().unwrap();
    let mut daemon = start_daemon(&name);
    let again = read_stats(&name, 3);
    assert!(again.iter().any(|s| s["executor"] == "control"));

    // SIGTERM: a clean stop that reports and releases its nodes.
    signal(&daemon, libc::SIGTERM);
    let status = wait_exit(&mut daemon, Duration::from_secs(10));
    assert!(status.success(), "daemon exit status {status}");
    let mut out = String::new();
    std::io::Read::read_to_string(daemon.stdout.as_mut().unwrap(), &mut out).unwrap();
    assert!(
        out.contains(&format!("robot {name}, schedule demo, real time")),
        "{out}"
    );
    let list = text(&monitor(&["list"]).stdout);
    assert!(
        !list.contains(&format!("mbot/{name}/")),
        "nodes left behind:\n{list}"
    );
}

#[test]
fn of_two_daemons_started_at_the_same_instant_for_one_robot_exactly_one_runs() {
    let name = robot("race");
    for round in 0..20 {
        // Both released by one barrier: their spawns are microseconds apart, far less than
        // either takes to reach its check for a running daemon.
        let barrier = std::sync::Arc::new(std::sync::Barrier::new(2));
        let racers: Vec<_> = (0..2)
            .map(|_| {
                let (barrier, name) = (barrier.clone(), name.clone());
                std::thread::spawn(move || {
                    let mut c = daemon_command("schedules/demo.toml", &name);
                    c.args(["--duration-s", "0.3"]);
                    barrier.wait();
                    c.output().expect("daemon runs")
                })
            })
            .collect();
        let outs: Vec<Output> = racers.into_iter().map(|t| t.join().unwrap()).collect();
        let (ran, refused): (Vec<_>, Vec<_>) = outs.iter().partition(|o| o.status.success());
        let report = || {
            outs.iter()
                .map(|o| format!("{}: {}", o.status, text(&o.stderr)))
                .collect::<Vec<_>>()
                .join("\n")
        };
        assert_eq!(
            (ran.len(), refused.len()),
            (1, 1),
            "round {round}:\n{}",
            report()
        );
        assert!(
            text(&ran[0].stdout).contains(&format!("robot {name}, schedule demo, real time")),
            "round {round}: {}",
            text(&ran[0].stdout)
        );
        let loser = refused[0];
        assert_eq!(loser.status.code(), Some(2), "round {round}:\n{}", report());
        let err = text(&loser.stderr);
        assert!(
            err.contains(&format!("robot '{name}' is already running")),
            "round {round}: {err}"
        );
    }
}

#[test]
fn a_schedule_with_a_typo_is_refused_with_file_line_and_key() {
    let dir = mbot_testkit::temp_dir("daemon-test");
    let bad: PathBuf = dir.join("typo.toml");
    let good = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/schedules/demo.toml"))
        .unwrap();
    std::fs::write(&bad, good.replacen("priority = 80", "priorty = 80", 1)).unwrap();
    let line = good
        .lines()
        .position(|l| l.starts_with("priority = 80"))
        .unwrap()
        + 1;
    let out = mbot()
        .args([
            "daemon",
            "--schedule",
            bad.to_str().unwrap(),
            "--robot-name",
            &robot("typo"),
            "--lockstep",
            "--duration-s",
            "1",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = text(&out.stderr);
    assert!(err.contains(&format!("typo.toml:{line}:")), "{err}");
    assert!(err.contains("priorty"), "{err}");
    assert!(out.stdout.is_empty(), "nothing ran: {}", text(&out.stdout));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn lockstep_daemon_runs_the_demo_faster_than_real_time() {
    let out = mbot()
        .args([
            "daemon",
            "--lockstep",
            "--duration-s",
            "20",
            "--robot-name",
            &robot("lockstep"),
        ])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out.stderr));
    let stdout = text(&out.stdout);
    let control = stdout
        .lines()
        .find(|l| l.starts_with("control"))
        .expect("summary row");
    let fields: Vec<_> = control.split_whitespace().collect();
    assert_eq!(fields[1], "1000", "20 s at 50 Hz: {control}");
    assert_eq!(fields[2], "0", "no missed deadline in simulated time");
    assert!(stdout.contains("simulated 20.00 s"), "{stdout}");
}
