//! `mbot slam --log` on the staff's square log: SLAM through the real actor in lockstep,
//! scored against the motion-capture ground truth beside the course's own SLAM_POSE.

use std::path::PathBuf;
use std::process::Command;

#[test]
fn slam_on_the_staff_square_log_tracks_within_6_cm_and_beats_the_course_in_y_and_heading() {
    let data = std::env::var_os("MBOT_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("../shared/data"));
    let data = if data.is_absolute() {
        data
    } else {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(data)
    };
    let log = data.join("lcm/logs/sweep_drive_square_10mx10m_5cm.log");
    if !log.is_file() {
        eprintln!(
            "skipped: no {} (set MBOT_DATA to the shared data folder)",
            log.display()
        );
        return;
    }
    let dir = std::env::temp_dir().join(format!("mbot-slam-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let prefix = dir.join("map");
    let out = Command::new(env!("CARGO_BIN_EXE_mbot"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env("MBOT_LOG", "warn")
        .args([
            "slam",
            "--log",
            log.to_str().unwrap(),
            "--json",
            "--map-out",
            prefix.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let f = |k: &str| r[k].as_f64().unwrap_or_else(|| panic!("{k} in {r}"));
    // 125 scans in the log; the first one builds the map.
    assert!(r["scans"].as_u64().unwrap() >= 120, "{r}");
    assert!(f("rmse_x") <= 0.06 && f("rmse_y") <= 0.06, "{r}");
    assert!(f("rmse_y") < f("course_rmse_y"), "{r}");
    assert!(f("rmse_theta") < f("course_rmse_theta"), "{r}");
    // The map and its picture were written, and the map loads back.
    for ext in ["yaml", "pgm", "png"] {
        assert!(prefix.with_extension(ext).is_file(), "{ext} missing");
    }
    let grid = mbot_actors::mapping::map_server::load(&prefix.with_extension("yaml")).unwrap();
    assert_eq!((grid.width(), grid.height()), (200, 200));
    assert!(
        grid.cells().iter().filter(|&&c| c > 0).count() > 300,
        "walls were mapped"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
