//! Unit tests of the explorer's state machine on a small room, partly known.

use super::*;

/// A 4 m x 2 m room of 0.05 m cells (80 x 40), walls all round, the left `known_x`
/// cells known (free), the rest unknown.
fn room(known_x: i64) -> Grid {
    let mut g = Grid::new(80, 40, 0.05, [0.0, 0.0]);
    for y in 0..40 {
        for x in 0..80 {
            let wall = x == 0 || y == 0 || x == 79 || y == 39;
            let v = if x >= known_x {
                0
            } else if wall {
                100
            } else {
                -50
            };
            g.set(x, y, v);
        }
    }
    g
}

fn explorer() -> Explorer {
    Explorer::new(ExplorerConfig {
        planner: PlannerConfig {
            unknown_is_traversable: false,
            landmarks: 0,
            ..PlannerConfig::default()
        },
        ..ExplorerConfig::default()
    })
    .unwrap()
}

const S: u64 = 1_000_000_000;

#[test]
fn it_drives_to_the_frontier_then_home_and_completes() {
    let mut e = explorer();
    assert_eq!(e.step(0, Some([0.5, 1.0, 0.0]), &[]), Request::Nothing);
    e.set_map(room(30));
    assert_eq!(e.state(), ExplorationState::Initializing);
    let Request::Goal(goal) = e.step(S, Some([0.5, 1.0, 0.0]), &[]) else {
        panic!("no goal")
    };
    assert_eq!(e.state(), ExplorationState::ExploringMap);
    // The frontier is the known region's last column, x in [1.45, 1.5).
    assert!((goal[0] - 1.475).abs() < 1e-9, "{goal:?}");
    assert_eq!(e.frontier_count(), 1);
    // On the way there: nothing new.
    assert_eq!(
        e.step(2 * S, Some([1.0, 1.0, 0.0]), &[goal]),
        Request::Nothing
    );
    // The whole room is known now: no frontier is left, so home.
    e.set_map(room(80));
    assert_eq!(
        e.step(3 * S, Some([1.4, 1.0, 0.0]), &[]),
        Request::Goal([0.5, 1.0])
    );
    assert_eq!(e.state(), ExplorationState::ReturningHome);
    assert_eq!(
        e.step(4 * S, Some([0.9, 1.0, 0.0]), &[[0.5, 1.0]]),
        Request::Nothing
    );
    assert_eq!(e.step(5 * S, Some([0.52, 1.0, 0.0]), &[]), Request::Stop);
    assert_eq!(e.state(), ExplorationState::CompletedExploration);
    assert_eq!(e.targets_chosen(), 1);
}

#[test]
fn a_run_that_ends_while_slam_does_not_trust_its_map_is_not_called_complete() {
    let mut e = explorer();
    e.set_map(room(80));
    assert_eq!(
        e.step(S, Some([1.0, 1.0, 0.0]), &[]),
        Request::Goal([1.0, 1.0])
    );
    assert_eq!(e.state(), ExplorationState::ReturningHome);
    e.set_map_trusted(false);
    assert_eq!(e.step(2 * S, Some([1.0, 1.0, 0.0]), &[]), Request::Stop);
    assert_eq!(e.state(), ExplorationState::MapNotTrusted);
    assert!(e.state().is_final());
}

