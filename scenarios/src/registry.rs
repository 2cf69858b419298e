//! The actor kinds a schedule may name: one list for the daemon, the benchmarks and every
//! scenario, so a schedule that runs on the robot runs in a scenario too.

use mbot_drivers::DriverKind;
use mbot_runtime::ActorRegistry;

/// Every actor kind a schedule may name, with the driver actors of `driver`.
pub fn registry(driver: DriverKind) -> ActorRegistry {
    let mut registry = ActorRegistry::default();
    mbot_actors::register(&mut registry);
    mbot_drivers::register(&mut registry, driver);
    mbot_drivers::lcm_log::register(&mut registry);
    mbot_record::register(&mut registry);
    registry
}
