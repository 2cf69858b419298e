//! `mbot bench map-memory`: the resident memory of the daemon with SLAM on a building's
//! floor. A hall `--side-m` metres square (pillars every 6 m, `drivers::sim::generated::hall`)
//! is saved as a map_server world; the daemon runs `--schedule` (SLAM's) in lockstep in its
//! own process, its robot driving a square of side 36 m round the hall's middle, its map
//! growing from the mapper's start grid as it goes. The bench samples the daemon's
//! /proc/PID/status and takes the map's tiles from the bus, like any monitor, to say how large
//! a map the figure is for.

use anyhow::{bail, Context};
use clap::Args;
use mbot_actors::mapping::MapInbox;
use mbot_runtime::bus::{Bus, Transport};
use mbot_runtime::rt::{process_memory, ProcessMemory};
use mbot_runtime::topics;
use serde_json::json;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[derive(Debug, Args)]
pub struct MapMemoryArgs {
    /// Side of the hall, metres (at least 40: the robot's square is 36 m).
    #[arg(long, default_value_t = 50.0, allow_hyphen_values = true, value_parser = crate::cli::values::length_m)]
    pub side_m: f64,
    /// Laps of the square (one takes 580 simulated seconds).
    #[arg(long, default_value_t = 1, allow_hyphen_values = true, value_parser = crate::cli::values::count(1, 20))]
    pub laps: usize,
    /// The daemon's schedule; its SLAM, driver and twist pattern are set for the hall.
    #[arg(long, default_value = "schedules/slam.toml")]
    pub schedule: PathBuf,
    /// Run the daemon in real time, as on the robot (its schedule's `lock_memory` then
    /// locks every page it maps), rather than in lockstep (only what it touches).
    #[arg(long)]
    pub real_time: bool,
    /// Seed of the hall's pillars and of the run.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Where the hall, the schedule and the daemon's log go.
    #[arg(long, default_value = "bench-map-memory")]
    pub out: PathBuf,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// One side at 0.25 m/s, then a quarter turn, four times a lap.
const SIDE_S: f64 = 144.0;
const LAP_S: f64 = 4.0 * (SIDE_S + 1.0);

/// `schedule` set for the hall at `world`: the robot starting at its square's south-west
/// corner, driving it; SLAM's map starting at the mapper's grid and growing.
fn schedule_for(schedule: &str, world: &str) -> anyhow::Result<String> {
    let mut doc: toml::Table = toml::from_str(schedule)?;
    let params = doc
        .entry("params")
        .or_insert_with(|| toml::Table::new().into())
        .as_table_mut()
        .context("`params` is not a table")?;
    let driver = table(params, "driver_read")?;
    driver.insert("world".into(), world.into());
    driver.insert(
        "start_pose".into(),
        toml::Value::Array(vec![(-18.0).into(), (-18.0).into(), 0.0.into()]),
    );
    let segment = |v: f64, w: f64, s: f64| toml::Value::Array(vec![v.into(), w.into(), s.into()]);
    table(params, "twist_pattern")?.insert(
        "segments".into(),
        toml::Value::Array(vec![
            segment(0.25, 0.0, SIDE_S),
            segment(0.0, std::f64::consts::FRAC_PI_2, 1.0),
        ]),
    );
    if !params.contains_key("slam") {
        bail!("the schedule runs no slam actor (no `params.slam`)");
    }
    Ok(toml::to_string(&doc)?)
}

/// `params.<name>`, made when missing.
fn table<'a>(params: &'a mut toml::Table, name: &str) -> anyhow::Result<&'a mut toml::Table> {
    params
        .entry(name)
        .or_insert_with(|| toml::Table::new().into())
        .as_table_mut()
        .with_context(|| format!("`params.{name}` is not a table"))
}

/// Peak and breakdown of the daemon's memory while it runs, and the map it published.
struct Sampled {
    peak: ProcessMemory,
    map_cells: [usize; 2],
    map_m: [f64; 2],
    wall_s: f64,
}

