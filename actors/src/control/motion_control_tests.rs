//! The `motion_control` actor: teleoperation with its deadman, path following on the pose
//! carried forward by odometry, and the stop command.

use super::build_motion_control as build;
use crate::test_scenes::pose;
use core::f64::consts::FRAC_PI_2;
use mbot_runtime::msg::{Command, CommandKind, CommandOutcome, Path, TeleopTwist, MAX_PATH_POSES};
use mbot_runtime::topics;
use mbot_testkit::Harness;

const MS: u64 = 1_000_000;

fn started() -> Harness {
    let mut h = Harness::builder("motion_control", build).start().unwrap();
    h.watch(topics::CMD_VEL).unwrap();
    h
}

fn teleop(v_mps: f32, w_radps: f32) -> TeleopTwist {
    TeleopTwist {
        stamp_ns: 0,
        v_mps,
        w_radps,
        session: 1,
        _reserved: 0,
    }
}

fn path(stamp_ns: u64, waypoints: &[[f32; 2]]) -> Path {
    let mut p = Path {
        stamp_ns,
        pose_count: waypoints.len() as u32,
        flags: 0,
        poses: [[0.0; 3]; MAX_PATH_POSES],
        clearance_m: [f32::INFINITY; MAX_PATH_POSES],
    };
    for (slot, w) in p.poses.iter_mut().zip(waypoints) {
        *slot = [w[0], w[1], 0.0];
    }
    p
}

/// The (stamp, v, w) published by the last tick, if any.
fn command(h: &Harness) -> Option<(u64, f32, f32)> {
    let t = h.latest(topics::CMD_VEL).unwrap()?;
    Some((t.stamp_ns, t.v_mps, t.w_radps))
}

#[test]
fn teleop_drives_clamped_to_the_limits_until_the_deadman_stops_it() {
    let mut h = started();
    h.publish(topics::TELEOP, &teleop(1.0, -0.5)).unwrap();
    h.tick().unwrap();
    // 1 m/s asked, 0.25 m/s allowed (the default robot's limit).
    assert_eq!(command(&h), Some((20 * MS, 0.25, -0.5)));
    // It arrived at 20 ms: obeyed for 0.5 s from then, however stale its own stamp.
    h.ticks(25).unwrap();
    assert_eq!(command(&h), Some((520 * MS, 0.25, -0.5)));
    // Then released: with no pose to follow a path from, a stop at once.
    h.tick().unwrap();
    assert_eq!(command(&h), Some((540 * MS, 0.0, 0.0)));
    // And nothing more until something drives it.
    h.tick().unwrap();
    assert_eq!(command(&h), None);
}

#[test]
fn a_non_finite_teleop_command_is_refused_and_drives_nothing() {
    let mut h = started();
    h.publish(topics::TELEOP, &teleop(f32::NAN, 0.0)).unwrap();
    h.publish(topics::TELEOP, &teleop(0.1, f32::INFINITY))
        .unwrap();
    h.tick().unwrap();
    assert_eq!(command(&h), None);
    h.publish(topics::TELEOP, &teleop(0.1, 0.2)).unwrap();
    h.tick().unwrap();
    assert_eq!(command(&h), Some((40 * MS, 0.1, 0.2)));
}

#[test]
fn a_path_is_followed_turning_toward_the_waypoint_first_then_ramping_up() {
    let mut h = started();
    h.publish(topics::POSE, &pose(0, 0.0, 0.0, 0.0)).unwrap();
    // A waypoint to the left: turn in place, speeding up at the follower's angular
    // acceleration limit (3.2 rad/s^2 for 20 ms).
    h.publish(topics::PATH, &path(0, &[[0.0, 1.0]])).unwrap();
    h.tick().unwrap();
    assert_eq!(command(&h), Some((20 * MS, 0.0, 0.064)));
    // A waypoint straight ahead: 0.5 m/s^2 for one 20 ms period at a time.
    h.publish(topics::PATH, &path(20 * MS, &[[1.0, 0.0]]))
        .unwrap();
    h.tick().unwrap();
    assert_eq!(command(&h), Some((40 * MS, 0.01, 0.0)));
    h.tick().unwrap();
    assert_eq!(command(&h), Some((60 * MS, 0.02, 0.0)));
}

#[test]
fn a_slow_estimate_is_carried_forward_by_the_odometry_since_it_was_computed() {
    let mut h = started();
    // The estimate was computed at odometry time 0; the robot has turned a quarter left
    // since (odometry at 10 ms), so it now faces +y, 90 degrees left of the waypoint.
    h.publish(topics::ODOMETRY, &pose(0, 0.0, 0.0, 0.0))
        .unwrap();
    h.publish(topics::ODOMETRY, &pose(10 * MS, 0.0, 0.0, FRAC_PI_2))
        .unwrap();
    h.publish(topics::POSE, &pose(0, 1.0, 0.0, 0.0)).unwrap();
    h.publish(topics::PATH, &path(0, &[[2.0, 0.0]])).unwrap();
    h.tick().unwrap();
    // Turning right on the spot: had the stale estimate been used, it would drive straight
    // on.
    assert_eq!(command(&h), Some((20 * MS, 0.0, -0.064)));
}

#[test]
fn a_stop_command_is_obeyed_and_answered_and_a_path_planned_before_it_is_not_driven() {
    let mut h = started();
    h.watch(topics::COMMAND_ACK).unwrap();
    h.publish(topics::POSE, &pose(0, 0.0, 0.0, 0.0)).unwrap();
    h.publish(topics::PATH, &path(0, &[[1.0, 0.0]])).unwrap();
    h.tick().unwrap();
    assert_eq!(command(&h), Some((20 * MS, 0.01, 0.0)));
    let stop = Command {
        stamp_ns: 0,
        kind: CommandKind::Stop as u32,
        seq: 5,
    };
    h.publish(topics::COMMAND, &stop).unwrap();
    h.tick().unwrap();
    assert_eq!(command(&h), Some((40 * MS, 0.0, 0.0)));
    let ack = *h.latest(topics::COMMAND_ACK).unwrap().unwrap();
    assert_eq!(
        (ack.seq, ack.outcome(), ack.actor(), ack.stamp_ns),
        (5, Some(CommandOutcome::Obeyed), "motion_control", 40 * MS)
    );
    // A path stamped before the stop (in flight when it came) stays undriven...
    h.publish(topics::PATH, &path(30 * MS, &[[1.0, 0.0]]))
        .unwrap();
    h.tick().unwrap();
    assert_eq!(command(&h), Some((60 * MS, 0.0, 0.0)));
    // ...a newer one is driven.
    h.publish(topics::PATH, &path(60 * MS, &[[1.0, 0.0]]))
        .unwrap();
    h.tick().unwrap();
    assert_eq!(command(&h), Some((80 * MS, 0.01, 0.0)));
}
