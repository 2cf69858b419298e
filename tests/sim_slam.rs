//! `mbot sim slam`: a route driven on SLAM's pose through the obstacles world, SLAM scored
//! against the simulator's ground truth.

mod common;
// The pictures' colours, as the scenarios draw them.
use mbot_scenarios::pictures::{ESTIMATE_RGB, TRUTH_RGB};

fn sim_slam(prefix: &std::path::Path, extra: &[&str]) -> serde_json::Value {
    let out = common::mbot_command()
        .args([
            "sim",
            "slam",
            "--world",
            "obstacles",
            "--loops",
            "1",
            "--json",
        ])
        .arg("--map-out")
        .arg(prefix)
        .args(extra)
        .output()
        .unwrap();
    common::json_of(&out)
}

#[test]
fn slam_in_the_loop_tracks_the_obstacles_world_within_3_cm_and_3_hundredths_of_a_radian() {
    let dir = mbot_testkit::temp_dir("sim-slam");
    let prefix = dir.join("map");
    let r = sim_slam(&prefix, &[]);
    let f = |k: &str| r[k].as_f64().unwrap_or_else(|| panic!("{k} in {r}"));
    assert_eq!(r["finished"], true, "{r}");
    assert_eq!(r["collisions"], 0, "{r}");
    // The route is 6 waypoints, ~10 m with its corners rounded, and 6 turns: at 0.25 m/s
    // at most, over 40 s, so over 300 scans at 8 Hz.
    assert!(r["scans"].as_u64().unwrap() > 300, "{r}");
    for k in ["rmse_x", "rmse_y", "rmse_theta"] {
        assert!(f(k) < 0.03, "{k}: {r}");
    }
    // Scored beam by beam from the pose each was taken at, turns do not drag the heading.
    assert!(f("max_err_theta") < 0.06, "{r}");
    let grid = mbot_maps::map_server::load(&prefix.with_extension("yaml")).unwrap();
    assert!(grid.cells().iter().filter(|&&c| c > 0).count() > 500);
    // The map with both paths drawn.
    let map = common::check_mapping_pictures(&r, &prefix, &grid);
    assert!(map.count(TRUTH_RGB) > 100 && map.count(ESTIMATE_RGB) > 100);
    // The same seed drives the same run.
    let again = sim_slam(&dir.join("again"), &[]);
    for k in ["rmse_x", "rmse_y", "rmse_theta", "scans"] {
        assert_eq!(r[k], again[k], "{k}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
