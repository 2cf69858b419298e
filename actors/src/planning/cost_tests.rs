//! Unit tests of the cost model: blocked cells, penalties, moves, the heuristic and the scale.

use super::*;

fn grid_with(w: usize, h: usize, occupied: &[(i64, i64)]) -> Grid {
    let mut g = Grid::new(w, h, 0.05, [0.0, 0.0]);
    g.cells_mut().fill(-10);
    for &(x, y) in occupied {
        g.set(x, y, 100);
    }
    g
}

#[test]
fn cells_at_the_radius_are_blocked_and_the_penalty_follows_the_course() {
    let mut c = CostGrid::empty();
    let config = PlannerConfig::default();
    c.set_map(&grid_with(40, 5, &[(0, 2)]), &config);
    // Two cells away is exactly the 0.1 m radius: blocked, as the course's test has it.
    assert!(!c.cell_is_free(2, 2));
    assert!(c.cell_is_free(2, 0), "sqrt(8) cells = 0.141 m");
    assert!(c.cell_is_free(3, 2));
    let (straight, _) = c.step_units();
    assert_eq!(straight, 1000);
    // (1.0 - 0.15)^1 m at 1000 units per 0.05 m.
    let enter = |x| c.enter[c.node(x, 2) as usize];
    assert_eq!(enter(3), 17_000);
    assert_eq!(enter(20), 0, "1 m away: no penalty");
    assert_eq!(enter(19), 1000, "0.95 m away");
    assert!((c.obstacle_distance_m(3, 2) - 0.15).abs() < 1e-12);

    let squared = PlannerConfig {
        cost_exponent: 2.0,
        ..config
    };
    c.set_map(&grid_with(40, 5, &[(0, 2)]), &squared);
    assert_eq!(c.enter[c.node(3, 2) as usize], 14_450); // 0.85^2 / 0.05 * 1000
}

#[test]
fn unknown_cells_are_free_unless_the_threshold_says_otherwise() {
    let mut g = Grid::new(9, 9, 0.05, [0.0; 2]);
    g.set(4, 4, 1);
    let mut c = CostGrid::empty();
    c.set_map(&g, &PlannerConfig::default());
    assert!(c.cell_is_free(0, 0) && !c.cell_is_free(4, 4));
    let strict = PlannerConfig {
        obstacle_log_odds: -1,
        ..PlannerConfig::default()
    };
    c.set_map(&g, &strict);
    assert!(!c.cell_is_free(0, 0));
    // Not entered, yet no obstacle: a free cell beside unknown ones stays reachable.
    g.set(0, 0, -5);
    let known_only = PlannerConfig {
        unknown_is_traversable: false,
        ..PlannerConfig::default()
    };
    c.set_map(&g, &known_only);
    assert!(c.cell_is_free(0, 0) && !c.cell_is_free(1, 0));
    assert_eq!(c.obstacle_distance_m(0, 0), (32.0f64).sqrt() * 0.05);
}

#[test]
fn diagonal_moves_never_cut_a_blocked_corner() {
    let mut c = CostGrid::empty();
    let config = PlannerConfig {
        robot_radius_m: 0.0,
        ..PlannerConfig::default()
    };
    c.set_map(&grid_with(3, 3, &[(1, 0)]), &config);
    let from = c.node(0, 0);
    let to: Vec<u32> = c.successors(from).map(|(n, _)| n).collect();
    assert_eq!(to, [c.node(0, 1)], "(1, 1) only past the obstacle's corner");
    let from = c.node(0, 1);
    let moves: Vec<(u32, u32)> = c.successors(from).collect();
    assert!(moves.contains(&(c.node(1, 2), 1414 + c.enter[c.node(1, 2) as usize])));
    assert!(!moves.iter().any(|&(n, _)| n == c.node(1, 0)));
}

#[test]
fn the_octile_heuristic_never_overestimates_a_move_sequence() {
    // Exhaustively: the cheapest penalty-free cost between (0, 0) and (dx, dy) by
    // dynamic programming over 8-connected moves equals the heuristic.
    let (s, d) = (1000u32, 1414u32);
    let n = 12usize;
    let mut best = vec![u32::MAX; n * n];
    best[0] = 0;
    for _ in 0..2 * n {
        for y in 0..n {
            for x in 0..n {
                for (ox, oy, c) in [(1, 0, s), (0, 1, s), (1, 1, d)] {
                    if x >= ox && y >= oy {
                        let from = best[(y - oy) * n + x - ox];
                        if from != u32::MAX {
                            best[y * n + x] = best[y * n + x].min(from + c);
                        }
                    }
                }
            }
        }
    }
    for y in 0..n {
        for x in 0..n {
            assert_eq!(octile(x as u32, y as u32, s, d), best[y * n + x]);
        }
    }
}

#[test]
fn huge_grids_and_steep_penalties_lower_the_scale_instead_of_overflowing() {
    let mut c = CostGrid::empty();
    let config = PlannerConfig::default();
    let sum_and_max = |c: &CostGrid| {
        let free = c.enter.iter().filter(|&&e| e != BLOCKED);
        let (_, diagonal) = c.step_units();
        let total: u64 = free.clone().map(|&e| u64::from(e + diagonal)).sum();
        (total, free.map(|&e| e + diagonal).max().unwrap())
    };
    c.set_map(&Grid::new(1000, 1000, 0.05, [0.0; 2]), &config);
    let (straight, _) = c.step_units();
    assert!((1..1000).contains(&straight), "{straight}");
    assert!(sum_and_max(&c).0 < 1 << 30);
    let steep = PlannerConfig {
        max_cost_distance_m: 3.0,
        cost_exponent: 4.0,
        ..config
    };
    c.set_map(&grid_with(80, 80, &[(40, 40)]), &steep);
    let (straight, _) = c.step_units();
    assert!(straight < 1000, "{straight}");
    assert!(sum_and_max(&c).1 <= MAX_MOVE_UNITS);
}

#[test]
fn bad_settings_name_their_key() {
    let bad = PlannerConfig {
        cost_exponent: 0.0,
        ..PlannerConfig::default()
    };
    assert_eq!(bad.validate().unwrap_err().key, "cost_exponent");
    let bad = PlannerConfig {
        robot_radius_m: f64::NAN,
        ..PlannerConfig::default()
    };
    assert!(bad
        .validate()
        .unwrap_err()
        .to_string()
        .contains("robot_radius_m"));
    use serde::de::value::{Error, MapDeserializer};
    let de = |pairs: Vec<(&'static str, f64)>| {
        PlannerConfig::deserialize(MapDeserializer::<_, Error>::new(pairs.into_iter()))
    };
    let c = de(vec![("robot_radius_m", 0.2)]).unwrap();
    assert_eq!(c.robot_radius_m, 0.2);
    assert_eq!(c.max_cost_distance_m, 1.0);
    let e = de(vec![("robot_radius", 0.2)]).unwrap_err();
    assert!(e.to_string().contains("robot_radius"), "{e}");
}
