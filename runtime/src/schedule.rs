//! The schedule file (`schedules/*.toml`): which executors exist, what wakes each, its
//! priority and core, and the order of its actors. One file says what runs where.
//!
// The example is a file the tests parse (the schedule here, the actors' parameters in
// `actors/tests/schedule_example.rs`), so it keeps up with the parsers.
#![doc = concat!("```toml\n", include_str!("schedule_example.toml"), "```")]

use crate::actor::ActorRegistry;
use crate::config::{find_key_line, load_toml, ConfigError};
use crate::topic::topics;
use serde::Deserialize;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// A parsed and checked schedule.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Schedule {
    pub name: String,
    /// Keep the daemon's pages in memory ([`crate::rt::MemoryLock`]); falls back with a warning.
    #[serde(default)]
    pub lock_memory: crate::rt::MemoryLock,
    /// How often each executor publishes its stats.
    #[serde(default = "default_stats_period_s")]
    pub stats_period_s: f64,
    /// Topics that actors publish elsewhere but that this schedule takes from another
    /// process (a replay, another daemon): an on-message executor may wait on them though no
    /// actor of its own publishes them. Topics that only other processes send (commands,
    /// goals: [`crate::topic::Origin::External`]) need no mention.
    #[serde(default)]
    pub external_inputs: Vec<String>,
    #[serde(rename = "executor")]
    pub executors: Vec<ExecutorSpec>,
    /// Per-actor parameters, `[params.<actor>]`.
    #[serde(default)]
    pub params: BTreeMap<String, toml::Table>,
    #[serde(skip)]
    pub source: PathBuf,
    /// The text it was read from, so that errors found later (an actor's parameters) can
    /// still name their line.
    #[serde(skip)]
    pub text: std::sync::Arc<str>,
}

/// Fastest fixed-rate executor: a 100 µs period, 200 times the control chain's 50 Hz; a
/// schedule asking for more has a typo in its rate.
pub const MAX_EXECUTOR_RATE_HZ: f64 = 10_000.0;
/// Longest period between executor reports (`stats`): a monitor waits at most this long.
pub const MAX_STATS_PERIOD_S: f64 = 60.0;

fn default_stats_period_s() -> f64 {
    1.0
}

fn default_max_restarts() -> u32 {
    3
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExecutorSpec {
    pub name: String,
    pub trigger: TriggerSpec,
    /// SCHED_FIFO priority 1-99; absent for normal scheduling.
    pub priority: Option<i32>,
    /// CPU to pin the executor's thread to.
    pub core: Option<usize>,
    #[serde(default)]
    pub on_failure: FailurePolicy,
    /// Restarts allowed before the policy gives up and stops the daemon.
    #[serde(default = "default_max_restarts")]
    pub max_restarts: u32,
    pub actors: Vec<String>,
}

/// What wakes an executor.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum TriggerSpec {
    /// Periodic, to absolute deadlines.
    FixedRate { rate_hz: f64 },
    /// Whenever a publisher sends on `topic`.
    OnMessage { topic: String },
    /// When asked through its request service.
    OnDemand,
}

impl TriggerSpec {
    pub fn period_ns(&self) -> u64 {
        match self {
            // Loading refused rates outside (0, 10000] Hz: this never falls back.
            TriggerSpec::FixedRate { rate_hz } => {
                crate::duration::period_ns_from_hz("rate_hz", *rate_hz).unwrap_or(0)
            }
            _ => 0,
        }
    }
}

/// What an executor does when one of its actors fails.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FailurePolicy {
    /// Stop and start the failed actor again (motors stay stopped until it runs again).
    #[default]
    Restart,
    /// Stop the daemon.
    StopDaemon,
}

impl Schedule {
    /// Loads a schedule and checks it against the actors `registry` knows.
    pub fn load(path: &Path, registry: &ActorRegistry) -> Result<Self, ConfigError> {
        let (mut schedule, text): (Schedule, String) = load_toml(path)?;
        schedule.source = path.to_path_buf();
        schedule.validate(&text, registry)?;
        schedule.text = text.into();
        Ok(schedule)
    }

