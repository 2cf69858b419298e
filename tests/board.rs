//! The commands for the robot itself: `mbot hw check` (and its motion self-test) and
//! `mbot install-service`.

mod common;
use common::mbot;
use mbot_drivers::bbb::fake::{BoardTree, Kernel};

#[test]
fn hw_check_names_every_device_found_or_where_it_looked() {
    let out = mbot(&["hw", "check", "--json"]);
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let devices = r["devices"].as_array().unwrap();
    assert_eq!(devices.len(), 11, "{r}");
    let mut missing = 0;
    for d in devices {
        if d["ok"] == true {
            assert!(!d["found"].as_str().unwrap().is_empty(), "{d}");
        } else {
            missing += 1;
            // What is missing says where it looked.
            assert!(
                d["missing"].as_str().unwrap().contains("/dev/")
                    || d["missing"].as_str().unwrap().contains("/sys/"),
                "{d}"
            );
        }
    }
    assert_eq!(r["missing"], missing, "{r}");
    // Anything missing fails the check, saying how much.
    assert_eq!(out.status.success(), missing == 0);
    if missing > 0 {
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains(&format!("{missing} of 11 devices missing")),
            "{err}"
        );
    }
}

/// `--root` runs the check over a copy of a board's tree: each kernel's layout is named,
/// sysfs devices are found where that kernel puts them, and the GPIO chips and I2C bus,
/// which no copy of a tree holds as character devices, are missing with their paths.
#[test]
fn hw_check_under_a_root_names_each_kernels_layout_and_every_path() {
    for (kernel, layout, counter) in [
        (Kernel::K419, "4.19", "48300180.eqep/position"),
        (Kernel::K510, "5.10+", "devices/counter2/count0/count"),
    ] {
        let board = BoardTree::new(kernel);
        let root = board.tree.root().to_str().unwrap().to_string();
        let out = mbot(&["hw", "check", "--json", "--root", &root]);
        let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(r["layout"], layout, "{r}");
        assert!(
            r["kernel"]
                .as_str()
                .unwrap()
                .starts_with(&kernel_prefix(kernel)),
            "{r}"
        );
        let devices = r["devices"].as_array().unwrap();
        assert_eq!(devices.len(), 11, "{r}");
        let by_name = |name: &str| devices.iter().find(|d| d["device"] == name).unwrap();
        let pwm = by_name("left motor PWM");
        assert_eq!(pwm["ok"], true, "{pwm}");
        assert!(pwm["path"].as_str().unwrap().starts_with(&root), "{pwm}");
        let encoder = by_name("left encoder");
        assert_eq!(encoder["ok"], true, "{encoder}");
        assert!(
            encoder["path"].as_str().unwrap().ends_with(counter),
            "{encoder}"
        );
        let standby = by_name("motor standby line");
        assert_eq!(standby["ok"], false);
        assert_eq!(standby["path"], "/dev/gpiochip0");
        assert!(standby["missing"]
            .as_str()
            .unwrap()
            .contains(&format!("{root}/dev/gpiochip0")));
        assert!(!out.status.success());
        // Nothing was exported.
        assert!(board.pwm_events().is_empty(), "{:?}", board.pwm_events());
    }
}

fn kernel_prefix(kernel: Kernel) -> String {
    match kernel {
        Kernel::K419 => "4.19".into(),
        Kernel::K510 => "5.10".into(),
    }
}

#[test]
fn the_motion_self_test_refuses_to_turn_a_wheel_without_yes() {
    let out = mbot(&["hw", "check", "--motion"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("lift them off the ground, then run it again with --yes"),
        "{err}"
    );
}

/// The self-test's whole path, on the simulator: both wheels count with their commands and
/// the gyro agrees with the encoders' turn.
#[test]
fn the_motion_self_test_passes_on_the_simulator_and_reports_each_wheel() {
    let out = mbot(&[
        "hw",
        "check",
        "--motion",
        "--yes",
        "--spin",
        "--driver",
        "sim",
        "--robot",
        "configs/robots/sim.toml",
    ]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 3, "{text}");
    assert!(lines[0].starts_with("ok    left wheel: +"), "{text}");
    assert!(lines[1].starts_with("ok    right wheel: +"), "{text}");
    assert!(lines[2].starts_with("ok    spin: gyro +"), "{text}");
}

#[test]
fn hw_check_of_a_robot_without_a_bbb_section_says_so() {
    let out = mbot(&["hw", "check", "--robot", "configs/robots/sim.toml"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("sim.toml: no [bbb] section"), "{err}");
}

#[test]
fn install_service_writes_a_unit_that_runs_the_board_schedule_with_realtime_rights() {
    let dir = mbot_testkit::temp_dir("units");
    let out = mbot(&[
        "install-service",
        "--unit-dir",
        dir.to_str().unwrap(),
        "--no-start",
        "--user",
        "debian",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let unit = std::fs::read_to_string(dir.join("mbot.service")).unwrap();
    let exec = unit.lines().find(|l| l.starts_with("ExecStart=")).unwrap();
    assert!(
        exec.contains(" daemon --schedule /") && exec.ends_with("--driver bbb"),
        "{exec}"
    );
    assert!(exec.contains("schedules/board.toml --robot /"), "{exec}");
    for line in [
        "User=debian",
        "RemoveIPC=no",
        "AmbientCapabilities=CAP_SYS_NICE CAP_IPC_LOCK",
    ] {
        assert!(unit.lines().any(|l| l == line), "{line} in\n{unit}");
    }
    // --print writes nothing and prints the same unit.
    let printed = mbot(&["install-service", "--print", "--user", "debian"]);
    assert_eq!(String::from_utf8_lossy(&printed.stdout), unit);
    // A schedule that is not there is named.
    let bad = mbot(&[
        "install-service",
        "--print",
        "--schedule",
        "schedules/nope.toml",
    ]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("schedules/nope.toml"));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The sweep on the robot moves it for minutes: it needs --yes, and then the motion
/// self-test first; where the board cannot be opened, nothing is written.
#[test]
fn calibrate_on_the_board_needs_yes_and_a_passing_self_test_and_writes_nothing_before() {
    let out = mbot(&["calibrate", "--driver", "bbb"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("then run it again with --yes"), "{err}");

    let dir = mbot_testkit::temp_dir("cal-bbb");
    let (config, plot) = (dir.join("out.toml"), dir.join("cal.png"));
    let out = mbot(&[
        "calibrate",
        "--driver",
        "bbb",
        "--yes",
        "--robot",
        "configs/robots/mbot-bbb.toml",
        "--out",
        config.to_str().unwrap(),
        "--plot",
        plot.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    if std::path::Path::new("/dev/i2c-2").exists() {
        return; // On a board: the self-test ran for real; what it says is the board's.
    }
    assert!(
        err.contains("the motion self-test cannot open the board"),
        "{err}"
    );
    assert!(!config.exists() && !plot.exists());
    std::fs::remove_dir_all(&dir).unwrap();
}
