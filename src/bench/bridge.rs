//! `mbot bench bridge`: what the Zenoh bridge adds. This process publishes poses and scans on
//! a robot's shared-memory topics (stamped when published); a real `mbot bridge` process
//! forwards them over the loopback; a Zenoh subscriber here takes them back. Latency is
//! publish to Zenoh delivery, on one clock. A local subscriber of the same poses, woken by
//! their events, is the reference measured in the same run (what a monitor on the robot
//! sees), so the bridge's own cost is the difference. Throughput is scans per second
//! through the bridge at a rate well above the LIDAR's; `dropped` counts every scan
//! published but never delivered, wherever it was lost.

use super::summary::Summary;
use anyhow::{bail, Context, Result};
use clap::Args;
use mbot_bridge::zenoh::{self, Wait};
use mbot_bridge::BridgeConfig;
use mbot_bridge::{keys, wire};
use mbot_runtime::bus::{Bus, Publisher, Transport};
use mbot_runtime::clock::{monotonic_ns, sleep_until_ns};
use mbot_runtime::duration::period_ns_from_hz;
use mbot_runtime::msg::{LidarScan, Pose2D};
use mbot_runtime::stats::percentile;
use mbot_runtime::topics;
use serde_json::json;
use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

#[derive(Debug, Args)]
pub struct BridgeBenchArgs {
    /// Seconds of poses for the latency, per round.
    #[arg(long, default_value_t = 10.0, allow_hyphen_values = true)]
    pub seconds: f64,
    /// Poses per second.
    #[arg(long, default_value_t = 100.0)]
    pub pose_rate_hz: f64,
    /// Seconds of scans for the throughput, per round.
    #[arg(long, default_value_t = 5.0, allow_hyphen_values = true)]
    pub scan_seconds: f64,
    /// Scans offered per second (the RPLidar A1 makes about 8).
    #[arg(long, default_value_t = 1000.0)]
    pub scan_rate_hz: f64,
    /// Rounds; the figures are their medians.
    #[arg(long, default_value_t = 3, allow_hyphen_values = true, value_parser = crate::cli::values::count(1, 1000))]
    pub rounds: usize,
    #[arg(long)]
    pub json: bool,
}

/// One round's figures.
#[derive(Debug, Clone, Copy)]
struct Round {
    through: Summary,
    local: Summary,
    poses_lost: u64,
    scans_per_s: f64,
    scans_dropped: u64,
}

struct BridgeChild(Child);

impl Drop for BridgeChild {
    fn drop(&mut self) {
        // SAFETY: plain kill(2) on our own child.
        unsafe { libc::kill(self.0.id() as i32, libc::SIGINT) };
        let _ = self.0.wait();
    }
}

fn start_bridge(robot: &str, endpoint: &str) -> Result<BridgeChild> {
    let exe = std::env::current_exe().context("finding the mbot binary")?;
    let mut child = Command::new(exe)
        .args([
            "bridge",
            "--robot-name",
            robot,
            "--listen",
            endpoint,
            "--topics",
            "pose,scan",
        ])
        .env("MBOT_LOG", "warn")
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .context("starting mbot bridge")?;
    let mut banner = String::new();
    BufReader::new(child.stdout.take().expect("piped")).read_line(&mut banner)?;
    if !banner.starts_with("bridging robot") {
        bail!("mbot bridge did not start: {banner:?}");
    }
    Ok(BridgeChild(child))
}

fn free_endpoint() -> Result<String> {
    let port = std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port();
    Ok(format!("tcp/127.0.0.1:{port}"))
}

/// Delivery times of one topic's frames at the Zenoh subscriber: (stamp, received).
type Deliveries = Arc<Mutex<Vec<(u64, u64)>>>;

fn subscribe(
    session: &zenoh::Session,
    robot: &str,
    topic: &'static str,
) -> Result<(zenoh::pubsub::Subscriber<()>, Deliveries)> {
    let index = wire::topic_index(topic).expect("a topic of the stack");
    let seen: Deliveries = Arc::default();
    let sink = seen.clone();
    let subscriber = session
        .declare_subscriber(keys::topic(robot, topic))
        .callback(move |sample| {
            let received = monotonic_ns();
            let bytes = sample.payload().to_bytes();
            if let Ok((header, _)) = wire::decode(index, &bytes) {
                sink.lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .push((header.stamp_ns, received));
            }
        })
        .wait()
        .map_err(|e| anyhow::anyhow!("subscribing to {topic}: {e}"))?;
    Ok((subscriber, seen))
}

