//! The regulated pure pursuit on an ideal unicycle: speed through corners, the bounds it
//! keeps, the stop on the goal and the turn to its heading.

use super::follower::{FollowState, PathFollower};
use super::MotionConfig;
use core::f64::consts::{FRAC_PI_2, PI};
use mbot_runtime::geometry::{distance_to_polyline, wrap_angle};

const DT: f64 = 0.02;

fn follower() -> PathFollower {
    PathFollower::new(&MotionConfig::default())
}

fn waypoints(points: &[[f64; 2]]) -> Vec<[f32; 3]> {
    points
        .iter()
        .map(|p| [p[0] as f32, p[1] as f32, 0.0])
        .collect()
}

/// One step of an ideal unicycle.
fn step(pose: &mut [f64; 3], (v, w): (f64, f64)) {
    pose[0] += v * DT * pose[2].cos();
    pose[1] += v * DT * pose[2].sin();
    pose[2] = wrap_angle(pose[2] + w * DT);
}

/// Drives until idle (or `max_steps`): every pose and command on the way.
fn drive(f: &mut PathFollower, mut pose: [f64; 3], max_steps: usize) -> Vec<([f64; 3], f64, f64)> {
    let mut track = Vec::new();
    for _ in 0..max_steps {
        let (v, w) = f.update(pose, f64::INFINITY, DT);
        track.push((pose, v, w));
        if f.state() == FollowState::Idle {
            break;
        }
        step(&mut pose, (v, w));
    }
    track
}

#[test]
fn a_straight_path_is_driven_at_top_speed_within_the_acceleration_limit_and_ends_on_the_goal() {
    let m = MotionConfig::default();
    let mut f = follower();
    f.set_path(&waypoints(&[[3.0, 0.0]]), &[], [0.0; 3], None);
    let track = drive(&mut f, [0.0; 3], 5_000);
    let top = track.iter().map(|t| t.1).fold(0.0, f64::max);
    assert!((top - m.max_speed_mps).abs() < 1e-9, "{top}");
    // Within the acceleration limit all the way, but for the stop on the goal from the
    // approach's floor speed.
    let (last, way) = track.split_last().unwrap();
    for pair in way.windows(2) {
        let dv = (pair[1].1 - pair[0].1).abs();
        assert!(dv <= m.max_accel_mps2 * DT + 1e-9, "{dv}");
    }
    assert_eq!(last.1, 0.0);
    let before = way.last().unwrap().1;
    assert!(
        before <= m.min_speed_mps + 2.0 * m.max_accel_mps2 * DT,
        "{before}"
    );
    let end = track.last().unwrap().0;
    assert!(
        (end[0] - 3.0).hypot(end[1]) <= m.final_arrive_radius_m,
        "{end:?}"
    );
    // 3 m at 0.25 m/s is 12 s; the ramps add half a second each.
    let s = track.len() as f64 * DT;
    assert!(s < 13.5, "{s} s");
}

#[test]
fn a_square_keeps_its_speed_through_the_corners_and_rounds_them_within_ten_centimetres() {
    let corners = [[1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.0, 0.0]];
    let mut f = follower();
    f.set_path(&waypoints(&corners), &[], [0.0; 3], None);
    let track = drive(&mut f, [0.0; 3], 10_000);
    assert_eq!(f.state(), FollowState::Idle);
    let square = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.0, 0.0]];
    for c in &corners[..3] {
        // How far the robot passes from each corner it rounds.
        let nearest = track
            .iter()
            .map(|t| (t.0[0] - c[0]).hypot(t.0[1] - c[1]))
            .fold(f64::INFINITY, f64::min);
        assert!(nearest <= 0.10, "corner {c:?} passed {nearest} m off");
        // It never stands to turn there.
        let slowest = track
            .iter()
            .filter(|t| (t.0[0] - c[0]).hypot(t.0[1] - c[1]) <= 0.3)
            .map(|t| t.1)
            .fold(f64::INFINITY, f64::min);
        assert!(slowest >= 0.05, "corner {c:?} at {slowest} m/s");
    }
    // On the straights, away from the corners, it stays on the line.
    let straight_off = track
        .iter()
        .filter(|t| {
            square
                .iter()
                .all(|c| (t.0[0] - c[0]).hypot(t.0[1] - c[1]) > 0.35)
        })
        .map(|t| distance_to_polyline([t.0[0], t.0[1]], &square))
        .fold(0.0, f64::max);
    assert!(straight_off <= 0.05, "{straight_off}");
    let end = track.last().unwrap().0;
    assert!(end[0].hypot(end[1]) <= 0.02, "{end:?}");
    // The seed's controller turns on the spot at each corner; this one takes under 20 s.
    let s = track.len() as f64 * DT;
    assert!(s < 20.0, "{s} s");
}

#[test]
fn a_path_behind_the_robot_is_turned_to_on_the_spot_first() {
    let mut f = follower();
    f.set_path(&waypoints(&[[-1.0, 0.0]]), &[], [0.0; 3], None);
    assert_eq!(f.state(), FollowState::Align);
    let (v, w) = f.update([0.0; 3], f64::INFINITY, DT);
    assert_eq!(v, 0.0);
    assert!(w.abs() > 0.0);
    let track = drive(&mut f, [0.0; 3], 5_000);
    let end = track.last().unwrap().0;
    assert!((end[0] + 1.0).hypot(end[1]) <= 0.02, "{end:?}");
}

