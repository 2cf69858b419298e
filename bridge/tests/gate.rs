//! A bridge and a remote monitor in one process, over real iceoryx2 shared memory and a real
//! Zenoh TCP link on the loopback: what goes out, what comes in, what is refused.

mod common;

use common::{command, free_port};

use mbot_bridge::BridgeConfig;
use mbot_bridge::{commands, wire, Bridge, BridgeOptions, Remote};
use mbot_record::codec;
use mbot_record::layout::as_bytes;
use mbot_runtime::bus::{Bus, Transport};
use mbot_runtime::msg::{CommandKind, Pose2D, TeleopTwist, Twist};
use mbot_runtime::topics;
use std::time::{Duration, Instant};

fn robot_name(tag: &str) -> String {
    format!("gate{tag}{}", std::process::id())
}

fn start(robot: &str, allow: &[&str]) -> (Bridge, String) {
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let bridge = Bridge::start(BridgeOptions {
        robot: robot.to_string(),
        topics: codec::ALL.iter().collect(),
        allow: commands::parse_list(allow).unwrap(),
        config: BridgeConfig {
            listen: vec![endpoint.clone()],
            ..BridgeConfig::default()
        },
    })
    .unwrap();
    (bridge, endpoint)
}

fn pose(x_m: f64) -> Pose2D {
    Pose2D {
        stamp_ns: 1,
        x_m,
        y_m: 2.0,
        theta_rad: 0.5,
        utime_ref_ns: 1,
    }
}

fn wait_for<T>(within: Duration, mut f: impl FnMut() -> Option<T>) -> Option<T> {
    let deadline = Instant::now() + within;
    while Instant::now() < deadline {
        if let Some(v) = f() {
            return Some(v);
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    None
}

#[test]
fn a_command_not_let_in_is_refused_and_an_allowed_one_arrives_on_the_robot() {
    let robot = robot_name("cmd");
    let (bridge, endpoint) = start(&robot, &["stop"]);
    let local = Bus::new(Transport::Ipc, &robot, "robot-side").unwrap();
    let commands_seen = local.subscriber(topics::COMMAND).unwrap();
    let goals_seen = local.subscriber(topics::GOAL).unwrap();
    let remote = Remote::connect(&[endpoint], &BridgeConfig::default()).unwrap();
    let timeout = Duration::from_secs(5);

    let goal = pose(1.0);
    let err = remote
        .send(&robot, "goal", as_bytes(&goal), timeout)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("does not let 'goal' in") && err.contains("allowed: stop"),
        "{err}"
    );
    let explore = command(CommandKind::ExploreStop, 1);
    let err = remote
        .send(&robot, "command", as_bytes(&explore), timeout)
        .unwrap_err();
    assert!(err.to_string().contains("'explore'"), "{err}");
    // Not a command topic at all: nothing from the network is ever published on it.
    let err = remote
        .send(&robot, "pose", as_bytes(&goal), timeout)
        .unwrap_err();
    assert!(err.to_string().contains("takes nothing on 'pose'"), "{err}");

    let stop = command(CommandKind::Stop, 77);
    let answer = remote
        .send(&robot, "command", as_bytes(&stop), timeout)
        .unwrap();
    assert_eq!(answer["accepted"], "stop");
    let arrived = wait_for(timeout, || commands_seen.receive().unwrap().map(|c| *c))
        .expect("the allowed stop arrives on the robot's command topic");
    assert_eq!((arrived.kind, arrived.seq), (CommandKind::Stop as u32, 77));
    // Restamped on the robot's clock, not the sender's.
    assert_ne!(arrived.stamp_ns, 5);
    assert!(
        commands_seen.receive().unwrap().is_none(),
        "the refused explore never arrived"
    );
    assert!(
        goals_seen.receive().unwrap().is_none(),
        "the refused goal never arrived"
    );
    assert_eq!(bridge.commands(), (1, 3));
    let info = remote.bridge_info(&robot, timeout).unwrap();
    assert_eq!(info["allow_commands"], serde_json::json!(["stop"]));
    assert_eq!(info["commands_refused"], 3);
    bridge.stop().unwrap();
}

#[test]
fn nan_and_infinite_commands_let_in_are_refused_before_they_reach_the_robot() {
    let robot = robot_name("nan");
    let (bridge, endpoint) = start(&robot, &["goal", "drive"]);
    let local = Bus::new(Transport::Ipc, &robot, "robot-side").unwrap();
    let goals_seen = local.subscriber(topics::GOAL).unwrap();
    let drives_seen = local.subscriber(topics::TELEOP).unwrap();
    let remote = Remote::connect(&[endpoint], &BridgeConfig::default()).unwrap();
    let timeout = Duration::from_secs(5);
    for x in [f64::NAN, f64::INFINITY] {
        let err = remote
            .send(&robot, "goal", as_bytes(&pose(x)), timeout)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("'goal': key 'x_m': must be a finite number"),
            "{err}"
        );
    }
    let drive = TeleopTwist {
        stamp_ns: 1,
        v_mps: 0.1,
        w_radps: f32::NAN,
        session: 9,
        _reserved: 0,
    };
    let err = remote
        .send(&robot, "teleop", as_bytes(&drive), timeout)
        .unwrap_err()
        .to_string();
    assert!(err.contains("'teleop': key 'w_radps'"), "{err}");
    // A good goal after them arrives, and it is the first thing that does.
    remote
        .send(&robot, "goal", as_bytes(&pose(1.5)), timeout)
        .unwrap();
    let arrived = wait_for(timeout, || goals_seen.receive().unwrap().map(|g| *g))
        .expect("the finite goal arrives");
    assert_eq!(arrived.x_m, 1.5);
    assert!(goals_seen.receive().unwrap().is_none());
    assert!(
        drives_seen.receive().unwrap().is_none(),
        "no NaN drive arrived"
    );
    assert_eq!(bridge.commands(), (1, 3));
    bridge.stop().unwrap();
}

