//! SLAM's refinement: a robot driving along a room whose odometry turns it 0.5 degrees a
//! scan that it did not turn. The filter alone follows part of that drift into its map;
//! refining each estimate against the map holds the heading.

use super::Slam;
use crate::mapping::TimedPose;
use crate::test_scenes::{cast_scan, fill, room, room_slam_config, WALL};
use mbot_runtime::geometry::wrap_angle;
use mbot_runtime::msg::LidarScan;

/// The final heading error after 40 scans, with the refinement on or off.
fn heading_error_rad(refine: bool) -> f64 {
    let mut world = room(6.0, 3.0);
    // Pillars along the room, so a drift along it shows.
    for x in [1.0, 2.5, 4.0, 5.0] {
        fill(&mut world, [x, 1.0, x + 0.2, 1.3], WALL);
    }
    let mut config = room_slam_config();
    config.filter.particles = 200;
    config.refine.enabled = refine;
    let start = [0.5, 0.5, 0.0];
    let mut slam = Slam::new(config, start, 7).unwrap();
    let mut scan = LidarScan::boxed_empty();
    let mut last = [0.0; 3];
    for k in 0..40u64 {
        let truth = [0.5 + 0.1 * k as f64, 0.5 + 0.02 * k as f64, 0.0];
        let spec = cast_scan(&world, truth, 180, k * 100_000_000);
        spec.write_to(&mut scan);
        // Odometry turned by half a degree a scan that the robot did not turn.
        let odo = [truth[0], truth[1], (0.5f64).to_radians() * k as f64];
        let at = TimedPose::new(spec.stamp_ns, odo[0], odo[1], odo[2]);
        last = slam.process(&scan, at, at).pose;
    }
    wrap_angle(last[2]).abs()
}

#[test]
fn refining_each_estimate_against_the_map_holds_the_heading_where_the_filter_drifts() {
    let (off, on) = (heading_error_rad(false), heading_error_rad(true));
    // Seeded: 1.13 degrees off alone, 0.01 refined.
    assert!(on < 0.2f64.to_radians(), "refined: {} deg", on.to_degrees());
    assert!(
        off > 0.5f64.to_radians(),
        "filter alone: {} deg",
        off.to_degrees()
    );
}