fn round(args: &BridgeBenchArgs, index: usize) -> Result<Round> {
    let robot = format!("benchbridge{}r{index}", std::process::id());
    let endpoint = free_endpoint()?;
    let bus = Bus::new(Transport::Ipc, &robot, "bench-robot")?;
    let poses = bus.publisher(topics::POSE)?;
    let scans = bus.publisher(topics::SCAN)?;
    let _bridge = start_bridge(&robot, &endpoint)?;
    let remote = mbot_bridge::Remote::connect(&[endpoint], &BridgeConfig::default())?;
    let (_pose_sub, pose_seen) = subscribe(remote.session(), &robot, "pose")?;
    let (_scan_sub, scan_seen) = subscribe(remote.session(), &robot, "scan")?;

    let stop = Arc::new(AtomicBool::new(false));
    let local = spawn_local_reference(&robot, stop.clone());
    wait_until_crossed(&poses, &pose_seen)?;
    let count = publish_poses(args, &poses)?;
    std::thread::sleep(Duration::from_millis(500));
    stop.store(true, Ordering::Relaxed);
    let mut local_ns = local
        .join()
        .map_err(|_| anyhow::anyhow!("local subscriber panicked"))??;
    let mut through_ns: Vec<u64> = pose_seen
        .lock()
        .unwrap()
        .iter()
        .map(|&(s, r)| r.saturating_sub(s))
        .collect();
    let poses_lost = count.saturating_sub(through_ns.len() as u64);

    let scan_count = publish_scans(args, &scans)?;
    std::thread::sleep(Duration::from_millis(1000));
    let delivered = scan_seen.lock().unwrap().clone();
    Ok(Round {
        through: Summary::of(&mut through_ns),
        local: Summary::of(&mut local_ns),
        poses_lost,
        scans_per_s: delivered_per_s(&delivered),
        scans_dropped: scan_count.saturating_sub(delivered.len() as u64),
    })
}

/// The local reference: a subscriber of the poses on its own thread, woken by the topic's
/// events, until `stop`; its latencies.
fn spawn_local_reference(robot: &str, stop: Arc<AtomicBool>) -> JoinHandle<Result<Vec<u64>>> {
    let robot = robot.to_string();
    std::thread::spawn(move || -> Result<Vec<u64>> {
        let bus = Bus::new(Transport::Ipc, &robot, "bench-local")?;
        let sub = bus.subscriber(topics::POSE)?;
        let woken = bus.listener(topics::POSE)?;
        let mut latencies = Vec::new();
        while !stop.load(Ordering::Relaxed) {
            woken.wait(Duration::from_millis(50))?;
            while let Some(p) = sub.receive()? {
                latencies.push(monotonic_ns().saturating_sub(p.stamp_ns));
            }
        }
        Ok(latencies)
    })
}

/// Until the subscription has crossed: a pose every 100 ms, up to 10 s. The poses sent
/// meanwhile are forgotten, so the figures start from a settled bridge.
fn wait_until_crossed(poses: &Publisher<Pose2D>, pose_seen: &Deliveries) -> Result<()> {
    let t0 = monotonic_ns();
    while pose_seen.lock().unwrap().is_empty() {
        if monotonic_ns() - t0 > 10_000_000_000 {
            bail!("no pose came back through the bridge within 10 s");
        }
        poses.publish(&Pose2D {
            stamp_ns: monotonic_ns(),
            ..Pose2D::default()
        })?;
        std::thread::sleep(Duration::from_millis(100));
    }
    std::thread::sleep(Duration::from_millis(200));
    pose_seen.lock().unwrap().clear();
    Ok(())
}

/// `--seconds` of poses at `--pose-rate-hz`; how many were published.
fn publish_poses(args: &BridgeBenchArgs, poses: &Publisher<Pose2D>) -> Result<u64> {
    paced(args.seconds, args.pose_rate_hz, |i| {
        poses.publish(&Pose2D {
            stamp_ns: monotonic_ns(),
            x_m: i as f64,
            ..Pose2D::default()
        })
    })
}

