//! The `lcm_log` actor on a course log (see `course_logs`): what it publishes in lockstep,
//! and the parameters it refuses when it is built.

mod course_logs;

use course_logs::{log, SQUARE};
use mbot_drivers::lcm_log::{self, fill_scan_timed, scan_period_and_span_ns, LogSource, Message};
use mbot_runtime::bus::{Bus, Transport};
use mbot_runtime::clock::{Clock, SimClock};
use mbot_runtime::executor::lockstep::Lockstep;
use mbot_runtime::executor::RunContext;
use mbot_runtime::msg::LidarScan;
use mbot_runtime::safety::MotorSafety;
use mbot_runtime::{topics, ActorRegistry, RobotConfig, Schedule};
use std::path::Path;

const REPLAY_SCHEDULE: &str = r#"
name = "lcm_log"
[[executor]]
name = "lcm_log"
trigger = { fixed_rate = { rate_hz = 1000.0 } }
actors = ["lcm_log"]
"#;

#[test]
fn the_lcm_log_actor_publishes_the_logs_first_seconds_in_lockstep() {
    let path = log(SQUARE);
    let mut registry = ActorRegistry::default();
    lcm_log::register(&mut registry);
    let text = format!(
        "{REPLAY_SCHEDULE}[params.lcm_log]\nlog = {}\n",
        toml::Value::String(path.display().to_string())
    );
    let schedule = Schedule::parse(Path::new("lcm_log.toml"), &text, &registry).unwrap();
    let robot = RobotConfig::with_name(&format!("rp{}-lockstep", std::process::id()));
    let (bus, mut lockstep) =
        Lockstep::start_local(&schedule, &robot, &registry, MotorSafety::new(), 1).unwrap();
    let scans = bus.subscriber(topics::SCAN).unwrap();
    let truth = bus.subscriber(topics::TRUE_POSE).unwrap();
    let encoders = bus.subscriber(topics::ENCODERS).unwrap();
    let imu = bus.subscriber(topics::IMU).unwrap();
    let odometry = bus.subscriber(topics::ODOMETRY).unwrap();

    // The first tick is at 1 ms: the replay clock starts there. Run 3 s of log time, at
    // 1 kHz so that no subscriber buffer overflows (robot messages reached the logger in
    // bursts of up to 10 odometry messages in a millisecond; those are not all counted).
    let (t0, span_ns) = (1_000_000u64, 3_000_000_000u64);
    let mut first_scan: Option<Box<LidarScan>> = None;
    let (mut n_scans, mut n_truth, mut n_enc, mut n_imu) = (0, 0, 0, 0);
    let mut last_stamp = 0;
    while lockstep
        .next_deadline_ns()
        .is_some_and(|t| t <= t0 + span_ns)
    {
        lockstep.step().unwrap();
        while let Some(s) = scans.receive().unwrap() {
            assert!(s.stamp_ns >= last_stamp && s.stamp_ns <= lockstep.clock().now_ns());
            last_stamp = s.stamp_ns;
            if first_scan.is_none() {
                first_scan = Some(Box::new(*s));
            }
            n_scans += 1;
        }
        while truth.receive().unwrap().is_some() {
            n_truth += 1;
        }
        while encoders.receive().unwrap().is_some() {
            n_enc += 1;
        }
        while imu.receive().unwrap().is_some() {
            n_imu += 1;
        }
    }
    let last_odometry = *odometry.latest().unwrap().unwrap();
    lockstep.stop();

    let src = LogSource::open(&path).unwrap();
    let in_span = |channel: &str| {
        src.iter()
            .filter(|m| m.channel == channel && m.offset_ns <= span_ns)
            .count()
    };
    assert_eq!(
        (n_scans, n_truth, n_enc, n_imu),
        (
            in_span("LIDAR"),
            in_span("TRUE_POSE"),
            in_span("MBOT_ENCODERS"),
            in_span("MBOT_IMU")
        )
    );
    // Measured: 15 scans, 311 true poses, 75 encoder and IMU messages in the first 3 s.
    assert_eq!((n_scans, n_truth, n_enc, n_imu), (15, 311, 75, 75));

    // The scan is the log's, angles converted, stamped t0 + its log offset.
    let logged = src.iter().find(|m| m.channel == "LIDAR").unwrap();
    let Message::Lidar(view) = logged.message else {
        unreachable!()
    };
    let mut expected = LidarScan::boxed_empty();
    // Stamped with the scan's own time counted from the log's first event (clamped at 0: the
    // robot's clock runs behind the logger's). The recorder stamped each rotation at once
    // when it ended (its beam times span 0.2 ms of a 203 ms period), so the beams are
    // spread over the period before that stamp.
    let own_ns = (view.utime - src.first_utime_us()).max(0) as u64 * 1000;
    let (period_ns, beam_span_ns) = scan_period_and_span_ns(&src).unwrap();
    assert_eq!((period_ns, beam_span_ns), (202_954_000, 200_000));
    fill_scan_timed(&view, t0 + own_ns, Some(period_ns), &mut expected);
    let got = first_scan.unwrap();
    let last_beam_ns = u64::from(got.time_offset_ns[207]);
    // The last beam at the scan's stamp (the first scan's start clamps at the clock's 0).
    assert_eq!(got.stamp_ns, (t0 + own_ns).saturating_sub(last_beam_ns));
    assert_eq!(got.stamp_ns, expected.stamp_ns);
    assert!((last_beam_ns as f64 - 202.954e6 * 207.0 / 208.0).abs() < 1e4);
    assert_eq!(got.beam_count, 208);
    assert!(got.beams().eq(expected.beams()));
    // The latest odometry is the last one logged in the span.
    let last = src
        .iter()
        .filter(|m| m.channel == "ODOMETRY" && m.offset_ns <= span_ns)
        .last()
        .unwrap();
    let Message::Pose(p) = last.message else {
        unreachable!()
    };
    let own_ns = (p.utime - src.first_utime_us()).max(0) as u64 * 1000;
    assert_eq!(last_odometry.stamp_ns, t0 + own_ns);
    assert_eq!(
        (last_odometry.x_m, last_odometry.theta_rad),
        (p.x.into(), p.theta.into())
    );
}

