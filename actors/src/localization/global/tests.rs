//! Unit tests of global localization on small synthetic rooms.

use super::free_space::hilbert_index;
use super::*;

/// A 3 m x 2 m room with a box off-centre, free inside, unknown outside, 5 cm cells.
fn room(width_m: f64) -> Grid {
    let mut g = Grid::new(100, 80, 0.05, [-0.5, -0.5]);
    let fill = |g: &mut Grid, x0: f64, y0: f64, x1: f64, y1: f64, v: i8| {
        let ((ax, ay), (bx, by)) = (g.cell_of(x0, y0), g.cell_of(x1 - 1e-9, y1 - 1e-9));
        for cy in ay..=by {
            for cx in ax..=bx {
                g.set(cx, cy, v);
            }
        }
    };
    fill(&mut g, 0.0, 0.0, width_m, 2.0, -100);
    for (x0, y0, x1, y1) in [
        (-0.1, -0.1, width_m + 0.1, 0.0),
        (-0.1, 2.0, width_m + 0.1, 2.1),
        (-0.1, -0.1, 0.0, 2.1),
        (width_m, -0.1, width_m + 0.1, 2.1),
        (0.6, 1.2, 1.0, 1.5),
    ] {
        fill(&mut g, x0, y0, x1, y1, 100);
    }
    g
}

/// A 180-beam scan from `pose` by marching each ray in 5 mm steps.
fn scan(g: &Grid, pose: [f64; 3]) -> Box<LidarScan> {
    let mut scan = LidarScan::boxed_empty();
    scan.beam_count = 180;
    for i in 0..180 {
        let a = wrap(f64::from(i as u32 * 2).to_radians());
        let (s, c) = (pose[2] + a).sin_cos();
        let mut r = 0.0;
        let range = loop {
            r += 0.005;
            let (cx, cy) = g.cell_of(pose[0] + r * c, pose[1] + r * s);
            match g.get(cx, cy) {
                Some(v) if v > 0 => break r,
                None => break 0.0,
                _ if r > 8.0 => break 0.0,
                _ => {}
            }
        };
        scan.range_m[i] = range as f32;
        scan.angle_rad[i] = a as f32;
    }
    scan
}

fn config() -> GlobalConfig {
    GlobalConfig {
        particles_per_m2: 1000.0,
        headings: 12,
        ..GlobalConfig::default()
    }
}

#[test]
fn initial_particles_lie_in_free_cells_clear_of_walls_only() {
    let g = room(3.0);
    let loc = GlobalLocalizer::new(config(), &g, 1).unwrap();
    assert!(loc.filter().len() > 1000);
    for p in loc.filter().particles() {
        let (cx, cy) = g.cell_of(p[0], p[1]);
        assert!(g.get(cx, cy).unwrap() < 0, "{p:?} not in a free cell");
        let d = loc.field().distance_m(cx, cy).unwrap();
        assert!(
            d >= loc.config().min_clearance_m,
            "{p:?}: {d} m from a wall"
        );
    }
    // Stratified: every 25 cm square of the room's clear interior holds particles.
    for ix in 1..11 {
        for iy in 1..7 {
            let (x, y) = (0.25 * f64::from(ix), 0.25 * f64::from(iy));
            let inside_box = (0.5..1.1).contains(&(x + 0.125)) && (1.1..1.6).contains(&(y + 0.125));
            let n = loc
                .filter()
                .particles()
                .iter()
                .filter(|p| (x..x + 0.25).contains(&p[0]) && (y..y + 0.25).contains(&p[1]))
                .count();
            assert!(inside_box || n > 0, "no particle in [{x}, {y}] + 0.25");
        }
    }
}

#[test]
fn the_seed_grid_spans_the_bounding_rectangle_with_four_headings() {
    let g = room(3.0);
    let c = GlobalConfig {
        method: GlobalMethod::Seed,
        seed_grid_side: Some(10),
        ..config()
    };
    let loc = GlobalLocalizer::new(c, &g, 1).unwrap();
    assert_eq!(loc.filter().len(), 400);
    let in_walls = loc
        .filter()
        .particles()
        .iter()
        .filter(|p| {
            let (cx, cy) = g.cell_of(p[0], p[1]);
            g.get(cx, cy).unwrap() > 0
        })
        .count();
    // The box: the grid does not know it is there.
    assert!(in_walls > 0);
    for p in loc.filter().particles() {
        let k = p[2] / std::f64::consts::FRAC_PI_2;
        assert!((k - k.round()).abs() < 1e-9, "{p:?}");
    }
}

