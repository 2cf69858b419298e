//! Monte-Carlo localization timings on a synthetic room (200 x 200 cells of 5 cm), all 360
//! beams of a scan ray cast from the true pose, std::time, medians of repeated runs.
//!
//! `cargo bench -p mbot-actors --bench localization`
//!
//! One update is the action model (`predict`), the sensor model (`update`) and resampling;
//! resampling is forced every time here (it normally runs only when the effective sample
//! size drops below N/2), so the figures are an upper bound. Also timed: the likelihood
//! field's `update_from` on 200 x 200 and 400 x 400 grids.

use mbot_actors::localization::{FilterConfig, LikelihoodField, ParticleFilter, SensorModel};
use mbot_maps::Grid;
use mbot_runtime::msg::LidarScan;
use mbot_runtime::stats::percentile;
use std::hint::black_box;
use std::time::{Duration, Instant};

/// A walled room with a few boxes, on a `cells` x `cells` grid of 5 cm centred on (0, 0).
fn room(cells: usize) -> Grid {
    let half = cells as f64 * 0.025;
    let mut g = Grid::new(cells, cells, 0.05, [-half, -half]);
    let mut fill = |x0: f64, y0: f64, x1: f64, y1: f64| {
        let (a, b) = (g.cell_of(x0, y0), g.cell_of(x1, y1));
        for cy in a.1..=b.1 {
            for cx in a.0..=b.0 {
                g.set(cx, cy, 100);
            }
        }
    };
    let (w, h) = (half - 1.0, half - 2.0);
    fill(-w, -h, w, -h + 0.05);
    fill(-w, h - 0.05, w, h);
    fill(-w, -h, -w + 0.05, h);
    fill(w - 0.05, -h, w, h);
    fill(1.0, 0.5, 1.6, 1.2);
    fill(-2.0, -1.5, -1.2, -1.0);
    fill(-0.5, 1.8, 0.2, 2.2);
    g
}

/// A 360-beam scan from `pose`, by marching each ray in 5 mm steps.
fn cast(grid: &Grid, pose: [f64; 3]) -> Box<LidarScan> {
    let mut scan = LidarScan::boxed_empty();
    scan.beam_count = 360;
    for i in 0..360 {
        let a = (i as f64).to_radians() - std::f64::consts::PI;
        let (s, c) = (pose[2] + a).sin_cos();
        let mut r = 0.0;
        while r < 12.0 {
            let (cx, cy) = grid.cell_of(pose[0] + r * c, pose[1] + r * s);
            if grid.get(cx, cy).is_none_or(|v| v > 0) {
                break;
            }
            r += 0.005;
        }
        scan.range_m[i] = if r < 12.0 { r as f32 } else { 0.0 };
        scan.angle_rad[i] = a as f32;
    }
    scan
}

fn quantiles(mut t: Vec<Duration>) -> (f64, f64) {
    t.sort();
    let ms = |d: Duration| d.as_secs_f64() * 1e3;
    let at = |q| percentile(&t, q).map_or(f64::NAN, ms);
    (at(0.5), at(0.99))
}

fn bench_filter(n: usize, threads: usize, model: SensorModel, grid: &Grid, scan: &LidarScan) {
    let mut config = FilterConfig {
        particles: n,
        threads,
        ..FilterConfig::default()
    };
    config.sensor.model = model;
    let field = LikelihoodField::from_grid(&config.sensor, grid).unwrap();
    let mut pf = ParticleFilter::new(config, 1).unwrap();
    let truth = [0.3, -0.2, 0.4];
    pf.init_at(truth, [0.05, 0.05, 0.03]);
    let runs = if n >= 10_000 { 150 } else { 400 };
    let (mut total, mut phases) = (Vec::new(), [Vec::new(), Vec::new(), Vec::new()]);
    let mut beams = 0;
    for i in 0..runs + 20 {
        // Back and forth along the heading, so the particles stay around the scan's pose.
        let d = if i % 2 == 0 { 0.02 } else { -0.02 };
        let (before, after) = ([0.0, 0.0, 0.0], [d, 0.0, 0.005]);
        let t0 = Instant::now();
        pf.predict(before, after);
        let t1 = Instant::now();
        beams = black_box(pf.update(scan, &field)).beams_used;
        let t2 = Instant::now();
        pf.set_particle_count(n).unwrap(); // a forced systematic resample
        let t3 = Instant::now();
        if i >= 20 {
            total.push(t3 - t0);
            for (p, d) in phases.iter_mut().zip([t1 - t0, t2 - t1, t3 - t2]) {
                p.push(d);
            }
        }
        black_box(pf.estimate());
    }
    let (med, p99) = quantiles(total);
    let [a, s, r] = phases.map(|p| quantiles(p).0);
    println!(
        "{n:>6} {threads:>7} {:>9} {beams:>5} {med:>9.3} {p99:>9.3} {a:>8.3} {s:>8.3} {r:>8.3}",
        match model {
            SensorModel::LikelihoodField => "field",
            SensorModel::EndPoint => "end_pt",
        }
    );
}

fn main() {
    let grid = room(200);
    let scan = cast(&grid, [0.3, -0.2, 0.4]);
    println!("particle filter update, 200x200 map, synthetic room scan (ms)");
    println!(
        "{:>6} {:>7} {:>9} {:>5} {:>9} {:>9} {:>8} {:>8} {:>8}",
        "N", "threads", "model", "beams", "median", "p99", "action", "sensor", "resample"
    );
    for n in [100, 300, 500, 1000, 10_000] {
        bench_filter(n, 1, SensorModel::LikelihoodField, &grid, &scan);
    }
    for n in [1000, 10_000] {
        bench_filter(n, 2, SensorModel::LikelihoodField, &grid, &scan);
    }
    for n in [1000, 10_000] {
        bench_filter(n, 1, SensorModel::EndPoint, &grid, &scan);
    }
    println!("\nlikelihood field update_from (ms)");
    println!("{:>9} {:>9} {:>9}", "grid", "median", "p99");
    for cells in [200, 400] {
        let g = room(cells);
        let config = FilterConfig::default().sensor;
        let mut field = LikelihoodField::from_grid(&config, &g).unwrap();
        let times = (0..100)
            .map(|_| {
                let t = Instant::now();
                field.update_from(black_box(&g));
                t.elapsed()
            })
            .collect();
        let (med, p99) = quantiles(times);
        println!("{:>9} {med:>9.3} {p99:>9.3}", format!("{cells}x{cells}"));
    }
}
