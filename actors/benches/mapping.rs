//! How long one 360-beam scan of a realistic room takes to integrate into a 200 x 200 map at
//! 0.05 m (the target is under 0.1 ms). Run with `cargo bench -p mbot-actors --bench mapping`.
//!
//! The room is 8 m x 6 m with a table-sized box 0.5 m from the robot, so ranges run from
//! 0.5 m to about 5.5 m; a few beams are dropouts (range 0). Three cases: standing still (the
//! beam directions come from the cache), turning at 2 rad/s while driving at 0.5 m/s (one
//! `sin_cos` per beam for the moving-scan correction), and beam angles that change every
//! scan (the cache refilled each time). Each case is timed scan by scan; medians are printed.

use mbot_actors::mapping::{Mapper, MapperConfig, TimedPose};
use mbot_runtime::msg::LidarScan;
use mbot_runtime::stats::percentile;
use std::f64::consts::TAU;
use std::hint::black_box;
use std::time::Instant;

const BEAMS: usize = 360;
const RUNS: usize = 5_000;

/// Distance from (x, y) along `angle` to the first of the room's walls and the box.
fn range(x: f64, y: f64, angle: f64) -> f64 {
    let (s, c) = angle.sin_cos();
    let mut t = f64::INFINITY;
    // Walls of [-4, 4] x [-3, 3], seen from inside.
    if c.abs() > 1e-12 {
        t = t.min((c.signum() * 4.0 - x) / c);
    }
    if s.abs() > 1e-12 {
        t = t.min((s.signum() * 3.0 - y) / s);
    }
    // The box [0.8, 1.4] x [-0.6, 0.2], seen from outside (slab method).
    let (lo, hi) = ([0.8, -0.6], [1.4, 0.2]);
    let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
    for (p, d, lo, hi) in [(x, c, lo[0], hi[0]), (y, s, lo[1], hi[1])] {
        if d.abs() < 1e-12 {
            if p < lo || p > hi {
                t1 = -1.0;
            }
        } else {
            let (a, b) = ((lo - p) / d, (hi - p) / d);
            t0 = t0.max(a.min(b));
            t1 = t1.min(a.max(b));
        }
    }
    if t0 <= t1 {
        t = t.min(t0);
    }
    t
}

fn room_scan(before: TimedPose, after: TimedPose, phase: f64) -> Box<LidarScan> {
    let mut s = LidarScan::boxed_empty();
    s.beam_count = BEAMS as u32;
    s.stamp_ns = before.stamp_ns;
    let period = after.stamp_ns - before.stamp_ns;
    for i in 0..BEAMS {
        let offset = (i as u64 * period / BEAMS as u64) as u32;
        let p = before.interpolate(&after, before.stamp_ns + u64::from(offset));
        let angle = phase + i as f64 * TAU / BEAMS as f64;
        s.angle_rad[i] = angle as f32;
        s.time_offset_ns[i] = offset;
        s.range_m[i] = if i % 61 == 7 {
            0.0
        } else {
            range(p.x_m, p.y_m, p.theta_rad + angle) as f32
        };
    }
    s
}

fn median_us(mut samples: Vec<f64>) -> (f64, f64, f64) {
    samples.sort_by(f64::total_cmp);
    let at = |q: f64| percentile(&samples, q).unwrap_or(f64::NAN);
    (at(0.5), at(0.9), at(0.0))
}

fn main() {
    let before = TimedPose::new(0, 0.3, -0.1, 0.2);
    let still = TimedPose {
        stamp_ns: 125_000_000,
        ..before
    };
    // 8 Hz scans: 0.125 s of 0.5 m/s and 2 rad/s.
    let moving = TimedPose::new(
        125_000_000,
        0.3 + 0.0625 * 0.2f64.cos(),
        -0.1 + 0.0625 * 0.2f64.sin(),
        0.45,
    );
    let scans = [
        room_scan(before, still, 0.0),
        room_scan(before, still, 0.001),
    ];
    let (min, max) = scans[0].range_m[..BEAMS]
        .iter()
        .filter(|&&r| r > 0.0)
        .fold((f32::MAX, 0.0f32), |(a, b), &r| (a.min(r), b.max(r)));
    // Cells the standing scan's rays cross, end cells included.
    let grid = Mapper::new(MapperConfig::default()).unwrap().new_grid();
    let (x0, y0) = grid.cell_of(before.x_m, before.y_m);
    let cells: i64 = (0..BEAMS)
        .filter(|&i| scans[0].range_m[i] > 0.0)
        .map(|i| {
            let (a, r) = (
                before.theta_rad + f64::from(scans[0].angle_rad[i]),
                f64::from(scans[0].range_m[i]),
            );
            let (x1, y1) = grid.cell_of(before.x_m + r * a.cos(), before.y_m + r * a.sin());
            (x1 - x0).abs().max((y1 - y0).abs()) + 1
        })
        .sum();
    println!("mapping: {BEAMS} beams, ranges {min:.2}-{max:.2} m, into 200 x 200 cells of 0.05 m; {RUNS} runs each");
    let mut mapper = Mapper::new(MapperConfig::default()).unwrap();
    let moving_scan = room_scan(before, moving, 0.0);
    let cases: [(&str, &LidarScan, TimedPose, bool); 3] = [
        ("standing still", &scans[0], still, false),
        (
            "turning 2 rad/s, driving 0.5 m/s",
            &moving_scan,
            moving,
            false,
        ),
        ("beam angles changing every scan", &scans[0], still, true),
    ];
    let mut worst = 0.0f64;
    for (name, scan, after, alternate) in cases {
        let mut grid = mapper.new_grid();
        let mut samples = Vec::with_capacity(RUNS);
        for run in 0..RUNS + 100 {
            let s = if alternate && run % 2 == 1 {
                &scans[1]
            } else {
                scan
            };
            let t = Instant::now();
            let stats = mapper.integrate(black_box(&mut grid), black_box(s), before, after);
            let us = t.elapsed().as_secs_f64() * 1e6;
            black_box(stats);
            if run >= 100 {
                samples.push(us);
            }
        }
        let (median, p90, min) = median_us(samples);
        worst = worst.max(median);
        println!("  {name:34} median {median:7.2} us   p90 {p90:7.2} us   min {min:7.2} us");
        if name == "standing still" {
            println!(
                "  ({cells} cells a scan: {:.2} ns a cell)",
                median * 1e3 / cells as f64
            );
        }
    }
    let verdict = if worst < 100.0 { "under" } else { "OVER" };
    println!("slowest median {worst:.2} us: {verdict} the 100 us target");
}
