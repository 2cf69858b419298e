//! The commands for the robot itself: `mbot hw check` and `mbot install-service`.

mod common;
use common::mbot;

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

#[test]
fn hw_check_of_a_robot_without_a_bbb_section_says_so() {
    let out = mbot(&["hw", "check", "--robot", "configs/robots/sim.toml"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("sim.toml: no [bbb] section"), "{err}");
}

#[test]
fn install_service_writes_a_unit_that_runs_the_board_schedule_with_realtime_rights() {
    let dir = std::env::temp_dir().join(format!("mbot-units-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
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
