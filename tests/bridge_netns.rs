//! Two hosts: two network namespaces joined by a veth pair, made by the test. The daemon and
//! its bridge run in one, a monitor in the other receives the pose stream; the link is cut
//! and restored, the monitor's stream resumes with nothing restarted, and the daemon's
//! 50 Hz executor misses no more deadlines than a timer that does nothing, measured beside
//! it over the same seconds (this machine's own stalls are not the runtime's).
//!
//! Making namespaces needs root and `ip`; where the test cannot, it says so and runs over
//! the loopback, where the cut is a bridge stopped (SIGSTOP) and continued.

#![cfg(feature = "zenoh")]

mod bridging;
mod common;
mod live;

use bridging::BridgeProcess;
use live::{one_daemon_at_a_time, robot, text, Daemon};
use mbot_runtime::executor::bare_timer::BareTimer;
use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Two namespaces and the veth pair between them; removed when dropped.
struct TwoHosts {
    robot_ns: String,
    robot_if: String,
    robot_ip: String,
}

fn ip(args: &[&str]) -> Result<(), String> {
    let out = Command::new("ip")
        .args(args)
        .output()
        .map_err(|e| format!("ip: {e}"))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "ip {}: {}",
            args.join(" "),
            text(&out.stderr).trim()
        ))
    }
}

impl TwoHosts {
    fn make() -> Result<(Self, String), String> {
        let id = std::process::id() % 100_000;
        let (a, b) = (format!("mbot-r{id}"), format!("mbot-m{id}"));
        let (ifa, ifb) = (format!("mbr{id}"), format!("mbm{id}"));
        let net = format!("10.{}.{}", 200 + id % 50, id % 250);
        ip(&["netns", "add", &a])?;
        let hosts = Self {
            robot_ns: a.clone(),
            robot_if: ifa.clone(),
            robot_ip: format!("{net}.1"),
        };
        ip(&["netns", "add", &b])?;
        ip(&[
            "link", "add", &ifa, "netns", &a, "type", "veth", "peer", "name", &ifb, "netns", &b,
        ])?;
        ip(&["-n", &a, "addr", "add", &format!("{net}.1/24"), "dev", &ifa])?;
        ip(&["-n", &b, "addr", "add", &format!("{net}.2/24"), "dev", &ifb])?;
        for (ns, dev) in [
            (&a, &ifa),
            (&b, &ifb),
            (&a, &"lo".to_string()),
            (&b, &"lo".to_string()),
        ] {
            ip(&["-n", ns, "link", "set", dev, "up"])?;
        }
        Ok((hosts, b))
    }

    fn link(&self, up: bool) {
        let state = if up { "up" } else { "down" };
        ip(&["-n", &self.robot_ns, "link", "set", &self.robot_if, state]).unwrap();
    }
}

impl Drop for TwoHosts {
    fn drop(&mut self) {
        let id = std::process::id() % 100_000;
        let _ = ip(&["netns", "del", &self.robot_ns]);
        let _ = ip(&["netns", "del", &format!("mbot-m{id}")]);
    }
}

/// `mbot` run inside network namespace `ns`.
fn mbot_in(ns: &str) -> Command {
    let mut c = Command::new("ip");
    c.args(["netns", "exec", ns, common::MBOT])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env("MBOT_LOG", "warn");
    c
}

