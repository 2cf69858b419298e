//! `mbot slam --log` on the staff's square log: SLAM through the real actor in lockstep,
//! scored against the motion-capture ground truth beside the course's own SLAM_POSE.

mod common;

use mbot_testkit::temp_dir;
use mbot_testkit::Picture;
// The pictures' colours, as the scenarios draw them.
use mbot_scenarios::pictures::{COURSE_RGB, ESTIMATE_RGB, ODOMETRY_RGB, TRUTH_RGB};
use std::path::Path;
use std::process::Output;

fn slam(log: &Path, prefix: &Path, extra: &[&str]) -> Output {
    common::mbot_command()
        .args([
            "slam",
            "--log",
            log.to_str().unwrap(),
            "--json",
            "--map-out",
        ])
        .arg(prefix)
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn slam_on_the_staff_square_log_tracks_within_5_cm_and_beats_the_course_on_every_axis() {
    let dir = temp_dir("square");
    let prefix = dir.join("map");
    let out = slam(&common::square_log(), &prefix, &[]);
    let r = common::json_of(&out);
    let f = |k: &str| r[k].as_f64().unwrap_or_else(|| panic!("{k} in {r}"));
    // 125 scans in the log; the first one builds the map.
    assert!(r["scans"].as_u64().unwrap() >= 120, "{r}");
    assert!(r["scored_poses"].as_u64().unwrap() >= 90, "{r}");
    assert!(f("rmse_x") <= 0.05 && f("rmse_y") <= 0.05, "{r}");
    for axis in ["x", "y", "theta"] {
        let (ours, course) = (
            f(&format!("rmse_{axis}")),
            f(&format!("course_rmse_{axis}")),
        );
        assert!(ours < course, "{axis}: ours {ours}, course {course}: {r}");
    }
    // The scans were stamped when a rotation ended, so their beams were spread over it.
    assert!(f("clock_offset_s") < -0.3, "{r}");
    // The map and its picture were written, and the map loads back.
    for ext in ["yaml", "pgm", "png"] {
        assert!(prefix.with_extension(ext).is_file(), "{ext} missing");
    }
    let grid = mbot_maps::map_server::load(&prefix.with_extension("yaml")).unwrap();
    // The course's 200 x 200 grid, grown by whole 64-cell tiles where the LIDAR saw past it.
    for side in [grid.width(), grid.height()] {
        assert!(side >= 200 && (side - 200) % 64 == 0, "{side}");
    }
    assert!(
        grid.cells().iter().filter(|&&c| c > 0).count() > 300,
        "walls were mapped"
    );
    // The map with both paths at 3 pixels a cell, and the error over time of ours, the
    // course's SLAM and the log's odometry, position (upper panel) and heading (lower).
    let (map_png, error_png) = (prefix.with_extension("png"), dir.join("map-error.png"));
    let names = [&map_png, &error_png].map(|p| p.display().to_string());
    assert_eq!(r["pictures"], serde_json::json!(names), "{r}");
    let map = Picture::read(&map_png);
    assert_eq!(
        (map.width, map.height),
        (3 * grid.width() as u32, 3 * grid.height() as u32)
    );
    assert!(map.count(TRUTH_RGB) > 100 && map.count(ESTIMATE_RGB) > 100);
    let errors = Picture::read(&error_png);
    assert_eq!((errors.width, errors.height), (900, 600));
    for half in [0..300, 300..600] {
        for rgb in [ESTIMATE_RGB, COURSE_RGB, ODOMETRY_RGB] {
            assert!(
                errors.count_in_rows(rgb, half.clone()) > 100,
                "{rgb:?} {half:?}"
            );
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_truncated_log_is_refused_with_its_byte_offset_and_writes_no_map() {
    let bytes = std::fs::read(common::square_log()).unwrap();
    let dir = temp_dir("cut");
    let cut = dir.join("cut.log");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let prefix = dir.join("map");
    let out = slam(&cut, &prefix, &[]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("byte"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    for ext in ["yaml", "pgm", "png"] {
        assert!(!prefix.with_extension(ext).exists(), "{ext} written");
    }
    assert!(!dir.join("map-error.png").exists(), "error picture written");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_log_without_ground_truth_is_still_mapped_and_its_trajectory_written() {
    use mbot_drivers::lcm_log::{reader::write_event, LogReader};
    let dir = temp_dir("square-no-truth");
    let bytes = std::fs::read(common::square_log()).unwrap();
    let mut copy = Vec::new();
    for e in LogReader::new(&bytes).map(Result::unwrap) {
        if e.channel != "TRUE_POSE" {
            write_event(&mut copy, e.number, e.utime_us, e.channel, e.data);
        }
    }
    let log = dir.join("no-truth.log");
    std::fs::write(&log, copy).unwrap();
    let prefix = dir.join("map");
    let r = common::json_of(&slam(&log, &prefix, &[]));
    assert_eq!(r["format"], "lcm", "{r}");
    assert_eq!(
        r["score_missing"], "the log has no TRUE_POSE to score against",
        "{r}"
    );
    assert!(
        r["rmse_x"].is_null() && r["clock_offset_s"].is_null(),
        "{r}"
    );
    assert!(r["scans"].as_u64().unwrap() >= 120, "{r}");
    for ext in ["yaml", "pgm", "png", "tum"] {
        assert!(prefix.with_extension(ext).is_file(), "{ext} missing: {r}");
    }
    let tum = std::fs::read_to_string(prefix.with_extension("tum")).unwrap();
    assert_eq!(
        tum.lines().count() as u64,
        r["scans"].as_u64().unwrap(),
        "{r}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_robot_clock_running_10_percent_slow_is_fitted_and_the_log_scored() {
    use mbot_drivers::lcm_log::{reader::write_event, LogReader};
    // Every robot message's own time (and each scan's beam times) counts 0.9 s for each
    // second of the motion capture's; the logger's times and TRUE_POSE keep the true clock.
    let dir = temp_dir("square-slow-clock");
    let bytes = std::fs::read(common::square_log()).unwrap();
    let events: Vec<_> = LogReader::new(&bytes).map(Result::unwrap).collect();
    let u0 = events[0].utime_us;
    let warp = |u: i64| u0 + ((u - u0) as f64 * 0.9).round() as i64;
    let mut copy = Vec::new();
    for e in &events {
        let mut data = e.data.to_vec();
        let robot = [
            "LIDAR",
            "ODOMETRY",
            "MBOT_IMU",
            "MBOT_ENCODERS",
            "SLAM_POSE",
        ];
        if robot.contains(&e.channel) {
            let at = |d: &[u8], i: usize| i64::from_be_bytes(d[i..i + 8].try_into().unwrap());
            let own = at(&data, 8);
            data[8..16].copy_from_slice(&warp(own).to_be_bytes());
            if e.channel == "LIDAR" {
                // lidar_t: utime, num_ranges, ranges, thetas, then the beam times.
                let n = i32::from_be_bytes(data[16..20].try_into().unwrap()) as usize;
                for k in 0..n {
                    let i = 20 + 8 * n + 8 * k;
                    let t = at(&data, i);
                    data[i..i + 8].copy_from_slice(&warp(t).to_be_bytes());
                }
            }
        }
        write_event(&mut copy, e.number, e.utime_us, e.channel, &data);
    }
    let log = dir.join("slow-clock.log");
    std::fs::write(&log, copy).unwrap();
    let r = common::json_of(&slam(&log, &dir.join("map"), &[]));
    let f = |k: &str| r[k].as_f64().unwrap_or_else(|| panic!("{k} in {r}"));
    // The fit lands near 0.9 (0.937 with an offset of -1.0 s matches SLAM's headings best
    // on this 25 s log); at rate 1 the best offset scores 0.45 m.
    assert!((0.88..=0.95).contains(&f("clock_rate")), "{r}");
    // Scored nearly as well as on the true clock (0.044 m and 0.035 m there).
    assert!(f("rmse_x") <= 0.06 && f("rmse_y") <= 0.06, "{r}");
    assert!(r["scored_poses"].as_u64().unwrap() >= 90, "{r}");
    std::fs::remove_dir_all(&dir).unwrap();
}
