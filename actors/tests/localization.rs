//! The particle filter's parts with numbers: the action model's mean and spread, the noise
//! floor, reverse motion, the distance transform against brute force, systematic
//! resampling, the circular mean, the config, and determinism.

use mbot_actors::localization::resample::{circular_mean, systematic_resample};
use mbot_actors::localization::{FilterConfig, LikelihoodField, ParticleFilter, SensorConfig};
use mbot_maps::Grid;
use mbot_runtime::config::Invalid;
use mbot_runtime::msg::LidarScan;
use proptest::prelude::*;
use serde::Deserialize;
use std::f64::consts::{FRAC_PI_2, PI};

fn filter(n: usize, seed: u64) -> ParticleFilter {
    let config = FilterConfig {
        particles: n,
        ..FilterConfig::default()
    };
    let mut pf = ParticleFilter::new(config, seed).unwrap();
    pf.init_at([0.0; 3], [0.0; 3]);
    pf
}

/// Mean and standard deviation of one coordinate over the particles.
fn stats(pf: &ParticleFilter, axis: usize) -> (f64, f64) {
    let n = pf.particles().len() as f64;
    let mean = pf.particles().iter().map(|p| p[axis]).sum::<f64>() / n;
    let var = pf
        .particles()
        .iter()
        .map(|p| (p[axis] - mean).powi(2))
        .sum::<f64>()
        / n;
    (mean, var.sqrt())
}

fn close(what: &str, got: f64, want: f64, tol: f64) {
    assert!(
        (got - want).abs() <= tol,
        "{what}: {got} vs {want} +- {tol}"
    );
}

#[test]
fn a_straight_metre_spreads_by_sqrt_k2_along_the_heading() {
    // trans std sqrt(0.01 * 1) = 0.1 m; rot1 = rot2 = 0, so both rotations sit at the
    // 2 mrad floor: lateral std 1 m * 2 mrad, heading std sqrt(2) * 2 mrad.
    let mut pf = filter(20_000, 1);
    pf.predict([0.0; 3], [1.0, 0.0, 0.0]);
    let ((mx, sx), (my, sy), (mt, st)) = (stats(&pf, 0), stats(&pf, 1), stats(&pf, 2));
    close("x mean", mx, 1.0, 0.003);
    close("x std", sx, 0.1, 0.003);
    close("y mean", my, 0.0, 1e-4);
    close("y std", sy, 0.002, 1e-4);
    close("theta mean", mt, 0.0, 1e-4);
    close("theta std", st, 2f64.sqrt() * 0.002, 1e-4);
    // A hundred 1 cm steps add up to the same spread: the variance is linear in distance.
    let mut pf = filter(20_000, 2);
    for i in 0..100 {
        let x = i as f64 * 0.01;
        pf.predict([x, 0.0, 0.0], [x + 0.01, 0.0, 0.0]);
    }
    let (mx, sx) = stats(&pf, 0);
    close("x mean, 100 steps", mx, 1.0, 0.003);
    close("x std, 100 steps", sx, 0.1, 0.004);
}

#[test]
fn a_quarter_turn_in_place_spreads_by_sqrt_k1_in_heading() {
    // rot1 = 0 (turn in place), rot2 = pi/2: heading std sqrt(0.01 pi/2 + 0.002^2) = 0.1253.
    let mut pf = filter(20_000, 3);
    pf.predict([0.0; 3], [0.0, 0.0, FRAC_PI_2]);
    let ((mx, sx), (_, sy), (mt, st)) = (stats(&pf, 0), stats(&pf, 1), stats(&pf, 2));
    close("theta mean", mt, FRAC_PI_2, 0.003);
    close("theta std", st, (0.01 * FRAC_PI_2 + 4e-6).sqrt(), 0.003);
    close("x mean", mx, 0.0, 1e-4);
    close("x std", sx, 0.002, 1e-4);
    close("y std", sy, 0.0, 1e-5);
}