/// The control executor's (ticks, missed deadlines) so far, from its own telemetry.
fn control_counts(robot: &str) -> (u64, u64) {
    let out = common::mbot(&[
        "monitor", "stats", "--robot", robot, "--json", "--count", "4",
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    text(&out.stdout)
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .filter(|v| v["executor"] == "control")
        .map(|v| {
            (
                v["total_ticks"].as_u64().unwrap(),
                v["total_missed"].as_u64().unwrap(),
            )
        })
        .next_back()
        .expect("the control executor reports")
}

/// Arrival times of the monitor's lines.
type Arrivals = Arc<Mutex<Vec<Instant>>>;

fn count_between(arrivals: &Arrivals, from: Instant, to: Instant) -> usize {
    let a = arrivals.lock().unwrap();
    a.iter().filter(|&&t| t >= from && t < to).count()
}

#[test]
fn a_cut_link_is_reconnected_the_stream_resumes_and_the_daemon_keeps_its_deadlines() {
    let _one = one_daemon_at_a_time();
    let name = robot("znet");
    let hosts = TwoHosts::make();
    let config = std::env::temp_dir().join(format!("{name}.toml"));
    let base = std::fs::read_to_string("configs/robots/sim.toml").unwrap();
    // A short lease: a silent link is declared lost in 2 s, not 10.
    let (listen, mut monitor_cmd) = match &hosts {
        Ok((h, monitor_ns)) => (format!("tcp/{}:7447", h.robot_ip), mbot_in(monitor_ns)),
        Err(why) => {
            eprintln!(
                "no network namespaces here ({why}); the two hosts are this one, over the loopback"
            );
            (bridging::loopback_endpoint(), common::mbot_command())
        }
    };
    std::fs::write(&config, format!("{base}\n[bridge]\nlease_ms = 2000\n")).unwrap();
    let config_arg = config.to_str().unwrap();
    let daemon = match &hosts {
        Ok((h, _)) => {
            let child = mbot_in(&h.robot_ns)
                .args([
                    "daemon",
                    "--schedule",
                    "schedules/slam.toml",
                    "--robot-name",
                    &name,
                ])
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .unwrap();
            common::wait_until_listed(&name);
            DaemonChild::Netns(child)
        }
        Err(_) => DaemonChild::Local(Daemon::start("schedules/slam.toml", &name)),
    };
    let bridge_cmd = match &hosts {
        Ok((h, _)) => mbot_in(&h.robot_ns),
        Err(_) => common::mbot_command(),
    };
    let bridge = BridgeProcess::start_with(
        bridge_cmd,
        &name,
        &["--robot", config_arg, "--listen", &listen],
    );

    let mut monitor = monitor_cmd
        .args([
            "monitor",
            "--zenoh",
            &listen,
            "--zenoh-config",
            config_arg,
            "echo",
            "pose",
        ])
        .args(["--robot", &name, "--timeout-s", "60"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let arrivals: Arrivals = Arc::default();
    {
        let (arrivals, stdout) = (arrivals.clone(), monitor.stdout.take().unwrap());
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines() {
                if line.is_ok_and(|l| l.starts_with("t=")) {
                    arrivals.lock().unwrap().push(Instant::now());
                }
            }
        });
    }
    let t0 = Instant::now();
    while arrivals.lock().unwrap().len() < 20 {
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "no pose stream through the bridge"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let (ticks_before, missed_before) = control_counts(&name);
    // On the control executor's core, at its priority (schedules/slam.toml).
    let timer = BareTimer::start(20_000_000, Some(80), Some(1), 0);
    let window_start = Instant::now();

    // The cut: 6 s, three leases.
    let cut = Instant::now();
    match &hosts {
        Ok((h, _)) => h.link(false),
        Err(_) => common::signal_pid(bridge.pid(), libc::SIGSTOP),
    }
    std::thread::sleep(Duration::from_secs(6));
    let restored = Instant::now();
    match &hosts {
        Ok((h, _)) => h.link(true),
        Err(_) => common::signal_pid(bridge.pid(), libc::SIGCONT),
    }
    // Nothing crossed while the link was down (after what was in flight).
    assert_eq!(
        count_between(&arrivals, cut + Duration::from_secs(1), restored),
        0
    );
    // The stream resumes by itself: the bridge and the monitor are the same processes.
    let resumed = loop {
        if count_between(&arrivals, restored, Instant::now()) >= 10 {
            break restored.elapsed();
        }
        assert!(
            restored.elapsed() < Duration::from_secs(25),
            "the pose stream did not resume within 25 s of the link coming back"
        );
        assert!(monitor.try_wait().unwrap().is_none(), "the monitor gave up");
        std::thread::sleep(Duration::from_millis(50));
    };
    eprintln!(
        "stream resumed {:.1} s after the link came back",
        resumed.as_secs_f64()
    );

    let (ticks_after, missed_after) = control_counts(&name);
    let machine_missed = timer.stop().missed;
    let window_s = window_start.elapsed().as_secs_f64();
    let (ticks, missed) = (ticks_after - ticks_before, missed_after - missed_before);
    eprintln!(
        "over {window_s:.1} s: control ran {ticks} ticks, missed {missed}; a bare timer missed {machine_missed}"
    );
    assert!(
        ticks as f64 >= 0.8 * 50.0 * (window_s - 2.0),
        "{ticks} ticks in {window_s:.1} s"
    );
    // The two see the same stalls but not at the same instants: a stall that ends just
    // before one's deadline and just after the other's costs them a deadline apart.
    assert!(
        missed <= machine_missed + machine_missed / 2 + 5,
        "the daemon missed {missed} deadlines, a timer that does nothing {machine_missed}"
    );
    let _ = monitor.kill();
    let _ = monitor.wait();
    let summary = bridge.stop();
    assert!(summary.contains("sent "), "{summary}");
    drop(daemon);
    let _ = std::fs::remove_file(&config);
}

/// The daemon: inside the robot's namespace, or a plain one over the loopback.
enum DaemonChild {
    Netns(std::process::Child),
    Local(#[allow(dead_code)] Daemon),
}

impl Drop for DaemonChild {
    fn drop(&mut self) {
        if let Self::Netns(child) = self {
            common::signal(child, libc::SIGTERM);
            let _ = common::wait_exit(child, Duration::from_secs(10));
        }
    }
}
