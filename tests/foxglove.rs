//! The Foxglove live view of a real daemon: a WebSocket client speaking
//! `foxglove.websocket.v1` attaches to `mbot daemon --foxglove`, reads the advertised
//! channels, subscribes and decodes live scans, poses, transforms and maps; a viewer that
//! vanishes disturbs nothing; a taken port and lockstep are refused before anything starts.

#[path = "foxglove/viewer.rs"]
mod viewer;

use mbot_runtime::clock::monotonic_ns;
use serde_json::{json, Value};
use std::net::TcpListener;
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};
use viewer::*;

mod common;
use common::{daemon_command, mbot_command as mbot, text, wait_exit};

fn robot(tag: &str) -> String {
    format!("f{}-{tag}", std::process::id())
}

/// A port nobody listens on now (the kernel's choice for port 0).
fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A daemon that a failing test does not leave running.
struct Daemon(Child);

impl Drop for Daemon {
    fn drop(&mut self) {
        if self.0.try_wait().ok().flatten().is_none() {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
}

fn start_daemon(robot: &str, port: u16) -> Daemon {
    let child = daemon_command("schedules/slam.toml", robot)
        .args(["--foxglove", &format!("127.0.0.1:{port}")])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("daemon starts");
    Daemon(child)
}

/// Scheduling policy (0 SCHED_OTHER, 1 SCHED_FIFO) of each thread of `pid`, by name.
fn thread_policies(pid: u32) -> Vec<(String, u32)> {
    let mut out = Vec::new();
    for task in std::fs::read_dir(format!("/proc/{pid}/task")).unwrap() {
        let dir = task.unwrap().path();
        let (Ok(comm), Ok(stat)) = (
            std::fs::read_to_string(dir.join("comm")),
            std::fs::read_to_string(dir.join("stat")),
        ) else {
            continue;
        };
        // Fields after the parenthesised name, from field 3 (state) on; policy is field 41.
        let rest = &stat[stat.rfind(')').unwrap() + 2..];
        let policy = rest.split(' ').nth(41 - 3).unwrap().parse().unwrap();
        out.push((comm.trim().to_string(), policy));
    }
    out
}

#[test]
fn a_viewer_sees_the_live_topics_and_one_that_vanishes_disturbs_nothing() {
    let name = robot("live");
    let port = free_port();
    let mut running = start_daemon(&name, port);
    let daemon = &mut running.0;
    let mut viewer = connect(port, "foxglove.websocket.v1").expect("handshake");

    let Some(Received::Json(info)) = receive(&mut viewer, Duration::from_secs(5)) else {
        panic!("no serverInfo");
    };
    assert_eq!(info["op"], "serverInfo");
    assert_eq!(info["name"], format!("mbot {name}"));
    assert_eq!(info["capabilities"], json!([]));
    assert_eq!(info["metadata"]["robot"], name);
    assert_eq!(info["metadata"]["log_clock"], "CLOCK_MONOTONIC");

    let Some(Received::Json(advertise)) = receive(&mut viewer, Duration::from_secs(5)) else {
        panic!("no advertise");
    };
    let ids = assert_advertised_like_the_recorder(&advertise);

    // Subscription ids are the viewer's own.
    const POSE: u32 = 10;
    const SCAN: u32 = 11;
    const MAP: u32 = 12;
    const TF: u32 = 13;
    const ODOMETRY: u32 = 14;
    const STATS: u32 = 15;
    let subscriptions = [
        (POSE, "/pose"),
        (SCAN, "/scan"),
        (MAP, "/map"),
        (TF, "/tf"),
        (ODOMETRY, "/odometry"),
        (STATS, "/executor_stats"),
    ];
    let list: Vec<Value> = subscriptions
        .iter()
        .map(|(id, topic)| json!({ "id": id, "channelId": ids[*topic] }))
        .collect();
    send(
        &mut viewer,
        json!({ "op": "subscribe", "subscriptions": list }),
    );

    // SLAM maps every 5 scans at 8 Hz: a map within a few seconds of the start.
    let window = Duration::from_secs(5);
    let t0 = Instant::now();
    let (data, other) = collect(&mut viewer, window);
    let seconds = t0.elapsed().as_secs_f64();
    assert!(other.is_empty(), "no status for good requests: {other:?}");
    assert!(
        data.keys()
            .all(|id| subscriptions.iter().any(|(s, _)| s == id)),
        "only subscribed ids: {:?}",
        data.keys()
    );
    let now = monotonic_ns();
    for (id, messages) in &data {
        let times: Vec<u64> = messages.iter().map(|(t, _)| *t).collect();
        assert!(
            times.windows(2).all(|w| w[0] <= w[1]),
            "log times in order ({id})"
        );
        // Log times are CLOCK_MONOTONIC, the clock this process reads too.
        let last = *times.last().unwrap();
        assert!(
            last <= now && now - last < 3_000_000_000,
            "log time {last}, now {now}"
        );
    }
    let count = |id| data.get(&id).map_or(0, Vec::len);

    // The scans come at 8 Hz, under the 20 Hz cap: all of them.
    assert!(
        count(SCAN) as f64 >= 5.0 * seconds,
        "{} scans in {seconds:.1} s",
        count(SCAN)
    );
    for (log_time, scan) in &data[&SCAN] {
        assert_plausible_scan(scan);
        let stamp = scan["timestamp"]["sec"].as_u64().unwrap() * 1_000_000_000
            + scan["timestamp"]["nsec"].as_u64().unwrap();
        assert!(stamp <= *log_time && log_time - stamp < 2_000_000_000);
    }
    assert!(count(POSE) >= 10, "{} poses", count(POSE));
    for (_, pose) in &data[&POSE] {
        assert_plausible_pose(pose);
    }
    // One transform beside each pose, placing the scan (base_link) on the map.
    assert_eq!(count(TF), count(POSE));
    let (_, tf) = data[&TF].last().unwrap();
    assert_eq!(
        (
            tf["parent_frame_id"].as_str(),
            tf["child_frame_id"].as_str()
        ),
        (Some("map"), Some("base_link"))
    );
    assert!(count(MAP) >= 1, "a map within {seconds:.1} s");
    assert!(
        count(MAP) as f64 <= 2.0 * seconds + 1.0,
        "the map at 2 Hz at most: {}",
        count(MAP)
    );
    // The whole map, put together from its tiles: the mapper's 200 x 200 cells, grown by
    // whole 64-cell tiles where the LIDAR saw past them.
    let map = &data[&MAP].last().unwrap().1;
    assert_plausible_map(map);
    let columns = map["column_count"].as_u64().unwrap();
    assert!(
        columns >= 200 && (columns - 200) % 64 == 0,
        "{columns} columns"
    );
    // Odometry is published at 50 Hz; the live view sends it at 20 Hz at most.
    let odometry_hz = count(ODOMETRY) as f64 / seconds;
    assert!(
        (5.0..=21.0).contains(&odometry_hz),
        "odometry at {odometry_hz:.1} Hz"
    );
    // Every executor's report: none is lost to a newer one of the other executor.
    let reports = &data[&STATS];
    for executor in ["control", "slam"] {
        assert!(
            reports.iter().any(|(_, r)| r["executor"] == executor),
            "a report of '{executor}'"
        );
    }

    // Requests it cannot serve are answered, not fatal.
    send(
        &mut viewer,
        json!({ "op": "subscribe", "subscriptions": [{ "id": 20 }] }),
    );
    send(
        &mut viewer,
        json!({ "op": "subscribe", "subscriptions": [{ "id": 21, "channelId": 999 }] }),
    );
    send(
        &mut viewer,
        json!({ "op": "unsubscribe", "subscriptionIds": [ODOMETRY] }),
    );
    let (after, statuses) = collect(&mut viewer, Duration::from_secs(2));
    let messages: Vec<&str> = statuses
        .iter()
        .filter(|s| s["op"] == "status")
        .map(|s| s["message"].as_str().unwrap())
        .collect();
    assert!(
        statuses
            .iter()
            .any(|s| s["level"] == 2 && s["message"].as_str().unwrap().contains("channelId")),
        "{messages:?}"
    );
    assert!(
        statuses
            .iter()
            .any(|s| s["level"] == 1 && s["message"].as_str().unwrap().contains("no channel 999")),
        "{messages:?}"
    );
    // What was in flight when it unsubscribed, and nothing after.
    assert!(
        after.get(&ODOMETRY).map_or(0, Vec::len) <= 3,
        "{:?}",
        after.get(&ODOMETRY).map(Vec::len)
    );
    assert!(
        after.get(&SCAN).map_or(0, Vec::len) >= 8,
        "scans keep coming"
    );

    // A second viewer asks for everything, reads nothing, and vanishes without a close:
    // unread data makes the kernel reset the connection under the daemon's writes.
    let mut vanishing = connect(port, "foxglove.websocket.v1").expect("second handshake");
    let everything: Vec<Value> = ids
        .values()
        .map(|&id| json!({ "id": id, "channelId": id }))
        .collect();
    send(
        &mut vanishing,
        json!({ "op": "subscribe", "subscriptions": everything }),
    );
    std::thread::sleep(Duration::from_millis(1500));
    drop(vanishing);
    // The name it goes by since Foxglove's SDK is the same protocol.
    let sdk = connect(port, "foxglove.sdk.v1").expect("handshake as foxglove.sdk.v1");
    drop(sdk);
    // No Foxglove subprotocol: refused at the handshake with 400.
    match connect(port, "graphql-ws") {
        Err(tungstenite::Error::Http(response)) => assert_eq!(response.status(), 400),
        other => panic!("expected a 400 refusal, got {:?}", other.map(|_| ())),
    }

    let (later, _) = collect(&mut viewer, Duration::from_secs(3));
    assert!(
        later.get(&SCAN).map_or(0, Vec::len) >= 15,
        "the first viewer still gets every scan: {:?}",
        later.get(&SCAN).map(Vec::len)
    );
    assert!(daemon.try_wait().unwrap().is_none(), "the daemon runs on");
    // The control executor kept time while viewers came and went. The machine the tests run
    // on is shared and delays a few runs with no viewer at all (a few in a hundred, the same
    // with one); an executor that waited for the live view would be late at every run, its
    // median lateness a large part of the 20 ms period and its windows short of runs.
    let control: Vec<&Value> = later
        .get(&STATS)
        .into_iter()
        .flatten()
        .map(|(_, r)| r)
        .filter(|r| r["executor"] == "control")
        .collect();
    assert!(control.len() >= 2, "{} control reports", control.len());
    for r in &control {
        assert!(r["window_ticks"].as_u64().unwrap() >= 25, "{r}");
        assert!(r["late_p50_ns"].as_u64().unwrap() < 2_000_000, "{r}");
    }

    let policies = thread_policies(daemon.id());
    let live: Vec<_> = policies.iter().filter(|(n, _)| n == "mbot-live").collect();
    assert_eq!(live.len(), 1, "one live view thread: {policies:?}");
    assert_eq!(
        live[0].1, 0,
        "the live view runs at normal priority (SCHED_OTHER)"
    );

    // SIGTERM: a clean stop, the live view's summary beside the executors'.
    // SAFETY: plain kill(2) on our own child's pid.
    assert_eq!(unsafe { libc::kill(daemon.id() as i32, libc::SIGTERM) }, 0);
    let status = wait_exit(daemon, Duration::from_secs(15));
    let mut out = String::new();
    std::io::Read::read_to_string(daemon.stdout.as_mut().unwrap(), &mut out).unwrap();
    let mut err = String::new();
    std::io::Read::read_to_string(daemon.stderr.as_mut().unwrap(), &mut err).unwrap();
    assert!(status.success(), "daemon exit status {status}: {err}");
    assert!(
        out.contains(&format!("Foxglove live view on ws://127.0.0.1:{port}")),
        "{out}"
    );
    assert!(out.contains("live view: 3 viewer(s)"), "{out}");
    let control_line = out
        .lines()
        .find(|l| l.starts_with("control "))
        .unwrap_or_else(|| panic!("{out}"));
    let fields: Vec<&str> = control_line.split_whitespace().collect();
    let runs: u64 = fields[1].parse().unwrap();
    let missed: u64 = fields[2].parse().unwrap();
    let wall_s: f64 = out
        .lines()
        .find_map(|l| {
            l.strip_prefix("wall time ")?
                .strip_suffix(" s")?
                .parse()
                .ok()
        })
        .unwrap_or_else(|| panic!("{out}"));
    // Loose bounds: a shared virtual machine alone can cost several percent of the ticks,
    // while a control chain that waited on the viewer (one reads nothing, then vanishes)
    // would lose most of them.
    assert!(
        runs as f64 >= 0.7 * 50.0 * wall_s,
        "a 50 Hz chain over {wall_s:.1} s: {control_line}"
    );
    assert!(
        missed * 4 <= runs,
        "at most 1 deadline in 4 missed: {control_line}"
    );
    let list = mbot().args(["monitor", "list"]).output().unwrap();
    assert!(
        !text(&list.stdout).contains(&format!("mbot/{name}/")),
        "nodes left behind:\n{}",
        text(&list.stdout)
    );
}

#[test]
fn a_taken_port_is_refused_before_the_daemon_starts() {
    let name = robot("taken");
    let holder = TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = holder.local_addr().unwrap();
    let t0 = Instant::now();
    let out = mbot()
        .args([
            "daemon",
            "--robot-name",
            &name,
            "--duration-s",
            "30",
            "--foxglove",
            &addr.to_string(),
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", text(&out.stderr));
    let err = text(&out.stderr);
    assert!(
        err.contains(&addr.to_string()) && err.contains("already in use"),
        "{err}"
    );
    assert!(
        t0.elapsed() < Duration::from_secs(15),
        "refused at once, not after its run"
    );
    assert!(
        !text(&out.stdout).contains("schedule demo"),
        "no executor ran: {}",
        text(&out.stdout)
    );
}

#[test]
fn lockstep_and_a_malformed_address_are_refused_with_what_to_do() {
    let out = mbot()
        .args(["daemon", "--lockstep", "--duration-s", "1", "--foxglove"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = text(&out.stderr);
    assert!(
        err.contains("--foxglove needs a real-time daemon") && err.contains("drop --lockstep"),
        "{err}"
    );
    assert!(!text(&out.stdout).contains("simulated"), "nothing ran");

    let out = mbot()
        .args(["daemon", "--foxglove", "localhost-8765"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = text(&out.stderr);
    assert!(
        err.contains("'localhost-8765'") && err.contains("--foxglove"),
        "{err}"
    );

    let help = mbot().args(["daemon", "--help"]).output().unwrap();
    let help = text(&help.stdout);
    assert!(help.contains("--foxglove [<ADDR:PORT>]"), "{help}");
    assert!(help.contains("127.0.0.1:8765"), "{help}");
}
