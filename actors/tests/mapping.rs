//! Scan integration with numbers: which cells one beam frees and hits, bad and max-range
//! beams, clamping, and the moving-scan correction putting a wall where it is.

use mbot_actors::mapping::{Mapper, MapperConfig, TimedPose};
use mbot_maps::Grid;
use mbot_runtime::msg::LidarScan;
use std::collections::BTreeSet;
use std::f64::consts::{FRAC_PI_2, TAU};

fn empty_scan(stamp_ns: u64) -> Box<LidarScan> {
    let mut scan = LidarScan::boxed_empty();
    scan.stamp_ns = stamp_ns;
    scan
}

fn scan_of(beams: &[(f32, f32)]) -> Box<LidarScan> {
    let mut s = empty_scan(1_000);
    for (i, &(r, a)) in beams.iter().enumerate() {
        s.range_m[i] = r;
        s.angle_rad[i] = a;
    }
    s.beam_count = beams.len() as u32;
    s
}

fn still(x: f64, y: f64, theta: f64) -> (TimedPose, TimedPose) {
    (
        TimedPose::new(0, x, y, theta),
        TimedPose::new(10_000, x, y, theta),
    )
}

/// A 2 m x 2 m grid of 5 cm cells around the origin; the robot sits in the centre of cell
/// (20, 20).
fn small_grid() -> Grid {
    Grid::new(40, 40, 0.05, [-1.0, -1.0])
}

fn nonzero(g: &Grid) -> BTreeSet<(i64, i64, i8)> {
    let mut out = BTreeSet::new();
    for y in 0..g.height() as i64 {
        for x in 0..g.width() as i64 {
            let v = g.get(x, y).unwrap();
            if v != 0 {
                out.insert((x, y, v));
            }
        }
    }
    out
}

#[test]
fn one_beam_straight_ahead_frees_ten_cells_and_hits_the_eleventh() {
    let mut mapper = Mapper::new(MapperConfig::default()).unwrap();
    let mut g = small_grid();
    let (a, b) = still(0.025, 0.025, 0.0);
    let stats = mapper.integrate(&mut g, &scan_of(&[(0.5, 0.0)]), a, b);
    assert_eq!((stats.hits, stats.max_range, stats.skipped), (1, 0, 0));
    let mut expected: BTreeSet<_> = (20..30).map(|x| (x, 20, -1)).collect();
    expected.insert((30, 20, 3));
    assert_eq!(nonzero(&g), expected);
}

#[test]
fn beam_angles_and_headings_turn_counter_clockwise() {
    let mut mapper = Mapper::new(MapperConfig::default()).unwrap();
    // A beam 90 degrees left of a robot facing +x, and a straight beam of a robot facing +y,
    // both go up the y axis.
    for (theta, angle) in [(0.0, FRAC_PI_2 as f32), (FRAC_PI_2, 0.0)] {
        let mut g = small_grid();
        let (a, b) = still(0.025, 0.025, theta);
        mapper.integrate(&mut g, &scan_of(&[(0.5, angle)]), a, b);
        let mut expected: BTreeSet<_> = (20..30).map(|y| (20, y, -1)).collect();
        expected.insert((20, 30, 3));
        assert_eq!(nonzero(&g), expected, "theta {theta}, angle {angle}");
    }
}

#[test]
fn bad_beams_change_nothing() {
    let mut mapper = Mapper::new(MapperConfig::default()).unwrap();
    let mut g = small_grid();
    let (a, b) = still(0.025, 0.025, 0.0);
    let bad = [0.0, f32::NAN, f32::INFINITY, f32::NEG_INFINITY, -0.5, 0.1];
    let beams: Vec<_> = bad.iter().map(|&r| (r, 0.3)).collect();
    let stats = mapper.integrate(&mut g, &scan_of(&beams), a, b);
    assert_eq!((stats.hits, stats.max_range, stats.skipped), (0, 0, 6));
    assert!(nonzero(&g).is_empty());
    // So do beams at angles that are not finite.
    let stats = mapper.integrate(
        &mut g,
        &scan_of(&[(0.5, f32::NAN), (0.5, f32::INFINITY)]),
        a,
        b,
    );
    assert_eq!((stats.hits, stats.skipped), (0, 2));
    assert!(nonzero(&g).is_empty());
    // A pose that is not finite skips the whole scan.
    let nan = TimedPose::new(0, f64::NAN, 0.0, 0.0);
    let stats = mapper.integrate(&mut g, &scan_of(&[(0.5, 0.0)]), nan, b);
    assert_eq!(stats.skipped, 1);
    assert!(nonzero(&g).is_empty());
}

