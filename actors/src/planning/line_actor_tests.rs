//! The `line_planner` actor: evenly spaced waypoints on the straight line to the goal.

use super::build_line_planner as build;
use crate::test_scenes::pose;
use mbot_runtime::topics;
use mbot_testkit::Harness;

fn started(params: &str) -> Harness {
    let mut h = Harness::builder("line_planner", build)
        .params(params)
        .on_demand()
        .start()
        .unwrap();
    h.watch(topics::PATH).unwrap();
    h
}

#[test]
fn the_path_ends_on_the_goal_in_steps_of_at_most_the_spacing() {
    let mut h = started("spacing_m = 0.3");
    h.publish(topics::GOAL, &pose(1, 1.0, 2.0, 0.0)).unwrap();
    // A goal but no pose yet: nothing to plan from.
    h.tick().unwrap();
    assert!(h.latest(topics::PATH).unwrap().is_none());
    h.publish(topics::POSE, &pose(2, 1.0, 1.0, 0.0)).unwrap();
    h.advance_ns(5);
    h.tick().unwrap();
    let path = *h.latest(topics::PATH).unwrap().unwrap();
    assert_eq!(path.stamp_ns, 5);
    // 1 m in steps of at most 0.3 m: four of 0.25 m, all heading +y.
    let heading = core::f32::consts::FRAC_PI_2;
    assert_eq!(
        path.waypoints(),
        [
            [1.0, 1.25, heading],
            [1.0, 1.5, heading],
            [1.0, 1.75, heading],
            [1.0, 2.0, heading]
        ]
    );
}

#[test]
fn a_spacing_that_is_not_positive_is_refused() {
    for spacing in ["0.0", "-0.25", "inf"] {
        let err = Harness::builder("line_planner", build)
            .params(&format!("spacing_m = {spacing}"))
            .build()
            .err()
            .unwrap();
        assert!(
            err.to_string()
                .contains("key 'spacing_m': must be a positive number"),
            "{err}"
        );
    }
}
