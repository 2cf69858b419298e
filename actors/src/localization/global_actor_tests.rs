//! The `global_localizer` actor: from an unknown start on a given map, the pose once the
//! particles agree, its state on `localization`, and `mbot localize` starting it over.

use super::build_global_localizer as build;
use crate::test_scenes::{cast_scan, fill, pose, room, WALL};
use mbot_maps::{course_map, Grid};
use mbot_runtime::msg::{Command, CommandKind, CommandOutcome, LocalizationState};
use mbot_runtime::topics;
use mbot_testkit::Harness;
use std::path::PathBuf;

const MS: u64 = 1_000_000;
/// Where the robot is, unknown to the localizer.
const TRUTH: [f64; 3] = [2.1, 0.6, 2.0];

/// A 3 m x 2 m room with a box off-centre (no symmetry to confuse it).
fn boxed_room() -> Grid {
    let mut g = room(3.0, 2.0);
    fill(&mut g, [0.6, 1.2, 1.0, 1.5], WALL);
    g
}

/// The room written as a course map file, removed when dropped.
struct MapFile(PathBuf);

impl MapFile {
    fn new(tag: &str, g: &Grid) -> Self {
        let name = format!("mbot-global-actor-{}-{tag}.map", std::process::id());
        let path = std::env::temp_dir().join(name);
        course_map::save(g, &path).unwrap();
        MapFile(path)
    }
}

impl Drop for MapFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

fn started(map: &MapFile) -> Harness {
    let params = format!(
        "map = {:?}\n[localizer]\nparticles_per_m2 = 1000.0\nheadings = 12",
        map.0.display().to_string()
    );
    let mut h = Harness::builder("global_localizer", build)
        .params(&params)
        .on_message("scan")
        .seed(4)
        .start()
        .unwrap();
    h.watch(topics::POSE).unwrap();
    h.watch(topics::LOCALIZATION).unwrap();
    h.watch(topics::COMMAND_ACK).unwrap();
    h
}

/// The scan the robot takes where it stands, 100 ms after the last, and its tick.
fn scan(h: &mut Harness, g: &Grid) {
    h.advance_ns(100 * MS);
    cast_scan(g, TRUTH, 180, h.now_ns()).publish(h).unwrap();
    h.tick().unwrap();
}

#[test]
fn it_finds_the_robot_and_publishes_the_pose_only_once_converged() {
    let g = boxed_room();
    let file = MapFile::new("converge", &g);
    let mut h = started(&file);
    // The robot stands still: one odometry pose serves every scan.
    h.publish(topics::ODOMETRY, &pose(0, 0.0, 0.0, 0.0))
        .unwrap();
    scan(&mut h, &g);
    let first = *h.latest(topics::LOCALIZATION).unwrap().unwrap();
    assert_eq!(first.state, LocalizationState::Searching as u32);
    assert!(first.particles > 1000 && first.spread_m > 0.5, "{first:?}");
    assert!(h.latest(topics::POSE).unwrap().is_none());

    let mut converged_at = None;
    for i in 1..40 {
        scan(&mut h, &g);
        let status = *h.latest(topics::LOCALIZATION).unwrap().unwrap();
        let estimate = h.latest(topics::POSE).unwrap().map(|p| *p);
        let converged = status.state == LocalizationState::Converged as u32;
        assert_eq!(estimate.is_some(), converged, "scan {i}: {status:?}");
        if let Some(p) = estimate {
            converged_at.get_or_insert(i);
            assert_eq!(
                (p.stamp_ns, p.utime_ref_ns),
                (status.stamp_ns, status.stamp_ns)
            );
            let off = (p.x_m - TRUTH[0]).hypot(p.y_m - TRUTH[1]);
            assert!(off < 0.1 && (p.theta_rad - TRUTH[2]).abs() < 0.1, "{p:?}");
        }
    }
    let at = converged_at.expect("never converged");
    assert!(at >= 3, "converged after {at} scans");
}

#[test]
fn a_localize_command_starts_it_over_from_the_whole_map() {
    let g = boxed_room();
    let file = MapFile::new("restart", &g);
    let mut h = started(&file);
    h.publish(topics::ODOMETRY, &pose(0, 0.0, 0.0, 0.0))
        .unwrap();
    scan(&mut h, &g);
    let initial = h.latest(topics::LOCALIZATION).unwrap().unwrap().particles;
    for _ in 0..40 {
        scan(&mut h, &g);
    }
    let tracking = *h.latest(topics::LOCALIZATION).unwrap().unwrap();
    assert_eq!(tracking.state, LocalizationState::Converged as u32);
    assert!(tracking.particles < initial / 4, "{tracking:?}");
    let _ = h.latest(topics::POSE).unwrap();

    let localize = Command {
        stamp_ns: 0,
        kind: CommandKind::Localize as u32,
        seq: 3,
    };
    h.publish(topics::COMMAND, &localize).unwrap();
    scan(&mut h, &g);
    let ack = *h.latest(topics::COMMAND_ACK).unwrap().unwrap();
    assert_eq!(
        (ack.seq, ack.outcome(), ack.actor()),
        (3, Some(CommandOutcome::Obeyed), "global_localizer")
    );
    let status = *h.latest(topics::LOCALIZATION).unwrap().unwrap();
    assert_eq!(status.state, LocalizationState::Searching as u32);
    assert_eq!(status.relocalizations, 0, "asked for, not found needed");
    assert!(h.latest(topics::POSE).unwrap().is_none());
}

#[test]
fn a_map_that_cannot_be_read_is_refused_with_its_path() {
    let err = Harness::builder("global_localizer", build)
        .params(r#"map = "/nonexistent/room.yaml""#)
        .build()
        .err()
        .unwrap();
    let Some(mbot_runtime::ActorError::Params { reason, .. }) = err.actor_error() else {
        panic!("{err}");
    };
    assert!(
        reason.starts_with("map /nonexistent/room.yaml:"),
        "{reason}"
    );
}