#[test]
fn a_read_only_bridge_refuses_every_command() {
    let robot = robot_name("ro");
    let (bridge, endpoint) = start(&robot, &[]);
    let remote = Remote::connect(&[endpoint], &BridgeConfig::default()).unwrap();
    let stop = command(CommandKind::Stop, 1);
    let err = remote
        .send(&robot, "command", as_bytes(&stop), Duration::from_secs(5))
        .unwrap_err()
        .to_string();
    assert!(err.contains("allowed: none"), "{err}");
    assert_eq!(bridge.commands(), (0, 1));
}

#[test]
fn a_monitor_that_attaches_late_gets_the_latest_state_and_then_the_stream() {
    let robot = robot_name("late");
    let (bridge, endpoint) = start(&robot, &[]);
    let local = Bus::new(Transport::Ipc, &robot, "robot-side").unwrap();
    let poses = local.publisher(topics::POSE).unwrap();
    poses.publish(&pose(3.25)).unwrap();
    // Sent (to nobody yet) before any monitor exists.
    assert!(wait_for(Duration::from_secs(5), || {
        let sent = bridge
            .counts()
            .iter()
            .find(|c| c.topic == "pose")
            .unwrap()
            .sent;
        (sent == 1).then_some(())
    })
    .is_some());

    let remote = Remote::connect(&[endpoint], &BridgeConfig::default()).unwrap();
    let robots = remote.robots(Duration::from_secs(3)).unwrap();
    assert!(robots.iter().any(|r| r.robot == robot), "{robots:?}");
    let mirror = remote.mirror(&robot).unwrap();
    let mirrored = Bus::new(Transport::Local, &robot, "monitor").unwrap();
    let seen = mirrored.subscriber(topics::POSE).unwrap();
    let first = wait_for(Duration::from_secs(5), || {
        seen.receive().unwrap().map(|p| *p)
    })
    .expect("the state published before the monitor attached");
    assert_eq!(first.x_m, 3.25);
    // A stream (64 samples of buffer on each side): every sample, in order.
    let twists = local.publisher(topics::CMD_VEL).unwrap();
    let seen = mirrored.subscriber(topics::CMD_VEL).unwrap();
    for i in 0..50 {
        twists
            .publish(&Twist {
                stamp_ns: 1,
                v_mps: i as f32,
                w_radps: 0.0,
            })
            .unwrap();
        std::thread::sleep(Duration::from_millis(2));
    }
    let mut vs = Vec::new();
    wait_for(Duration::from_secs(5), || {
        while let Some(t) = seen.receive().unwrap() {
            vs.push(t.v_mps);
        }
        (vs.len() >= 50).then_some(())
    });
    let expected: Vec<f32> = (0..50).map(|i| i as f32).collect();
    assert_eq!(vs, expected, "every sample, in order, none lost");
    assert_eq!(
        mirror
            .counts()
            .lost
            .load(std::sync::atomic::Ordering::Relaxed),
        0
    );
    assert!(mirror.refusal().is_none());
}

