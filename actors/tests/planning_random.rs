//! The planner on random grids and settings: A* (with or without landmarks) returns the
//! optimum that Dijkstra over the same costs finds, so its heuristic never overestimates;
//! every path starts and ends on the query's points, keeps its segments clear, and passes
//! the course's rule; failures agree with Dijkstra and with the planner's own tests.

use mbot_actors::planning::queries::{query_passes, Query};
use mbot_actors::planning::{PlanError, Planner, PlannerConfig};
use mbot_maps::Grid;
use proptest::prelude::*;

fn grid(w: usize, h: usize, kinds: &[u8], origin: [f64; 2]) -> Grid {
    let cells = kinds[..w * h]
        .iter()
        .map(|&k| match k % 10 {
            0 => 100,   // occupied
            1 | 2 => 0, // unknown
            _ => -60,
        })
        .collect();
    Grid::from_cells(w, h, 0.05, origin, cells).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 300,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x706c_616e),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn plans_are_optimal_clear_and_pass_the_courses_rule(
        w in 4usize..40, h in 4usize..40,
        kinds in proptest::collection::vec(any::<u8>(), 1600),
        ox in -2.0f64..2.0, oy in -2.0f64..2.0,
        landmarks in prop::sample::select(vec![0usize, 1, 4, 8]),
        radius_cells in 0usize..3,
        exponent in prop::sample::select(vec![1.0f64, 2.0, 0.5]),
        unknown_is_traversable in any::<bool>(),
        ends in proptest::collection::vec((0.0f64..1.0, 0.0f64..1.0, 0.0f64..1.0, 0.0f64..1.0), 6),
    ) {
        let g = grid(w, h, &kinds, [ox, oy]);
        let config = PlannerConfig {
            robot_radius_m: 0.05 * radius_cells as f64,
            cost_exponent: exponent,
            unknown_is_traversable,
            landmarks,
            ..PlannerConfig::default()
        };
        let radius = config.robot_radius_m;
        let mut planner = Planner::new(config).unwrap();
        planner.set_map(&g);
        let (width_m, height_m) = (w as f64 * 0.05, h as f64 * 0.05);
        for &(a, b, c, d) in &ends {
            let start = [ox + a * width_m, oy + b * height_m];
            let goal = [ox + c * width_m, oy + d * height_m];
            let result = planner.plan(start, goal).map(<[_]>::to_vec);
            let cost = planner.last_plan_cost();
            let (gx, gy) = g.cell_of(goal[0], goal[1]);
            let Some(goal_index) = g.index(gx, gy) else { continue };
            match result {
                Ok(path) => {
                    let optimum = f64::from(planner.costs_from(start).unwrap()[goal_index]);
                    let cost = cost.unwrap();
                    prop_assert!((cost - optimum).abs() <= 1e-5 * optimum.max(1.0), "A* {} vs Dijkstra {}", cost, optimum);
                    prop_assert_eq!(path[0], start);
                    prop_assert_eq!(path[path.len() - 1], goal);
                    prop_assert!(path.len() >= 2);
                    for s in path.windows(2) {
                        prop_assert!(planner.segment_is_clear(s[0], s[1]), "{:?}", path);
                    }
                    let q = Query { start, goal, should_exist: true };
                    prop_assert!(query_passes(&g, radius, &q, Some(&path)), "{:?}", path);
                }
                Err(PlanError::NoPath) => {
                    prop_assert!(planner.costs_from(start).unwrap()[goal_index].is_infinite());
                }
                Err(PlanError::StartBlocked { .. }) => prop_assert!(!planner.is_traversable(start[0], start[1])),
                Err(PlanError::GoalBlocked { .. }) => prop_assert!(!planner.is_traversable(goal[0], goal[1])),
                Err(e) => prop_assert!(false, "{}", e),
            }
        }
    }
}
