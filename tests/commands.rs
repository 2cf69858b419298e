//! Commands to a running daemon from other processes, in real time on the simulator: a goal
//! is driven to, a drive moves the robot and the deadman stops it, a stop halts a goal, the
//! explorer pauses and resumes, the localizer starts over; a command nothing takes, or sent
//! with no daemon running, fails with a clear message.
//!
//! The tests watch the daemon's topics through a bus of their own, as any monitor does.

mod common;
mod live;

use live::{
    distance, fails, mbot, moved, ok, one_daemon_at_a_time, robot, run, test_bus, text, turn,
    wait_for, Daemon, Watch,
};
use mbot_runtime::msg::{
    Command, CommandKind, ExplorationState, ExplorationStatus, LocalizationState,
};
use mbot_runtime::topics;
use std::process::Stdio;
use std::time::{Duration, Instant};

#[test]
fn a_goal_is_driven_to_and_a_stop_halts_the_next_one_short() {
    let _one = one_daemon_at_a_time();
    let name = robot("goal");
    let _daemon = Daemon::start("schedules/navigate.toml", &name);
    let watch = Watch::new(&name);
    let t0 = Instant::now();
    // SLAM needs a scan or two for its first map and pose: until then the planner does not
    // answer, and the goal says so.
    let line = loop {
        let out = run(&[
            "goal",
            "1",
            "0.5",
            "--robot-name",
            &name,
            "--timeout-s",
            "2",
        ]);
        if out.status.success() {
            break text(&out.stdout);
        }
        let err = text(&out.stderr);
        assert!(err.contains("did not answer"), "{err}");
        assert!(t0.elapsed() < Duration::from_secs(10), "{err}");
    };
    assert!(
        line.starts_with(&format!(
            "goal (1.00, 0.50) sent to robot '{name}': a path of "
        )),
        "{line}"
    );
    let reached = wait_for(&watch.truth, "true_pose", Duration::from_secs(20), |p| {
        (p.x_m - 1.0).hypot(p.y_m - 0.5) < 0.1
    });
    let reached = reached.unwrap_or_else(|e| panic!("goal not reached: {e}"));
    // It stops there: the final waypoint's arrival radius is 2 cm, SLAM's error a few more.
    let end = watch.until_still(0.005, Duration::from_millis(500), Duration::from_secs(5));
    assert!(
        distance(end, [1.0, 0.5, 0.0]) < 0.1,
        "{end:?} (reached {reached:?})"
    );

    // The next goal is 2.2 m away; a stop 2 s into it leaves the robot standing short of it.
    ok(&["goal", "-1.2", "0.5", "--robot-name", &name]);
    std::thread::sleep(Duration::from_secs(2));
    let line = ok(&["stop", "--robot-name", &name]);
    assert_eq!(line, format!("robot '{name}' stopped (by motion_control)"));
    let stopped = watch.until_still(0.005, Duration::from_millis(500), Duration::from_secs(3));
    let short_m = distance(stopped, [-1.2, 0.5, 0.0]);
    assert!(
        short_m > 1.0,
        "stopped {short_m:.2} m from the goal: {stopped:?}"
    );
    // And it stays stopped.
    std::thread::sleep(Duration::from_secs(1));
    assert!(distance(watch.truth(), stopped) < 0.01);
}

