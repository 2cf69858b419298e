//! The `astar_planner` actor: a path from the latest pose to each goal on the latest map.

use super::build_astar_planner as build;
use crate::test_scenes::{fill, pose, publish_map, room, WALL};
use mbot_runtime::topics;
use mbot_testkit::Harness;

/// A 3 m x 2 m room split at x = 1.5 m by a wall with a 0.6 m gap at the top.
fn split_room() -> mbot_maps::Grid {
    let mut g = room(3.0, 2.0);
    fill(&mut g, [1.45, 0.0, 1.55, 1.4], WALL);
    g
}

fn started() -> Harness {
    let mut h = Harness::builder("astar_planner", build)
        .params("robot_radius_m = 0.1\nunknown_is_traversable = false")
        .on_message("goal")
        .start()
        .unwrap();
    h.watch(topics::PATH).unwrap();
    h
}

#[test]
fn the_path_goes_round_the_wall_through_the_gap_and_ends_on_the_goal() {
    let mut h = started();
    // A goal before a map and a pose is ignored, not planned.
    h.publish(topics::GOAL, &pose(1, 2.5, 0.5, 0.0)).unwrap();
    h.tick().unwrap();
    assert!(h.latest(topics::PATH).unwrap().is_none());

    publish_map(&mut h, &split_room(), 2).unwrap();
    h.publish(topics::POSE, &pose(3, 0.5, 0.5, 0.0)).unwrap();
    h.publish(topics::GOAL, &pose(4, 2.5, 0.5, 0.0)).unwrap();
    h.advance_ns(10);
    h.tick().unwrap();
    let path = *h.latest(topics::PATH).unwrap().unwrap();
    assert_eq!(path.stamp_ns, 10);
    let w = path.waypoints();
    assert!(w.len() >= 2, "{w:?}");
    // The route's first corner is where the robot stands: not a waypoint to drive to.
    assert!(w[0][0] > 0.6, "{w:?}");
    let last = w[w.len() - 1];
    assert_eq!([last[0], last[1]], [2.5, 0.5]);
    // The straight line is walled off: some corner lies in the gap, above the wall.
    assert!(
        w.iter().any(|p| (1.3..=1.7).contains(&p[0]) && p[1] > 1.4),
        "{w:?}"
    );
    // No corner is inside the wall or within the robot's radius of the room's walls.
    for p in w {
        assert!(
            p[1] >= 0.1 && p[1] <= 1.9 && p[0] >= 0.1 && p[0] <= 2.9,
            "{w:?}"
        );
    }
    // Each segment's clearance: never inside the robot's radius, and through the 0.6 m gap
    // (the wall's end at 1.4 m) no more than half the gap.
    let c = path.clearances_m();
    assert_eq!(c.len(), w.len());
    assert!(c.iter().all(|&d| d > 0.1 && d.is_finite()), "{c:?}");
    let least = c.iter().copied().fold(f32::INFINITY, f32::min);
    assert!(least <= 0.3 + 1e-6, "{c:?}");
    // The goal had a heading (0): the path ends on it.
    assert_eq!(path.final_heading_rad(), Some(0.0));

    // A goal of a place only (a NaN heading) ends on none.
    h.publish(topics::GOAL, &pose(5, 2.5, 0.5, f64::NAN))
        .unwrap();
    h.tick().unwrap();
    let path = *h.latest(topics::PATH).unwrap().unwrap();
    assert!(path.pose_count > 0);
    assert_eq!(path.final_heading_rad(), None);
}

#[test]
fn a_goal_inside_the_wall_gives_an_empty_path_so_the_robot_stops() {
    let mut h = started();
    publish_map(&mut h, &split_room(), 1).unwrap();
    h.publish(topics::POSE, &pose(2, 0.5, 0.5, 0.0)).unwrap();
    h.publish(topics::GOAL, &pose(3, 1.5, 0.5, 0.0)).unwrap();
    h.tick().unwrap();
    let path = *h.latest(topics::PATH).unwrap().unwrap();
    assert_eq!(path.pose_count, 0);
}

#[test]
fn an_unknown_planner_key_is_refused() {
    let err = Harness::builder("astar_planner", build)
        .params("robot_radius = 0.1")
        .build()
        .err()
        .unwrap();
    assert!(
        err.to_string().contains("unknown field `robot_radius`"),
        "{err}"
    );
}