    /// Parses schedule text (as if read from `path`) and checks it.
    pub fn parse(path: &Path, text: &str, registry: &ActorRegistry) -> Result<Self, ConfigError> {
        let mut schedule: Schedule = crate::config::parse_toml(path, text)?;
        schedule.source = path.to_path_buf();
        schedule.validate(text, registry)?;
        schedule.text = text.into();
        Ok(schedule)
    }

    pub fn executor(&self, name: &str) -> Option<&ExecutorSpec> {
        self.executors.iter().find(|e| e.name == name)
    }

    fn validate(&self, text: &str, registry: &ActorRegistry) -> Result<(), ConfigError> {
        let path = &self.source;
        let at = |line: usize, key: &str, message: String| ConfigError::Invalid {
            path: path.clone(),
            line,
            key: key.to_string(),
            message,
        };
        if self.executors.is_empty() {
            return Err(at(
                1,
                "executor",
                "a schedule needs at least one [[executor]]".into(),
            ));
        }
        if !(self.stats_period_s > 0.0 && self.stats_period_s <= MAX_STATS_PERIOD_S) {
            let line = find_key_line(text, "", "stats_period_s");
            return Err(at(
                line,
                "stats_period_s",
                format!("must be in (0, {MAX_STATS_PERIOD_S}] seconds"),
            ));
        }
        for topic in &self.external_inputs {
            if topics::find(topic).is_none() {
                let known: Vec<_> = topics::ALL.iter().map(|t| t.name).collect();
                return Err(at(
                    find_key_line(text, "", "external_inputs"),
                    "external_inputs",
                    format!("unknown topic '{topic}' (known: {})", known.join(", ")),
                ));
            }
        }
        let mut names = BTreeSet::new();
        let mut actors = BTreeSet::new();
        for (i, exec) in self.executors.iter().enumerate() {
            let line = |key: &str| executor_key_line(text, i, key);
            let key = |k: &str| format!("executor[{i}].{k}");
            if let Err(e) = crate::bus::validate_name(&exec.name) {
                return Err(at(line("name"), &key("name"), e.to_string()));
            }
            if !names.insert(exec.name.as_str()) {
                return Err(at(
                    line("name"),
                    &key("name"),
                    format!("executor '{}' is defined twice", exec.name),
                ));
            }
            match &exec.trigger {
                TriggerSpec::FixedRate { rate_hz }
                    if !(*rate_hz > 0.0 && *rate_hz <= MAX_EXECUTOR_RATE_HZ) =>
                {
                    return Err(at(
                        line("trigger"),
                        &key("trigger"),
                        format!("rate_hz must be in (0, {MAX_EXECUTOR_RATE_HZ}], got {rate_hz}"),
                    ));
                }
                TriggerSpec::OnMessage { topic } if topics::find(topic).is_none() => {
                    let known: Vec<_> = topics::ALL.iter().map(|t| t.name).collect();
                    return Err(at(
                        line("trigger"),
                        &key("trigger"),
                        format!("unknown topic '{topic}' (known: {})", known.join(", ")),
                    ));
                }
                _ => {}
            }
            if let Some(p) = exec.priority {
                if !(1..=99).contains(&p) {
                    return Err(at(
                        line("priority"),
                        &key("priority"),
                        format!("SCHED_FIFO priority must be 1-99, got {p}"),
                    ));
                }
            }
            if exec.actors.is_empty() {
                return Err(at(
                    line("actors"),
                    &key("actors"),
                    "an executor needs at least one actor".into(),
                ));
            }
            for actor in &exec.actors {
                if let Some(new) = registry.renamed_to(actor) {
                    return Err(at(
                        line("actors"),
                        &key("actors"),
                        format!(
                            "actor '{actor}' is now called '{new}': rename it here and in \
                             its [params.{actor}] table"
                        ),
                    ));
                }
                if registry.get(actor).is_none() {
                    let known: Vec<_> = registry.kinds().collect();
                    return Err(at(
                        line("actors"),
                        &key("actors"),
                        format!("unknown actor '{actor}' (known: {})", known.join(", ")),
                    ));
                }
                if !actors.insert(actor.as_str()) {
                    return Err(at(
                        line("actors"),
                        &key("actors"),
                        format!("actor '{actor}' appears twice in the schedule"),
                    ));
                }
            }
        }
        for name in self.params.keys() {
            if !actors.contains(name.as_str()) {
                let line = text
                    .lines()
                    .position(|l| l.trim() == format!("[params.{name}]"))
                    .map_or(1, |i| i + 1);
                return Err(at(
                    line,
                    &format!("params.{name}"),
                    format!("no actor '{name}' in this schedule"),
                ));
            }
        }
        Ok(())
    }