/// `--scan-seconds` of scans at `--scan-rate-hz`; how many were published.
fn publish_scans(args: &BridgeBenchArgs, scans: &Publisher<LidarScan>) -> Result<u64> {
    paced(args.scan_seconds, args.scan_rate_hz, |_| {
        scans.publish_with(|s: &mut LidarScan| {
            s.stamp_ns = monotonic_ns();
            s.beam_count = 360;
        })
    })
}

/// Calls `publish` with 0, 1, ... at `rate_hz` for `seconds`, each call on its due time
/// (late ones at once, never skipped); how many calls were made.
fn paced<E: Into<anyhow::Error>>(
    seconds: f64,
    rate_hz: f64,
    mut publish: impl FnMut(u64) -> std::result::Result<(), E>,
) -> Result<u64> {
    let period_ns = period_ns_from_hz("rate", rate_hz)?;
    let count = (seconds * rate_hz) as u64;
    let start = monotonic_ns();
    for i in 0..count {
        sleep_until_ns(start + i * period_ns);
        publish(i).map_err(Into::into)?;
    }
    Ok(count)
}

/// Frames per second from the first one's stamp to the last one's delivery.
fn delivered_per_s(delivered: &[(u64, u64)]) -> f64 {
    let span_ns = match (delivered.first(), delivered.last()) {
        (Some(a), Some(b)) if b.1 > a.0 => b.1 - a.0,
        _ => 1,
    };
    delivered.len() as f64 / (span_ns as f64 * 1e-9)
}

fn median_f(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    percentile(&v, 0.5).unwrap_or(f64::NAN)
}

fn median_u(mut v: Vec<u64>) -> u64 {
    v.sort_unstable();
    percentile(&v, 0.5).unwrap_or(0)
}

pub fn run(args: &BridgeBenchArgs) -> Result<()> {
    super::bench_seconds("--seconds", args.seconds)?;
    super::bench_seconds("--scan-seconds", args.scan_seconds)?;
    if args.rounds == 0 {
        bail!("--rounds must be at least 1");
    }
    if !(1.0..=10_000.0).contains(&args.pose_rate_hz)
        || !(1.0..=20_000.0).contains(&args.scan_rate_hz)
    {
        bail!("--pose-rate-hz must be 1-10000 and --scan-rate-hz 1-20000");
    }
    let mut rounds = Vec::new();
    for i in 0..args.rounds {
        rounds.push(round(args, i).with_context(|| format!("round {}", i + 1))?);
    }
    let us = |ns: u64| ns as f64 / 1e3;
    let m = |f: fn(&Round) -> u64| median_u(rounds.iter().map(f).collect());
    let out = json!({
        "p50_us": us(m(|r| r.through.p50_ns)),
        "p99_us": us(m(|r| r.through.p99_ns)),
        "scans_per_s": median_f(rounds.iter().map(|r| r.scans_per_s).collect()),
        "dropped": m(|r| r.scans_dropped),
        "local_p50_us": us(m(|r| r.local.p50_ns)),
        "local_p99_us": us(m(|r| r.local.p99_ns)),
        "max_us": us(m(|r| r.through.max_ns)),
        "poses_lost": m(|r| r.poses_lost),
        "poses_per_round": (args.seconds * args.pose_rate_hz) as u64,
        "scans_offered_per_s": args.scan_rate_hz,
        "rounds": args.rounds,
    });
    if args.json {
        println!("{out}");
        return Ok(());
    }
    println!(
        "through the bridge over the loopback (median of {} rounds):\n  pose latency p50 {:.0} us, p99 {:.0} us (a local subscriber: p50 {:.0} us, p99 {:.0} us), {} lost\n  scans {:.0}/s of {:.0}/s offered, {} dropped",
        args.rounds,
        out["p50_us"].as_f64().unwrap_or(0.0),
        out["p99_us"].as_f64().unwrap_or(0.0),
        out["local_p50_us"].as_f64().unwrap_or(0.0),
        out["local_p99_us"].as_f64().unwrap_or(0.0),
        out["poses_lost"],
        out["scans_per_s"].as_f64().unwrap_or(0.0),
        args.scan_rate_hz,
        out["dropped"],
    );
    Ok(())
}