#[test]
fn the_count_scales_with_the_free_area() {
    let (small, large) = (room(2.0), room(4.0));
    let c = GlobalConfig {
        min_particles: 10,
        ..config()
    };
    let a = GlobalLocalizer::new(c.clone(), &small, 1).unwrap();
    let b = GlobalLocalizer::new(c.clone(), &large, 1).unwrap();
    let per_m2 = |l: &GlobalLocalizer| l.initial_particles() as f64 / l.free_area_m2();
    for l in [&a, &b] {
        assert!((per_m2(l) - c.particles_per_m2).abs() < 0.01 * c.particles_per_m2);
    }
    let ratio = b.initial_particles() as f64 / a.initial_particles() as f64;
    let area_ratio = b.free_area_m2() / a.free_area_m2();
    assert!(area_ratio > 2.0, "{area_ratio}");
    assert!(
        (ratio - area_ratio).abs() < 0.01 * area_ratio,
        "{ratio} {area_ratio}"
    );
    // Bounded by max_particles.
    let capped = GlobalConfig {
        max_particles: 2000,
        ..c
    };
    let l = GlobalLocalizer::new(capped, &large, 1).unwrap();
    assert!(l.initial_particles() <= 2000 && l.initial_particles() > 1900);
}

#[test]
fn convergence_is_declared_once_the_spread_is_small_for_long_enough() {
    let g = room(3.0);
    let truth = [2.1, 0.6, 2.0];
    let mut loc = GlobalLocalizer::new(config(), &g, 4).unwrap();
    let s = scan(&g, truth);
    let mut first = None;
    for i in 0..40 {
        let r = loc.update(&s, [0.0; 3]);
        let small = r.spread.0 <= 0.1 && r.spread.1 <= 0.1;
        if i == 0 {
            assert!(!r.converged && !small, "{r:?}");
            // One scan can at most halve the effective sample size.
            assert!(r.tempering < 1.0, "{r:?}");
        }
        if r.converged {
            assert!(small, "{r:?}");
            first.get_or_insert((i, r));
        }
    }
    let (i, r) = first.expect("never converged");
    assert_eq!(loc.state(), GlobalState::Converged);
    assert!(i >= 3, "converged after {i} scans");
    let e = (r.estimate[0] - truth[0]).hypot(r.estimate[1] - truth[1]);
    assert!(
        e < 0.1 && wrap(r.estimate[2] - truth[2]).abs() < 0.1,
        "{r:?}"
    );
    // Tracking needs far fewer particles than searching.
    assert!(loc.filter().len() < loc.initial_particles() / 4);
}

#[test]
fn particles_are_injected_when_the_likelihood_drops() {
    let g = room(3.0);
    let truth = [2.1, 0.6, 2.0];
    let mut loc = GlobalLocalizer::new(config(), &g, 4).unwrap();
    let s = scan(&g, truth);
    for _ in 0..30 {
        let r = loc.update(&s, [0.0; 3]);
        assert_eq!(r.injected, 0, "{r:?}");
    }
    assert!(loc.state() == GlobalState::Converged);
    // The robot is elsewhere now: the match gets worse, random particles come in.
    let elsewhere = scan(&g, [0.5, 0.5, -1.0]);
    let reports: Vec<_> = (0..3).map(|_| loc.update(&elsewhere, [0.0; 3])).collect();
    assert!(reports[0].mean_log_likelihood < -1.0, "{reports:?}");
    assert!(reports.iter().any(|r| r.injected > 0), "{reports:?}");
}

#[test]
fn a_bad_key_is_named() {
    let c = GlobalConfig {
        kld: KldConfig {
            epsilon: 0.0,
            ..KldConfig::default()
        },
        ..GlobalConfig::default()
    };
    let e = GlobalLocalizer::new(c, &room(3.0), 1).err().unwrap();
    assert!(e.to_string().contains("'kld.epsilon'"), "{e}");
    let all_unknown = Grid::new(10, 10, 0.05, [0.0, 0.0]);
    let e = GlobalLocalizer::new(GlobalConfig::default(), &all_unknown, 1)
        .err()
        .unwrap();
    assert!(matches!(e, GlobalError::NoFreeSpace { .. }), "{e}");
}

#[test]
fn the_kld_bound_grows_with_the_bins() {
    assert_eq!(kld_particles(1, 0.05, 2.326), 1.0);
    // (k - 1) / (2 eps) (1 - 2/(9(k-1)) + sqrt(2/(9(k-1))) z)^3 at k = 100.
    assert!((kld_particles(100, 0.05, 2.326) - 1346.5).abs() < 1.0);
    let mut last = 0.0;
    for k in 2..500 {
        let n = kld_particles(k, 0.05, 2.326);
        assert!(n > last);
        last = n;
    }
}

#[test]
fn the_hilbert_order_visits_every_cell_once_stepping_to_neighbours() {
    let bits = 4;
    let n = 1u64 << bits;
    let mut by_index = vec![None; (n * n) as usize];
    for x in 0..n {
        for y in 0..n {
            let d = hilbert_index(bits, x, y) as usize;
            assert!(by_index[d].is_none());
            by_index[d] = Some((x as i64, y as i64));
        }
    }
    for w in by_index.windows(2) {
        let ((ax, ay), (bx, by)) = (w[0].unwrap(), w[1].unwrap());
        assert_eq!((ax - bx).abs() + (ay - by).abs(), 1);
    }
}