#[test]
fn max_range_beams_clear_to_the_clearing_distance_and_mark_no_hit() {
    let config = MapperConfig {
        max_range_m: 4.0,
        max_range_clear_m: 0.3,
        ..MapperConfig::default()
    };
    let mut mapper = Mapper::new(config.clone()).unwrap();
    let mut g = small_grid();
    let (a, b) = still(0.025, 0.025, 0.0);
    let stats = mapper.integrate(&mut g, &scan_of(&[(4.0, 0.0), (9.0, 0.0)]), a, b);
    assert_eq!((stats.hits, stats.max_range, stats.skipped), (0, 2, 0));
    // 0.025 + 0.3 = 0.325 m lies in cell 26: cells 20..=26 are freed, twice.
    let expected: BTreeSet<_> = (20..=26).map(|x| (x, 20, -2)).collect();
    assert_eq!(nonzero(&g), expected);
    // With no clearing distance, a max-range beam does nothing at all.
    let mut mapper = Mapper::new(MapperConfig {
        max_range_clear_m: 0.0,
        ..config
    })
    .unwrap();
    let mut g = small_grid();
    let stats = mapper.integrate(&mut g, &scan_of(&[(4.0, 0.0)]), a, b);
    assert_eq!(stats.max_range, 1);
    assert!(nonzero(&g).is_empty());
}

#[test]
fn log_odds_saturate_at_plus_minus_127_without_wrapping() {
    let mut mapper = Mapper::new(MapperConfig::default()).unwrap();
    let mut g = small_grid();
    g.set(25, 20, -128); // the course's files hold -128
    let (a, b) = still(0.025, 0.025, 0.0);
    let scan = scan_of(&[(0.5, 0.0)]);
    mapper.integrate(&mut g, &scan, a, b);
    assert_eq!(g.get(25, 20), Some(-127));
    for _ in 0..200 {
        mapper.integrate(&mut g, &scan, a, b);
    }
    let mut expected: BTreeSet<_> = (20..30).map(|x| (x, 20, -127)).collect();
    expected.insert((30, 20, 127));
    assert_eq!(nonzero(&g), expected);
}

#[test]
fn a_sensor_outside_the_grid_still_marks_the_cells_inside() {
    let mut mapper = Mapper::new(MapperConfig::default()).unwrap();
    let mut g = small_grid();
    // From 0.5 m left of the grid, 1 m along row 20: cells 0..=9 are crossed, 10 is hit.
    let (a, b) = still(-1.475, 0.025, 0.0);
    mapper.integrate(&mut g, &scan_of(&[(1.0, 0.0)]), a, b);
    let mut expected: BTreeSet<_> = (0..10).map(|x| (x, 20, -1)).collect();
    expected.insert((10, 20, 3));
    assert_eq!(nonzero(&g), expected);
}

#[test]
fn the_sensor_offset_moves_the_ray_with_the_robot() {
    let config = MapperConfig {
        sensor_offset_m: [0.1, 0.0],
        ..MapperConfig::default()
    };
    let mut mapper = Mapper::new(config).unwrap();
    let mut g = small_grid();
    // Facing +y, the LIDAR 0.1 m ahead sits at y = 0.125 (cell 22).
    let (a, b) = still(0.025, 0.025, FRAC_PI_2);
    mapper.integrate(&mut g, &scan_of(&[(0.5, 0.0)]), a, b);
    let mut expected: BTreeSet<_> = (22..32).map(|y| (20, y, -1)).collect();
    expected.insert((20, 32, 3));
    assert_eq!(nonzero(&g), expected);
}

