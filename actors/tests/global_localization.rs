//! Global localization on a synthetic room: scans ray cast from seeded random true poses,
//! a standing robot, the free-space method against the seed's grid; a kidnapped robot; and
//! no allocation per update (a counting global allocator, as tests/localization_alloc.rs).

mod common;

use common::scan;
use mbot_actors::localization::{
    GlobalConfig, GlobalLocalizer, GlobalMethod, GlobalReport, GlobalState, Rng,
};
use mbot_maps::Grid;
use mbot_runtime::geometry::wrap_angle;
use mbot_testkit::{count_allocations, CountingAlloc};

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

/// A 7 m x 5 m room with a corner cut out and five boxes, none alike, placed without
/// symmetry, on a 200 x 200 grid of 5 cm centred on (0, 0). Outside the walls is unknown,
/// inside free, as on a map built by SLAM.
fn room() -> Grid {
    let mut g = Grid::new(200, 200, 0.05, [-5.0, -5.0]);
    let fill = |g: &mut Grid, x0: f64, y0: f64, x1: f64, y1: f64, v: i8| {
        let ((ax, ay), (bx, by)) = (g.cell_of(x0, y0), g.cell_of(x1 - 1e-9, y1 - 1e-9));
        for cy in ay..=by {
            for cx in ax..=bx {
                g.set(cx, cy, v);
            }
        }
    };
    fill(&mut g, -3.5, -2.5, 3.5, 2.5, -100);
    // The cut-out corner: unknown beyond its walls.
    fill(&mut g, 2.0, 1.2, 3.5, 2.5, 0);
    for (x0, y0, x1, y1) in [
        (-3.6, -2.6, 3.6, -2.5),
        (-3.6, 2.5, 2.1, 2.6),
        (-3.6, -2.6, -3.5, 2.6),
        (3.5, -2.6, 3.6, 1.3),
        (2.0, 1.2, 3.6, 1.3),
        (2.0, 1.2, 2.1, 2.6),
        (-0.8, -0.4, 0.4, 0.2),
        (-2.6, 1.0, -2.2, 1.8),
        (1.4, -1.9, 2.3, -1.6),
        (-2.9, -1.9, -2.6, -1.6),
        (0.6, 1.4, 0.8, 2.5),
    ] {
        fill(&mut g, x0, y0, x1, y1, 100);
    }
    g
}

/// Distance (m) from `(x, y)` to the nearest occupied cell centre, by brute force.
fn clearance(g: &Grid, x: f64, y: f64) -> f64 {
    let mut best = f64::INFINITY;
    for cy in 0..g.height() as i64 {
        for cx in 0..g.width() as i64 {
            if g.get(cx, cy).unwrap() > 0 {
                let [px, py] = g.center_of(cx, cy);
                best = best.min((px - x).hypot(py - y));
            }
        }
    }
    best
}

/// `count` seeded poses in free cells at least 0.3 m from any wall.
fn true_poses(g: &Grid, count: usize, seed: u64) -> Vec<[f64; 3]> {
    let mut rng = Rng::new(seed);
    let mut out = Vec::new();
    while out.len() < count {
        let (x, y) = (-3.5 + 7.0 * rng.uniform(), -2.5 + 5.0 * rng.uniform());
        let (cx, cy) = g.cell_of(x, y);
        if g.get(cx, cy).is_some_and(|v| v < 0) && clearance(g, x, y) >= 0.3 {
            out.push([x, y, wrap_angle(std::f64::consts::TAU * rng.uniform())]);
        }
    }
    out
}

fn errors(estimate: [f64; 3], truth: [f64; 3]) -> (f64, f64) {
    (
        (estimate[0] - truth[0]).hypot(estimate[1] - truth[1]),
        wrap_angle(estimate[2] - truth[2]).abs(),
    )
}

/// What one run from an unknown start ended with.
#[derive(Debug, Clone, Copy)]
struct Outcome {
    /// Scans until the localizer declared convergence.
    converged_after: Option<usize>,
    /// Error when it converged, then after the last scan: (m, rad).
    at_convergence: (f64, f64),
    at_end: (f64, f64),
    last: GlobalReport,
}

impl Outcome {
    fn success(&self) -> bool {
        let ok = |e: (f64, f64)| e.0 <= 0.10 && e.1 <= 0.10;
        self.converged_after.is_some() && ok(self.at_convergence) && ok(self.at_end)
    }
}

/// A standing robot at `truth` scanned `scans` times.
fn localize(g: &Grid, config: &GlobalConfig, truth: [f64; 3], scans: usize, seed: u64) -> Outcome {
    let mut loc = GlobalLocalizer::new(config.clone(), g, seed).unwrap();
    let mut rng = Rng::new(seed ^ 0x5ca1);
    let mut converged_after = None;
    let mut at_convergence = (f64::INFINITY, f64::INFINITY);
    let mut last = None;
    for i in 0..scans {
        loc.predict([0.0; 3], [0.0; 3]);
        let r = loc.update(&scan(g, truth, &mut rng), [0.0; 3]);
        if r.converged && converged_after.is_none() {
            converged_after = Some(i + 1);
            at_convergence = errors(r.estimate, truth);
        }
        last = Some(r);
    }
    let last = last.unwrap();
    Outcome {
        converged_after,
        at_convergence,
        at_end: errors(last.estimate, truth),
        last,
    }
}

/// The defaults, scoring every other beam: 800 updates of up to 59 000 particles stay quick.
fn ours() -> GlobalConfig {
    let mut config = GlobalConfig::default();
    config.sensor.beam_stride = 2;
    config
}

fn seed_method() -> GlobalConfig {
    GlobalConfig {
        method: GlobalMethod::Seed,
        ..ours()
    }
}

