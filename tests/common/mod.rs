//! What the integration tests share.

// Each test crate uses a part of this module; what one leaves unused is not dead.
#![allow(dead_code)]

use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus, Output};
use std::time::{Duration, Instant};

/// The `mbot` binary under test.
pub const MBOT: &str = env!("CARGO_BIN_EXE_mbot");

/// The `mbot` binary, run from the project folder with its log kept to warnings.
pub fn mbot_command() -> Command {
    let mut c = Command::new(MBOT);
    c.current_dir(env!("CARGO_MANIFEST_DIR"))
        .env("MBOT_LOG", "warn");
    c
}

/// `mbot daemon` of `schedule` on the simulator (the default robot config), its topics
/// under `robot_name`; the caller adds flags and starts it.
pub fn daemon_command(schedule: &str, robot_name: &str) -> Command {
    let mut c = mbot_command();
    c.args(["daemon", "--schedule", schedule, "--robot-name", robot_name]);
    c
}

/// A mapping run's two pictures, as its report `r` names them: PREFIX.png, the map `grid`
/// at 3 pixels a cell, and PREFIX-error.png, 900x600, with SLAM's error over time (red)
/// and the odometry's (orange) in both panels (position above, heading below). Returns
/// the map picture for the caller's own checks.
pub fn check_mapping_pictures(
    r: &serde_json::Value,
    prefix: &std::path::Path,
    grid: &mbot_maps::Grid,
) -> mbot_testkit::Picture {
    use mbot_scenarios::pictures::{error_picture_path, ESTIMATE_RGB, ODOMETRY_RGB};
    use mbot_testkit::Picture;
    let (map_png, error_png) = (prefix.with_extension("png"), error_picture_path(prefix));
    let names = [&map_png, &error_png].map(|p| p.display().to_string());
    assert_eq!(r["pictures"], serde_json::json!(names), "{r}");
    let map = Picture::read(&map_png);
    assert_eq!(
        (map.width as usize, map.height as usize),
        (grid.width() * 3, grid.height() * 3)
    );
    let errors = Picture::read(&error_png);
    assert_eq!((errors.width, errors.height), (900, 600));
    for half in [0..300, 300..600] {
        for rgb in [ESTIMATE_RGB, ODOMETRY_RGB] {
            assert!(
                errors.count_in_rows(rgb, half.clone()) > 300,
                "{rgb:?} {half:?}"
            );
        }
    }
    map
}

/// Runs `mbot ARGS` to its end.
pub fn mbot(args: &[&str]) -> Output {
    mbot_command().args(args).output().expect("mbot runs")
}

/// Waits for `child` to exit; fails the test when it takes longer than `within`.
pub fn wait_exit(child: &mut Child, within: Duration) -> ExitStatus {
    let t0 = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return status;
        }
        assert!(
            t0.elapsed() < within,
            "process did not exit within {within:?}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Waits until `mbot monitor list` shows a daemon of `robot`: monitors attached from then
/// on see it. Fails the test after 20 s.
pub fn wait_until_listed(robot: &str) {
    let t0 = Instant::now();
    while !text(&mbot(&["monitor", "list"]).stdout).contains(&format!("daemon {robot} ")) {
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "daemon did not start"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// Sends `sig` to `child`.
pub fn signal(child: &Child, sig: i32) {
    // SAFETY: plain kill(2) on our own child's pid.
    assert_eq!(unsafe { libc::kill(child.id() as i32, sig) }, 0);
}

/// A command's `--json` output, after checking that it succeeded (its stderr says why not).
pub fn json_of(out: &Output) -> serde_json::Value {
    assert!(out.status.success(), "{}", text(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{e}: {}", text(&out.stdout)))
}

/// A process's output as text.
pub fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// The shared data folder (`$MBOT_DATA`, default `../shared/data`).
pub fn data_dir() -> PathBuf {
    mbot_testkit::data_dir()
}

/// The staff's square log, the one the SLAM and odometry figures are measured on.
pub fn square_log() -> PathBuf {
    data_dir().join("lcm/logs/sweep_drive_square_10mx10m_5cm.log")
}

/// Sends `sig` to process `pid` (one the test started).
pub fn signal_pid(pid: i32, sig: i32) {
    // SAFETY: plain kill(2) on a process the test started.
    assert_eq!(unsafe { libc::kill(pid, sig) }, 0);
}