fn sample(args: &MapMemoryArgs, schedule: &PathBuf, robot: &str) -> anyhow::Result<Sampled> {
    let log = args.out.join("daemon.log");
    let duration_s = LAP_S * args.laps as f64;
    let mut daemon = Command::new(std::env::current_exe()?);
    daemon.arg("daemon");
    if !args.real_time {
        daemon.arg("--lockstep");
    }
    let mut child = daemon
        .arg("--schedule")
        .arg(schedule)
        .args(["--duration-s", &duration_s.to_string()])
        .args(["--seed", &args.seed.to_string(), "--robot-name", robot])
        .env("MBOT_LOG", "warn")
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&log)?)
        .spawn()?;
    let bus = Bus::new(Transport::Ipc, robot, "bench-map-memory")?;
    let wall = Instant::now();
    let mut tiles = None;
    let mut inbox = MapInbox::new();
    let mut peak = ProcessMemory::default();
    while child.try_wait()?.is_none() {
        if let Some(m) = process_memory(Some(child.id())) {
            if m.rss_bytes >= peak.rss_bytes {
                peak = ProcessMemory {
                    peak_bytes: m.peak_bytes.max(peak.peak_bytes),
                    ..m
                };
            }
            peak.peak_bytes = peak.peak_bytes.max(m.peak_bytes);
        }
        // The topic exists once the daemon's SLAM has made its publisher.
        if tiles.is_none() {
            tiles = bus.subscriber(topics::MAP).ok();
        }
        if let Some(t) = &tiles {
            inbox.drain(t)?;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let status = child.wait()?;
    if !status.success() {
        let text = std::fs::read_to_string(&log).unwrap_or_default();
        bail!("the daemon failed ({status}): {}", text.trim());
    }
    let map = inbox
        .partial()
        .context("the daemon published no map tile")?;
    let res = map.resolution_m();
    Ok(Sampled {
        peak,
        map_cells: [map.width(), map.height()],
        map_m: [map.width() as f64 * res, map.height() as f64 * res],
        wall_s: wall.elapsed().as_secs_f64(),
    })
}

pub fn run(args: &MapMemoryArgs) -> anyhow::Result<()> {
    if !(40.0..=200.0).contains(&args.side_m) {
        bail!(
            "--side-m {}: the hall must hold the robot's 36 m square, 40 to 200 m",
            args.side_m
        );
    }
    std::fs::create_dir_all(&args.out)?;
    let hall = mbot_drivers::sim::generated::hall(args.side_m, args.seed);
    let world = args.out.join("hall.yaml");
    mbot_maps::map_server::save(&hall, &world)
        .with_context(|| format!("saving {}", world.display()))?;
    let text = std::fs::read_to_string(&args.schedule)
        .with_context(|| format!("{}: cannot read", args.schedule.display()))?;
    let world_path = std::fs::canonicalize(&world)?;
    let schedule = args.out.join("schedule.toml");
    std::fs::write(
        &schedule,
        schedule_for(&text, &world_path.display().to_string())
            .with_context(|| args.schedule.display().to_string())?,
    )?;
    let robot = format!("map-memory-{}", std::process::id());
    let s = sample(args, &schedule, &robot)?;
    let mb = |b: u64| b as f64 / 1048576.0;
    if args.json {
        println!(
            "{}",
            json!({
                "side_m": args.side_m,
                "laps": args.laps,
                "seed": args.seed,
                "real_time": args.real_time,
                "peak_rss_mb": mb(s.peak.peak_bytes),
                "at_peak": {
                    "rss_mb": mb(s.peak.rss_bytes),
                    "pss_mb": mb(s.peak.pss_bytes),
                    "anon_mb": mb(s.peak.anon_bytes),
                    "file_mb": mb(s.peak.file_bytes),
                    "shmem_mb": mb(s.peak.shmem_bytes),
                },
                "map_cells": s.map_cells,
                "map_m": s.map_m,
                "wall_s": s.wall_s,
            })
        );
    } else {
        println!(
            "daemon peak RSS {:.1} MB (at the peak: {:.1} MB own, {:.1} MB of its files, {:.1} MB shared memory; \
             {:.1} MB with each page once), map {} x {} cells ({:.1} m x {:.1} m), {:.0} s",
            mb(s.peak.peak_bytes),
            mb(s.peak.anon_bytes),
            mb(s.peak.file_bytes),
            mb(s.peak.shmem_bytes),
            mb(s.peak.pss_bytes),
            s.map_cells[0],
            s.map_cells[1],
            s.map_m[0],
            s.map_m[1],
            s.wall_s
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_schedule_is_set_for_the_hall_and_one_without_slam_is_refused() {
        let text = std::fs::read_to_string("schedules/slam.toml").unwrap();
        let out: toml::Table =
            toml::from_str(&schedule_for(&text, "/h/hall.yaml").unwrap()).unwrap();
        let p = &out["params"];
        assert_eq!(p["driver_read"]["world"].as_str(), Some("/h/hall.yaml"));
        assert_eq!(p["driver_read"]["start_pose"][0].as_float(), Some(-18.0));
        assert_eq!(
            p["twist_pattern"]["segments"][0][2].as_float(),
            Some(SIDE_S)
        );
        // The rest of the schedule is kept.
        assert_eq!(out["executor"].as_array().unwrap().len(), 3);
        let err = schedule_for("name = \"x\"", "/h.yaml").unwrap_err();
        assert!(err.to_string().contains("no slam actor"), "{err}");
    }
}