#[test]
fn a_frontier_behind_a_wall_is_unreachable_and_a_slow_target_is_given_up() {
    let mut e = explorer();
    let mut g = room(80);
    // A strip of unknown cells behind a wall at x = 2 m: the free cells round it are a
    // frontier that no path reaches.
    for y in 1..39 {
        g.set(40, y, 100);
    }
    for y in 10..20 {
        g.set(50, y, 0);
    }
    e.set_map(g.clone());
    assert_eq!(
        e.step(0, Some([0.5, 1.0, 0.0]), &[]),
        Request::Goal([0.5, 1.0])
    );
    assert_eq!(e.state(), ExplorationState::ReturningHome);
    assert_eq!(e.frontier_count(), 1);
    let counts = e.frontier_counts();
    assert_eq!((counts.unreachable, counts.reachable), (1, 0), "{counts:?}");

    // A reachable frontier the robot never gets to is given up after its deadline.
    let mut e = explorer();
    e.set_map(room(30));
    let Request::Goal(goal) = e.step(0, Some([0.5, 1.0, 0.0]), &[]) else {
        panic!("no goal")
    };
    // Allowed: 20 s plus 10 s per metre of the cost model's way there (under 100 m).
    assert_eq!(
        e.step(20 * S, Some([0.5, 1.0, 0.0]), &[goal]),
        Request::Nothing
    );
    assert_eq!(e.given_up_count(), 0);
    let next = e.step(1100 * S, Some([0.5, 1.0, 0.0]), &[goal]);
    assert_eq!(e.given_up_count(), 1);
    // The next target is another part of the same frontier, away from the one given up.
    match next {
        Request::Goal(g2) => assert!((g2[0] - goal[0]).hypot(g2[1] - goal[1]) > 0.3),
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_resume_replans_the_target_and_the_pause_does_not_count_against_it() {
    let mut e = explorer();
    assert_eq!(e.resume(S), Request::Nothing, "no target yet");
    e.set_map(room(30));
    let Request::Goal(goal) = e.step(0, Some([0.5, 1.0, 0.0]), &[]) else {
        panic!("no goal")
    };
    // Paused for 2000 s, far beyond the target's time: resuming asks for it again...
    assert_eq!(e.resume(2000 * S), Request::Goal(goal));
    // ...and it is not given up on at once.
    assert_eq!(
        e.step(2001 * S, Some([0.5, 1.0, 0.0]), &[goal]),
        Request::Nothing
    );
    assert_eq!(e.given_up_count(), 0);
    assert_eq!(e.state(), ExplorationState::ExploringMap);
}

#[test]
fn a_blocked_path_is_replanned_at_most_once_a_period() {
    let mut e = explorer();
    e.set_map(room(30));
    let Request::Goal(goal) = e.step(0, Some([0.5, 1.0, 0.0]), &[]) else {
        panic!("no goal")
    };
    // A path through the wall at y = 0 is blocked.
    let bad = [[1.0, 0.0], goal];
    assert_eq!(e.step(S / 2, Some([0.5, 1.0, 0.0]), &bad), Request::Nothing);
    assert_eq!(e.step(S, Some([0.5, 1.0, 0.0]), &bad), Request::Goal(goal));
    assert_eq!(
        e.step(S + S / 2, Some([0.5, 1.0, 0.0]), &bad),
        Request::Nothing
    );
    assert_eq!(
        e.step(3 * S, Some([0.5, 1.0, 0.0]), &[goal]),
        Request::Nothing
    );
}

#[test]
fn every_frontier_left_is_counted_under_its_reason_and_none_reachable_means_home() {
    let mut e = Explorer::new(ExplorerConfig {
        min_frontier_cells: 5,
        planner: PlannerConfig {
            unknown_is_traversable: false,
            landmarks: 0,
            ..PlannerConfig::default()
        },
        ..ExplorerConfig::default()
    })
    .unwrap();
    let mut g = room(80);
    // One unknown cell mid-room: a border of four cells, under the minimum of five.
    g.set(60, 20, 0);
    // Unknown cells along the bottom wall: their border lies within the robot's 0.1 m of
    // the wall, where it may not stand.
    for x in 20..30 {
        g.set(x, 1, 0);
    }
    e.set_map(g);
    assert_eq!(
        e.step(S, Some([1.0, 1.0, 0.0]), &[]),
        Request::Goal([1.0, 1.0])
    );
    assert_eq!(e.state(), ExplorationState::ReturningHome);
    let counts = e.frontier_counts();
    assert_eq!(
        counts,
        FrontierCounts {
            too_small: 1,
            inside_clearance: 1,
            ..FrontierCounts::default()
        }
    );
}

#[test]
fn a_frontier_timed_out_on_is_tried_again_last_and_after_a_second_timeout_never() {
    let mut e = explorer();
    e.set_map(room(30));
    let Request::Goal(first) = e.step(0, Some([0.5, 1.0, 0.0]), &[]) else {
        panic!("no goal")
    };
    // Every part of the frontier times out in turn: the robot never moves.
    let mut t = 0;
    let mut goals = vec![first];
    loop {
        t += 2000 * S;
        match e.step(t, Some([0.5, 1.0, 0.0]), &[]) {
            Request::Goal(g) if e.state() == ExplorationState::ExploringMap => goals.push(g),
            _ => break,
        }
        assert!(goals.len() < 50, "{goals:?}");
    }
    // Once home is the goal, the frontier is left as timed out, nothing reachable.
    assert_eq!(e.state(), ExplorationState::ReturningHome);
    let counts = e.frontier_counts();
    assert_eq!((counts.timed_out, counts.reachable), (1, 0), "{counts:?}");
    // Each spot was tried twice: once, then again when nothing else was left.
    let first_tries = goals.iter().filter(|g| distance(**g, first) <= 0.3).count();
    assert_eq!(first_tries, 2, "{goals:?}");
}
