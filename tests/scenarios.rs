//! The motion stack's scenarios on the simulator, run as the `mbot` command runs them.

mod common;
use mbot_testkit::Picture;
// The pictures' colours, as the scenarios draw them.
use mbot_scenarios::pictures::{ODOMETRY_RGB, REFERENCE_RGB, TRUTH_RGB};
use std::path::Path;

fn mbot_json(args: &[&str]) -> serde_json::Value {
    let out = common::mbot_command().args(args).output().unwrap();
    assert!(
        out.status.success(),
        "mbot {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&out.stdout)))
}

fn tmp(name: &str) -> String {
    std::env::temp_dir()
        .join(format!("mbot-scenario-{}-{name}", std::process::id()))
        .display()
        .to_string()
}

fn drive_square(extra: &[&str]) -> serde_json::Value {
    let plot = tmp(&format!(
        "square-{}.png",
        extra.join("_").replace(['/', '='], "-")
    ));
    let mut args = vec![
        "sim",
        "drive-square",
        "--json",
        "--plot",
        &plot,
        "--sim",
        "bumps.rate_hz=0.1",
        "--sim",
        "bumps.kick_rad=0.1",
    ];
    args.extend_from_slice(extra);
    let r = mbot_json(&args);
    let error_plot = plot.replace(".png", "-error.png");
    assert_eq!(r["pictures"], serde_json::json!([plot, error_plot]), "{r}");
    // The square in the plane: the reference, the truth and the odometry drawn.
    let square = Picture::read(Path::new(&plot));
    assert!(square.width == 800 || square.height == 800, "{square:?}");
    for rgb in [TRUTH_RGB, ODOMETRY_RGB, REFERENCE_RGB] {
        assert!(square.count(rgb) > 100, "{rgb:?} in {plot}");
    }
    // The error over time: off the square (m, green) in the upper panel only, the
    // odometry's error in both (m above, rad below).
    let errors = Picture::read(Path::new(&error_plot));
    assert_eq!((errors.width, errors.height), (900, 600));
    let (upper, lower) = (0..errors.height / 2, errors.height / 2..errors.height);
    assert!(errors.count_in_rows(REFERENCE_RGB, upper.clone()) > 300);
    assert_eq!(errors.count_in_rows(REFERENCE_RGB, lower.clone()), 0);
    assert!(errors.count_in_rows(ODOMETRY_RGB, upper) > 100);
    assert!(errors.count_in_rows(ODOMETRY_RGB, lower) > 300);
    std::fs::remove_file(&plot).unwrap();
    std::fs::remove_file(&error_plot).unwrap();
    r
}

fn f(r: &serde_json::Value, k: &str) -> f64 {
    r[k].as_f64().unwrap_or_else(|| panic!("{k} in {r}"))
}

#[test]
fn closed_loop_square_with_bumps_ends_within_5_cm_and_beats_open_loop_at_tracking_wheels() {
    let closed = drive_square(&["--mode", "closed"]);
    let open = drive_square(&["--mode", "open"]);
    assert_eq!(closed["finished"], true);
    assert_eq!(closed["loops"], 4);
    // The seed's robot ended about 0.15 m off after four loops.
    assert!(f(&closed, "final_error_m") < 0.05, "{closed}");
    assert!(f(&closed, "odometry_final_error_m") < 0.05, "{closed}");
    assert!(f(&closed, "max_cross_track_m") < 0.15, "{closed}");
    assert_eq!(closed["collisions"], 0);
    // The wheel PID follows its set points better than the calibration alone.
    assert!(
        f(&closed, "wheel_speed_rmse_mps") < 0.8 * f(&open, "wheel_speed_rmse_mps"),
        "closed {closed}\nopen {open}"
    );
    // 16 m take over a minute of simulated time even at the top speed of 0.25 m/s, and
    // well under a second of CPU in release.
    assert!(f(&closed, "sim_time_s") > 16.0 / 0.25);
}

#[test]
fn wheel_only_heading_drifts_where_the_gyro_heading_does_not() {
    let dir = tmp("schedules");
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/schedules/control.toml"
    ))
    .unwrap();
    let wheels = format!("{dir}/wheels.toml");
    std::fs::write(
        &wheels,
        text.replace("heading = \"gyro\"", "heading = \"wheels\""),
    )
    .unwrap();
    let gyro = drive_square(&[]);
    let only_wheels = drive_square(&["--schedule", &wheels]);
    // The simulated robot is built 1% wider and with wheels 0.3% apart from its config, and
    // the bumps kick its heading: wheel odometry cannot see either.
    assert!(
        f(&only_wheels, "final_error_m") > 3.0 * f(&gyro, "final_error_m"),
        "wheels {only_wheels}\ngyro {gyro}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn drive_square_is_deterministic_for_a_seed() {
    let strip = |mut v: serde_json::Value| {
        v.as_object_mut().unwrap().remove("wall_time_s");
        v
    };
    let a = strip(drive_square(&["--seed", "5", "--loops", "1"]));
    let b = strip(drive_square(&["--seed", "5", "--loops", "1"]));
    assert_eq!(a, b);
}

