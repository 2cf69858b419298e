//! Subcommands of the `mbot` binary.

pub mod calibrate;
pub mod daemon;
pub mod daemon_record;
pub mod hw;
pub mod install;
pub mod localize;
pub mod log;
pub mod monitor;
pub mod odometry;
pub mod outputs;
pub mod progress;
pub mod record;
pub mod replay;
pub mod scenario;
pub mod sim;
pub mod sim_explore;
pub mod sim_localize;
pub mod sim_slam;
pub mod slam;
pub mod top;

use anyhow::{bail, Context};
use mbot_drivers::DriverKind;
use mbot_runtime::ActorRegistry;

/// Every actor kind a schedule may name, with the driver actors of `driver`.
pub fn registry(driver: DriverKind) -> ActorRegistry {
    let mut registry = ActorRegistry::default();
    mbot_actors::register(&mut registry);
    mbot_drivers::register(&mut registry, driver);
    mbot_drivers::replay::register(&mut registry);
    mbot_record::register(&mut registry);
    registry
}

/// The robot a monitor attaches to: the one named, or the only one with a running daemon.
pub fn resolve_robot(named: Option<&str>) -> anyhow::Result<String> {
    if let Some(name) = named {
        return Ok(name.to_string());
    }
    let daemons =
        mbot_runtime::discovery::running_daemons().context("looking for running daemons")?;
    match daemons.as_slice() {
        [] => bail!("no mbot daemon is running (start one with `mbot daemon`, or name a robot with --robot)"),
        [(robot, _)] => Ok(robot.clone()),
        many => {
            let names: Vec<_> = many.iter().map(|(r, pid)| format!("{r} (pid {pid})")).collect();
            bail!("several daemons are running: {}; choose one with --robot", names.join(", "))
        }
    }
}

/// A monitor's node role, unique per process so several monitors can attach at once.
pub fn monitor_role(what: &str) -> String {
    format!("monitor-{what}-{}", std::process::id())
}
