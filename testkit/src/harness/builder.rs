//! Building a [`Harness`]: its settings, and the one-executor schedule its actors'
//! parameters go through.

use super::{Harness, HarnessError};
use mbot_runtime::actor::{ActorFactory, ActorRegistry, BuildContext, Resources};
use mbot_runtime::bus::{Bus, Transport};
use mbot_runtime::clock::{Clock, SimClock};
use mbot_runtime::config::{parse_toml, RobotConfig};
use mbot_runtime::safety::MotorSafety;
use mbot_runtime::schedule::{Schedule, TriggerSpec};
use std::collections::HashMap;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};

enum RobotSource {
    Default,
    Config(Box<RobotConfig>),
    Toml(String),
}

struct ActorSpec {
    kind: &'static str,
    factory: ActorFactory,
    params: String,
}

/// What a [`Harness`] runs, and how. Every setting has a default: a 50 Hz executor, the
/// default robot config, no parameters, seed 0, the clock at 0.
pub struct HarnessBuilder {
    actors: Vec<ActorSpec>,
    robot: RobotSource,
    trigger: TriggerSpec,
    seed: u64,
    start_ns: u64,
}

impl HarnessBuilder {
    pub(super) fn new() -> Self {
        Self {
            actors: Vec::new(),
            robot: RobotSource::Default,
            trigger: TriggerSpec::FixedRate { rate_hz: 50.0 },
            seed: 0,
            start_ns: 0,
        }
    }

    /// Another actor after the previous ones, in the same executor (sharing its resources,
    /// as `driver_write` shares `driver_read`'s hardware).
    pub fn actor(mut self, kind: &'static str, factory: ActorFactory) -> Self {
        self.actors.push(ActorSpec {
            kind,
            factory,
            params: String::new(),
        });
        self
    }

    /// The `[params.<actor>]` table, as TOML text, of the actor added last.
    pub fn params(mut self, toml: &str) -> Self {
        if let Some(last) = self.actors.last_mut() {
            last.params = toml.to_string();
        }
        self
    }

    pub fn robot(mut self, robot: RobotConfig) -> Self {
        self.robot = RobotSource::Config(Box::new(robot));
        self
    }

    /// The robot config from the text of a config file (its `name` included), checked as
    /// `--robot` files are.
    pub fn robot_toml(mut self, toml: &str) -> Self {
        self.robot = RobotSource::Toml(toml.to_string());
        self
    }

    /// A fixed-rate executor: each tick advances the clock by one period.
    pub fn rate_hz(mut self, rate_hz: f64) -> Self {
        self.trigger = TriggerSpec::FixedRate { rate_hz };
        self
    }

    /// An executor that a topic wakes: the period is 0 and a tick leaves the clock where
    /// it is (move it with [`Harness::advance_ns`]). The harness ticks only when told to.
    pub fn on_message(mut self, topic: &str) -> Self {
        self.trigger = TriggerSpec::OnMessage {
            topic: topic.to_string(),
        };
        self
    }

    /// An on-demand executor: as [`HarnessBuilder::on_message`], with no topic.
    pub fn on_demand(mut self) -> Self {
        self.trigger = TriggerSpec::OnDemand;
        self
    }

    /// The run's seed, from which each actor derives its own generator's.
    pub fn seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }

    /// Where the simulated clock starts.
    pub fn start_at_ns(mut self, start_ns: u64) -> Self {
        self.start_ns = start_ns;
        self
    }

    /// Builds the actors, in order, without starting them.
    pub fn build(self) -> Result<Harness, HarnessError> {
        let robot = match self.robot {
            RobotSource::Default => RobotConfig::with_name("harness"),
            RobotSource::Config(robot) => *robot,
            RobotSource::Toml(text) => {
                RobotConfig::parse(Path::new("robot.toml"), &text).map_err(HarnessError::Robot)?
            }
        };
        let schedule = schedule_of(&self.actors, &self.trigger)?;
        let bus = Bus::new(Transport::Local, &unique_bus_name(), "harness")?;
        let sim = SimClock::new(self.start_ns);
        let clock = Clock::Simulated(sim.clone());
        let safety = MotorSafety::new();
        let mut resources = Resources::default();
        let mut actors = Vec::with_capacity(self.actors.len());
        for spec in &self.actors {
            let params = schedule.params_of(spec.kind);
            let mut ctx = BuildContext {
                bus: &bus,
                robot: &robot,
                params: &params,
                schedule: &schedule,
                actor: spec.kind,
                executor: EXECUTOR,
                seed: self.seed,
                clock: &clock,
                safety: &safety,
                resources: &mut resources,
            };
            let actor = (spec.factory)(&mut ctx).map_err(|source| HarnessError::Build {
                actor: spec.kind.to_string(),
                source,
            })?;
            actors.push(actor);
        }
        Ok(Harness {
            actors,
            publishers: HashMap::new(),
            watched: HashMap::new(),
            period_ns: self.trigger.period_ns(),
            sim,
            clock,
            safety,
            robot,
            tick: 0,
            running: false,
            bus,
        })
    }

    /// Builds the actors and starts them, as an executor does before its first run.
    pub fn start(self) -> Result<Harness, HarnessError> {
        let mut harness = self.build()?;
        harness.start()?;
        Ok(harness)
    }
}

const EXECUTOR: &str = "harness";

fn unique_bus_name() -> String {
    static NEXT: AtomicU64 = AtomicU64::new(0);
    let n = NEXT.fetch_add(1, Ordering::Relaxed);
    format!("harness-{}-{n}", std::process::id())
}

/// The actors' parameters, through the schedule file's own parser and checks.
fn schedule_of(actors: &[ActorSpec], trigger: &TriggerSpec) -> Result<Schedule, HarnessError> {
    let mut params = toml::Table::new();
    let mut registry = ActorRegistry::default();
    for spec in actors {
        let path = format!("[params.{}]", spec.kind);
        let table: toml::Table =
            parse_toml(Path::new(&path), &spec.params).map_err(|source| HarnessError::Params {
                actor: spec.kind.to_string(),
                source,
            })?;
        params.insert(spec.kind.into(), table.into());
        registry.register(spec.kind, spec.factory);
    }
    let mut executor = toml::Table::new();
    executor.insert("name".into(), EXECUTOR.into());
    executor.insert("trigger".into(), trigger_value(trigger));
    let kinds: Vec<toml::Value> = actors.iter().map(|a| a.kind.into()).collect();
    executor.insert("actors".into(), kinds.into());
    let mut doc = toml::Table::new();
    doc.insert("name".into(), "harness".into());
    doc.insert("executor".into(), vec![toml::Value::from(executor)].into());
    doc.insert("params".into(), params.into());
    let text = toml::to_string(&doc).map_err(|e| HarnessError::Schedule(e.to_string()))?;
    Schedule::parse(Path::new("harness.toml"), &text, &registry)
        .map_err(|e| HarnessError::Schedule(e.to_string()))
}

fn trigger_value(trigger: &TriggerSpec) -> toml::Value {
    let tagged = |tag: &str, key: &str, value: toml::Value| {
        let mut inner = toml::Table::new();
        inner.insert(key.into(), value);
        let mut outer = toml::Table::new();
        outer.insert(tag.into(), inner.into());
        toml::Value::from(outer)
    };
    match trigger {
        TriggerSpec::FixedRate { rate_hz } => tagged("fixed_rate", "rate_hz", (*rate_hz).into()),
        TriggerSpec::OnMessage { topic } => tagged("on_message", "topic", topic.as_str().into()),
        TriggerSpec::OnDemand => "on_demand".into(),
    }
}
