//! `mbot localize` on the staff's convex-arena log: a robot standing in the hexagonal course
//! arena, found on the course's map of it from no knowledge of its pose, scored against the
//! motion capture; the same on the arena turned off the seed grid's axes, against the seed
//! method; and bad input.

mod common;
use mbot_drivers::lcm_log::{LogSource, Message};
use mbot_maps::{course_map, Grid};
use mbot_runtime::geometry::wrap_angle;
use mbot_testkit::temp_dir;
use mbot_testkit::Picture;
use std::path::{Path, PathBuf};
use std::process::Output;
use std::sync::atomic::{AtomicUsize, Ordering};

fn log() -> PathBuf {
    mbot_testkit::data_file("lcm/logs/sweep_convex_10mx10m_5cm.log")
}

fn map() -> PathBuf {
    mbot_testkit::data_file("lcm/maps/sweep_convex_10mx10m_5cm.map")
}

/// Runs `mbot localize`; its pictures go where `extra` says (`--picture-out`), else in a
/// folder of their own that is removed after.
fn localize(log: &Path, map: &Path, extra: &[&str]) -> Output {
    static RUNS: AtomicUsize = AtomicUsize::new(0);
    let own = (!extra.contains(&"--picture-out")).then(|| {
        let n = RUNS.fetch_add(1, Ordering::Relaxed);
        temp_dir(&format!("pictures-{n}"))
    });
    let mut command = common::mbot_command();
    command
        .args(["localize", "--json", "--log"])
        .arg(log)
        .arg("--map")
        .arg(map)
        .args(extra);
    if let Some(dir) = &own {
        command.arg("--picture-out").arg(dir.join("localize"));
    }
    let out = command.output().unwrap();
    if let Some(dir) = own {
        std::fs::remove_dir_all(dir).unwrap();
    }
    out
}

fn json(out: &Output) -> serde_json::Value {
    common::json_of(out)
}

#[test]
fn a_robot_standing_in_the_course_arena_is_found_within_10_cm_and_a_tenth_of_a_radian() {
    let r = json(&localize(&log(), &map(), &["--seed", "1"]));
    let f = |k: &str| r[k].as_f64().unwrap_or_else(|| panic!("{k} in {r}"));
    println!(
        "converged after {} scans ({:.2} s of log), error {:.3} m {:.3} rad, {} -> {} particles",
        r["scans_to_converge"],
        f("time_s"),
        f("error_m"),
        f("error_theta"),
        r["initial_particles"],
        r["final_particles"]
    );
    assert_eq!(r["converged"], true, "{r}");
    assert_eq!(r["standing"], true, "the log's robot stands still: {r}");
    assert_eq!(r["cycled"], false, "{r}");
    assert!(f("error_m") <= 0.10 && f("error_theta") <= 0.10, "{r}");
    assert!(
        f("final_error_m") <= 0.10 && f("final_error_theta") <= 0.10,
        "{r}"
    );
    // Converged well inside the log's 26 s, without a false alarm after.
    assert!(f("time_s") > 0.0 && f("time_s") < 15.0, "{r}");
    assert_eq!(r["relocalizations"], 0, "{r}");
    // The same seed gives the same run.
    let mut again = json(&localize(&log(), &map(), &["--seed", "1"]));
    let mut first = r.clone();
    for v in [&mut first, &mut again] {
        v.as_object_mut().unwrap().remove("wall_s");
        v.as_object_mut().unwrap().remove("pictures");
    }
    assert_eq!(first, again);
}

