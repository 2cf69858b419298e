//! The planner on the course's six A* test grids: every query passes by the course's rule,
//! every returned path keeps its ends and is clear by the planner's own test, and A*'s
//! cost is the optimum Dijkstra finds over the same costs.

use mbot_actors::planning::queries::{self, query_passes};
use mbot_actors::planning::{PlanError, Planner, PlannerConfig};
use mbot_maps::course_map;

const GRIDS: [&str; 6] = ["convex", "empty", "filled", "maze", "narrow", "wide"];

#[test]
fn every_query_of_every_course_grid_passes() {
    let dir = mbot_testkit::data_dir().join("astar");
    let config = PlannerConfig::default();
    let radius = config.robot_radius_m;
    let mut planner = Planner::new(config).unwrap();
    let mut total = 0;
    for name in GRIDS {
        let grid = course_map::load(&dir.join(format!("{name}.map"))).unwrap();
        let qs = queries::load(&dir.join(format!("{name}_poses.txt"))).unwrap();
        assert!(!qs.is_empty(), "{name}: no queries");
        planner.set_map(&grid);
        for (i, q) in qs.iter().enumerate() {
            let what = format!("{name} query {}: {:?} -> {:?}", i + 1, q.start, q.goal);
            let result = planner.plan(q.start, q.goal).map(<[_]>::to_vec);
            let path = result.as_deref().ok();
            assert!(
                query_passes(&grid, radius, q, path),
                "{what}: should_exist {} but got {result:?}",
                q.should_exist
            );
            if let Ok(path) = &result {
                assert_eq!(path.first(), Some(&q.start), "{what}");
                assert_eq!(path.last(), Some(&q.goal), "{what}");
                assert!(
                    path.windows(2)
                        .all(|w| planner.segment_is_clear(w[0], w[1])),
                    "{what}: {path:?}"
                );
                let cost = planner.last_plan_cost().unwrap();
                let (gx, gy) = grid.cell_of(q.goal[0], q.goal[1]);
                let goal_index = grid.index(gx, gy).unwrap();
                let optimum = f64::from(planner.costs_from(q.start).unwrap()[goal_index]);
                assert!(
                    (cost - optimum).abs() <= 1e-6 * optimum.max(1.0),
                    "{what}: A* {cost} vs Dijkstra {optimum}"
                );
            }
            total += 1;
        }
    }
    assert_eq!(total, 27);
}

#[test]
fn failures_say_why() {
    let dir = mbot_testkit::data_dir().join("astar");
    let mut planner = Planner::new(PlannerConfig::default()).unwrap();
    assert_eq!(
        planner.plan([0.0; 2], [1.0; 2]).unwrap_err(),
        PlanError::NoMap
    );
    planner.set_map(&course_map::load(&dir.join("empty.map")).unwrap());
    assert!(matches!(
        planner.plan([-20.0, 0.0], [0.0, 0.0]),
        Err(PlanError::StartOffMap { .. })
    ));
    assert!(matches!(
        planner.plan([0.0, 0.0], [0.0, 20.0]),
        Err(PlanError::GoalOffMap { .. })
    ));
    planner.set_map(&course_map::load(&dir.join("filled.map")).unwrap());
    assert!(matches!(
        planner.plan([-5.0, 0.0], [5.0, 0.0]),
        Err(PlanError::StartBlocked { .. })
    ));
    planner.set_map(&course_map::load(&dir.join("narrow.map")).unwrap());
    // The goal lies in the wall; the crossing is too narrow for the robot.
    assert!(matches!(
        planner.plan([-5.0, -1.0], [-5.0, 0.05]),
        Err(PlanError::GoalBlocked { .. })
    ));
    assert_eq!(
        planner.plan([0.0, -5.0], [0.0, 5.0]).unwrap_err(),
        PlanError::NoPath
    );
    assert!(planner.costs_from([0.0, -5.0]).unwrap()[0].is_finite());
    assert!(!planner.is_traversable(0.0, 0.0));
    assert!(planner.is_traversable(0.0, -5.0));
    assert_eq!(planner.obstacle_distance_m(0.0, 20.0), None);
}
