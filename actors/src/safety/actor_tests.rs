//! The `geofence` actor: a pose outside the fence stops the motors and fails once.

use super::build_geofence as build;
use crate::test_scenes::pose;
use mbot_runtime::{topics, ActorError};
use mbot_testkit::{Harness, HarnessError};

const FENCE: &str = "min_x_m = -1.0\nmax_x_m = 1.0\nmin_y_m = -0.5\nmax_y_m = 0.5";

#[test]
fn leaving_the_fence_stops_the_motors_and_fails_the_tick_once() {
    // As in the demo schedule: woken by each new pose.
    let mut h = Harness::builder("geofence", build)
        .params(FENCE)
        .on_message("pose")
        .start()
        .unwrap();
    // On the border is inside.
    h.publish(topics::POSE, &pose(1, 1.0, -0.5, 0.0)).unwrap();
    h.tick().unwrap();
    assert!(!h.safety().is_engaged());
    h.publish(topics::POSE, &pose(2, 1.5, 0.0, 0.0)).unwrap();
    let err = h.tick().unwrap_err();
    assert!(h.safety().is_engaged());
    assert_eq!(h.safety().engagements(), 1);
    let HarnessError::Tick {
        actor,
        source: ActorError::Failed(reason),
        ..
    } = err
    else {
        panic!("{err}");
    };
    assert_eq!(actor, "geofence");
    assert_eq!(reason, "robot left the geofence at (1.50, 0.00)");
    // Still outside: the motors were stopped once; no failure on every pose.
    h.publish(topics::POSE, &pose(3, 2.0, 0.0, 0.0)).unwrap();
    h.tick().unwrap();
    assert_eq!(h.safety().engagements(), 1);
}

#[test]
fn a_fence_without_area_is_refused() {
    let err = Harness::builder("geofence", build)
        .params("min_x_m = 1.0\nmax_x_m = 1.0\nmin_y_m = -0.5\nmax_y_m = 0.5")
        .build()
        .err()
        .unwrap();
    assert!(
        err.to_string()
            .contains("key 'max_x_m': must be above its min (1), got 1"),
        "{err}"
    );
}
