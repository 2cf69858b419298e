//! The `lcm_log` actor's ticks allocate nothing of their own: after the log is read at build
//! time, replaying ten seconds of it (scans written in place, poses, encoders, IMU) only
//! makes iceoryx2's one 48-byte handle per loaned sample, freed in the same tick (as in the
//! workspace's `tests/no_alloc.rs`). Skips when the logs are absent.

use mbot_drivers::lcm_log;
use mbot_runtime::executor::lockstep::Lockstep;
use mbot_runtime::safety::MotorSafety;
use mbot_runtime::{ActorRegistry, RobotConfig, Schedule};
use mbot_testkit::{count_allocations, CountingAlloc};
use std::path::{Path, PathBuf};

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

fn square_log() -> PathBuf {
    mbot_testkit::data_file("lcm/logs/sweep_drive_square_10mx10m_5cm.log")
}

#[test]
#[cfg(target_pointer_width = "64")]
fn lcm_log_ticks_allocate_nothing_but_iceoryx2s_per_loan_handle() {
    let path = square_log();
    let mut registry = ActorRegistry::default();
    lcm_log::register(&mut registry);
    let text = format!(
        "name = \"lcm_log\"\n[[executor]]\nname = \"lcm_log\"\n\
         trigger = {{ fixed_rate = {{ rate_hz = 100.0 }} }}\nactors = [\"lcm_log\"]\n\
         [params.lcm_log]\nlog = {}\n",
        toml::Value::String(path.display().to_string())
    );
    let schedule = Schedule::parse(Path::new("lcm_log.toml"), &text, &registry).unwrap();
    let robot = RobotConfig::with_name(&format!("ra{}-alloc", std::process::id()));
    let (_bus, mut lockstep) =
        Lockstep::start_local(&schedule, &robot, &registry, MotorSafety::new(), 1).unwrap();
    lockstep.run_until(2_000_000_000).unwrap();
    let (result, counts) = count_allocations(|| lockstep.run_until(12_000_000_000));
    result.unwrap();
    lockstep.stop();
    let loans = counts.assert_only_loans("while replaying");
    // 10 s of the log: ~50 scans, ~980 true poses, ~500 odometry, ~250 encoders and IMU.
    assert!((1500..2500).contains(&loans), "{loans} loans");
}
