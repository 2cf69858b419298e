//! `mbot bench pf`: the particle filter's update (action model, sensor model, resampling)
//! on the real scans of a course log against the course's map of that arena, for the seed's
//! particle counts (Table V) and 10000, with every beam of every scan.

use anyhow::Context;
use clap::Args;
use mbot_actors::localization::{FilterConfig, LikelihoodField, ParticleFilter};
use mbot_drivers::lcm_log::{fill_scan, resolve_log_path, LogSource, Message};
use mbot_maps::{course_map, Grid};
use mbot_runtime::clock::monotonic_ns;
use mbot_runtime::msg::LidarScan;
use mbot_runtime::stats::percentile;
use serde_json::json;
use std::path::PathBuf;

#[derive(Debug, Args)]
pub struct PfArgs {
    #[arg(
        long,
        default_value = "$MBOT_DATA/lcm/logs/sweep_drive_square_10mx10m_5cm.log"
    )]
    pub log: PathBuf,
    /// The arena's map (the course's `.map` grid).
    #[arg(
        long,
        default_value = "$MBOT_DATA/lcm/maps/sweep_drive_square_10mx10m_5cm.map"
    )]
    pub map: PathBuf,
    /// Passes over the log's scans per particle count.
    #[arg(long, default_value_t = 3, allow_hyphen_values = true, value_parser = crate::cli::values::count(1, crate::cli::values::MAX_REPEATS))]
    pub repeats: usize,
    #[arg(long)]
    pub json: bool,
}

const COUNTS: [usize; 5] = [100, 300, 500, 1000, 10_000];

/// Each scan with the log's odometry at it.
fn scans_with_odometry(source: &LogSource) -> Vec<(Box<LidarScan>, [f64; 3])> {
    let mut odometry = [0.0; 3];
    let mut out = Vec::new();
    for m in source.iter() {
        match (m.channel, m.message) {
            ("ODOMETRY", Message::Pose(p)) => odometry = [p.x.into(), p.y.into(), p.theta.into()],
            ("LIDAR", Message::Lidar(view)) => {
                let mut scan = LidarScan::boxed_empty();
                fill_scan(&view, m.offset_ns, &mut scan);
                out.push((scan, odometry));
            }
            _ => {}
        }
    }
    out
}

/// One particle count's figures: beams used per scan and the update's mean, p99 and
/// median in milliseconds.
struct Row {
    particles: usize,
    beams: usize,
    mean_ms: f64,
    p99_ms: f64,
    median_ms: f64,
}

pub fn run(args: &PfArgs) -> anyhow::Result<()> {
    let log = resolve_log_path(&args.log);
    let source = LogSource::open(&log).with_context(|| format!("reading {}", log.display()))?;
    let grid = course_map::load(&resolve_log_path(&args.map))?;
    let scans = scans_with_odometry(&source);
    anyhow::ensure!(scans.len() > 1, "{}: no LIDAR scans", log.display());
    let beams = scans
        .iter()
        .map(|(s, _)| s.beam_count as usize)
        .sum::<usize>()
        / scans.len();
    let mut rows = Vec::new();
    for &n in &COUNTS {
        rows.push(time_filter(n, &scans, &grid, args.repeats)?);
    }
    if args.json {
        let v: Vec<_> = rows
            .iter()
            .map(|r| json!({"particles": r.particles, "beams": r.beams, "mean_ms": r.mean_ms, "p99_ms": r.p99_ms, "median_ms": r.median_ms}))
            .collect();
        println!("{}", serde_json::Value::Array(v));
    } else {
        println!(
            "{}: {} scans, about {beams} beams each; map {}",
            log.display(),
            scans.len(),
            args.map.display()
        );
        println!(
            "{:>9} {:>6} {:>9} {:>9} {:>9}",
            "particles", "beams", "mean_ms", "median_ms", "p99_ms"
        );
        for r in rows {
            println!(
                "{:>9} {:>6} {:>9.3} {:>9.3} {:>9.3}",
                r.particles, r.beams, r.mean_ms, r.median_ms, r.p99_ms
            );
        }
    }
    Ok(())
}

/// `repeats` passes of a filter of `particles` over the scans, each update timed.
fn time_filter(
    particles: usize,
    scans: &[(Box<LidarScan>, [f64; 3])],
    grid: &Grid,
    repeats: usize,
) -> anyhow::Result<Row> {
    let config = FilterConfig {
        particles,
        ..FilterConfig::default()
    };
    let field = LikelihoodField::from_grid(&config.sensor, grid)?;
    let mut filter = ParticleFilter::new(config, 1)?;
    let mut times_ms = Vec::with_capacity(scans.len() * repeats);
    let mut beams_used = 0;
    for _ in 0..repeats.max(1) {
        filter.init_at(scans[0].1, [0.05, 0.05, 0.05]);
        for pair in scans.windows(2) {
            let (before, (scan, after)) = (pair[0].1, (&pair[1].0, pair[1].1));
            let t0 = monotonic_ns();
            filter.predict(before, after);
            beams_used = filter.update(scan, &field).beams_used;
            filter.resample_if_needed();
            times_ms.push((monotonic_ns() - t0) as f64 * 1e-6);
        }
    }
    times_ms.sort_by(f64::total_cmp);
    let mean = times_ms.iter().sum::<f64>() / times_ms.len() as f64;
    Ok(Row {
        particles,
        beams: beams_used,
        mean_ms: mean,
        p99_ms: percentile(&times_ms, 0.99).unwrap_or(f64::NAN),
        median_ms: percentile(&times_ms, 0.5).unwrap_or(f64::NAN),
    })
}