/// Distance from (x, y) along `angle` to the walls of the square |x|, |y| <= half.
fn to_wall(x: f64, y: f64, angle: f64, half: f64) -> f64 {
    let (s, c) = angle.sin_cos();
    let mut t = f64::INFINITY;
    if c.abs() > 1e-12 {
        t = t.min((c.signum() * half - x) / c);
    }
    if s.abs() > 1e-12 {
        t = t.min((s.signum() * half - y) / s);
    }
    t
}

/// One revolution of 360 beams over 0.2 s in a square room, the robot truly moving as the
/// mapper interpolates between `before` and `after`; and the cells the beams truly end in.
fn room_scan(
    grid: &Grid,
    before: TimedPose,
    after: TimedPose,
    half: f64,
) -> (Box<LidarScan>, BTreeSet<(i64, i64)>) {
    let mut s = empty_scan(before.stamp_ns);
    let mut ends = BTreeSet::new();
    s.beam_count = 360;
    for i in 0..360 {
        let offset = (i as u64 * 200_000_000 / 360) as u32;
        let p = before.interpolate(&after, before.stamp_ns + u64::from(offset));
        s.angle_rad[i] = (i as f64 * TAU / 360.0) as f32;
        s.time_offset_ns[i] = offset;
        let world = p.theta_rad + f64::from(s.angle_rad[i]);
        let r = to_wall(p.x_m, p.y_m, world, half);
        s.range_m[i] = r as f32;
        ends.insert(grid.cell_of(p.x_m + r * world.cos(), p.y_m + r * world.sin()));
    }
    (s, ends)
}

/// Hit cells, split into those on the room's walls and those off them.
fn hits(g: &Grid, wall: [i64; 2]) -> (usize, usize) {
    let on_wall = |x: i64, y: i64| {
        let inside = |v: i64| (wall[0]..=wall[1]).contains(&v);
        (wall.contains(&x) && inside(y)) || (wall.contains(&y) && inside(x))
    };
    let (mut on, mut off) = (0, 0);
    for (x, y, v) in nonzero(g) {
        if v > 0 {
            if on_wall(x, y) {
                on += 1;
            } else {
                off += 1;
            }
        }
    }
    (on, off)
}

#[test]
fn a_scan_taken_while_turning_puts_the_walls_where_they_are() {
    // Walls through the centres of cells 59 and 140 of a 10 m grid at 5 cm.
    let half = 2.025;
    let config = MapperConfig::default();
    for (name, after) in [
        (
            "turning at 2 rad/s",
            TimedPose::new(200_000_000, 0.0, 0.0, 0.4),
        ),
        (
            "turning back across pi",
            TimedPose::new(200_000_000, 0.0, 0.0, 3.0),
        ),
        (
            "driving 1 m/s and turning",
            TimedPose::new(200_000_000, 0.2, 0.1, 0.5),
        ),
    ] {
        let before = if name.contains("pi") {
            TimedPose::new(0, 0.0, 0.0, -2.9)
        } else {
            TimedPose::new(0, 0.0, 0.0, 0.1)
        };
        let mut mapper = Mapper::new(config.clone()).unwrap();
        let mut corrected = mapper.new_grid();
        let (scan, true_ends) = room_scan(&corrected, before, after, half);
        let stats = mapper.integrate(&mut corrected, &scan, before, after);
        assert_eq!(stats.hits, 360, "{name}");
        let hit_cells: BTreeSet<_> = nonzero(&corrected)
            .into_iter()
            .filter(|&(_, _, v)| v > 0)
            .map(|(x, y, _)| (x, y))
            .collect();
        assert_eq!(
            hit_cells, true_ends,
            "{name}: hits where the beams truly ended"
        );
        let (on, off) = hits(&corrected, [59, 140]);
        assert_eq!(off, 0, "{name}: corrected hits off the walls");
        assert!(on >= 250, "{name}: only {on} wall cells hit");
        // Cast from the pose at the scan's start, the same beams smear the walls.
        let mut smeared = mapper.new_grid();
        mapper.integrate(&mut smeared, &scan, before, before);
        let (_, off) = hits(&smeared, [59, 140]);
        assert!(off >= 150, "{name}: only {off} smeared hits off the walls");
    }
}