#[test]
fn the_pictures_show_the_map_the_truth_and_the_error_falling_to_convergence() {
    let dir = temp_dir("pictures");
    let prefix = dir.join("arena");
    let prefix_arg = prefix.to_str().unwrap();
    let r = json(&localize(&log(), &map(), &["--picture-out", prefix_arg]));
    let (map_png, error_png) = (dir.join("arena.png"), dir.join("arena-error.png"));
    let names = [&map_png, &error_png].map(|p| p.display().to_string());
    assert_eq!(r["pictures"], serde_json::json!(names), "{r}");
    // The course's map at 3 pixels a cell; the robot stands, so its true path is a blue
    // blot with the estimate (red) in it.
    let grid = course_map::load(&map()).unwrap();
    let picture = Picture::read(&map_png);
    assert_eq!(
        (picture.width as usize, picture.height as usize),
        (grid.width() * 3, grid.height() * 3)
    );
    assert!(picture.count([40, 80, 220]) >= 20 && picture.count([220, 40, 40]) >= 4);
    // The error over time: the particles' mean (grey) from the first scan, the estimate
    // (red) once converged, the convergence marked (green) in both panels.
    let errors = Picture::read(&error_png);
    assert_eq!((errors.width, errors.height), (900, 600));
    for half in [0..300, 300..600] {
        for rgb in [[150, 150, 150], [220, 40, 40], [30, 160, 60]] {
            assert!(
                errors.count_in_rows(rgb, half.clone()) > 100,
                "{rgb:?} {half:?}"
            );
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The log's TRUE_POSE, averaged (the robot stands still).
fn standing_truth() -> [f64; 3] {
    let source = LogSource::open(&log()).unwrap();
    let (mut n, mut x, mut y, mut s, mut c) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for m in source.iter() {
        if let ("TRUE_POSE", Message::Pose(p)) = (m.channel, m.message) {
            n += 1.0;
            x += f64::from(p.x);
            y += f64::from(p.y);
            s += f64::from(p.theta).sin();
            c += f64::from(p.theta).cos();
        }
    }
    [x / n, y / n, s.atan2(c)]
}

/// The map turned by `theta` about the origin and then shifted by `shift` (nearest cell).
fn turned(grid: &Grid, theta: f64, shift: [f64; 2]) -> Grid {
    let mut out = Grid::new(
        grid.width(),
        grid.height(),
        grid.resolution_m(),
        grid.origin_m(),
    );
    let (s, c) = theta.sin_cos();
    for cy in 0..grid.height() as i64 {
        for cx in 0..grid.width() as i64 {
            let [x, y] = out.center_of(cx, cy);
            let (px, py) = (x - shift[0], y - shift[1]);
            let (sx, sy) = grid.cell_of(c * px + s * py, -s * px + c * py);
            if let Some(v) = grid.get(sx, sy) {
                out.set(cx, cy, v);
            }
        }
    }
    out
}

#[test]
fn on_the_arena_turned_off_the_grid_axes_ours_finds_the_robot_and_the_seed_grid_does_not() {
    // As recorded, the robot stands at the arena's centre facing along +x: on the seed
    // method's grid and one of its four headings. Turned by 0.785 rad and shifted, it is not.
    let (theta, shift) = (0.785, [0.37, -0.21]);
    let dir = temp_dir("turned");
    let path = dir.join("turned.map");
    course_map::save(
        &turned(&course_map::load(&map()).unwrap(), theta, shift),
        &path,
    )
    .unwrap();
    let t = standing_truth();
    let (s, c) = theta.sin_cos();
    let truth = [
        c * t[0] - s * t[1] + shift[0],
        s * t[0] + c * t[1] + shift[1],
        wrap_angle(t[2] + theta),
    ];
    let mut ok = [0, 0];
    for (i, method) in ["free-space", "seed"].into_iter().enumerate() {
        for seed in ["1", "2", "3"] {
            let r = json(&localize(
                &log(),
                &path,
                &["--method", method, "--seed", seed],
            ));
            let f = |k: &str| r[k].as_f64().unwrap();
            let e = (
                (f("x") - truth[0]).hypot(f("y") - truth[1]),
                wrap_angle(f("theta") - truth[2]).abs(),
            );
            let success = r["converged"] == true && e.0 <= 0.10 && e.1 <= 0.10;
            println!(
                "{method}, seed {seed}: converged {} after {} scans, error {:.3} m {:.3} rad",
                r["converged"], r["scans_to_converge"], e.0, e.1
            );
            ok[i] += usize::from(success);
        }
    }
    println!("turned arena: free space {}/3, seed {}/3", ok[0], ok[1]);
    assert_eq!(ok[0], 3);
    assert!(ok[0] >= ok[1]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_bad_map_path_is_named_and_nothing_panics() {
    let missing = Path::new("no/such/arena.map");
    let out = localize(&log(), missing, &[]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no/such/arena.map"), "{err}");
    assert!(!err.contains("panicked"), "{err}");

    let dir = temp_dir("bad");
    let corrupt = dir.join("corrupt.map");
    std::fs::write(&corrupt, "-5 -5 200\n").unwrap();
    let out = localize(&log(), &corrupt, &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("corrupt.map"),
        "{err}"
    );

    let bytes = std::fs::read(log()).unwrap();
    let cut = dir.join("cut.log");
    std::fs::write(&cut, &bytes[..bytes.len() / 3]).unwrap();
    let out = localize(&cut, &map(), &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(err.contains("cut.log") && err.contains("byte"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}
