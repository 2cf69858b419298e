//! The bus on both transports: typed, in place, event-woken, with history for late joiners.

use mbot_runtime::bus::{Bus, Transport};
use mbot_runtime::msg::{LidarScan, Pose2D, Twist};
use mbot_runtime::topics;
use std::time::{Duration, Instant};

fn robot(tag: &str) -> String {
    format!("t{}-{tag}", std::process::id())
}

fn round_trip(transport: Transport, tag: &str) {
    let bus = Bus::new(transport, &robot(tag), "test").unwrap();
    let publisher = bus.publisher(topics::ODOMETRY).unwrap();
    let subscriber = bus.subscriber(topics::ODOMETRY).unwrap();
    // The pose topic buffers 4 samples: of 6, the 2 oldest are dropped (safe overflow).
    for i in 0..6 {
        publisher
            .publish(&Pose2D {
                stamp_ns: i,
                x_m: i as f64,
                y_m: -1.0,
                theta_rad: 0.5,
                utime_ref_ns: 0,
            })
            .unwrap();
    }
    let got: Vec<u64> =
        std::iter::from_fn(|| subscriber.receive().unwrap().map(|s| s.stamp_ns)).collect();
    assert_eq!(got, vec![2, 3, 4, 5]);
    assert!(subscriber.receive().unwrap().is_none());
}

#[test]
fn samples_arrive_in_order_on_local_transport() {
    round_trip(Transport::Local, "local");
}

#[test]
fn samples_arrive_in_order_on_ipc_transport() {
    round_trip(Transport::Ipc, "ipc");
}

#[test]
fn a_scan_is_written_in_place_and_read_in_place() {
    let bus = Bus::new(Transport::Local, &robot("scan"), "test").unwrap();
    let publisher = bus.publisher(topics::SCAN).unwrap();
    let subscriber = bus.subscriber(topics::SCAN).unwrap();
    publisher
        .publish_with(|scan: &mut LidarScan| {
            scan.stamp_ns = 7;
            scan.beam_count = 3;
            scan.range_m[..3].copy_from_slice(&[1.0, 2.0, 3.0]);
            scan.angle_rad[..3].copy_from_slice(&[0.0, 0.1, 0.2]);
            scan.time_offset_ns[..3].copy_from_slice(&[0, 10, 20]);
        })
        .unwrap();
    let scan = subscriber.receive().unwrap().unwrap();
    let beams: Vec<_> = scan.beams().collect();
    assert_eq!(beams, vec![(1.0, 0.0, 0), (2.0, 0.1, 10), (3.0, 0.2, 20)]);
}

#[test]
fn a_listener_sleeps_until_a_publish_wakes_it() {
    let bus = Bus::new(Transport::Local, &robot("wake"), "test").unwrap();
    let publisher = bus.publisher(topics::POSE).unwrap();
    let listener = bus.listener(topics::POSE).unwrap();
    let t0 = Instant::now();
    assert_eq!(listener.wait(Duration::from_millis(30)).unwrap(), 0);
    assert!(
        t0.elapsed() >= Duration::from_millis(25),
        "an idle wait returned early"
    );
    publisher.publish(&Pose2D::default()).unwrap();
    publisher.publish(&Pose2D::default()).unwrap();
    assert!(listener.wait(Duration::from_secs(5)).unwrap() >= 1);
    // Every pending notification was consumed.
    assert_eq!(listener.drain().unwrap(), 0);
}

#[test]
fn a_late_subscriber_gets_the_latest_state() {
    let bus = Bus::new(Transport::Local, &robot("history"), "test").unwrap();
    let publisher = bus.publisher(topics::GOAL).unwrap();
    publisher
        .publish(&Pose2D {
            stamp_ns: 1,
            x_m: 2.0,
            ..Default::default()
        })
        .unwrap();
    let late = bus.subscriber(topics::GOAL).unwrap();
    // History is delivered when the publisher next updates its connections (on send).
    publisher
        .publish(&Pose2D {
            stamp_ns: 2,
            x_m: 3.0,
            ..Default::default()
        })
        .unwrap();
    let got: Vec<u64> =
        std::iter::from_fn(|| late.receive().unwrap().map(|s| s.stamp_ns)).collect();
    assert_eq!(got.last(), Some(&2));
    assert!(got.contains(&1), "history sample missing: {got:?}");
}