    /// The parameter table of `actor` (empty when the schedule gives none).
    pub fn params_of(&self, actor: &str) -> toml::Table {
        self.params.get(actor).cloned().unwrap_or_default()
    }

    /// The line of `key` in the text's `[[executor]]` named `executor` (of the table's
    /// header when the key is not written there). Found by name, not by position: a caller
    /// may have dropped or added executors since the text was parsed.
    pub fn executor_line(&self, executor: &str, key: &str) -> Option<usize> {
        let doc: toml::Table = toml::from_str(&self.text).ok()?;
        let index = doc
            .get("executor")?
            .as_array()?
            .iter()
            .position(|e| e.get("name").and_then(|n| n.as_str()) == Some(executor))?;
        Some(executor_key_line(&self.text, index, key))
    }
}

/// The line of `key` inside the `index`-th `[[executor]]` table: its `key = ...` line, or
/// the header of its sub-table `[executor.KEY...]`; else the table's header.
fn executor_key_line(text: &str, index: usize, key: &str) -> usize {
    // `current` is the executor whose tables the lines are in; `direct`, whether they are
    // its own keys rather than a sub-table's.
    let (mut seen, mut current, mut direct) = (0usize, None::<usize>, false);
    let mut header = 1;
    for (i, raw) in text.lines().enumerate() {
        let l = raw.trim();
        if l.starts_with('[') {
            if l == "[[executor]]" {
                (current, direct) = (Some(seen), true);
                if seen == index {
                    header = i + 1;
                }
                seen += 1;
            } else if let Some(sub) = l.strip_prefix("[executor.") {
                direct = false;
                let first = sub.split(['.', ']']).next().unwrap_or("").trim();
                if current == Some(index) && first == key {
                    return i + 1;
                }
            } else {
                (current, direct) = (None, false);
            }
            continue;
        }
        if current == Some(index) && direct {
            if let Some((k, _)) = l.split_once('=') {
                if k.trim() == key {
                    return i + 1;
                }
            }
        }
    }
    header
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::actor::{Actor, ActorError, BuildContext};

    fn never(_: &mut BuildContext) -> Result<Box<dyn Actor>, ActorError> {
        Err(ActorError::Failed("not built in this test".into()))
    }

    fn registry() -> ActorRegistry {
        let mut r = ActorRegistry::default();
        r.register("a", never);
        r.register("b", never);
        r
    }

    const GOOD: &str = r#"
name = "t"
[[executor]]
name = "control"
trigger = { fixed_rate = { rate_hz = 50.0 } }
priority = 80
actors = ["a"]

[[executor]]
name = "watch"
trigger = { on_message = { topic = "odometry" } }
actors = ["b"]

[params.a]
gain = 2.0
"#;

    fn parse(text: &str) -> Result<Schedule, ConfigError> {
        Schedule::parse(Path::new("s.toml"), text, &registry())
    }

    #[test]
    fn a_good_schedule_parses() {
        let s = parse(GOOD).unwrap();
        assert_eq!(s.executors.len(), 2);
        assert_eq!(s.executors[0].trigger.period_ns(), 20_000_000);
        assert_eq!(
            s.executors[1].trigger,
            TriggerSpec::OnMessage {
                topic: "odometry".into()
            }
        );
        assert_eq!(s.executors[1].on_failure, FailurePolicy::Restart);
        assert_eq!(s.params_of("a")["gain"].as_float(), Some(2.0));
        assert!(s.params_of("b").is_empty());
    }

    #[test]
    fn unknown_key_in_an_executor_is_rejected_with_its_line() {
        let text = GOOD.replace("priority = 80", "priorty = 80");
        let err = parse(&text).unwrap_err();
        assert_eq!(err.key(), Some("priorty"));
        assert_eq!(err.line(), Some(6));
    }

    #[test]
    fn unknown_actor_names_the_second_executors_line() {
        let text = GOOD.replace("actors = [\"b\"]", "actors = [\"nope\"]");
        let err = parse(&text).unwrap_err();
        assert_eq!(err.key(), Some("executor[1].actors"));
        assert_eq!(err.line(), Some(12));
        assert!(err.to_string().contains("unknown actor 'nope'"), "{err}");
    }

    #[test]
    fn unknown_topic_and_bad_rate_and_duplicates_are_rejected() {
        let err = parse(&GOOD.replace("\"odometry\"", "\"odom\"")).unwrap_err();
        assert!(err.to_string().contains("unknown topic 'odom'"), "{err}");
        let err = parse(&GOOD.replace("50.0", "0.0")).unwrap_err();
        assert_eq!(err.line(), Some(5));
        let err = parse(&GOOD.replace("[\"b\"]", "[\"a\"]")).unwrap_err();
        assert!(err.to_string().contains("appears twice"), "{err}");
        let err = parse(&GOOD.replace("priority = 80", "priority = 120")).unwrap_err();
        assert_eq!(err.key(), Some("executor[0].priority"));
        let err = parse(&GOOD.replace("[params.a]", "[params.c]")).unwrap_err();
        assert_eq!(err.key(), Some("params.c"));
        assert_eq!(err.line(), Some(14));
        let inputs = |list: &str| {
            GOOD.replace(
                "name = \"t\"",
                &format!("name = \"t\"\nexternal_inputs = {list}"),
            )
        };
        assert_eq!(
            parse(&inputs("[\"scan\"]")).unwrap().external_inputs,
            ["scan"]
        );
        let err = parse(&inputs("[\"scan\", \"scna\"]")).unwrap_err();
        assert_eq!((err.key(), err.line()), (Some("external_inputs"), Some(3)));
        assert!(err.to_string().contains("unknown topic 'scna'"), "{err}");
    }

    #[test]
    fn an_executors_line_is_found_by_its_name() {
        let mut s = parse(GOOD).unwrap();
        assert_eq!(s.executor_line("watch", "trigger"), Some(11));
        assert_eq!(s.executor_line("control", "actors"), Some(7));
        assert_eq!(s.executor_line("control", "core"), Some(3), "the header");
        s.executors.remove(0);
        assert_eq!(s.executor_line("watch", "trigger"), Some(11));
        assert_eq!(s.executor_line("added_in_code", "trigger"), None);
    }

    #[test]
    fn a_line_is_found_past_sub_tables_as_toml_writes_them_not_overflowing() {
        let text = "[[executor]]\n[executor.trigger.fixed_rate]\nrate_hz = 1.0\n[[executor]]\nname = 'b'\n[executor.trigger]\non_demand = {}\n[params]\nname = 'x'\n";
        assert_eq!(executor_key_line(text, 0, "trigger"), 2);
        assert_eq!(executor_key_line(text, 1, "name"), 5);
        assert_eq!(executor_key_line(text, 1, "trigger"), 6);
        assert_eq!(executor_key_line(text, 1, "core"), 4, "the header");
    }

    #[test]
    fn the_example_in_the_module_docs_parses() {
        let mut r = ActorRegistry::default();
        for kind in ["driver_read", "odometry", "driver_write"] {
            r.register(kind, never);
        }
        let text = include_str!("schedule_example.toml");
        let s = Schedule::parse(Path::new("demo.toml"), text, &r).unwrap();
        let control = s.executor("control").unwrap();
        assert_eq!((control.priority, control.core), (Some(80), Some(1)));
        assert_eq!(control.actors, ["driver_read", "odometry", "driver_write"]);
        assert!(!s.params_of("odometry").is_empty());
    }
}
