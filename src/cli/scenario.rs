//! What every `mbot sim ...` scenario shares: the real schedule and robot config, settings
//! laid over the schedule's actor parameters, and a lockstep run on a process-local bus.

use anyhow::Context;
use mbot_drivers::DriverKind;
use mbot_runtime::bus::Bus;
use mbot_runtime::executor::lockstep::Lockstep;
use mbot_runtime::safety::MotorSafety;
use mbot_runtime::{ActorRegistry, RobotConfig, Schedule};
use std::path::Path;

/// A schedule ready to run in lockstep.
pub struct Scenario {
    pub schedule: Schedule,
    pub robot: RobotConfig,
    pub registry: ActorRegistry,
    pub seed: u64,
}

impl Scenario {
    pub fn load(schedule: &Path, robot: &Path, seed: u64) -> anyhow::Result<Self> {
        let registry = super::registry(DriverKind::Sim);
        let schedule = Schedule::load(schedule, &registry)?;
        let mut robot = RobotConfig::load(robot)?;
        // A scenario's topics are its own: another run (or a daemon) cannot see or disturb them.
        robot.name = format!("scenario-{}-{seed}", std::process::id());
        Ok(Self {
            schedule,
            robot,
            registry,
            seed,
        })
    }

    /// Sets `[params.<actor>] key = value`, replacing what the schedule said.
    pub fn set_param(
        &mut self,
        actor: &str,
        key: &str,
        value: impl Into<toml::Value>,
    ) -> anyhow::Result<()> {
        anyhow::ensure!(
            self.schedule
                .executors
                .iter()
                .any(|e| e.actors.iter().any(|a| a == actor)),
            "schedule '{}' has no actor '{actor}'",
            self.schedule.name
        );
        self.schedule
            .params
            .entry(actor.to_string())
            .or_default()
            .insert(key.to_string(), value.into());
        Ok(())
    }

    /// Lays `key=value` settings (dotted keys for nested tables) over `[params.<actor>]`.
    pub fn apply_settings(&mut self, actor: &str, settings: &[String]) -> anyhow::Result<()> {
        let mut params = self.schedule.params_of(actor);
        for s in settings {
            let (path, value) = parse_setting(s)?;
            insert_path(&mut params, &path, value)?;
        }
        self.schedule.params.insert(actor.to_string(), params);
        Ok(())
    }

    /// Builds and starts every executor on a process-local bus, with a simulated clock at 0.
    pub fn start(&self) -> anyhow::Result<(Bus, Lockstep)> {
        Lockstep::start_local(
            &self.schedule,
            &self.robot,
            &self.registry,
            MotorSafety::new(),
            self.seed,
        )
        .context("starting the schedule")
    }
}

/// Parses `key=value` settings as TOML values (`world="maze"`, `bumps.rate_hz=0.2`).
pub fn parse_setting(text: &str) -> anyhow::Result<(Vec<String>, toml::Value)> {
    let (key, value) = text
        .split_once('=')
        .with_context(|| format!("setting '{text}' is not key=value"))?;
    let doc: toml::Table = toml::from_str(&format!("v = {value}"))
        .or_else(|_| toml::from_str(&format!("v = \"{value}\"")))
        .with_context(|| format!("setting '{text}': cannot read the value"))?;
    let path: Vec<String> = key.trim().split('.').map(str::to_string).collect();
    Ok((path, doc["v"].clone()))
}

/// Inserts `value` at the dotted `path` inside `table`, making tables on the way.
pub fn insert_path(
    table: &mut toml::Table,
    path: &[String],
    value: toml::Value,
) -> anyhow::Result<()> {
    let (last, parents) = path.split_last().context("empty setting name")?;
    let mut t = table;
    for p in parents {
        let entry = t
            .entry(p.clone())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        t = entry
            .as_table_mut()
            .with_context(|| format!("setting '{p}' is not a table"))?;
    }
    t.insert(last.clone(), value);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_parse_as_toml_values_and_nest() {
        let (path, v) = parse_setting("bumps.rate_hz=0.5").unwrap();
        assert_eq!(path, vec!["bumps", "rate_hz"]);
        assert_eq!(v.as_float(), Some(0.5));
        let (_, v) = parse_setting("world=maze").unwrap();
        assert_eq!(v.as_str(), Some("maze"));
        let mut t = toml::Table::new();
        insert_path(&mut t, &path, v).unwrap();
        assert_eq!(t["bumps"]["rate_hz"].as_str(), Some("maze"));
        assert!(parse_setting("novalue").is_err());
    }
}
