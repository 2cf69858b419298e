use super::*;
use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};

/// Set in the child process that [`a_lock_held_by_a_killed_process_is_free_again`] starts:
/// the folder its lock goes in.
const CHILD_DIR: &str = "MBOT_ROBOT_LOCK_TEST_CHILD_DIR";
const CHILD_LOCKED: &str = "robot-lock-child-holds-the-lock";

fn dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mbot-robot-lock-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn a_second_lock_is_refused_at_once_naming_robot_pid_and_file() {
    let dir = dir("twice");
    let first = RobotLock::acquire_in(&dir, "twice").unwrap();
    assert_eq!(first.robot(), "twice");
    assert_eq!(first.path(), dir.join("twice.lock"));
    let pid = std::process::id();
    assert_eq!(
        std::fs::read_to_string(first.path()).unwrap(),
        format!("{pid}\n")
    );
    let err = RobotLock::acquire_in(&dir, "twice").unwrap_err();
    let RobotLockError::Held {
        robot,
        pid: held_by,
        path,
    } = &err
    else {
        panic!("expected Held, got {err:?}");
    };
    assert_eq!(
        (robot.as_str(), *held_by, path),
        ("twice", Some(pid as i32), &dir.join("twice.lock"))
    );
    let text = err.to_string();
    assert!(text.contains("'twice'"), "{text}");
    assert!(text.contains(&format!("pid {pid}")), "{text}");
    assert!(
        text.contains(&dir.join("twice.lock").display().to_string()),
        "{text}"
    );
    // Another robot is another lock.
    RobotLock::acquire_in(&dir, "other").unwrap();
    drop(first);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn dropping_the_lock_releases_it_and_the_next_holder_writes_its_pid() {
    let dir = dir("drop");
    let first = RobotLock::acquire_in(&dir, "r").unwrap();
    // A stale pid longer than ours must not survive the next holder's write.
    drop(first);
    std::fs::write(dir.join("r.lock"), "999999999999\n").unwrap();
    let second = RobotLock::acquire_in(&dir, "r").unwrap();
    assert_eq!(
        std::fs::read_to_string(second.path()).unwrap(),
        format!("{}\n", std::process::id())
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn names_that_could_leave_the_directory_are_refused() {
    let dir = dir("names");
    for bad in ["", "../escape", "a/b", ".", "..", "x.lock", &"n".repeat(49)] {
        let err = RobotLock::acquire_in(&dir, bad).unwrap_err();
        assert!(
            matches!(err, RobotLockError::InvalidName { .. }),
            "{bad:?}: {err:?}"
        );
        assert!(matches!(
            RobotLock::acquire(bad),
            Err(RobotLockError::InvalidName { .. })
        ));
    }
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_private_directory_is_made_0700_and_a_file_in_its_place_is_refused() {
    let base = dir("private");
    let made = base.join("made");
    make_private_dir(&made).unwrap();
    let mode = std::fs::metadata(&made).unwrap().mode() & 0o777;
    assert_eq!(mode, 0o700);
    std::fs::set_permissions(&made, std::fs::Permissions::from_mode(0o777)).unwrap();
    make_private_dir(&made).unwrap();
    assert_eq!(std::fs::metadata(&made).unwrap().mode() & 0o777, 0o700);
    let file = base.join("file");
    std::fs::write(&file, "").unwrap();
    assert!(matches!(
        make_private_dir(&file),
        Err(RobotLockError::Dir { .. })
    ));
    let default = lock_dir().unwrap();
    assert!(default.is_dir(), "{}", default.display());
    std::fs::remove_dir_all(&base).unwrap();
}

/// The child's side of the next test: holds a lock until it is killed. Does nothing in a
/// normal test run.
#[test]
fn child_holds_a_lock_until_killed() {
    let Some(dir) = std::env::var_os(CHILD_DIR) else {
        return;
    };
    let _lock = RobotLock::acquire_in(Path::new(&dir), "child").unwrap();
    println!("{CHILD_LOCKED}");
    std::io::stdout().flush().unwrap();
    // Bounded: a child whose parent died before killing it still goes away.
    std::thread::sleep(Duration::from_secs(60));
}

#[test]
fn a_lock_held_by_a_killed_process_is_free_again() {
    let dir = dir("killed");
    // The test binary itself is the child: it runs only the test above.
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "robot_lock::tests::child_holds_a_lock_until_killed",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(CHILD_DIR, &dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let stdout = BufReader::new(child.stdout.take().unwrap());
    let locked = stdout
        .lines()
        .map_while(Result::ok)
        .any(|l| l.contains(CHILD_LOCKED));
    assert!(locked, "the child did not take the lock");

    let err = RobotLock::acquire_in(&dir, "child").unwrap_err();
    assert!(
        matches!(&err, RobotLockError::Held { pid: Some(p), .. } if *p == child.id() as i32),
        "{err:?} (child pid {})",
        child.id()
    );
    child.kill().unwrap(); // SIGKILL: nothing of the child's runs after it.
    child.wait().unwrap();
    let lock = RobotLock::acquire_in(&dir, "child").unwrap();
    assert_eq!(
        std::fs::read_to_string(lock.path()).unwrap(),
        format!("{}\n", std::process::id())
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
