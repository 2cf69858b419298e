//! Unit tests of the wanderer on synthetic scans: open rooms, walls, corridors.

use super::*;

/// A scan with every beam at `range` except those within `blocked_rad` of `toward`.
fn scan(range: f32, toward: f32, blocked_rad: f32, blocked_range: f32) -> Box<LidarScan> {
    let mut s = LidarScan::boxed_empty();
    s.beam_count = 360;
    for i in 0..360 {
        let a = (i as f32).to_radians() - std::f32::consts::PI;
        s.angle_rad[i] = a;
        s.range_m[i] = if (a - toward).abs() <= blocked_rad {
            blocked_range
        } else {
            range
        };
    }
    s
}

const S: u64 = 1_000_000_000;

#[test]
fn it_spins_first_then_drives_where_it_is_clear() {
    let mut w = Wander::new(WanderConfig::default(), 1).unwrap();
    let open = scan(3.0, 0.0, 0.0, 3.0);
    let (v, omega) = w.step(0, Some((&open, 0)));
    assert_eq!(v, 0.0);
    assert_eq!(omega.abs(), 1.0);
    // Spins last at most 6 s; then the open room lets it drive.
    let (v, omega) = w.step(6 * S + 1, Some((&open, 6 * S)));
    assert_eq!((v, omega), (0.15, 0.0));
}

#[test]
fn a_wall_ahead_stops_the_drive_and_no_scan_stops_everything() {
    let mut w = Wander::new(WanderConfig::default(), 2).unwrap();
    let open = scan(3.0, 0.0, 0.0, 3.0);
    w.step(0, Some((&open, 0)));
    assert_eq!(w.step(7 * S, Some((&open, 7 * S))).0, 0.15);
    // A wall 0.2 m away, 30 degrees to the right: inside the cone.
    let wall = scan(3.0, -0.5, 0.1, 0.2);
    assert_eq!(w.step(7 * S + S / 50, Some((&wall, 7 * S))).0, 0.0);
    // While it is there (the scan does not turn with the robot here), it only turns.
    for k in 0..200 {
        let t = 8 * S + k * S / 10;
        assert_eq!(w.step(t, Some((&wall, t))).0, 0.0);
    }
    let c = WanderConfig::default();
    // A wall 60 degrees off at 0.16 m (0.14 m aside, in the lane): it blocks, though
    // outside the cone; at 0.4 m (0.35 m aside) it does not.
    let beside = Ahead::of(&scan(3.0, 1.05, 0.02, 0.16), &c);
    assert!(beside.lane_m < 0.09 && beside.cone_m > 2.9 && !beside.is_clear(&c));
    assert!(Ahead::of(&scan(3.0, 1.05, 0.02, 0.4), &c).is_clear(&c));
    // With a wider clearance, a wall in the cone nearer than it blocks though it is off
    // the lane (with the defaults the lane is the stricter test near the robot).
    let wide = WanderConfig {
        clearance_m: 0.5,
        ..WanderConfig::default()
    };
    let cone = Ahead::of(&scan(3.0, 0.7, 0.02, 0.4), &wide);
    assert!(cone.lane_m > 2.9 && cone.cone_m < 0.5 && !cone.is_clear(&wide));
    assert!(cone.is_clear(&c));
    // The same wall behind the robot does not matter.
    assert!(Ahead::of(&scan(3.0, 3.0, 0.1, 0.16), &c).is_clear(&c));
    // A scan a second old: stop.
    assert_eq!(w.step(40 * S, Some((&open, 39 * S))), (0.0, 0.0));
    assert_eq!(w.step(40 * S, None), (0.0, 0.0));
}

/// A scan in a corridor `width_m` wide along x, from its centre line, the robot turned
/// `heading_rad` from the corridor's axis; beams reach at most 5 m.
fn corridor(width_m: f32, heading_rad: f32) -> Box<LidarScan> {
    let mut s = LidarScan::boxed_empty();
    s.beam_count = 360;
    for i in 0..360 {
        let a = (i as f32).to_radians() - std::f32::consts::PI;
        let lateral = (a + heading_rad).sin().abs();
        s.angle_rad[i] = a;
        s.range_m[i] = (0.5 * width_m / lateral.max(1e-6)).min(5.0);
    }
    s
}

#[test]
fn a_half_metre_corridor_has_room_along_its_axis_and_none_across_it() {
    let c = WanderConfig::default();
    for heading in [0.0, 0.1, -0.1, std::f32::consts::PI] {
        assert!(
            Ahead::of(&corridor(0.5, heading), &c).has_room(&c),
            "{heading}"
        );
    }
    for heading in [0.8, -0.8, 1.2, std::f32::consts::FRAC_PI_2] {
        assert!(
            !Ahead::of(&corridor(0.5, heading), &c).has_room(&c),
            "{heading}"
        );
    }
    // Across it, the far wall 0.25 m ahead: a drive under way may creep on, none starts.
    let across = Ahead::of(&corridor(0.5, std::f32::consts::FRAC_PI_2), &c);
    assert!(across.is_clear(&c) && !across.has_room(&c));
}

#[test]
fn after_its_spin_it_turns_on_slowly_until_it_faces_the_corridor_then_drives() {
    let mut w = Wander::new(WanderConfig::default(), 4).unwrap();
    let (_, first) = w.step(0, Some((&corridor(0.5, 1.2), 0)));
    // Long after any spin's time, facing a wall: turning the same way, at most 0.5 rad/s,
    // slower as the corridor's axis comes round.
    let t = 7 * S;
    let (v, omega) = w.step(t, Some((&corridor(0.5, 1.2), t)));
    assert_eq!(v, 0.0);
    assert_eq!(omega.signum(), first.signum());
    assert!(omega.abs() <= 0.5 && omega.abs() >= 0.1, "{omega}");
    // The corridor comes into view, 3 degrees to the right: it drives at once, turning
    // right to line up with it.
    let t = t + S / 5;
    let (v, omega) = w.step(t, Some((&corridor(0.5, 0.05), t)));
    assert_eq!(v, 0.15);
    assert!((-0.3..0.0).contains(&omega), "{omega}");
    // Lined up, it drives straight.
    let t = t + S / 5;
    assert_eq!(w.step(t, Some((&corridor(0.5, 0.0), t))), (0.15, 0.0));
}

#[test]
fn blind_beams_do_not_count_as_clearance() {
    let mut w = Wander::new(WanderConfig::default(), 3).unwrap();
    // Every return ahead is a 0 (no echo): nothing to judge by, so it never drives.
    let blind = scan(3.0, 0.0, 1.0, 0.0);
    for k in 0..300 {
        let t = k * S / 10;
        assert_eq!(w.step(t, Some((&blind, t))).0, 0.0);
    }
}

#[test]
fn the_same_seed_wanders_the_same_way() {
    let open = scan(3.0, 0.0, 0.0, 3.0);
    let run = |seed| {
        let mut w = Wander::new(WanderConfig::default(), seed).unwrap();
        (0..400)
            .map(|k| w.step(k * S / 10, Some((&open, k * S / 10))))
            .collect::<Vec<_>>()
    };
    assert_eq!(run(5), run(5));
    assert_ne!(run(5), run(6));
}