#[test]
fn a_stopped_robot_keeps_the_noise_floor() {
    let mut pf = filter(20_000, 4);
    pf.init_at([0.0, 0.0, 0.5], [0.0; 3]);
    pf.predict([2.0, 1.0, -1.0], [2.0, 1.0, -1.0]);
    // Trans N(0, 2 mm) along the heading 0.5 rad; heading N(0, sqrt(2) * 2 mrad).
    let ((mx, sx), (my, sy), (mt, st)) = (stats(&pf, 0), stats(&pf, 1), stats(&pf, 2));
    close("x mean", mx, 0.0, 1e-4);
    close("y mean", my, 0.0, 1e-4);
    close("x std", sx, 0.002 * 0.5f64.cos(), 1e-4);
    close("y std", sy, 0.002 * 0.5f64.sin(), 1e-4);
    close("theta mean", mt, 0.5, 1e-4);
    close("theta std", st, 2f64.sqrt() * 0.002, 1e-4);
}

#[test]
fn driving_backwards_is_not_a_half_turn() {
    let mut pf = filter(20_000, 5);
    pf.predict([0.0; 3], [-0.5, 0.0, 0.0]);
    let ((mx, sx), (_, sy), (mt, st)) = (stats(&pf, 0), stats(&pf, 1), stats(&pf, 2));
    close("x mean", mx, -0.5, 0.002);
    close("x std", sx, 0.005f64.sqrt(), 0.003);
    close("y std", sy, 0.5 * 0.002, 1e-4);
    // Eq. 14 taken literally would give rot1 = rot2 = pi and a heading std of 0.25 rad.
    close("theta mean", mt, 0.0, 1e-4);
    close("theta std", st, 2f64.sqrt() * 0.002, 1e-4);
}

fn brute_sq(occ: &[bool], w: usize, x: usize, y: usize) -> f64 {
    occ.iter()
        .enumerate()
        .filter(|(_, &o)| o)
        .map(|(i, _)| {
            let (dx, dy) = ((i % w) as f64 - x as f64, (i / w) as f64 - y as f64);
            dx * dx + dy * dy
        })
        .fold(f64::INFINITY, f64::min)
}

proptest! {
    #[test]
    fn the_distance_transform_is_exact(
        w in 1usize..24, h in 1usize..24, density in 0.0f64..0.3, seed in any::<u64>(),
    ) {
        let mut rng = mbot_actors::localization::Rng::new(seed);
        let occ: Vec<bool> = (0..w * h).map(|_| rng.uniform() < density).collect();
        let cells = occ.iter().map(|&o| if o { 50 } else { -20 }).collect();
        let grid = Grid::from_cells(w, h, 1.0, [0.0, 0.0], cells).unwrap();
        let field = LikelihoodField::from_grid(&SensorConfig::default(), &grid).unwrap();
        for y in 0..h {
            for x in 0..w {
                let want = brute_sq(&occ, w, x, y).sqrt();
                prop_assert_eq!(field.distance_m(x as i64, y as i64), Some(want));
            }
        }
    }

    #[test]
    fn systematic_resampling_draws_floor_or_ceil_of_n_w(
        raw in prop::collection::vec(0.0f64..1.0, 1..40), n in 1usize..200, u in 0.0f64..1.0,
    ) {
        let total: f64 = raw.iter().map(|r| r + 1e-3).sum();
        let w: Vec<f64> = raw.iter().map(|r| (r + 1e-3) / total).collect();
        let mut out = vec![0; n];
        systematic_resample(&w, u, &mut out);
        prop_assert!(out.windows(2).all(|p| p[0] <= p[1]));
        for (i, wi) in w.iter().enumerate() {
            let count = out.iter().filter(|&&j| j == i).count() as f64;
            let want = n as f64 * wi;
            prop_assert!((count - want).abs() < 1.0 + 1e-9, "index {} drawn {} times for n w = {}", i, count, want);
        }
    }
}

#[test]
fn systematic_resampling_gives_known_counts() {
    let counts = |w: &[f64], n: usize, u: f64| {
        let mut out = vec![0; n];
        systematic_resample(w, u, &mut out);
        (0..w.len())
            .map(|i| out.iter().filter(|&&j| j == i).count())
            .collect::<Vec<_>>()
    };
    assert_eq!(counts(&[0.1, 0.2, 0.3, 0.4], 10, 0.5), [1, 2, 3, 4]);
    // n w = [1, 12, 7]; pointers (0.25 + i) / 20.
    assert_eq!(counts(&[0.05, 0.6, 0.35], 20, 0.25), [1, 12, 7]);
    // n w = [0.5, 1.5, 2]: the pointers decide between floor and ceil.
    assert_eq!(counts(&[0.125, 0.375, 0.5], 4, 0.1), [1, 1, 2]);
    assert_eq!(counts(&[0.125, 0.375, 0.5], 4, 0.9), [0, 2, 2]);
}

