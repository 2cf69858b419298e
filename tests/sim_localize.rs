//! `mbot sim localize`: localization from unknown start poses on a given map.

mod worlds;

use mbot_actors::mapping::map_server;
use std::process::Command;

fn localize(args: &[&str]) -> serde_json::Value {
    let out = Command::new(env!("CARGO_BIN_EXE_mbot"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env("MBOT_LOG", "error")
        .args(["sim", "localize", "--json"])
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn f(r: &serde_json::Value, k: &str) -> f64 {
    r[k].as_f64().unwrap_or_else(|| panic!("{k} in {r}"))
}

#[test]
fn every_trial_in_the_obstacles_world_localizes_within_10_cm_without_touching_a_wall() {
    let r = localize(&["--world", "obstacles", "--trials", "8", "--seed", "4"]);
    assert_eq!(f(&r, "success_rate"), 1.0, "{r}");
    assert_eq!(r["collisions"], 0, "{r}");
    assert_eq!(r["wrong_convergences"], 0, "{r}");
    assert!(f(&r, "median_converge_s") < 20.0, "{r}");
    assert!(f(&r, "median_error_m") < 0.10, "{r}");
    // The same seed gives the same trials.
    let again = localize(&["--world", "obstacles", "--trials", "8", "--seed", "4"]);
    for k in ["success_rate", "median_converge_s", "median_error_m"] {
        assert_eq!(r[k], again[k], "{k}");
    }
}

#[test]
fn a_kidnapped_robot_notices_and_localizes_again() {
    let r = localize(&[
        "--world",
        "obstacles",
        "--trials",
        "4",
        "--kidnap",
        "--seed",
        "2",
    ]);
    assert_eq!(f(&r, "success_rate"), 1.0, "{r}");
    assert_eq!(f(&r, "kidnap_recovery_rate"), 1.0, "{r}");
    assert_eq!(r["collisions"], 0, "{r}");
}

#[test]
fn the_maze_is_localized_without_settling_on_a_look_alike_corridor() {
    let r = localize(&["--world", "maze", "--trials", "8", "--seed", "5"]);
    // Before the wall-crossing test, look-alike corridors won in about one trial in six;
    // one trial in 30 or so still fails to settle within 60 s (it never settles wrong).
    assert!(f(&r, "success_rate") >= 0.85, "{r}");
    assert_eq!(r["wrong_convergences"], 0, "{r}");
    assert_eq!(r["collisions"], 0, "{r}");
}

#[test]
fn a_house_it_has_never_seen_is_localized_in_every_trial() {
    let dir = std::env::temp_dir().join(format!("mbot-localize-house-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let yaml = dir.join("house.yaml");
    map_server::save(&worlds::house(11), &yaml).unwrap();
    let r = localize(&[
        "--world-file",
        yaml.to_str().unwrap(),
        "--trials",
        "8",
        "--seed",
        "3",
    ]);
    assert_eq!(f(&r, "success_rate"), 1.0, "{r}");
    assert_eq!(r["wrong_convergences"], 0, "{r}");
    assert_eq!(r["collisions"], 0, "{r}");
    assert!(f(&r, "median_converge_s") < 20.0, "{r}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_arena_the_same_under_quarter_turns_is_reported_ambiguous_never_settled_on_a_twin() {
    let r = localize(&["--world", "arena", "--trials", "6", "--seed", "1"]);
    // Every pose has three twins a quarter turn apart about the centre: guessing would be
    // right one time in four (the localizer did, before it looked for rivals).
    assert_eq!(r["wrong_convergences"], 0, "{r}");
    assert_eq!(f(&r, "success_rate"), 0.0, "{r}");
    // The rest end with the particles still spread over twins, which is as honest.
    assert!(r["ambiguous_trials"].as_u64().unwrap() >= 2, "{r}");
    assert_eq!(r["collisions"], 0, "{r}");
}
