//! The `explorer` actor: a goal at the nearest frontier of the map it is given, its state
//! on `exploration`, and the pause and resume commands.

use super::build_explorer as build;
use crate::test_scenes::{fill, pose, publish_map, room};
use mbot_runtime::msg::{Command, CommandKind, CommandOutcome, ExplorationState};
use mbot_runtime::topics;
use mbot_testkit::Harness;

const S: u64 = 1_000_000_000;

/// A 4 m x 2 m room known (free, walled) up to x = 1.5 m and unknown beyond: one frontier,
/// the known region's last column of cells, x in [1.45, 1.5).
fn half_known_room() -> mbot_maps::Grid {
    let mut g = room(4.0, 2.0);
    fill(&mut g, [1.5, -0.5, 4.5, 2.5], 0);
    g
}

fn started() -> Harness {
    let mut h = Harness::builder("explorer", build)
        .params("[planner]\nunknown_is_traversable = false\nlandmarks = 0")
        .rate_hz(2.0)
        .start()
        .unwrap();
    h.watch(topics::GOAL).unwrap();
    h.watch(topics::PATH).unwrap();
    h.watch(topics::EXPLORATION).unwrap();
    h.watch(topics::COMMAND_ACK).unwrap();
    h
}

fn command(h: &mut Harness, kind: CommandKind, seq: u32) {
    let c = Command {
        stamp_ns: 0,
        kind: kind as u32,
        seq,
    };
    h.publish(topics::COMMAND, &c).unwrap();
}

#[test]
fn the_goal_is_the_frontier_and_the_status_says_so() {
    let mut h = started();
    // No map and no pose: nothing to explore yet, but the state is told.
    h.tick().unwrap();
    assert!(h.latest(topics::GOAL).unwrap().is_none());
    let status = *h.latest(topics::EXPLORATION).unwrap().unwrap();
    assert_eq!(status.state, ExplorationState::Initializing as u32);
    assert!(status.target_x_m.is_nan());

    publish_map(&mut h, &half_known_room(), 1).unwrap();
    h.publish(topics::POSE, &pose(1, 0.5, 1.0, 0.0)).unwrap();
    h.tick().unwrap();
    let goal = *h.latest(topics::GOAL).unwrap().unwrap();
    assert_eq!(goal.stamp_ns, S);
    assert!((goal.x_m - 1.475).abs() < 1e-9, "{goal:?}");
    assert!(goal.y_m > 0.0 && goal.y_m < 2.0, "{goal:?}");
    let status = *h.latest(topics::EXPLORATION).unwrap().unwrap();
    assert_eq!(
        (
            status.state,
            status.frontiers,
            status.targets,
            status.paused
        ),
        (ExplorationState::ExploringMap as u32, 1, 1, 0)
    );
    assert_eq!(
        (status.target_x_m, status.target_y_m),
        (goal.x_m as f32, goal.y_m as f32)
    );
    // On the way there: no new goal.
    h.tick().unwrap();
    assert!(h.latest(topics::GOAL).unwrap().is_none());
}

#[test]
fn a_pause_drops_the_path_and_a_resume_asks_for_the_same_goal_again() {
    let mut h = started();
    publish_map(&mut h, &half_known_room(), 1).unwrap();
    h.publish(topics::POSE, &pose(1, 0.5, 1.0, 0.0)).unwrap();
    h.tick().unwrap();
    let goal = *h.latest(topics::GOAL).unwrap().unwrap();

    command(&mut h, CommandKind::ExploreStop, 1);
    h.tick().unwrap();
    // The robot stands: an empty path, and the state machine waits where it was.
    assert_eq!(h.latest(topics::PATH).unwrap().unwrap().pose_count, 0);
    assert!(h.latest(topics::GOAL).unwrap().is_none());
    let status = *h.latest(topics::EXPLORATION).unwrap().unwrap();
    assert_eq!(
        (status.paused, status.state),
        (1, ExplorationState::ExploringMap as u32)
    );
    // Paused, ticks change nothing.
    h.ticks(3).unwrap();
    assert!(h.latest(topics::GOAL).unwrap().is_none());
    assert!(h.latest(topics::PATH).unwrap().is_none());

    command(&mut h, CommandKind::ExploreStart, 2);
    h.tick().unwrap();
    let again = *h.latest(topics::GOAL).unwrap().unwrap();
    assert_eq!((again.x_m, again.y_m), (goal.x_m, goal.y_m));
    assert_eq!(again.stamp_ns, 6 * S / 2);
    assert_eq!(h.latest(topics::EXPLORATION).unwrap().unwrap().paused, 0);
    let acks: Vec<_> = h
        .received(topics::COMMAND_ACK)
        .unwrap()
        .iter()
        .map(|a| (a.seq, a.outcome(), a.actor().to_string()))
        .collect();
    let obeyed = |seq| (seq, Some(CommandOutcome::Obeyed), "explorer".to_string());
    assert_eq!(acks, [obeyed(1), obeyed(2)]);
}

#[test]
fn a_localize_command_is_not_the_explorers_and_is_answered_ignored() {
    let mut h = started();
    command(&mut h, CommandKind::Localize, 9);
    h.tick().unwrap();
    let ack = *h.latest(topics::COMMAND_ACK).unwrap().unwrap();
    assert_eq!((ack.seq, ack.outcome()), (9, Some(CommandOutcome::Ignored)));
    assert_eq!(h.latest(topics::EXPLORATION).unwrap().unwrap().paused, 0);
}
