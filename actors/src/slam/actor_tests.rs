//! The `slam` actor: each scan with the odometry over it, the pose estimate, the particles
//! and, every few scans, the map.

use super::build_slam as build;
use crate::mapping::MapInbox;
use crate::test_scenes::{pose, uniform_scan};
use mbot_runtime::topics;
use mbot_testkit::Harness;

const S: u64 = 1_000_000_000;
const START: [f64; 3] = [1.0, 0.5, 0.25];

fn started() -> Harness {
    let mut h = Harness::builder("slam", build)
        .params(
            "start_pose = [1.0, 0.5, 0.25]\nmap_every_scans = 2\n[slam.filter]\nparticles = 100",
        )
        .on_message("scan")
        .seed(11)
        .start()
        .unwrap();
    h.watch(topics::POSE).unwrap();
    h.watch(topics::MAP).unwrap();
    h.watch(topics::PARTICLES).unwrap();
    h
}

/// One scan (1 m all round, as from the middle of a 2 m round room) with a still robot's
/// odometry at its time, then the tick it wakes.
fn scan_at(h: &mut Harness, stamp_ns: u64) {
    h.publish(topics::ODOMETRY, &pose(stamp_ns, 0.0, 0.0, 0.0))
        .unwrap();
    uniform_scan(1.0, 90, stamp_ns).publish(h).unwrap();
    h.advance_ns(stamp_ns.saturating_sub(h.now_ns()));
    h.tick().unwrap();
}

#[test]
fn the_first_scan_is_mapped_from_the_start_pose_which_is_the_first_estimate() {
    let mut h = started();
    // A scan before any odometry cannot be placed: skipped, nothing published.
    uniform_scan(1.0, 90, S).publish(&mut h).unwrap();
    h.tick().unwrap();
    assert!(h.latest(topics::POSE).unwrap().is_none());
    assert!(h.latest(topics::MAP).unwrap().is_none());

    scan_at(&mut h, 2 * S);
    let estimate = *h.latest(topics::POSE).unwrap().unwrap();
    assert_eq!(
        [estimate.x_m, estimate.y_m, estimate.theta_rad],
        START,
        "the map's frame is the start pose's"
    );
    assert_eq!((estimate.stamp_ns, estimate.utime_ref_ns), (2 * S, 2 * S));
    let particles = h.latest(topics::PARTICLES).unwrap().unwrap();
    assert_eq!(
        (particles.filter_count, particles.particle_count),
        (100, 100)
    );
    assert_eq!(particles.stamp_ns, 2 * S);

    // The whole 200 x 200 map goes out at once: 4 x 4 tiles, all new.
    let tiles = h.received(topics::MAP).unwrap();
    assert_eq!(tiles.len(), 16);
    let mut inbox = MapInbox::new();
    for t in &tiles {
        inbox.take(t).unwrap();
    }
    let grid = inbox.map().expect("every tile came");
    assert_eq!((grid.width(), grid.height()), (200, 200));
    let at = |x: f64, y: f64| {
        let (cx, cy) = grid.cell_of(x, y);
        grid.get(cx, cy).unwrap()
    };
    // Where the robot stands is free; 1 m along its heading (beam 0) is a hit.
    let (s, c) = START[2].sin_cos();
    assert!(at(START[0], START[1]) < 0);
    assert!(at(START[0] + 0.5 * c, START[1] + 0.5 * s) < 0);
    assert!(at(START[0] + c, START[1] + s) > 0);
    // Beyond the hit nothing was seen.
    assert_eq!(at(START[0] + 1.5 * c, START[1] + 1.5 * s), 0);
}

#[test]
fn a_still_robot_stays_put_and_the_map_goes_out_every_second_scan() {
    let mut h = started();
    scan_at(&mut h, S);
    assert!(h.latest(topics::MAP).unwrap().is_some());
    for i in 2..=5u64 {
        scan_at(&mut h, i * S);
        let p = *h.latest(topics::POSE).unwrap().unwrap();
        let off = (p.x_m - START[0]).hypot(p.y_m - START[1]);
        assert!(off < 0.05 && (p.theta_rad - START[2]).abs() < 0.05, "{p:?}");
        // Scans 1, 3, 5 carry the map: the tiles that changed (a still robot's scan
        // changes the tiles it sees) and 8 more in turn.
        let tiles = h.received(topics::MAP).unwrap();
        if i % 2 == 1 {
            assert!((8..=16).contains(&tiles.len()), "scan {i}: {}", tiles.len());
            assert!(tiles.iter().all(|t| t.revision == i.div_ceil(2) as u32));
        } else {
            assert!(tiles.is_empty(), "scan {i}");
        }
    }
}

#[test]
fn a_scan_past_the_map_grows_it_by_whole_tiles_and_its_tiles_keep_their_numbers() {
    // A 64 x 64 map (3.2 m) from (0, 0); the robot at (1, 1) sees 3 m all round.
    let mut h = Harness::builder("slam", build)
        .params(
            "start_pose = [1.0, 1.0, 0.0]\nmap_every_scans = 1\n[slam.filter]\nparticles = 50\n\
             [slam.mapper]\nwidth_cells = 64\nheight_cells = 64\norigin_m = [0.0, 0.0]",
        )
        .on_message("scan")
        .start()
        .unwrap();
    h.watch(topics::MAP).unwrap();
    h.publish(topics::ODOMETRY, &pose(S, 0.0, 0.0, 0.0))
        .unwrap();
    uniform_scan(3.0, 90, S).publish(&mut h).unwrap();
    h.advance_ns(S);
    h.tick().unwrap();
    let mut inbox = MapInbox::new();
    for t in h.received(topics::MAP).unwrap() {
        assert_eq!((t.anchor_x_m, t.anchor_y_m), (0.0, 0.0));
        inbox.take(&t).unwrap();
    }
    let grid = inbox.map().expect("every tile came");
    // From -2 m to 4 m each way, with the 0.8 m margin: one more tile on every side.
    assert_eq!((grid.width(), grid.height()), (192, 192));
    assert_eq!(grid.origin_m(), [-3.2, -3.2]);
    let west = |wanted: fn(i8) -> bool| {
        (0..grid.height() as i64)
            .flat_map(|y| (0..grid.width() as i64).map(move |x| (x, y)))
            .filter(|&(x, y)| grid.center_of(x, y)[0] < -1.5 && wanted(grid.get(x, y).unwrap()))
            .count()
    };
    // Past the old map's west edge (x = 0): free space out to the wall at x = -2 m.
    assert!(
        west(|c| c < 0) > 20,
        "seen free 1.5 m west of the old map's edge"
    );
    assert!(
        west(|c| c > 0) > 0,
        "the wall 2 m west of the old map's edge is mapped"
    );
}
#[test]
fn a_key_in_the_wrong_table_is_refused() {
    let err = Harness::builder("slam", build)
        .params("[slam]\nparticles = 100")
        .build()
        .err()
        .unwrap();
    assert!(
        err.to_string().contains("unknown field `particles`"),
        "{err}"
    );
}
