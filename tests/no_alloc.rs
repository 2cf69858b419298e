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

#[test]
#[cfg(target_pointer_width = "64")]
fn the_control_chain_allocates_nothing_but_iceoryx2s_per_loan_handle() {
    let mut registry = ActorRegistry::default();
    mbot_actors::register(&mut registry);
    mbot_drivers::register(&mut registry, DriverKind::Sim);
    let schedule = Schedule::load(Path::new("schedules/demo.toml"), &registry).unwrap();
    let robot = RobotConfig {
        name: format!("na{}", std::process::id()),
        ..RobotConfig::load(Path::new("configs/robots/sim.toml")).unwrap()
    };
    let (_bus, mut lockstep) =
        Lockstep::start_local(&schedule, &robot, &registry, MotorSafety::new(), 3).unwrap();
    // Warm up: first samples, first stats window.
    lockstep.run_until(2_000_000_000).unwrap();
    let (result, counts) = count_allocations(|| lockstep.run_until(22_000_000_000));
    result.unwrap();
    let totals = lockstep.stop();
    assert_eq!(totals[0].total_ticks, 1100);
    assert_eq!(
        counts.other, 0,
        "{counts:?}: allocations of our own on the control path"
    );
    assert_eq!(
        counts.loan_sized, counts.loan_sized_freed,
        "every loan handle is freed in its tick"
    );
    let loans = counts.loan_sized;
    // Ten loans a tick: encoders, IMU, scan (loaned, not sent), true pose, odometry, pose,
    // wheel speeds, command, set points, PWM; plus the stats windows.
    assert!((10_000..=10_100).contains(&loans), "{loans} loan handles");
}
