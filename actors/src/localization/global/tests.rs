//! Unit tests of global localization on small synthetic rooms.

use super::super::field::Beams;
use super::free_space::hilbert_index;
use super::rivals::{Judge, Verdict};
use super::*;
use mbot_runtime::geometry::wrap_angle;
use mbot_runtime::msg::LidarScan;
use std::f64::consts::PI;

/// A 3 m x 2 m room with a box off-centre, free inside, unknown outside, 5 cm cells.
fn room(width_m: f64) -> Grid {
    room_with(width_m, true)
}

/// The room, with or without its box: without, it is the same under a half turn.
fn room_with(width_m: f64, with_box: bool) -> Grid {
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
        if with_box {
            (0.6, 1.2, 1.0, 1.5)
        } else {
            (0.0, 0.0, 0.0, 0.0)
        },
    ] {
        if x1 <= x0 {
            continue;
        }
        fill(&mut g, x0, y0, x1, y1, 100);
    }
    g
}

/// A 180-beam scan from `pose` by marching each ray in 5 mm steps.
fn scan(g: &Grid, pose: [f64; 3]) -> Box<LidarScan> {
    let mut scan = LidarScan::boxed_empty();
    scan.beam_count = 180;
    for i in 0..180 {
        let a = wrap_angle(f64::from(i as u32 * 2).to_radians());
        scan.range_m[i] = crate::test_scenes::ray_range(g, pose, a) as f32;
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
        e < 0.1 && wrap_angle(r.estimate[2] - truth[2]).abs() < 0.1,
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

/// The pose a half turn about the bare room's centre (1.5, 1.0) makes of `p`.
fn half_turn(p: [f64; 3]) -> [f64; 3] {
    [3.0 - p[0], 2.0 - p[1], wrap_angle(p[2] + PI)]
}

fn near(a: [f64; 3], b: [f64; 3]) -> bool {
    (a[0] - b[0]).hypot(a[1] - b[1]) < 0.1 && wrap_angle(a[2] - b[2]).abs() < 0.1
}

#[test]
fn a_room_the_same_under_a_half_turn_is_reported_ambiguous_instead_of_guessed() {
    let g = room_with(3.0, false);
    let truth = [2.1, 0.6, 2.0];
    let s = scan(&g, truth);
    let weight_near = |loc: &GlobalLocalizer, p: [f64; 3]| -> f64 {
        let f = loc.filter();
        f.particles()
            .iter()
            .zip(f.weights())
            .filter(|(q, _)| (q[0] - p[0]).hypot(q[1] - p[1]) < 0.2)
            .map(|(_, w)| w)
            .sum()
    };
    for seed in 1..=4 {
        // From no idea: the belief keeps both twins, or one and names the other.
        let mut loc = GlobalLocalizer::new(config(), &g, seed).unwrap();
        for _ in 0..60 {
            let r = loc.update(&s, [0.0; 3]);
            assert!(
                !r.converged,
                "seed {seed}: converged on a place with a twin: {r:?}"
            );
        }
        let both = weight_near(&loc, truth) > 0.2 && weight_near(&loc, half_turn(truth)) > 0.2;
        assert!(
            both || loc.state() == GlobalState::Ambiguous,
            "seed {seed}: {:?} {:?}",
            loc.state(),
            loc.estimate()
        );
        // Once the cloud is tight at one twin, the other is found and named its rival.
        let at = if seed % 2 == 0 {
            truth
        } else {
            half_turn(truth)
        };
        loc.filter.init_at(at, [0.01, 0.01, 0.01]);
        let mut ambiguous = 0;
        for _ in 0..30 {
            let r = loc.update(&s, [0.0; 3]);
            assert!(
                !r.converged,
                "seed {seed}: converged on a place with a twin: {r:?}"
            );
            if loc.state() == GlobalState::Ambiguous {
                ambiguous += 1;
                assert!(r.rivals >= 1, "{r:?}");
            }
        }
        assert_eq!(loc.state(), GlobalState::Ambiguous, "seed {seed}");
        assert!(
            ambiguous >= 25,
            "seed {seed}: ambiguous at {ambiguous} of 30 scans"
        );
        let other = if near(at, truth) {
            half_turn(truth)
        } else {
            truth
        };
        assert!(near(loc.estimate(), at), "{:?}", loc.estimate());
        assert!(
            loc.rivals.rivals().iter().any(|r| near(r.pose, other)),
            "seed {seed}: {:?}",
            loc.rivals.rivals()
        );
    }
}

fn judge() -> Judge {
    let c = GlobalConfig::default();
    Judge {
        config: c.ambiguity,
        scale: c.sensor.log_likelihood_scale,
        crossing_margin_m: c.wall_crossing_margin_m,
        crossing_depth_m: c.wall_crossing_depth_m,
        max_crossing_fraction: c.convergence.max_wall_crossing_fraction,
    }
}

/// A field and the beams of a scan from `truth` in the room with its box.
fn scored_scan(truth: [f64; 3]) -> (LikelihoodField, Beams) {
    let g = room(3.0);
    let c = GlobalConfig::default();
    let field = LikelihoodField::from_grid(&c.sensor, &g).unwrap();
    let mut beams = Beams::new();
    beams.load(&scan(&g, truth), &c.sensor);
    (field, beams)
}

#[test]
fn a_rival_that_fits_worse_scan_after_scan_is_dropped() {
    let truth = [2.1, 0.6, 2.0];
    let (field, beams) = scored_scan(truth);
    let mut rivals = Rivals::new(Vec::new(), &judge().config);
    rivals.cluster = [2.11, 0.59, 2.01];
    rivals.rivals.push(Rival {
        pose: half_turn(truth),
        evidence: 0.0,
    });
    let mut verdicts = Vec::new();
    for _ in 0..10 {
        let v = rivals.weigh(&judge(), &field, &beams, [2.11, 0.59, 2.01]);
        verdicts.push(v);
        if v == Verdict::Resolved {
            break;
        }
    }
    // The box is where the twin's scan sees none: decided within a few scans, not at once.
    assert_eq!(verdicts.last(), Some(&Verdict::Resolved), "{verdicts:?}");
    assert!(verdicts.len() <= 5, "{verdicts:?}");
}

#[test]
fn a_cluster_at_the_wrong_twin_moves_to_the_rival_that_fits_better() {
    let truth = [2.1, 0.6, 2.0];
    let (field, beams) = scored_scan(truth);
    let mut rivals = Rivals::new(Vec::new(), &judge().config);
    rivals.rivals.push(Rival {
        pose: [2.12, 0.58, 1.98],
        evidence: 0.0,
    });
    let wrong = half_turn(truth);
    rivals.cluster = wrong;
    let verdict = (0..10)
        .map(|_| rivals.weigh(&judge(), &field, &beams, wrong))
        .find(|v| *v != Verdict::Pending);
    match verdict {
        Some(Verdict::MoveTo(p)) => assert!(near(p, truth), "{p:?}"),
        other => panic!("{other:?}"),
    }
    // The place the cluster left is kept as a rival, already far behind.
    let r = rivals.rivals();
    assert_eq!(r.len(), 1, "{r:?}");
    assert!(near(r[0].pose, wrong) && r[0].evidence >= judge().config.decide_log_ratio);
}

#[test]
fn the_refined_pose_fits_at_least_as_well_as_the_one_the_scan_was_taken_from() {
    let truth = [2.1, 0.6, 2.0];
    let (field, beams) = scored_scan(truth);
    let start = [2.18, 0.53, 2.06];
    let (p, fit) = refine(&field, &beams, start, 0.05, 0.05, 5);
    // The field's best sits up to half a cell off the truth: its walls are cell centres.
    assert!(
        (p[0] - truth[0]).hypot(p[1] - truth[1]) < 0.04 && wrap_angle(p[2] - truth[2]).abs() < 0.02,
        "{p:?}"
    );
    let at_truth = field.scan_log_likelihood_smooth(&truth, &beams);
    assert!(fit >= at_truth - 1e-9, "{fit} < {at_truth} at the truth");
    assert!(fit > field.scan_log_likelihood_smooth(&start, &beams) + 1.0);
}

#[test]
fn a_restart_forgets_a_converged_belief_and_searches_the_whole_room_again() {
    let g = room(3.0);
    let truth = [2.1, 0.6, 2.0];
    let mut loc = GlobalLocalizer::new(config(), &g, 4).unwrap();
    let s = scan(&g, truth);
    for _ in 0..40 {
        loc.update(&s, [0.0; 3]);
    }
    assert_eq!(loc.state(), GlobalState::Converged);
    assert!(loc.filter().len() < loc.initial_particles() / 4);
    loc.restart();
    assert_eq!(loc.state(), GlobalState::Searching);
    assert_eq!(loc.filter().len(), loc.initial_particles());
    // A restart is asked for, not a relocalization the localizer found it needed.
    assert_eq!(loc.relocalizations(), 0);
    let (_, spread) = loc.moments();
    assert!(spread.0 > 0.5, "spread over the room again: {spread:?}");
    // The next scan is weighed as a first one: not converged, tempered.
    let r = loc.update(&s, [0.0; 3]);
    assert!(!r.converged && r.tempering < 1.0, "{r:?}");
}
