//! The `odometry` actor: encoder readings in, the integrated pose and wheel speeds out.

use super::build_odometry as build;
use mbot_runtime::msg::EncoderTicks;
use mbot_runtime::{topics, ActorError};
use mbot_testkit::Harness;

const PERIOD_NS: u64 = 20_000_000;

/// About 1 mm of travel per count (1 / pi m wheels, 1000 counts a turn), 0.2 m apart.
const ROBOT: &str = r#"
name = "odometry-test"
[geometry]
wheelbase_m = 0.2
wheel_diameter_m = 0.3183098861837907
gear_ratio = 1.0
encoder_counts_per_rev = 1000.0
"#;

fn reading(stamp_ns: u64, left_delta: i32, right_delta: i32, dt_ns: u64) -> EncoderTicks {
    EncoderTicks {
        stamp_ns,
        left_ticks: 0,
        right_ticks: 0,
        left_delta,
        right_delta,
        dt_ns,
    }
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-9
}

#[test]
fn encoder_deltas_integrate_to_the_midpoint_arc_pose_with_wheel_speeds() {
    let mut h = Harness::builder("odometry", build)
        .robot_toml(ROBOT)
        .params(r#"heading = "wheels""#)
        .start()
        .unwrap();
    h.watch(topics::ODOMETRY).unwrap();
    h.watch(topics::POSE).unwrap();
    h.watch(topics::WHEEL_SPEEDS).unwrap();
    let mpt = h.robot().geometry.meters_per_tick();
    assert!(close(mpt, 0.001), "{mpt}");

    h.publish(topics::ENCODERS, &reading(PERIOD_NS, 10, 10, PERIOD_NS))
        .unwrap();
    h.tick().unwrap();
    let pose = *h.latest(topics::ODOMETRY).unwrap().unwrap();
    assert!(close(pose.x_m, 10.0 * mpt) && pose.y_m == 0.0 && pose.theta_rad == 0.0);
    assert_eq!((pose.stamp_ns, pose.utime_ref_ns), (PERIOD_NS, PERIOD_NS));
    let speeds = *h.latest(topics::WHEEL_SPEEDS).unwrap().unwrap();
    // 10 mm in 20 ms.
    assert!(
        (f64::from(speeds.left_mps) - 0.5).abs() < 1e-6,
        "{speeds:?}"
    );
    assert_eq!(speeds.left_mps, speeds.right_mps);

    // The right wheel 0.2 m further than the left over 1 m: a 1 rad turn to the left,
    // travelled along the heading at the arc's midpoint (0.5 rad).
    h.publish(
        topics::ENCODERS,
        &reading(2 * PERIOD_NS, 900, 1100, PERIOD_NS),
    )
    .unwrap();
    h.tick().unwrap();
    let pose = *h.latest(topics::ODOMETRY).unwrap().unwrap();
    assert!(close(pose.x_m, 0.01 + 0.5f64.cos()), "{pose:?}");
    assert!(close(pose.y_m, 0.5f64.sin()), "{pose:?}");
    assert!(close(pose.theta_rad, 1.0), "{pose:?}");
    // The best estimate, when nothing better runs, is the same pose.
    assert_eq!(*h.latest(topics::POSE).unwrap().unwrap(), pose);
    let speeds = *h.latest(topics::WHEEL_SPEEDS).unwrap().unwrap();
    assert!(
        (f64::from(speeds.left_mps) - 45.0).abs() < 1e-4,
        "{speeds:?}"
    );
    assert!(
        (f64::from(speeds.right_mps) - 55.0).abs() < 1e-4,
        "{speeds:?}"
    );
}

#[test]
fn readings_queued_over_one_period_all_count_and_give_one_pose() {
    let mut h = Harness::builder("odometry", build)
        .robot_toml(ROBOT)
        .params("heading = \"wheels\"\npublish_pose = false")
        .start()
        .unwrap();
    h.watch(topics::ODOMETRY).unwrap();
    h.watch(topics::POSE).unwrap();
    h.watch(topics::WHEEL_SPEEDS).unwrap();
    // Two readings before one tick, the second without its interval (a driver's first).
    h.publish(topics::ENCODERS, &reading(5, 100, 100, PERIOD_NS))
        .unwrap();
    h.publish(topics::ENCODERS, &reading(6, -30, -30, 0))
        .unwrap();
    h.tick().unwrap();
    let poses = h.received(topics::ODOMETRY).unwrap();
    assert_eq!(poses.len(), 1);
    assert!(
        close(poses[0].x_m, 0.07) && poses[0].stamp_ns == 6,
        "{poses:?}"
    );
    // publish_pose = false: odometry keeps to its own topic.
    assert!(h.latest(topics::POSE).unwrap().is_none());
    // No interval, no speed.
    assert!(h.latest(topics::WHEEL_SPEEDS).unwrap().is_none());
    // No reading, no pose.
    h.tick().unwrap();
    assert!(h.latest(topics::ODOMETRY).unwrap().is_none());
}

#[test]
fn a_misspelt_parameter_is_refused_by_name() {
    let err = Harness::builder("odometry", build)
        .params("publish_pos = false")
        .build()
        .err()
        .unwrap();
    let Some(ActorError::Params { actor, reason }) = err.actor_error() else {
        panic!("{err}");
    };
    assert_eq!(actor, "odometry");
    assert!(reason.contains("unknown field `publish_pos`"), "{reason}");
}