#[test]
fn beams_after_the_later_pose_are_cast_from_it() {
    let mut mapper = Mapper::new(MapperConfig::default()).unwrap();
    let mut g = small_grid();
    let before = TimedPose::new(0, 0.025, 0.025, 0.0);
    let after = TimedPose::new(500, 0.525, 0.025, 0.0);
    // The scan starts at 1000 ns, after `after`: the beam starts from x = 0.525 (cell 30).
    mapper.integrate(&mut g, &scan_of(&[(0.2, 0.0)]), before, after);
    let expected: BTreeSet<_> = [
        (30, 20, -1),
        (31, 20, -1),
        (32, 20, -1),
        (33, 20, -1),
        (34, 20, 3),
    ]
    .into_iter()
    .collect();
    assert_eq!(nonzero(&g), expected);
}

#[test]
fn configs_deserialize_with_defaults_and_refuse_unknown_keys() {
    use serde::de::value::{Error, MapDeserializer};
    use serde::Deserialize;
    let read = |pairs: Vec<(&'static str, u8)>| {
        MapperConfig::deserialize(MapDeserializer::<_, Error>::new(pairs.into_iter()))
    };
    let c = read(vec![("hit_log_odds", 5)]).unwrap();
    assert_eq!(
        c,
        MapperConfig {
            hit_log_odds: 5,
            ..MapperConfig::default()
        }
    );
    let d = MapperConfig::default();
    assert_eq!(
        (d.miss_log_odds, d.resolution_m, d.width_cells),
        (1, 0.05, 200)
    );
    let e = read(vec![("hit_odds", 5)]).unwrap_err().to_string();
    assert!(e.contains("unknown field `hit_odds`"), "{e}");
    let e = Mapper::new(MapperConfig {
        miss_log_odds: 200,
        ..d
    })
    .unwrap_err();
    assert_eq!(e.to_string(), "key 'miss_log_odds': 200 is not in 0..=127");
}

fn any_f32() -> impl proptest::strategy::Strategy<Value = f32> {
    use proptest::prelude::*;
    prop_oneof![
        -20.0f32..20.0,
        Just(0.0),
        Just(f32::NAN),
        Just(f32::INFINITY),
        Just(f32::MAX),
        Just(-1.0e30)
    ]
}

fn any_f64() -> impl proptest::strategy::Strategy<Value = f64> {
    use proptest::prelude::*;
    prop_oneof![-12.0f64..12.0, Just(f64::NAN), Just(1.0e300), Just(-1.0e12)]
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig { cases: 500, rng_seed: proptest::test_runner::RngSeed::Fixed(0x6d61_7070), failure_persistence: None, ..Default::default() })]

    #[test]
    fn any_scan_and_poses_leave_every_cell_in_plus_minus_127(
        beams in proptest::collection::vec((any_f32(), any_f32(), 0u32..u32::MAX), 0..64),
        poses in proptest::collection::vec((0u64..1_000_000, any_f64(), any_f64(), any_f64()), 2),
        resolution in proptest::prop_oneof![proptest::strategy::Just(0.05), 0.001f64..2.0],
    ) {
        let mut mapper = Mapper::new(MapperConfig::default()).unwrap();
        let mut g = Grid::new(50, 30, resolution, [-1.0, -0.5]);
        let mut s = empty_scan(poses[0].0 / 2);
        for (i, &(r, a, t)) in beams.iter().enumerate() {
            s.range_m[i] = r;
            s.angle_rad[i] = a;
            s.time_offset_ns[i] = t;
        }
        s.beam_count = beams.len() as u32;
        let [p, q] = [poses[0], poses[1]].map(|(t, x, y, th)| TimedPose::new(t, x, y, th));
        for _ in 0..3 {
            let stats = mapper.integrate(&mut g, &s, p, q);
            proptest::prop_assert_eq!(stats.hits + stats.max_range + stats.skipped, beams.len());
        }
        proptest::prop_assert!(g.cells().iter().all(|&v| v >= -127));
    }
}
