//! The schedule example in the runtime's docs (`runtime/src/schedule_example.toml`) is one
//! a run accepts: every actor it names builds with the parameters it gives, the drivers'
//! actors (of another crate) stood in for.

use mbot_runtime::actor::{Actor, ActorError, BuildContext, TickContext};
use mbot_runtime::executor::lockstep::Lockstep;
use mbot_runtime::safety::MotorSafety;
use mbot_runtime::{ActorRegistry, RobotConfig, Schedule};
use std::path::Path;

const EXAMPLE: &str = include_str!("../../runtime/src/schedule_example.toml");

struct StandIn(String);

impl Actor for StandIn {
    fn name(&self) -> &str {
        &self.0
    }

    fn tick(&mut self, _: &TickContext) -> Result<(), ActorError> {
        Ok(())
    }
}

fn stand_in(ctx: &mut BuildContext) -> Result<Box<dyn Actor>, ActorError> {
    Ok(Box::new(StandIn(ctx.actor.to_string())))
}

#[test]
fn the_runtimes_schedule_example_builds_with_its_parameters() {
    let mut registry = ActorRegistry::default();
    mbot_actors::register(&mut registry);
    registry.register("driver_read", stand_in);
    registry.register("driver_write", stand_in);
    let schedule = Schedule::parse(Path::new("demo.toml"), EXAMPLE, &registry).unwrap();
    let robot = RobotConfig::with_name(&format!("se{}", std::process::id()));
    let (_bus, lockstep) =
        Lockstep::start_local(&schedule, &robot, &registry, MotorSafety::new(), 1)
            .unwrap_or_else(|e| panic!("{e}"));
    lockstep.stop();
}