#[test]
fn from_20_unknown_standing_poses_the_free_space_method_converges_on_the_truth() {
    let g = room();
    let poses = true_poses(&g, 20, 2024);
    let (ours, seed) = (ours(), seed_method());
    let (mut ours_ok, mut seed_ok) = (0, 0);
    for (i, &truth) in poses.iter().enumerate() {
        let a = localize(&g, &ours, truth, 20, 100 + i as u64);
        let b = localize(&g, &seed, truth, 20, 100 + i as u64);
        println!(
            "{i:2} truth ({:5.2}, {:5.2}, {:5.2}): ours {} after {:?} scans, err {:.3} m {:.3} rad, \
             {} particles; seed {} err {:.3} m {:.3} rad",
            truth[0],
            truth[1],
            truth[2],
            if a.success() { "ok  " } else { "FAIL" },
            a.converged_after,
            a.at_end.0,
            a.at_end.1,
            a.last.particles,
            if b.success() { "ok  " } else { "FAIL" },
            b.at_end.0,
            b.at_end.1,
        );
        ours_ok += usize::from(a.success());
        seed_ok += usize::from(b.success());
    }
    println!(
        "success: free space {ours_ok}/20, seed {seed_ok}/20 (free area {:.1} m^2, {} and {} particles)",
        GlobalLocalizer::new(ours.clone(), &g, 1).unwrap().free_area_m2(),
        GlobalLocalizer::new(ours, &g, 1).unwrap().initial_particles(),
        GlobalLocalizer::new(seed, &g, 1).unwrap().initial_particles(),
    );
    assert_eq!(ours_ok, 20);
    assert!(ours_ok >= seed_ok);
}

#[test]
fn a_kidnapped_robot_is_noticed_and_found_again() {
    let g = room();
    let poses = true_poses(&g, 6, 77);
    let config = GlobalConfig::default();
    for (i, pair) in poses.chunks(2).enumerate() {
        let (a, b) = (pair[0], pair[1]);
        let mut loc = GlobalLocalizer::new(config.clone(), &g, 500 + i as u64).unwrap();
        let mut rng = Rng::new(900 + i as u64);
        let mut step = |truth: [f64; 3]| {
            loc.predict([0.0; 3], [0.0; 3]);
            loc.update(&scan(&g, truth, &mut rng), [0.0; 3])
        };
        let before = (0..20).map(|_| step(a)).last().unwrap();
        assert!(before.converged, "{before:?}");
        let e = errors(before.estimate, a);
        assert!(e.0 <= 0.1 && e.1 <= 0.1, "{e:?}");
        // Carried off to b: odometry saw nothing.
        let mut noticed = None;
        let mut found = None;
        for k in 1..=60 {
            let r = step(b);
            if r.relocalizing && noticed.is_none() {
                noticed = Some(k);
            }
            if noticed.is_some() && r.converged {
                found = Some((k, r));
                break;
            }
        }
        let noticed = noticed.expect("the kidnapping went unnoticed");
        assert_eq!(loc.state(), GlobalState::Converged);
        let (k, r) = found.expect("not found again");
        let e = errors(r.estimate, b);
        println!(
            "kidnap {i}: ({:.2}, {:.2}) to ({:.2}, {:.2}): noticed after {noticed} scans, \
             converged again after {k}, error {:.3} m {:.3} rad",
            a[0], a[1], b[0], b[1], e.0, e.1
        );
        assert!(e.0 <= 0.1 && e.1 <= 0.1, "{e:?} {r:?}");
        assert!(noticed <= 10, "{noticed}");
    }
}

#[test]
fn the_same_seed_gives_the_same_run() {
    let g = room();
    let truth = true_poses(&g, 1, 5)[0];
    let config = GlobalConfig::default();
    let run = |seed| {
        let mut loc = GlobalLocalizer::new(config.clone(), &g, seed).unwrap();
        let mut rng = Rng::new(3);
        (0..8)
            .map(|_| loc.update(&scan(&g, truth, &mut rng), [0.0; 3]))
            .collect::<Vec<_>>()
    };
    let (a, b, c) = (run(1), run(1), run(2));
    assert_eq!(a, b);
    assert_ne!(a, c);
}

#[test]
fn updates_allocate_nothing_after_construction_through_resizing_and_relocalizing() {
    let g = room();
    let poses = true_poses(&g, 2, 31);
    let mut rng = Rng::new(8);
    let (at_a, at_b): (Vec<_>, Vec<_>) = (0..25)
        .map(|_| (scan(&g, poses[0], &mut rng), scan(&g, poses[1], &mut rng)))
        .unzip();
    let mut loc = GlobalLocalizer::new(ours(), &g, 12).unwrap();
    let start = loc.filter().len();
    let mut sizes = std::collections::BTreeSet::new();
    let mut reports = Vec::with_capacity(50);
    let ((), counts) = count_allocations(|| {
        for s in at_a.iter().chain(&at_b) {
            loc.predict([0.0; 3], [0.001, 0.0, 0.001]);
            reports.push(loc.update(s, [0.0; 3]));
        }
    });
    for r in &reports {
        sizes.insert(r.particles);
    }
    assert_eq!(counts.other + counts.loan_sized, 0, "{counts:?}");
    // The run did resize (KLD), converge, and relocalize after the move.
    assert!(
        sizes.len() > 2 && *sizes.iter().next().unwrap() < start,
        "{sizes:?}"
    );
    assert!(reports.iter().any(|r| r.converged));
    assert!(reports.iter().any(|r| r.relocalizing));
    assert_eq!(loc.relocalizations(), 1);
}
