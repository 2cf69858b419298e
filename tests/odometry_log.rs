//! `mbot odometry` on a real log with motion-capture ground truth: the figures it reports.

use mbot_testkit::Picture;

mod common;

#[test]
fn odometry_on_the_staff_square_log_reproduces_the_logs_odometry_and_measures_its_error() {
    let log = common::square_log();
    let dir = mbot_testkit::temp_dir("odometry-pictures");
    let plot = dir.join("odometry.png");
    let out = common::mbot_command()
        .args([
            "odometry",
            "--log",
            log.to_str().unwrap(),
            "--json",
            "--plot",
        ])
        .arg(&plot)
        .output()
        .unwrap();
    let r = common::json_of(&out);
    let f = |path: &[&str]| {
        path.iter()
            .fold(&r, |v, k| &v[*k])
            .as_f64()
            .unwrap_or_else(|| panic!("{path:?} in {r}"))
    };

    assert_eq!(r["reference"], "TRUE_POSE");
    assert_eq!(r["encoder_messages"], 620);
    // The motion-capture clock runs about 0.43 s ahead of the robot's.
    let offset = f(&["clock_offset_s", "fitted"]);
    assert!((-0.46..=-0.41).contains(&offset), "clock offset {offset}");
    // Our odometry from the encoders, with the 2017 constants, is the log's own odometry.
    for k in ["rmse_x_m", "rmse_y_m", "rmse_theta_rad", "final_xy_m"] {
        let (ours, logged) = (f(&["odometry", k]), f(&["log_odometry", k]));
        assert!(
            (ours - logged).abs() < 2e-3,
            "{k}: ours {ours} vs the log's {logged}"
        );
    }
    // Dead reckoning's error against the ground truth over 25 s and one square-ish loop.
    assert!((f(&["odometry", "rmse_x_m"]) - 0.055).abs() < 0.003);
    assert!((f(&["odometry", "rmse_y_m"]) - 0.053).abs() < 0.003);
    assert!((f(&["odometry", "final_xy_m"]) - 0.146).abs() < 0.003);
    // Gyrodometry (Algorithm 1, on turn rates) takes the gyro where the wheels' turning
    // disagrees with it, and ends closer; the bias-corrected gyro heading ends nearly exact.
    let steps = r["gyro_steps"].as_u64().unwrap();
    assert!((40..=90).contains(&steps), "gyro steps {steps}");
    assert!(f(&["gyrodometry", "final_xy_m"]) < 0.05, "{r}");
    assert!(f(&["gyro_heading", "final_theta_rad"]) < 0.02, "{r}");
    assert!(f(&["gyro_heading", "rmse_xy_m"]) < f(&["odometry", "rmse_xy_m"]));
    // The truth's turning says the effective wheelbase was about 0.203 m.
    assert!((f(&["fitted_wheelbase_m"]) - 0.203).abs() < 0.002);

    // The paths in the plane (800 pixels on the longer side) and their error over time:
    // blue truth, orange odometry, green gyrodometry, red gyro heading, purple the log's
    // odometry, which hides ours (the same numbers) in both panels of the error plot.
    let error_plot = dir.join("odometry-error.png");
    let names = [&plot, &error_plot].map(|p| p.display().to_string());
    assert_eq!(r["pictures"], serde_json::json!(names), "{r}");
    let paths = Picture::read(&plot);
    assert_eq!(paths.width.max(paths.height), 800);
    for rgb in [[40, 80, 220], [30, 160, 60], [220, 40, 40], [140, 60, 190]] {
        assert!(paths.count(rgb) > 300, "{rgb:?}");
    }
    let errors = Picture::read(&error_plot);
    assert_eq!((errors.width, errors.height), (900, 600));
    for half in [0..300, 300..600] {
        for rgb in [[30, 160, 60], [220, 40, 40], [140, 60, 190]] {
            assert!(
                errors.count_in_rows(rgb, half.clone()) > 300,
                "{rgb:?} {half:?}"
            );
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_truncated_log_is_refused_with_its_byte_offset_and_draws_nothing() {
    let bytes = std::fs::read(common::square_log()).unwrap();
    let dir = mbot_testkit::temp_dir("odo-test");
    let cut = dir.join("cut.log");
    std::fs::write(&cut, &bytes[..100_000]).unwrap();
    let plot = dir.join("odometry.png");
    let out = common::mbot_command()
        .args(["odometry", "--log", cut.to_str().unwrap(), "--plot"])
        .arg(&plot)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("truncated event at byte 97437"), "{err}");
    assert!(!plot.exists() && !dir.join("odometry-error.png").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_log_whose_odometry_turns_nan_halfway_is_refused_at_that_event() {
    // The staff's square log with one ODOMETRY message, halfway, given a NaN x.
    let bytes = std::fs::read(common::square_log()).unwrap();
    let odometry: Vec<_> = mbot_drivers::lcm_log::LogReader::new(&bytes)
        .filter_map(Result::ok)
        .filter(|e| e.channel == "ODOMETRY")
        .map(|e| (e.offset, e.data_offset()))
        .collect();
    let (event_at, data_at) = odometry[odometry.len() / 2];
    // odometry_t: fingerprint (8), utime (8), then x.
    let x_at = data_at as usize + 16;
    let mut broken = bytes.clone();
    broken[x_at..x_at + 4].copy_from_slice(&f32::NAN.to_be_bytes());
    let dir = mbot_testkit::temp_dir("odometry-nan");
    let log = dir.join("nan.log");
    std::fs::write(&log, &broken).unwrap();
    let out = common::mbot_command()
        .args(["odometry", "--log", log.to_str().unwrap(), "--json"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(out.stdout.is_empty(), "no figures from a broken log");
    let err = common::text(&out.stderr);
    assert!(
        err.contains(&format!("event at byte {event_at} on channel 'ODOMETRY'"))
            && err.contains("x is NaN, not a finite number"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
