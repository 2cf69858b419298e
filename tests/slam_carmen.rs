//! `mbot slam --log` on a CARMEN log with no ground truth: the first 800 scans of the
//! Radish ACES log (written to a temporary file from the data folder), mapped through the
//! real SLAM actor; the map and the TUM trajectory written, scored by the benchmark's own
//! relations for that stretch, and the same bytes from the same seed.

mod common;

use std::path::{Path, PathBuf};

const SCANS: usize = 800;

/// The log's first `SCANS` scans (and the lines before them), and the relations inside them.
fn excerpt(dir: &Path) -> (PathBuf, PathBuf) {
    let radish = common::data_dir().join("radish");
    let text = std::fs::read_to_string(radish.join("aces.clf")).unwrap();
    let (mut out, mut scans, mut last_s) = (String::new(), 0, 0.0);
    for line in text.lines() {
        if line.starts_with("FLASER") {
            if scans == SCANS {
                break;
            }
            scans += 1;
            let words: Vec<&str> = line.split_whitespace().collect();
            last_s = words[words.len() - 3].parse().unwrap();
        }
        out.push_str(line);
        out.push('\n');
    }
    let relations = std::fs::read_to_string(radish.join("aces.relations")).unwrap();
    let inside: String = relations
        .lines()
        .filter(|l| {
            let t2: f64 = l.split_whitespace().nth(1).unwrap().parse().unwrap();
            t2 <= last_s
        })
        .map(|l| format!("{l}\n"))
        .collect();
    let (log, rel) = (dir.join("aces-800.clf"), dir.join("aces-800.relations"));
    std::fs::write(&log, out).unwrap();
    std::fs::write(&rel, inside).unwrap();
    (log, rel)
}

fn slam(log: &Path, rel: Option<&Path>, prefix: &Path) -> serde_json::Value {
    let mut cmd = common::mbot_command();
    cmd.args(["slam", "--particles", "300", "--json", "--log"])
        .arg(log)
        .arg("--map-out")
        .arg(prefix);
    if let Some(rel) = rel {
        cmd.arg("--relations").arg(rel);
    }
    common::json_of(&cmd.output().unwrap())
}

#[test]
fn a_carmen_log_is_mapped_without_ground_truth_and_scored_by_its_relations() {
    let dir = mbot_testkit::temp_dir("slam-carmen");
    let (log, rel) = excerpt(&dir);
    let r = slam(&log, Some(&rel), &dir.join("a"));
    assert_eq!(r["format"], "carmen", "{r}");
    // Every scan mapped, none skipped.
    assert_eq!(r["scans"], SCANS as u64, "{r}");
    assert_eq!(r["scans_in_log"], SCANS as u64, "{r}");
    // The back end ran beside it: a node every half metre or so, none lost on the way, and
    // the poses as published scored too; on this stretch the graph agrees with every
    // closure it made.
    let closure = &r["closure"];
    assert!(closure["nodes"].as_u64().unwrap() > 20, "{r}");
    assert_eq!(closure["lost_nodes"], 0, "{r}");
    assert!(closure["rejected_closures"] == 0, "{r}");
    assert!(
        r["published_relations"]["translational_mean_m"]
            .as_f64()
            .unwrap()
            < 0.06,
        "{r}"
    );
    // One pose a scan, in the TUM format: t x y z qx qy qz qw, a unit quaternion about z.
    let tum = std::fs::read_to_string(r["trajectory"].as_str().unwrap()).unwrap();
    assert_eq!(tum.lines().count(), SCANS, "{r}");
    for line in tum.lines().step_by(50) {
        let v: Vec<f64> = line.split(' ').map(|w| w.parse().unwrap()).collect();
        assert_eq!(v.len(), 8, "{line}");
        assert_eq!((v[3], v[4], v[5]), (0.0, 0.0, 0.0), "{line}");
        assert!((v[6].hypot(v[7]) - 1.0).abs() < 1e-6, "{line}");
    }
    let ours = &r["relations"];
    let odometry = &r["odometry_relations"];
    let t = |e: &serde_json::Value| e["translational_mean_m"].as_f64().unwrap();
    let rot = |e: &serde_json::Value| e["rotational_mean_deg"].as_f64().unwrap();
    assert!(ours["used"].as_u64().unwrap() > 100, "{r}");
    assert_eq!(ours["skipped"], 0, "{r}");
    // Over this stretch the odometry is good (0.032 m, 0.81 deg): SLAM turns far better
    // (0.33 deg) and moves within 5 cm on average (0.041 m: the building's action model is
    // looser than this stretch needs).
    assert!(rot(ours) < 0.5 * rot(odometry), "{r}");
    assert!(t(ours) < 0.05, "{r}");
    for key in ["map", "picture"] {
        assert!(Path::new(r[key].as_str().unwrap()).is_file(), "{key}: {r}");
    }
    assert!(dir.join("a.pgm").is_file());
    // The same seed again: the same trajectory, byte for byte. Without relations the map
    // and trajectory still come out, and the score says why it is missing.
    let again = slam(&log, None, &dir.join("b"));
    let tum_again = std::fs::read_to_string(again["trajectory"].as_str().unwrap()).unwrap();
    assert_eq!(tum, tum_again);
    assert_eq!(again["score_missing"], "no --relations given", "{again}");
    assert!(again["relations"].is_null(), "{again}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_slam_benchmark_runs_every_log_with_relations_over_seeds_and_reports_medians() {
    let dir = mbot_testkit::temp_dir("bench-slam");
    let radish = dir.join("data").join("radish");
    std::fs::create_dir_all(&radish).unwrap();
    let (log, _) = excerpt(&radish);
    // A log without relations is not a benchmark log, and is left out.
    std::fs::copy(&log, radish.join("no-relations.clf")).unwrap();
    let out = common::mbot_command()
        .args(["bench", "slam", "--seeds", "2", "--json", "--data"])
        .arg(dir.join("data"))
        .arg("--out")
        .arg(dir.join("out"))
        .output()
        .unwrap();
    let r = common::json_of(&out);
    let logs = r["logs"].as_array().unwrap();
    assert_eq!(logs.len(), 1, "{r}");
    let b = &logs[0];
    assert_eq!(b["log"], "aces-800", "{r}");
    let t = &b["relations"]["translational_mean_m"];
    assert_eq!(t["values"].as_array().unwrap().len(), 2, "{r}");
    assert!(t["median"].as_f64().unwrap() < 0.05, "{r}");
    assert!(t["spread"].as_f64().unwrap() >= 0.0, "{r}");
    assert!(b["peak_rss_mb"].as_f64().unwrap() > 1.0, "{r}");
    assert!(
        b["realtime_factor"]["median"].as_f64().unwrap() > 1.0,
        "{r}"
    );
    assert!(dir.join("out").join("aces-800-seed2.tum").is_file());
    std::fs::remove_dir_all(&dir).unwrap();
}