#[test]
fn a_drive_moves_the_robot_and_the_deadman_stops_it_and_commands_nothing_takes_fail() {
    let _one = one_daemon_at_a_time();
    let name = robot("drive");
    let _daemon = Daemon::start("schedules/control.toml", &name);
    let watch = Watch::new(&name);
    let start = watch.until_still(0.002, Duration::from_millis(300), Duration::from_secs(5));

    let line = ok(&[
        "drive",
        "0.2",
        "0",
        "--duration-s",
        "1",
        "--robot-name",
        &name,
    ]);
    assert!(
        line.starts_with(&format!(
            "drove robot '{name}' at v 0.20 m/s, w 0.00 rad/s for 1.0 s"
        )),
        "{line}"
    );
    let end = watch.until_still(0.002, Duration::from_millis(300), Duration::from_secs(3));
    // 0.2 m/s for 1 s through the velocity loop's 0.5 s filter: about 0.11 m, straight on.
    let forward_m = (end[0] - start[0]) * start[2].cos() + (end[1] - start[1]) * start[2].sin();
    assert!(
        (0.06..0.25).contains(&forward_m),
        "drove {forward_m:.3} m: {start:?} -> {end:?}"
    );
    assert!(
        turn(start, end).abs() < 0.1,
        "it turned: {start:?} -> {end:?}"
    );

    // A sender killed mid-drive sends no zero: the deadman stops the robot.
    let mut sender = spawn_drive(&name, "0.15", Stdio::null());
    std::thread::sleep(Duration::from_millis(1500));
    let moving = watch.truth();
    assert!(
        distance(moving, end) > 0.05,
        "the drive did not move it: {moving:?}"
    );
    sender.kill().unwrap();
    let killed_at = Instant::now();
    sender.wait().unwrap();
    let halted = watch.until_still(0.002, Duration::from_millis(300), Duration::from_secs(3));
    assert!(
        killed_at.elapsed() < Duration::from_millis(2500),
        "it took {:?} to stand",
        killed_at.elapsed()
    );
    // At most the deadman's 0.5 s at 0.15 m/s after the kill, and the braking.
    let coasted_m = distance(halted, moving);
    assert!(
        coasted_m < 0.12,
        "coasted {coasted_m:.3} m after the sender died"
    );

    // Ctrl-C ends a drive early, with its zero.
    let sender = spawn_drive(&name, "0.1", Stdio::piped());
    std::thread::sleep(Duration::from_millis(1000));
    // SAFETY: plain kill(2) on our own child's pid.
    assert_eq!(unsafe { libc::kill(sender.id() as i32, libc::SIGINT) }, 0);
    let out = sender.wait_with_output().unwrap();
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(text(&out.stdout)
        .trim_end()
        .ends_with("then stopped it (interrupted)"));
    let interrupted = watch.until_still(0.002, Duration::from_millis(300), Duration::from_secs(3));
    assert!(
        distance(interrupted, halted) > 0.02,
        "the drive did not move it"
    );

    // This schedule has no planner, no explorer and no localizer.
    let err = fails(&["goal", "1", "0.5", "--robot-name", &name]);
    assert!(
        err.contains(&format!("robot '{name}' runs no planner")) && err.contains("'goal'"),
        "{err}"
    );
    let err = fails(&["explore", "start", "--robot-name", &name]);
    assert!(
        err.contains(&format!(
            "robot '{name}' runs no actor that takes 'explore start' (its command readers: motion_control)"
        )),
        "{err}"
    );
    let err = fails(&["localize", "--robot-name", &name]);
    assert!(err.contains("runs no actor that takes 'localize'"), "{err}");
    // Nothing of them moved the robot.
    assert!(distance(watch.truth(), interrupted) < 0.01);
}

#[test]
fn exploration_pauses_and_resumes_and_ignores_a_command_sent_before_it_started() {
    let _one = one_daemon_at_a_time();
    let name = robot("explore");
    // A pause sent before the daemon runs, its sender still attached: not for this daemon.
    let early = test_bus(&name, "early");
    let early_sender = early.publisher(topics::COMMAND).unwrap();
    early_sender
        .publish(&Command {
            stamp_ns: 1,
            kind: CommandKind::ExploreStop as u32,
            seq: 1,
        })
        .unwrap();
    let _daemon = Daemon::start("schedules/explore.toml", &name);
    let watch = Watch::new(&name);
    let exploring = wait_for(
        &watch.exploration,
        "exploration",
        Duration::from_secs(10),
        |s| s.state() == Some(ExplorationState::ExploringMap),
    )
    .unwrap();
    assert!(!exploring.is_paused(), "{exploring:?}");
    std::thread::sleep(Duration::from_secs(2));
    let before = watch.truth();
    std::thread::sleep(Duration::from_secs(1));
    assert!(moved(before, watch.truth()), "not exploring: {before:?}");

    let line = ok(&["explore", "stop", "--robot-name", &name]);
    assert_eq!(
        line,
        format!("exploration paused on robot '{name}'; it stands until `mbot explore start`")
    );
    let paused = exploration_within_2_s(&watch, |s| s.is_paused());
    assert_eq!(paused.state(), Some(ExplorationState::ExploringMap));
    let stood = watch.until_still(0.003, Duration::from_millis(500), Duration::from_secs(4));
    std::thread::sleep(Duration::from_secs(2));
    assert!(distance(watch.truth(), stood) < 0.01, "moved while paused");
    exploration_within_2_s(&watch, |s| s.is_paused());

    let line = ok(&["explore", "start", "--robot-name", &name]);
    assert_eq!(line, format!("exploration resumed on robot '{name}'"));
    let resumed = exploration_within_2_s(&watch, |s| !s.is_paused());
    assert_eq!(resumed.state(), Some(ExplorationState::ExploringMap));
    let t0 = Instant::now();
    while !moved(stood, watch.truth()) {
        assert!(t0.elapsed() < Duration::from_secs(8), "did not move again");
        std::thread::sleep(Duration::from_millis(100));
    }

    // `mbot stop` pauses exploration too.
    let line = ok(&["stop", "--robot-name", &name]);
    assert_eq!(
        line,
        format!("robot '{name}' stopped (by motion_control, explorer)")
    );
    exploration_within_2_s(&watch, |s| s.is_paused());
    drop(early_sender);
}

