//! `mbot sim localize`: localization from unknown start poses on a given map.

mod common;

use mbot_maps::map_server;
use mbot_testkit::temp_dir;
use mbot_testkit::Picture;
// The pictures' colours, as the scenarios draw them.
use mbot_scenarios::pictures::{CONVERGED_RGB, ESTIMATE_RGB, SEARCH_RGB, TRUTH_RGB};
use std::path::Path;
use std::process::Output;
use std::sync::atomic::{AtomicUsize, Ordering};

fn mbot_localize(args: &[&str]) -> Output {
    common::mbot_command()
        .env("MBOT_LOG", "error")
        .args(["sim", "localize", "--json"])
        .args(args)
        .output()
        .unwrap()
}

/// Runs the trials with their pictures written in `dir` (as `trial.png`, `trial-error.png`).
fn localize_in(dir: &Path, args: &[&str]) -> serde_json::Value {
    let prefix = dir.join("trial");
    let mut all = vec!["--picture-out", prefix.to_str().unwrap()];
    all.extend_from_slice(args);
    let out = mbot_localize(&all);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn localize(args: &[&str]) -> serde_json::Value {
    static RUNS: AtomicUsize = AtomicUsize::new(0);
    let dir = temp_dir(&format!(
        "sim-localize-{}",
        RUNS.fetch_add(1, Ordering::Relaxed)
    ));
    let r = localize_in(&dir, args);
    std::fs::remove_dir_all(&dir).unwrap();
    r
}

/// Columns of the picture's upper half that `rgb` runs down for most of a panel's height:
/// vertical lines (a mark, or the black frame's sides).
fn full_height_columns(p: &Picture, rgb: [u8; 3]) -> usize {
    (0..p.width)
        .filter(|&x| {
            (0..p.height / 2)
                .filter(|&y| p.pixel(x, y) == Some(rgb))
                .count()
                > 150
        })
        .count()
}

/// The pictures of the drawn trial in `dir`: the world's map with the true path, and the
/// error over time of the estimate and of the particles' mean, with the convergence marked.
fn check_pictures(dir: &Path, r: &serde_json::Value, world_yaml: &str) -> Picture {
    let (map_png, error_png) = (dir.join("trial.png"), dir.join("trial-error.png"));
    let names = [&map_png, &error_png].map(|p| p.display().to_string());
    assert_eq!(r["pictures"], serde_json::json!(names), "{r}");
    let grid = map_server::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join(world_yaml)).unwrap();
    let map = Picture::read(&map_png);
    assert_eq!(
        (map.width as usize, map.height as usize),
        (grid.width() * 3, grid.height() * 3)
    );
    assert!(map.count(TRUTH_RGB) > 20 && map.count(ESTIMATE_RGB) > 20);
    let errors = Picture::read(&error_png);
    assert_eq!((errors.width, errors.height), (900, 600));
    for half in [0..300, 300..600] {
        for rgb in [ESTIMATE_RGB, SEARCH_RGB] {
            assert!(
                errors.count_in_rows(rgb, half.clone()) > 50,
                "{rgb:?} {half:?}"
            );
        }
        assert!(
            errors.count_in_rows(CONVERGED_RGB, half.clone()) > 200,
            "{half:?}"
        );
    }
    errors
}

fn f(r: &serde_json::Value, k: &str) -> f64 {
    r[k].as_f64().unwrap_or_else(|| panic!("{k} in {r}"))
}

#[test]
fn every_trial_in_the_obstacles_world_localizes_within_10_cm_without_touching_a_wall() {
    let dir = temp_dir("sim-localize-obstacles");
    let r = localize_in(
        &dir,
        &["--world", "obstacles", "--trials", "8", "--seed", "4"],
    );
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
    assert_eq!(r["picture_trial"], 0);
    let errors = check_pictures(&dir, &r, "configs/worlds/obstacles.yaml");
    // One convergence mark, two pixels wide, down the panel.
    assert_eq!(full_height_columns(&errors, CONVERGED_RGB), 2);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_picture_trial_beyond_the_trials_is_refused_before_any_runs() {
    let out = mbot_localize(&[
        "--world",
        "obstacles",
        "--trials",
        "2",
        "--picture-trial",
        "2",
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--picture-trial 2: there are 2 trials"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn a_kidnapped_robot_notices_and_localizes_again() {
    let dir = temp_dir("sim-localize-kidnap");
    let r = localize_in(
        &dir,
        &[
            "--world",
            "obstacles",
            "--trials",
            "4",
            "--kidnap",
            "--seed",
            "2",
            "--picture-trial",
            "3",
        ],
    );
    assert_eq!(f(&r, "success_rate"), 1.0, "{r}");
    assert_eq!(f(&r, "kidnap_recovery_rate"), 1.0, "{r}");
    assert_eq!(r["collisions"], 0, "{r}");
    // The last trial drawn: converged, kidnapped (black, beside the frame's two black
    // sides), converged again.
    assert_eq!(r["picture_trial"], 3);
    let errors = check_pictures(&dir, &r, "configs/worlds/obstacles.yaml");
    assert_eq!(full_height_columns(&errors, CONVERGED_RGB), 4);
    assert_eq!(full_height_columns(&errors, [0, 0, 0]), 4);
    std::fs::remove_dir_all(&dir).unwrap();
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
    let dir = temp_dir("sim-localize-house");
    let yaml = dir.join("house.yaml");
    map_server::save(&mbot_drivers::sim::generated::house(11), &yaml).unwrap();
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

#[test]
fn bench_localize_runs_generated_offices_of_identical_rooms_and_sums_the_wrong_convergences() {
    let dir = temp_dir("bench-localize");
    let out = common::mbot_command()
        .args([
            "bench", "localize", "--json", "--trials", "2", "--houses", "0",
        ])
        .args(["--offices", "1", "--worlds", "office-1", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let worlds = r["worlds"].as_array().unwrap();
    assert_eq!(worlds.len(), 1, "{r}");
    assert_eq!(worlds[0]["world"], "office-1");
    assert_eq!(worlds[0]["report"]["trials"], 2);
    // Rooms that look the same: ambiguous or right, never settled in the wrong one.
    assert_eq!(r["wrong_convergences"], 0, "{r}");
    assert_eq!(
        r["wrong_convergences"], worlds[0]["report"]["wrong_convergences"],
        "the sum is the worlds' own: {r}"
    );
    assert!(
        dir.join("office-1.yaml").is_file(),
        "the generated map is saved"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