#[test]
fn the_goal_heading_is_reached_when_the_path_carries_one() {
    let m = MotionConfig::default();
    let mut f = follower();
    f.set_path(&waypoints(&[[1.0, 0.0]]), &[], [0.0; 3], Some(FRAC_PI_2));
    let track = drive(&mut f, [0.0; 3], 5_000);
    let end = track.last().unwrap().0;
    assert_eq!(f.state(), FollowState::Idle);
    assert!((end[0] - 1.0).hypot(end[1]) <= 0.03, "{end:?}");
    assert!(
        wrap_angle(end[2] - FRAC_PI_2).abs() <= m.turn_tolerance_rad,
        "{end:?}"
    );
    // Without one the robot ends on the path's own direction.
    let mut f = follower();
    f.set_path(&waypoints(&[[1.0, 0.0]]), &[], [0.0; 3], None);
    let end = drive(&mut f, [0.0; 3], 5_000).last().unwrap().0;
    assert!(end[2].abs() < 0.1, "{end:?}");
    // A path of a heading only turns on the spot.
    let mut f = follower();
    f.set_path(&[], &[], [0.0; 3], Some(PI));
    let end = drive(&mut f, [0.0; 3], 5_000).last().unwrap().0;
    assert!(
        wrap_angle(end[2] - PI).abs() <= m.turn_tolerance_rad,
        "{end:?}"
    );
    assert!(end[0].abs() < 1e-9, "{end:?}");
}

#[test]
fn a_replan_along_the_way_keeps_the_speed() {
    let mut f = follower();
    let mut pose = [0.0; 3];
    f.set_path(&waypoints(&[[3.0, 0.0]]), &[], pose, None);
    let mut v = 0.0;
    for _ in 0..200 {
        let cmd = f.update(pose, f64::INFINITY, DT);
        v = cmd.0;
        step(&mut pose, cmd);
    }
    assert!(v > 0.2, "{v}");
    // The same way on, a little to the left: no stop, no turn on the spot.
    f.set_path(&waypoints(&[[2.0, 0.1], [3.0, 0.1]]), &[], pose, None);
    assert_eq!(f.state(), FollowState::Track);
    let (v2, _) = f.update(pose, f64::INFINITY, DT);
    assert!(v2 >= v - 0.011, "{v} then {v2}");
    // A new path behind: it slows and turns.
    f.set_path(&waypoints(&[[0.0, 0.0]]), &[], pose, None);
    assert_eq!(f.state(), FollowState::Align);
}

#[test]
fn a_path_that_doubles_back_is_followed_to_its_far_end() {
    let mut f = follower();
    // A hairpin 0.4 m wide: the nearest point of the way back is never taken for progress.
    let hairpin = [[2.0, 0.0], [2.0, 0.4], [0.0, 0.4]];
    f.set_path(&waypoints(&hairpin), &[], [0.0; 3], None);
    let track = drive(&mut f, [0.0; 3], 10_000);
    let far = track.iter().map(|t| t.0[0]).fold(f64::MIN, f64::max);
    assert!(far >= 1.85, "{far}");
    let end = track.last().unwrap().0;
    assert!(end[0].hypot(end[1] - 0.4) <= 0.02, "{end:?}");
}

#[test]
fn obstacles_near_slow_it_and_a_stop_stops_it() {
    let m = MotionConfig::default();
    let mut f = follower();
    let mut pose = [0.0; 3];
    f.set_path(&waypoints(&[[5.0, 0.0]]), &[], pose, None);
    let mut v = 0.0;
    // An obstacle at 0.6 of the slowing distance: 0.6 of the speed, above the floor.
    let clearance = 0.6 * m.follower.slow_within_m;
    for _ in 0..300 {
        let cmd = f.update(pose, clearance, DT);
        v = cmd.0;
        step(&mut pose, cmd);
    }
    let expected = 0.6 * m.max_speed_mps;
    assert!(expected > m.follower.min_regulated_speed_mps);
    assert!((v - expected).abs() < 1e-9, "{v} {expected}");
    f.stop();
    assert_eq!(f.state(), FollowState::Idle);
    assert_eq!(f.update(pose, f64::INFINITY, DT), (0.0, 0.0));
}

#[test]
fn a_narrow_stretch_the_path_names_is_driven_slower_and_the_rest_at_top_speed() {
    let m = MotionConfig::default();
    let mut f = follower();
    // The way to (2, 0) is open; the way on to (4, 0) passes 0.1 m from a wall.
    let clearance = [f32::INFINITY, 0.1];
    assert!(0.1 < m.follower.slow_within_m);
    f.set_path(
        &waypoints(&[[2.0, 0.0], [4.0, 0.0]]),
        &clearance,
        [0.0; 3],
        None,
    );
    let track = drive(&mut f, [0.0; 3], 10_000);
    let top = |from: f64, to: f64| {
        track
            .iter()
            .filter(|t| (from..to).contains(&t.0[0]))
            .map(|t| t.1)
            .fold(0.0, f64::max)
    };
    assert!((top(0.5, 1.0) - m.max_speed_mps).abs() < 1e-9);
    // The speed in proportion to the clearance within the slowing distance (no lower than
    // the regulations' floor), once the carrot is in the narrow stretch.
    let f = &m.follower;
    let narrow = (m.max_speed_mps * 0.1 / f.slow_within_m).max(f.min_regulated_speed_mps);
    assert!((top(2.5, 3.5) - narrow).abs() < 1e-6, "{}", top(2.5, 3.5));
    let end = track.last().unwrap().0;
    assert!((end[0] - 4.0).hypot(end[1]) <= 0.02, "{end:?}");
}
