//! A real-time daemon on the simulator, started and stopped by a test, and the test's own
//! view of its topics (a bus of its own, as any monitor has): for tests that command it.

#![allow(dead_code)]

use mbot_runtime::bus::{Bus, Subscriber, Transport};
use mbot_runtime::msg::{ExplorationStatus, LocalizationStatus, Pose2D};
use mbot_runtime::topics;
use std::process::{Child, Output, Stdio};
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// The daemons run in real time on a machine of few cores: one at a time, so none misses
/// its deadlines for another test's sake.
static ONE_DAEMON_AT_A_TIME: Mutex<()> = Mutex::new(());

/// Held for as long as a test runs its daemons (a test that failed while holding it does
/// not stop the next one).
pub fn one_daemon_at_a_time() -> MutexGuard<'static, ()> {
    ONE_DAEMON_AT_A_TIME
        .lock()
        .unwrap_or_else(|e| e.into_inner())
}

pub use super::common::mbot_command as mbot;
use super::common::wait_until_listed;

pub fn robot(tag: &str) -> String {
    format!("c{}-{tag}", std::process::id())
}

pub fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// A real-time daemon of a schedule on the simulator; stopped (SIGTERM) when dropped.
pub struct Daemon(Child);

impl Daemon {
    pub fn start(schedule: &str, robot: &str) -> Self {
        let child = super::common::daemon_command(schedule, robot)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("daemon starts");
        let d = Self(child);
        wait_until_listed(robot);
        d
    }

    pub fn pid(&self) -> i32 {
        self.0.id() as i32
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        // SAFETY: plain kill(2) on our own child's pid.
        unsafe { libc::kill(self.0.id() as i32, libc::SIGTERM) };
        let t0 = Instant::now();
        while self.0.try_wait().unwrap().is_none() && t0.elapsed() < Duration::from_secs(10) {
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

/// `mbot ARGS...`, run to its end.
pub fn run(args: &[&str]) -> Output {
    mbot().args(args).output().expect("mbot runs")
}

/// Runs a command that must succeed; returns its one line of output.
pub fn ok(args: &[&str]) -> String {
    let out = run(args);
    assert!(
        out.status.success(),
        "mbot {args:?} failed: {}",
        text(&out.stderr)
    );
    let stdout = text(&out.stdout);
    assert_eq!(stdout.lines().count(), 1, "one line: {stdout}");
    stdout.trim().to_string()
}

/// Runs a command that must fail (exit status 2); returns its error message.
pub fn fails(args: &[&str]) -> String {
    let out = run(args);
    assert_eq!(
        out.status.code(),
        Some(2),
        "mbot {args:?}: {}",
        text(&out.stdout)
    );
    text(&out.stderr)
}

/// A bus of the test's own on `robot`'s topics.
pub fn test_bus(robot: &str, role: &str) -> Bus {
    // As the mbot command does: iceoryx2's own logger only for real problems.
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Error);
    Bus::new(
        Transport::Ipc,
        robot,
        &format!("test-{role}-{}", std::process::id()),
    )
    .unwrap()
}

/// The test's own view of a robot's topics.
pub struct Watch {
    pub truth: Subscriber<Pose2D>,
    pub exploration: Subscriber<ExplorationStatus>,
    pub localization: Subscriber<LocalizationStatus>,
    _bus: Bus,
}

impl Watch {
    pub fn new(robot: &str) -> Self {
        let bus = test_bus(robot, "watch");
        let watch = Self {
            truth: bus.subscriber(topics::TRUE_POSE).unwrap(),
            exploration: bus.subscriber(topics::EXPLORATION).unwrap(),
            localization: bus.subscriber(topics::LOCALIZATION).unwrap(),
            _bus: bus,
        };
        // The daemon's node is up before its executors are; once the simulator publishes,
        // every executor has been built (they start together).
        watch.truth();
        watch
    }

    /// The simulator's ground truth now: x, y, theta.
    pub fn truth(&self) -> [f64; 3] {
        let t0 = Instant::now();
        loop {
            if let Some(p) = self.truth.latest().unwrap() {
                return [p.x_m, p.y_m, p.theta_rad];
            }
            assert!(t0.elapsed() < Duration::from_secs(5), "no true_pose");
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Waits until the robot's position changes by less than `still_m` over `window`.
    pub fn until_still(&self, still_m: f64, window: Duration, within: Duration) -> [f64; 3] {
        let t0 = Instant::now();
        let mut before = self.truth();
        loop {
            std::thread::sleep(window);
            let now = self.truth();
            if distance(before, now) < still_m && turn(before, now).abs() < 0.02 {
                return now;
            }
            assert!(
                t0.elapsed() < within,
                "the robot never stood still: {now:?}"
            );
            before = now;
        }
    }
}

/// The first sample of `subscriber`, in order, that `ok` accepts, waiting up to `within`.
pub fn wait_for<T: mbot_runtime::msg::Message>(
    subscriber: &Subscriber<T>,
    what: &str,
    within: Duration,
    ok: impl Fn(&T) -> bool,
) -> Result<T, String> {
    let t0 = Instant::now();
    let mut last = None;
    loop {
        while let Some(s) = subscriber.receive().unwrap() {
            if ok(&s) {
                return Ok(*s);
            }
            last = Some(*s);
        }
        if t0.elapsed() > within {
            return Err(format!(
                "no {what} as wanted within {within:?}; last {last:?}"
            ));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

pub fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// The heading change from `a` to `b`, wrapped to (-pi, pi].
pub fn turn(a: [f64; 3], b: [f64; 3]) -> f64 {
    use std::f64::consts::{PI, TAU};
    (b[2] - a[2] + PI).rem_euclid(TAU) - PI
}

/// Whether the robot went somewhere or turned (the explorer turns in place before a leg).
pub fn moved(a: [f64; 3], b: [f64; 3]) -> bool {
    distance(a, b) > 0.02 || turn(a, b).abs() > 0.1
}
