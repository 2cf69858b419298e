//! `mbot sim explore`: the whole stack maps a world it has never seen and comes home.

mod common;

use mbot_drivers::sim::generated::house;
use mbot_maps::map_server;
use mbot_scenarios::pictures::TRUTH_RGB;
use mbot_testkit::temp_dir;
use std::path::Path;
use std::process::Output;

fn mbot(args: &[&str]) -> Output {
    common::mbot_command()
        .env("MBOT_LOG", "error")
        .args(args)
        .output()
        .unwrap()
}

fn explore(world: &[&str], dir: &Path, extra: &[&str]) -> serde_json::Value {
    let prefix = dir.join("map");
    let mut args = vec![
        "sim",
        "explore",
        "--json",
        "--map-out",
        prefix.to_str().unwrap(),
    ];
    args.extend_from_slice(world);
    args.extend_from_slice(extra);
    let out = mbot(&args);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let grid = map_server::load(&prefix.with_extension("yaml")).unwrap();
    let map = common::check_mapping_pictures(&r, &prefix, &grid);
    // In the arena the robot sees every wall from the start and hardly moves: a dot.
    assert!(map.count(TRUTH_RGB) >= 4);
    r
}

/// The bar for every world: 95% of the reachable free area mapped, home within
/// 0.10 m, no collision, and the explorer says it completed.
fn assert_explored(r: &serde_json::Value) {
    let f = |k: &str| r[k].as_f64().unwrap_or_else(|| panic!("{k} in {r}"));
    assert_eq!(r["state"], "COMPLETED_EXPLORATION", "{r}");
    assert!(f("coverage") >= 0.95, "{r}");
    assert!(f("return_home_error_m") <= 0.10, "{r}");
    assert_eq!(r["collisions"], 0, "{r}");
    assert!(f("map_agreement") >= 0.85, "{r}");
}

#[test]
fn the_arena_is_mapped_and_the_robot_comes_home() {
    let dir = temp_dir("arena");
    assert_explored(&explore(&["--world", "arena"], &dir, &[]));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_obstacles_world_is_mapped_around_every_obstacle() {
    let dir = temp_dir("obstacles");
    let r = explore(&["--world", "obstacles"], &dir, &[]);
    assert_explored(&r);
    // Mapping behind the obstacles takes driving.
    assert!(r["path_length_m"].as_f64().unwrap() > 10.0, "{r}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_maze_is_mapped_corridor_by_corridor() {
    let dir = temp_dir("maze");
    let r = explore(&["--world", "maze"], &dir, &[]);
    assert_explored(&r);
    assert!(r["path_length_m"].as_f64().unwrap() > 50.0, "{r}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_house_it_has_never_seen_is_mapped_and_the_same_seed_explores_it_the_same_way() {
    let dir = temp_dir("house");
    let yaml = dir.join("house.yaml");
    map_server::save(&house(7), &yaml).unwrap();
    let world = ["--world-file", yaml.to_str().unwrap()];
    let r = explore(&world, &dir, &["--seed", "3"]);
    assert_explored(&r);
    let again = explore(&world, &dir, &["--seed", "3"]);
    for k in [
        "coverage",
        "map_agreement",
        "path_length_m",
        "sim_time_s",
        "return_home_error_m",
    ] {
        assert_eq!(r[k], again[k], "{k}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_list_names_the_builtin_worlds_and_bad_worlds_are_refused() {
    let out = mbot(&["sim", "explore", "--list"]);
    assert!(out.status.success());
    assert_eq!(
        String::from_utf8_lossy(&out.stdout),
        "arena\nobstacles\nmaze\nwarehouse\n"
    );
    let out = mbot(&["sim", "explore", "--world", "atlantis"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("atlantis"));
    // A start inside a wall of the arena (its walls are at +-4.9 to 5 m).
    let out = mbot(&["sim", "explore", "--world", "arena", "--start", "4.95,0,0"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("not free"));
}