#[test]
fn resampling_keeps_the_count_and_makes_weights_uniform() {
    let mut pf = filter(500, 6);
    pf.init_at([0.0; 3], [0.3, 0.3, 0.3]);
    let grid = room_grid();
    let field = LikelihoodField::from_grid(&SensorConfig::default(), &grid).unwrap();
    let scan = ring_scan(1.95);
    let report = pf.update(&scan, &field);
    assert_eq!(report.beams_used, 360);
    assert!(report.effective_sample_size < 250.0, "{report:?}");
    assert!(pf.resample_if_needed());
    assert_eq!(pf.particles().len(), 500);
    assert!(pf.weights().iter().all(|&w| w == 1.0 / 500.0));
    assert_eq!(pf.effective_sample_size().round(), 500.0);
    assert!(!pf.resample_if_needed());
    pf.set_particle_count(300).unwrap();
    assert_eq!((pf.particles().len(), pf.weights().len()), (300, 300));
    assert_eq!(
        pf.set_particle_count(501),
        Err(Invalid::new("particles", "must be in 1..=500, got 501"))
    );
}

#[test]
fn the_heading_estimate_is_a_circular_mean() {
    let m = circular_mean([PI - 0.1, -PI + 0.1].into_iter(), &[0.5, 0.5]);
    assert!((m.abs() - PI).abs() < 1e-12, "{m}");
    let m = circular_mean([PI - 0.1, -PI + 0.3].into_iter(), &[0.5, 0.5]);
    assert!((m - (-PI + 0.1)).abs() < 1e-12, "{m}");
    let mut pf = filter(2000, 7);
    pf.init_at([1.0, -1.0, PI], [0.01, 0.01, 0.2]);
    let est = pf.estimate();
    assert!((est[0] - 1.0).abs() < 0.002 && (est[1] + 1.0).abs() < 0.002);
    // An arithmetic mean of angles on both sides of +-pi would be near 0.
    assert!(est[2].abs() > PI - 0.02, "{est:?}");
}

/// A 4 m x 4 m walled room on a 100 x 100 grid of 5 cm centred on (0, 0).
fn room_grid() -> Grid {
    let mut g = Grid::new(100, 100, 0.05, [-2.5, -2.5]);
    for i in 10..90 {
        for (x, y) in [(i, 10), (i, 89), (10, i), (89, i)] {
            g.set(x, y, 100);
        }
    }
    g
}

/// 360 beams, all of range r.
fn ring_scan(r: f32) -> Box<LidarScan> {
    let mut scan = LidarScan::boxed_empty();
    scan.beam_count = 360;
    for i in 0..360 {
        scan.range_m[i] = r;
        scan.angle_rad[i] = (i as f32).to_radians();
    }
    scan
}

#[test]
fn beams_are_subsampled_and_the_count_reported() {
    let grid = room_grid();
    let mut scan = ring_scan(1.0);
    scan.range_m[0] = 0.0; // no return
    scan.range_m[2] = 20.0; // beyond max_range_m
    let run = |stride: usize, max: usize| {
        let mut config = FilterConfig {
            particles: 10,
            ..FilterConfig::default()
        };
        (config.sensor.beam_stride, config.sensor.max_beams) = (stride, max);
        let field = LikelihoodField::from_grid(&config.sensor, &grid).unwrap();
        let mut pf = ParticleFilter::new(config, 1).unwrap();
        pf.update(&scan, &field).beams_used
    };
    assert_eq!(run(1, 2048), 358);
    assert_eq!(run(2, 2048), 178); // even indices, less beams 0 and 2
    assert_eq!(run(1, 90), 90);
    assert_eq!(run(4, 30), 30);
}

