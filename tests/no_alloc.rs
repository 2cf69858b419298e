//! The 50 Hz path allocates nothing of its own: over a thousand ticks of the demo schedule
//! (the control chain, the geofence it wakes, and the stats windows) the only heap traffic is
//! the one 48-byte handle iceoryx2 0.10 allocates per loaned sample (an `Rc` around the loan's
//! shared state, upstream issue eclipse-iceoryx/iceoryx2#101), freed again in the same tick.

use mbot_drivers::DriverKind;
use mbot_runtime::executor::lockstep::Lockstep;
use mbot_runtime::safety::MotorSafety;
use mbot_runtime::{ActorRegistry, RobotConfig, Schedule};
use mbot_testkit::{count_allocations, CountingAlloc};
use std::path::Path;

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

/// `schedule` in lockstep on the simulator with the sim robot, its topics named by `tag`.
fn start(schedule: &str, tag: &str) -> (mbot_runtime::bus::Bus, Lockstep) {
    let mut registry = ActorRegistry::default();
    mbot_actors::register(&mut registry);
    mbot_drivers::register(&mut registry, DriverKind::Sim);
    let schedule = Schedule::load(Path::new(schedule), &registry).unwrap();
    let robot = RobotConfig {
        name: format!("{tag}{}", std::process::id()),
        ..RobotConfig::load(Path::new("configs/robots/sim.toml")).unwrap()
    };
    Lockstep::start_local(&schedule, &robot, &registry, MotorSafety::new(), 3).unwrap()
}

#[test]
#[cfg(target_pointer_width = "64")]
fn the_control_chain_allocates_nothing_but_iceoryx2s_per_loan_handle() {
    let (_bus, mut lockstep) = start("schedules/demo.toml", "na");
    // Warm up: first samples, first stats window.
    lockstep.run_until(2_000_000_000).unwrap();
    let (result, counts) = count_allocations(|| lockstep.run_until(22_000_000_000));
    result.unwrap();
    let totals = lockstep.stop();
    assert_eq!(totals[0].total_ticks, 1100);
    let loans = counts.assert_only_loans("on the control path");
    // Ten loans a tick: encoders, IMU, scan (loaned, not sent), true pose, odometry, pose,
    // wheel speeds, command, set points, PWM; plus the stats windows.
    assert!((10_000..=10_100).contains(&loans), "{loans} loan handles");
}

/// The motion chain with an operator driving it and stopping it: the teleop deadman, the
/// command inbox and its answers allocate nothing either.
#[test]
#[cfg(target_pointer_width = "64")]
fn teleoperation_and_commands_on_the_control_chain_allocate_nothing_of_their_own() {
    use mbot_runtime::msg::{Command, CommandKind, TeleopTwist};
    use mbot_runtime::topics;
    let (bus, mut lockstep) = start("schedules/control.toml", "nt");
    let teleop = bus.publisher(topics::TELEOP).unwrap();
    let commands = bus.publisher(topics::COMMAND).unwrap();
    let acks = bus.subscriber(topics::COMMAND_ACK).unwrap();
    let truth = bus.subscriber(topics::TRUE_POSE).unwrap();
    let drive = |session: u32| TeleopTwist {
        stamp_ns: 0,
        v_mps: 0.2,
        w_radps: 0.3,
        session,
        _reserved: 0,
    };
    let stop = |seq: u32| Command {
        stamp_ns: 0,
        kind: CommandKind::Stop as u32,
        seq,
    };
    // Warm up: first samples, first stats window, and a first drive and stop, so every
    // connection between the ports exists.
    lockstep.run_until(1_000_000_000).unwrap();
    teleop.publish(&drive(1)).unwrap();
    lockstep.run_until(1_500_000_000).unwrap();
    commands.publish(&stop(1)).unwrap();
    lockstep.run_until(2_000_000_000).unwrap();
    while acks.receive().unwrap().is_some() {}
    let start = *truth.latest().unwrap().unwrap();

    let (result, counts) = count_allocations(|| {
        // Two drives of 2 s at 10 Hz, each ended by a stop.
        for (i, session) in [2u32, 3].into_iter().enumerate() {
            let t0 = 2_000_000_000 + i as u64 * 3_000_000_000;
            for k in 0..20 {
                teleop.publish(&drive(session))?;
                lockstep.run_until(t0 + (k + 1) * 100_000_000)?;
            }
            commands.publish(&stop(10 + session))?;
            lockstep.run_until(t0 + 3_000_000_000)?;
        }
        Ok::<_, Box<dyn std::error::Error>>(())
    });
    result.unwrap();
    counts.assert_only_loans("on the control path");
    // Both stops were answered, and the drives drove.
    let mut answered = Vec::new();
    while let Some(a) = acks.receive().unwrap() {
        answered.push((a.seq, a.actor().to_string()));
    }
    assert_eq!(
        answered,
        [(12, "motion_control".into()), (13, "motion_control".into())]
    );
    let end = *truth.latest().unwrap().unwrap();
    let moved_m = (end.x_m - start.x_m).hypot(end.y_m - start.y_m);
    assert!(moved_m > 0.3, "drove {moved_m:.3} m");
    lockstep.stop();
}

/// The path follower, the default controller: following a path round a square, taking a
/// replan on the way and turning to the goal's heading at the end, allocates nothing.
#[test]
#[cfg(target_pointer_width = "64")]
fn following_a_path_and_its_replans_allocates_nothing_of_its_own() {
    use mbot_runtime::msg::{Path as PathMsg, MAX_PATH_POSES};
    use mbot_runtime::topics;
    let (bus, mut lockstep) = start("schedules/control.toml", "nf");
    let paths = bus.publisher(topics::PATH).unwrap();
    let truth = bus.subscriber(topics::TRUE_POSE).unwrap();
    let path = |stamp_ns: u64, points: &[[f32; 3]], flags: u32| {
        let mut p = PathMsg {
            stamp_ns,
            pose_count: points.len() as u32,
            flags,
            poses: [[0.0; 3]; MAX_PATH_POSES],
            clearance_m: [f32::INFINITY; MAX_PATH_POSES],
        };
        p.poses[..points.len()].copy_from_slice(points);
        p
    };
    // Warm up with a first short path, so every connection between the ports exists.
    lockstep.run_until(1_000_000_000).unwrap();
    paths.publish(&path(0, &[[0.1, 0.0, 0.0]], 0)).unwrap();
    lockstep.run_until(3_000_000_000).unwrap();

    let square = [
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.5],
    ];
    let (result, counts) = count_allocations(|| {
        paths.publish(&path(3_000_000_000, &square, 0))?;
        lockstep.run_until(8_000_000_000)?;
        // A replan from where it is, ending on a heading.
        paths.publish(&path(8_000_000_000, &square[1..], PathMsg::FINAL_HEADING))?;
        lockstep.run_until(30_000_000_000)?;
        Ok::<_, Box<dyn std::error::Error>>(())
    });
    result.unwrap();
    counts.assert_only_loans("on the control path");
    let end = *truth.latest().unwrap().unwrap();
    assert!(end.x_m.hypot(end.y_m) < 0.05, "{end:?}");
    assert!((end.theta_rad - 1.5).abs() < 0.1, "{end:?}");
}
