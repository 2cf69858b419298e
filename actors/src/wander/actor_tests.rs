//! The `wander` actor: a command every control period from the latest scan alone.

use super::build_wander as build;
use crate::test_scenes::{uniform_scan, ScanSpec};
use mbot_runtime::topics;
use mbot_testkit::Harness;

const MS: u64 = 1_000_000;

fn started(seed: u64) -> Harness {
    let mut h = Harness::builder("wander", build)
        .params("spin_s = [0.1, 0.1]\ndrive_s = [1.0, 1.0]")
        .seed(seed)
        .start()
        .unwrap();
    h.watch(topics::CMD_VEL).unwrap();
    h
}

fn command(h: &Harness) -> (f32, f32) {
    let t = h.latest(topics::CMD_VEL).unwrap().unwrap();
    (t.v_mps, t.w_radps)
}

/// Open space: every beam returns at 2 m.
fn open(stamp_ns: u64) -> ScanSpec {
    uniform_scan(2.0, 360, stamp_ns)
}

#[test]
fn without_a_fresh_scan_it_stands_still() {
    let mut h = started(1);
    h.tick().unwrap();
    assert_eq!(command(&h), (0.0, 0.0));
    open(0).publish(&mut h).unwrap();
    h.tick().unwrap();
    assert_ne!(command(&h), (0.0, 0.0));
    // The scan arrived at 40 ms: at 520 ms it still drives on it (the spin is over)...
    h.ticks(24).unwrap();
    assert_eq!(command(&h), (0.15, 0.0));
    // ...at 560 ms it is more than 0.5 s old: a stop.
    h.ticks(2).unwrap();
    assert_eq!(command(&h), (0.0, 0.0));
}

#[test]
fn in_the_open_it_spins_for_its_drawn_time_then_drives_straight() {
    let spin_direction = |seed| {
        let mut h = started(seed);
        open(0).publish(&mut h).unwrap();
        h.tick().unwrap();
        let (v, w) = command(&h);
        assert_eq!((v, w.abs()), (0.0, 1.0), "a spin at the turn rate");
        // 0.1 s of spin from 20 ms: the tick at 120 ms drives, at the wander speed, and
        // straight, every lane ahead being as long.
        h.ticks(4).unwrap();
        assert_eq!(command(&h), (0.0, w));
        h.tick().unwrap();
        assert_eq!(command(&h), (0.15, 0.0));
        w
    };
    // Which way it spins is drawn, from the run's seed: the same seed, the same way.
    let first = spin_direction(7);
    assert_eq!(spin_direction(7), first);
    let ways: Vec<f32> = (0..8).map(spin_direction).collect();
    assert!(ways.contains(&1.0) && ways.contains(&-1.0), "{ways:?}");
}

#[test]
fn with_a_wall_just_ahead_it_never_drives() {
    let mut h = started(3);
    // Open, except a wall 0.18 m ahead (inside the 0.2 m clearance) across the front cone.
    let mut scan = open(0);
    for (angle, range) in &mut scan.ranges {
        if angle.cos() > 0.5 {
            *range = 0.18 / angle.cos();
        }
    }
    for i in 0..50u64 {
        scan.stamp_ns = i * 20 * MS;
        scan.publish(&mut h).unwrap();
        h.tick().unwrap();
        assert_eq!(command(&h).0, 0.0, "tick {i}");
    }
}