#[test]
fn frames_of_another_build_are_refused_and_never_reach_the_monitor() {
    let robot = robot_name("schema");
    let port = free_port();
    // A stand-in for a bridge of another build: a plain Zenoh router publishing frames.
    let other = zenoh_session(&format!("tcp/127.0.0.1:{port}"));
    let remote =
        Remote::connect(&[format!("tcp/127.0.0.1:{port}")], &BridgeConfig::default()).unwrap();
    let mirror = remote.mirror(&robot).unwrap();
    let mirrored = Bus::new(Transport::Local, &robot, "monitor").unwrap();
    let seen = mirrored.subscriber(topics::POSE).unwrap();
    let key = format!("mbot/{robot}/pose");
    let topic = wire::topic_index("pose").unwrap();
    let mut frame = Vec::new();
    wire::encode(topic, 1, 0, as_bytes(&pose(1.0)), &mut frame);
    let mut newer = frame.clone();
    newer[4..6].copy_from_slice(&(wire::WIRE_VERSION + 1).to_le_bytes());
    let mut other_layout = frame.clone();
    other_layout[8] ^= 0xff;
    use zenoh::Wait;
    let refused = || {
        mirror
            .counts()
            .refused
            .load(std::sync::atomic::Ordering::Relaxed)
    };
    // The subscription reaches the router asynchronously: repeat until one is refused.
    wait_for(Duration::from_secs(5), || {
        other.put(&key, newer.clone()).wait().unwrap();
        (refused() >= 1).then_some(())
    })
    .expect("a frame of a newer wire version is refused");
    other.put(&key, other_layout).wait().unwrap();
    wait_for(Duration::from_secs(5), || (refused() >= 2).then_some(())).unwrap();
    assert!(
        seen.receive().unwrap().is_none(),
        "nothing misread reached the monitor"
    );
    let why = mirror.refusal().unwrap();
    assert!(
        why.contains("wire version") && why.contains("'pose'"),
        "{why}"
    );
    other.put(&key, frame).wait().unwrap();
    let good = wait_for(Duration::from_secs(5), || {
        seen.receive().unwrap().map(|p| *p)
    })
    .unwrap();
    assert_eq!(good.x_m, 1.0);
}

fn zenoh_session(listen: &str) -> zenoh::Session {
    use zenoh::Wait;
    let mut config = zenoh::Config::default();
    config.insert_json5("mode", "\"router\"").unwrap();
    config
        .insert_json5("listen/endpoints", &format!("[\"{listen}\"]"))
        .unwrap();
    config
        .insert_json5("scouting/multicast/enabled", "false")
        .unwrap();
    zenoh::open(config).wait().unwrap()
}
