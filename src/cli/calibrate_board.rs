//! `mbot calibrate --driver bbb`: the seed's PWM sweep on the robot itself. The motion
//! self-test runs first (each motor alone, its encoder must count with it), and a failing
//! one refuses the sweep: with a wrong sign the fit would come out mirrored. Then the
//! calibrate schedule runs on its executor threads in real time, as the daemon runs it, on
//! a process-local bus, and its wheel speeds are summed per step.

use super::calibrate::{CalibrateArgs, SweepSums};
use super::hw_motion;
use anyhow::{bail, Context};
use mbot_drivers::bbb::MonotonicClock;
use mbot_drivers::DriverKind;
use mbot_runtime::bus::{Bus, Transport};
use mbot_runtime::executor::threaded::{ThreadedConfig, ThreadedRun};
use mbot_runtime::safety::MotorSafety;
use mbot_runtime::shutdown::{self, StopToken};
use mbot_runtime::{topics, RobotConfig, Schedule};
use std::time::Duration;

pub fn measure(args: &CalibrateArgs) -> anyhow::Result<SweepSums> {
    if !args.yes {
        bail!(
            "the sweep spins the robot in place at up to full duty for minutes: stand it on \
             the floor with room around it, then run it again with --yes"
        );
    }
    let mut robot = super::load_robot(&args.robot)?;
    shutdown::install_signal_handlers();
    self_test_passes(&robot, args)?;

    let registry = super::registry(DriverKind::Bbb);
    let schedule = Schedule::load(&args.schedule, &registry)?;
    let mut sweep = SweepSums::new(super::calibrate::sweep_plan(
        &schedule.params_of("pwm_sweep"),
    ));
    // The sweep's topics are its own: a daemon of the same robot cannot see or disturb them.
    robot.name = format!("calibrate-{}", std::process::id());
    let bus = Bus::new(Transport::Local, &robot.name, "calibrate")?;
    let speeds = bus.subscriber(topics::WHEEL_SPEEDS)?;
    let config = ThreadedConfig {
        schedule,
        robot,
        registry,
        safety: MotorSafety::new(),
        seed: args.seed,
        transport: Transport::Local,
    };
    let duration_s = sweep.plan.duration_s();
    let stop = StopToken::new();
    let threads = ThreadedRun::start(config, stop).context("starting the calibrate schedule")?;
    let progress = super::progress::bar("duty sweep", duration_s.ceil() as u64, "s");
    let mut t_s = 0.0;
    while t_s < duration_s && !shutdown::requested() && !threads.any_finished() {
        while let Some(s) = speeds.receive()? {
            t_s = sweep.add(s.stamp_ns, f64::from(s.left_mps), f64::from(s.right_mps));
        }
        progress.set_position(t_s as u64);
        std::thread::sleep(Duration::from_millis(20));
    }
    progress.finish_and_clear();
    // Stopping the executors zeroes the motors (the driver's stop and the safety hook).
    let report = threads.stop_and_join();
    if let Some(failure) = report.failure {
        return Err(failure).context("the calibrate schedule stopped");
    }
    if t_s < duration_s {
        bail!("the sweep stopped after {t_s:.0} of {duration_s:.0} s; nothing written");
    }
    Ok(sweep)
}

/// Runs the motion self-test's wheel steps; an error unless both wheels count with their
/// commands.
fn self_test_passes(robot: &RobotConfig, args: &CalibrateArgs) -> anyhow::Result<()> {
    let plan = hw_motion::plan_for(robot, None)?;
    let outcome = {
        let mut hw = hw_motion::open_board(robot, &args.robot)
            .context("the motion self-test cannot open the board")?;
        hw_motion::test(&mut hw, &MonotonicClock, robot, &plan, false)?
    };
    if !hw_motion::wheels_agree(&outcome, &plan) {
        let runs: Vec<String> = outcome
            .wheels
            .iter()
            .map(|w| {
                format!(
                    "{} {:+}/{:+} ticks",
                    w.wheel.name(),
                    w.forward_ticks,
                    w.reverse_ticks
                )
            })
            .collect();
        bail!(
            "the motion self-test fails ({}): run `mbot hw check --motion --yes --robot {}` \
             and fix what it names before calibrating",
            runs.join(", "),
            args.robot.display()
        );
    }
    Ok(())
}
