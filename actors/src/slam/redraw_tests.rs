//! SLAM with nodes on: when the back end moves the nodes, the next node redraws the map from
//! the keyframes at their new poses, and the pose and the particles move with them, so the
//! robot stays where its map says it is.

use super::Slam;
use crate::mapping::TimedPose;
use crate::test_scenes::{cast_scan, fill, room, room_slam_config, WALL};
use mbot_runtime::msg::LidarScan;

#[test]
fn a_graph_that_moves_the_nodes_redraws_the_map_there_at_the_next_node() {
    let mut world = room(6.0, 3.0);
    fill(&mut world, [2.5, 1.0, 2.7, 1.3], WALL);
    let mut config = room_slam_config();
    config.filter.particles = 100;
    config.nodes.enabled = true;
    let mut slam = Slam::new(config, [0.5, 0.5, 0.0], 3).unwrap();
    let mut scan = LidarScan::boxed_empty();
    let mut nodes = Vec::new();
    let step = |slam: &mut Slam, scan: &mut LidarScan, k: u64| {
        let truth = [0.5 + 0.1 * k as f64, 0.5, 0.0];
        cast_scan(&world, truth, 180, k * 100_000_000).write_to(scan);
        let at = TimedPose::new(scan.stamp_ns, truth[0], truth[1], truth[2]);
        slam.process(scan, at, at)
    };
    for k in 0..20u64 {
        if let Some(n) = step(&mut slam, &mut scan, k).node {
            nodes.push((k * 100_000_000, n.pose));
        }
    }
    let value = |slam: &Slam, x: f64, y: f64| {
        let (cx, cy) = slam.grid().cell_of(x, y);
        slam.grid().get(cx, cy).unwrap()
    };
    assert!(value(&slam, 1.5, -0.025) > 0, "the south wall is mapped");
    assert!(value(&slam, 1.5, 0.275) < 0, "0.3 m north of it is free");
    assert_eq!(slam.redraws(), 0);
    // The back end says every node is 0.3 m farther north.
    slam.take_graph(nodes.iter().map(|&(t, p)| (t, [p[0], p[1] + 0.3, p[2]])));
    let mut moved = None;
    for k in 20..30u64 {
        let s = step(&mut slam, &mut scan, k);
        if s.node.is_some() && moved.is_none() {
            moved = Some(s.pose);
        }
    }
    assert_eq!(
        slam.redraws(),
        1,
        "one redraw, at the first node after the graph"
    );
    let pose = moved.expect("a node was made");
    assert!(
        (pose[1] - 0.8).abs() < 0.05,
        "the pose moved with the nodes: {pose:?}"
    );
    assert!(
        value(&slam, 1.5, 0.275) > 0,
        "the south wall drawn 0.3 m north"
    );
    assert_eq!(value(&slam, 1.5, -0.025), 0, "and no longer where it was");
}