#[test]
fn the_table_holds_the_likelihood_field_formula() {
    let grid = room_grid();
    let c = SensorConfig::default();
    let field = LikelihoodField::from_grid(&c, &grid).unwrap();
    let wall = grid.center_of(10, 50);
    let at = |dx: f64| field.log_likelihood_at(wall[0] + dx, wall[1]);
    close("on the wall", at(0.0), (c.z_hit + c.z_rand).ln(), 1e-6);
    let two_cells = (c.z_hit * (-0.5f64).exp() + c.z_rand).ln(); // d = 0.1 m = sigma
    close("two cells off", at(0.1), two_cells, 1e-6);
    let far = (c.z_hit * (-50.0f64).exp() + c.z_rand).ln(); // clamped at 1 m
    close("room centre", field.log_likelihood_at(0.0, 0.0), far, 1e-6);
    close("off the map", field.log_likelihood_at(40.0, 0.0), far, 1e-6);
}

#[test]
fn end_points_below_and_left_of_the_map_score_as_off_the_map_on_32_bit_too() {
    // A row index below the map is a huge unsigned number; times the width it wrapped
    // around on the 32-bit board (a panic in a debug build, some other cell's value in a
    // release build).
    let grid = room_grid();
    let c = SensorConfig::default();
    let field = LikelihoodField::from_grid(&c, &grid).unwrap();
    let far = (c.z_hit * (-50.0f64).exp() + c.z_rand).ln();
    for (x, y) in [
        (0.0, -40.0),
        (-40.0, 0.0),
        (-40.0, -40.0),
        (3.0, -7.5),
        (0.0, 40.0),
    ] {
        close(
            "below or left of the map",
            field.log_likelihood_at(x, y),
            far,
            1e-6,
        );
    }
}

#[test]
fn the_config_has_defaults_and_refuses_unknown_keys() {
    use serde::de::value::{Error, MapDeserializer};
    let de = |pairs: Vec<(&'static str, u64)>| {
        FilterConfig::deserialize(MapDeserializer::<_, Error>::new(pairs.into_iter()))
    };
    let c = de(vec![("particles", 300), ("threads", 2)]).unwrap();
    assert_eq!((c.particles, c.threads, c.capacity()), (300, 2, 300));
    assert_eq!((c.action.k1, c.action.k2), (0.01, 0.01));
    assert_eq!(c.resample_ess_fraction, 0.5);
    assert!(de(vec![("particle", 300)]).is_err());
    let bad = FilterConfig {
        particles: 0,
        ..FilterConfig::default()
    };
    assert!(ParticleFilter::new(bad, 1).is_err());
}

fn run_filter(threads: usize, seed: u64) -> (ParticleFilter, usize) {
    let config = FilterConfig {
        particles: 3001,
        threads,
        parallel_min_particles: 0,
        ..FilterConfig::default()
    };
    let field = LikelihoodField::from_grid(&config.sensor, &room_grid()).unwrap();
    let mut pf = ParticleFilter::new(config, seed).unwrap();
    pf.init_at([0.1, -0.1, 0.2], [0.2, 0.2, 0.2]);
    let scan = ring_scan(1.95);
    let mut resampled = 0;
    for i in 0..5 {
        let x = i as f64 * 0.05;
        pf.predict([x, 0.0, 0.1 * x], [x + 0.05, 0.01, 0.1 * x + 0.02]);
        pf.update(&scan, &field);
        resampled += usize::from(pf.resample_if_needed());
    }
    (pf, resampled)
}

fn bits((pf, _): &(ParticleFilter, usize)) -> Vec<u64> {
    let p = pf.particles().iter().flatten();
    p.chain(pf.log_weights()).map(|v| v.to_bits()).collect()
}

#[test]
fn the_same_seed_gives_bit_identical_particles_for_any_thread_count() {
    let run = run_filter(1, 9);
    assert!(run.1 >= 2, "resampled {} times", run.1);
    let one = bits(&run);
    assert_eq!(one, bits(&run_filter(1, 9)));
    assert_eq!(one, bits(&run_filter(2, 9)));
    assert_eq!(one, bits(&run_filter(3, 9)));
    assert_ne!(one, bits(&run_filter(1, 10)));
}