#[test]
fn a_bad_log_parameter_is_refused_when_the_actor_is_built() {
    let mut registry = ActorRegistry::default();
    lcm_log::register(&mut registry);
    for (params, needle) in [
        ("log = \"/nonexistent/x.log\"", "/nonexistent/x.log"),
        ("log = \"a.log\"\nspeed = 2.0", "speed"),
        ("", "log"),
    ] {
        let text = format!("{REPLAY_SCHEDULE}[params.lcm_log]\n{params}\n");
        let schedule = Schedule::parse(Path::new("lcm_log.toml"), &text, &registry).unwrap();
        let robot = RobotConfig::with_name(&format!("rp{}-bad", std::process::id()));
        let run = RunContext {
            schedule: &schedule,
            robot: &robot,
            registry: &registry,
            clock: Clock::Simulated(SimClock::new(0)),
            safety: MotorSafety::new(),
            seed: 1,
        };
        let bus = Bus::new(Transport::Local, &robot.name, "test").unwrap();
        let err = Lockstep::start(&run, &bus).err().unwrap().to_string();
        assert!(err.contains(needle), "{err}");
    }
}

#[test]
fn a_schedule_naming_the_old_replay_actor_is_refused_with_a_pointer_to_lcm_log() {
    let mut registry = ActorRegistry::default();
    lcm_log::register(&mut registry);
    let text = "name = \"old\"\n[[executor]]\nname = \"replay\"\n\
                trigger = { fixed_rate = { rate_hz = 100.0 } }\nactors = [\"replay\"]\n";
    let err = Schedule::parse(Path::new("old.toml"), text, &registry).unwrap_err();
    assert_eq!(
        (err.line(), err.key()),
        (Some(5), Some("executor[0].actors"))
    );
    assert!(
        err.to_string()
            .contains("actor 'replay' is now called 'lcm_log'"),
        "{err}"
    );
}