/// A drive of `v_mps` for 20 s, left running.
fn spawn_drive(name: &str, v_mps: &str, stdout: Stdio) -> std::process::Child {
    mbot()
        .args([
            "drive",
            v_mps,
            "0",
            "--duration-s",
            "20",
            "--robot-name",
            name,
        ])
        .stdout(stdout)
        .spawn()
        .unwrap()
}

/// The first exploration status within 2 s that `holds`.
fn exploration_within_2_s(
    watch: &Watch,
    holds: impl Fn(&ExplorationStatus) -> bool,
) -> ExplorationStatus {
    wait_for(
        &watch.exploration,
        "exploration",
        Duration::from_secs(2),
        holds,
    )
    .unwrap()
}

#[test]
fn the_localizer_starts_over_on_command() {
    let _one = one_daemon_at_a_time();
    let name = robot("localize");
    let _daemon = Daemon::start("schedules/localize.toml", &name);
    let watch = Watch::new(&name);
    // The obstacles world is no puzzle: the localizer tracks the robot within seconds.
    let tracked = wait_for(
        &watch.localization,
        "localization",
        Duration::from_secs(20),
        |s| s.state() == Some(LocalizationState::Converged),
    )
    .unwrap();

    let line = ok(&["localize", "--robot-name", &name]);
    assert_eq!(
        line,
        format!("robot '{name}' localizes again from an unknown start (by global_localizer)")
    );
    let again = wait_for(
        &watch.localization,
        "localization",
        Duration::from_secs(3),
        |s| s.stamp_ns > tracked.stamp_ns && s.state() == Some(LocalizationState::Searching),
    )
    .unwrap();
    // The whole map again: the initial set, many times the tracking one, spread over it.
    assert!(
        again.particles >= 10 * tracked.particles && again.spread_m > 1.0,
        "{again:?} after {tracked:?}"
    );
    // A restart asked for is not a relocalization the localizer found it needed.
    assert_eq!(again.relocalizations, tracked.relocalizations);
    // And it finds the robot again.
    wait_for(
        &watch.localization,
        "localization",
        Duration::from_secs(20),
        |s| s.state() == Some(LocalizationState::Converged),
    )
    .unwrap();
}

#[test]
fn without_a_daemon_every_command_says_so_and_bad_numbers_are_refused() {
    let name = robot("nobody");
    let expected = format!("no mbot daemon is running for robot '{name}'");
    for args in [
        &["goal", "1", "0.5"][..],
        &["drive", "0.1", "0"],
        &["stop"],
        &["explore", "start"],
        &["explore", "stop"],
        &["localize"],
    ] {
        let mut args = args.to_vec();
        args.extend(["--robot-name", &name]);
        let err = fails(&args);
        assert!(err.contains(&expected), "mbot {args:?}: {err}");
    }
    let err = fails(&["drive", "nan", "0", "--robot-name", &name]);
    assert!(
        err.contains("invalid value 'nan' for '<V>': must be a finite number"),
        "{err}"
    );
    let err = fails(&["goal", "1", "inf", "--robot-name", &name]);
    assert!(
        err.contains("invalid value 'inf' for '<Y>': must be a finite number"),
        "{err}"
    );
    let err = fails(&[
        "drive",
        "0.1",
        "0",
        "--duration-s",
        "-1",
        "--robot-name",
        &name,
    ]);
    assert!(
        err.contains("invalid value '-1' for '--duration-s <DURATION_S>': must be a positive number of seconds"),
        "{err}"
    );
}