#[test]
fn latest_drops_older_samples() {
    let bus = Bus::new(Transport::Local, &robot("latest"), "test").unwrap();
    let publisher = bus.publisher(topics::ODOMETRY).unwrap();
    let subscriber = bus.subscriber(topics::ODOMETRY).unwrap();
    for i in 0..10 {
        publisher
            .publish(&Pose2D {
                stamp_ns: i,
                ..Default::default()
            })
            .unwrap();
    }
    assert_eq!(subscriber.latest().unwrap().map(|s| s.stamp_ns), Some(9));
    assert!(subscriber.latest().unwrap().is_none());
}

#[test]
fn a_type_erased_subscriber_counts_what_it_drains() {
    let bus = Bus::new(Transport::Local, &robot("drain"), "test").unwrap();
    let publisher = bus.publisher(topics::CMD_VEL).unwrap();
    let mut erased = (topics::find("cmd_vel").unwrap().open)(&bus).unwrap();
    assert_eq!(erased.drain().unwrap(), 0);
    for _ in 0..5 {
        publisher.publish(&Twist::default()).unwrap();
    }
    assert_eq!(erased.drain().unwrap(), 5);
    assert_eq!(erased.drain().unwrap(), 0);
    // Past the stream buffer (64), the oldest were dropped: the count is what was queued.
    for _ in 0..70 {
        publisher.publish(&Twist::default()).unwrap();
    }
    assert_eq!(erased.drain().unwrap(), topics::CMD_VEL.qos.buffer);
}

#[test]
fn several_monitors_can_attach_to_one_topic() {
    let bus = Bus::new(Transport::Local, &robot("many"), "test").unwrap();
    let publisher = bus.publisher(topics::ODOMETRY).unwrap();
    let subs: Vec<_> = (0..8)
        .map(|_| bus.subscriber(topics::ODOMETRY).unwrap())
        .collect();
    publisher
        .publish(&Pose2D {
            stamp_ns: 42,
            ..Default::default()
        })
        .unwrap();
    for s in &subs {
        assert_eq!(s.receive().unwrap().map(|p| p.stamp_ns), Some(42));
    }
}

/// Monitors that wait for samples (`monitor echo`) take a subscriber and a listener each,
/// over IPC as separate processes do; as many fit as the topic has subscribers, and the
/// next is refused with the limit and how to raise it.
#[test]
fn a_topic_takes_as_many_waiting_monitors_as_it_has_subscriber_slots_then_says_it_is_full() {
    let name = robot("full");
    let daemon = Bus::new(Transport::Ipc, &name, "daemon").unwrap();
    let _scans = daemon.publisher(topics::SCAN).unwrap();
    let limit = topics::SCAN.qos.max_subscribers;
    assert_eq!(limit, 16, "the README's figure");
    let monitors: Vec<_> = (0..limit)
        .map(|i| {
            let bus = Bus::new(Transport::Ipc, &name, &format!("monitor-{i}")).unwrap();
            let sub = bus.subscriber(topics::SCAN).unwrap();
            let listener = bus
                .listener(topics::SCAN)
                .unwrap_or_else(|e| panic!("monitor {i} of {limit}: {e}"));
            (bus, sub, listener)
        })
        .collect();
    let one_more = Bus::new(Transport::Ipc, &name, "monitor-extra").unwrap();
    let e = one_more
        .subscriber(topics::SCAN)
        .err()
        .expect("a 17th is refused")
        .to_string();
    assert!(
        e.contains("all 16 subscriber slots of the topic are taken")
            && e.contains("max_subscribers in runtime/src/topic.rs"),
        "{e}"
    );
    drop(monitors);
    // Detached, their slots are free again.
    assert!(one_more.subscriber(topics::SCAN).is_ok());
    assert!(one_more.listener(topics::SCAN).is_ok());
}

#[test]
fn bad_robot_names_are_refused() {
    assert!(Bus::new(Transport::Local, "has/slash", "test").is_err());
    assert!(Bus::new(Transport::Local, "", "test").is_err());
}