#[test]
fn calibration_recovers_the_simulated_motors_within_5_percent() {
    let out = tmp("calibrated.toml");
    let plot = tmp("calibration.png");
    let r = mbot_json(&["calibrate", "--out", &out, "--plot", &plot, "--json"]);
    // The simulator's motors (Table I's third robot), as its encoders see them: the wheels
    // are built 0.15% larger (left) and smaller (right) than the config says.
    let truth = [
        ("left", 1.06783 * 1.0015, 0.03394),
        ("right", 1.07096 * 0.9985, 0.01308),
    ];
    for (wheel, slope, intercept) in truth {
        for (dir, sign) in [("forward", 1.0), ("reverse", -1.0)] {
            let fit = &r[wheel][dir];
            let (m, c) = (
                fit["slope"].as_f64().unwrap(),
                fit["intercept"].as_f64().unwrap(),
            );
            assert!(
                (m / slope - 1.0).abs() < 0.05,
                "{wheel} {dir} slope {m} vs {slope}"
            );
            assert!(
                (c / (sign * intercept) - 1.0).abs() < 0.05,
                "{wheel} {dir} intercept {c} vs {}",
                sign * intercept
            );
            assert!(fit["rms_residual"].as_f64().unwrap() < 0.005);
        }
    }
    // The written config loads and carries the fit; the rest of it is unchanged.
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(text.contains("# Table III."), "comments are kept");
    let config: toml::Table = toml::from_str(&text).unwrap();
    let left_slope = config["motors"]["left"]["slope_fwd"].as_float().unwrap();
    assert!((left_slope - r["left"]["forward"]["slope"].as_f64().unwrap()).abs() < 1e-4);
    assert_eq!(config["wheel_pid"]["kp"].as_float(), Some(2.0));
    assert!(std::fs::metadata(&plot).unwrap().len() > 1000);
    std::fs::remove_file(&out).unwrap();
    std::fs::remove_file(&plot).unwrap();
}

#[test]
fn a_square_larger_than_the_arena_ends_at_the_wall_with_the_collision_reported() {
    let plot = tmp("wall.png");
    // The arena's walls stand at +-4.9 m; the first side asks for 6 m.
    let r = mbot_json(&[
        "sim",
        "drive-square",
        "--json",
        "--plot",
        &plot,
        "--side",
        "6",
        "--loops",
        "1",
        "--max-sim-s",
        "60",
        "--controller",
        "waypoints",
    ]);
    assert_eq!(r["finished"], false);
    assert!(r["collisions"].as_u64().unwrap() >= 1, "{r}");
    // Never driven through: the robot's centre stops a radius (0.1 m) from the wall's face,
    // 4.8 m from the start, where its final error to the start is measured. (The waypoint
    // controller turns on the spot where its odometry, slipping at the wall, says the
    // corner is, and pushes into the wall again; the follower turns along the wall there
    // and slides up it to the next.)
    let reached = f(&r, "final_error_m");
    assert!((4.7..=4.8001).contains(&reached), "{r}");
    std::fs::remove_file(&plot).unwrap();
    std::fs::remove_file(plot.replace(".png", "-error.png")).unwrap();
}
