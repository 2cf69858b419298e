//! One actor (or an executor's few actors) run by a test, without the daemon.
//!
//! # Design
//!
//! An actor sees the world only through its [`BuildContext`] and [`TickContext`]: the
//! topics of a [`Bus`], a [`Clock`], its parameters and the robot config. So a test needs
//! no daemon, thread or executor to run one, only those, built by hand:
//!
//! - a bus on [`Transport::Local`], the same iceoryx2 ports the daemon uses, kept inside
//!   the process. Each harness names its bus after the process and a counter, so tests
//!   running in parallel threads (or processes) never share a topic.
//! - a [`SimClock`] that only the harness moves: [`Harness::tick`] advances it by the
//!   executor's period and then ticks, as the lockstep executor does; a test decides what
//!   time it is, so timeouts and rates are exact and a run is repeatable.
//! - the parameters of `[params.<actor>]`, from TOML text put into a one-executor schedule
//!   and read back with [`Schedule::parse`], so they reach the actor exactly as a
//!   schedule's would and unknown keys are refused with the same error.
//!
//! Messages go in with [`Harness::publish`] and come out of topics watched with
//! [`Harness::watch`] before the ticks that publish on them. This is the copper-rs idea
//! of a task as a function of (clock, inputs) -> outputs, kept with this runtime's own
//! ports so the actor under test is the one the daemon runs.

use mbot_runtime::actor::{Actor, ActorError, ActorFactory, ActorRegistry};
use mbot_runtime::actor::{BuildContext, Resources, TickContext};
use mbot_runtime::bus::{Bus, BusError, Publisher, Received, Subscriber, Transport};
use mbot_runtime::clock::{Clock, SimClock};
use mbot_runtime::config::{parse_toml, ConfigError, RobotConfig};
use mbot_runtime::msg::Message;
use mbot_runtime::safety::MotorSafety;
use mbot_runtime::schedule::{Schedule, TriggerSpec};
use mbot_runtime::topic::Topic;
use std::any::Any;
use std::collections::HashMap;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};

/// Why a harness could not be set up, or what its actors did wrong.
#[derive(Debug, thiserror::Error)]
pub enum HarnessError {
    #[error("robot config: {0}")]
    Robot(#[source] ConfigError),
    #[error("parameters of '{actor}': {source}")]
    Params { actor: String, source: ConfigError },
    /// The one-executor schedule the harness writes was refused (a bad trigger topic).
    #[error("schedule: {0}")]
    Schedule(String),
    #[error("cannot build actor '{actor}': {source}")]
    Build { actor: String, source: ActorError },
    #[error("actor '{actor}' failed to start: {source}")]
    Start { actor: String, source: ActorError },
    #[error("actor '{actor}' failed on tick {tick}: {source}")]
    Tick {
        actor: String,
        tick: u64,
        source: ActorError,
    },
    #[error("actor '{actor}' failed to stop: {source}")]
    Stop { actor: String, source: ActorError },
    #[error(transparent)]
    Bus(#[from] BusError),
    #[error("topic '{0}' is not watched: watch it before the ticks that publish on it")]
    NotWatched(&'static str),
    #[error("topic '{0}' is already open with another payload type")]
    WrongType(&'static str),
    #[error("the actors are not running")]
    NotRunning,
    #[error("the actors are already running")]
    AlreadyRunning,
}

impl HarnessError {
    /// The actor's own error, when an actor failed (to build, start, tick or stop).
    pub fn actor_error(&self) -> Option<&ActorError> {
        match self {
            HarnessError::Build { source, .. }
            | HarnessError::Start { source, .. }
            | HarnessError::Tick { source, .. }
            | HarnessError::Stop { source, .. } => Some(source),
            _ => None,
        }
    }
}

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

/// Actors built on a process-local bus, run on a clock the test moves.
pub struct Harness {
    // Declared first so the actors' ports go before the bus they were opened on.
    actors: Vec<Box<dyn Actor>>,
    publishers: HashMap<&'static str, Box<dyn Any>>,
    watched: HashMap<&'static str, Box<dyn Any>>,
    period_ns: u64,
    sim: SimClock,
    clock: Clock,
    safety: MotorSafety,
    robot: RobotConfig,
    tick: u64,
    running: bool,
    bus: Bus,
}

impl Harness {
    /// A harness for the actor kind `kind`, made by `factory` (its registry entry).
    pub fn builder(kind: &'static str, factory: ActorFactory) -> HarnessBuilder {
        HarnessBuilder {
            actors: Vec::new(),
            robot: RobotSource::Default,
            trigger: TriggerSpec::FixedRate { rate_hz: 50.0 },
            seed: 0,
            start_ns: 0,
        }
        .actor(kind, factory)
    }

    /// Starts every actor in order, at the current time (again after [`Harness::stop`]:
    /// what supervision does to restart one).
    pub fn start(&mut self) -> Result<(), HarnessError> {
        if self.running {
            return Err(HarnessError::AlreadyRunning);
        }
        let ctx = TickContext {
            clock: &self.clock,
            scheduled_ns: self.sim.now_ns(),
            tick: 0,
            period_ns: self.period_ns,
        };
        for actor in &mut self.actors {
            actor.start(&ctx).map_err(|source| HarnessError::Start {
                actor: actor.name().to_string(),
                source,
            })?;
        }
        self.running = true;
        Ok(())
    }

    /// Advances the clock by the period (not at all when the executor is not periodic),
    /// then ticks every actor in order. The first failure ends the tick and is returned.
    pub fn tick(&mut self) -> Result<(), HarnessError> {
        if !self.running {
            return Err(HarnessError::NotRunning);
        }
        let now = self.sim.now_ns().saturating_add(self.period_ns);
        self.sim.advance_to(now);
        let ctx = TickContext {
            clock: &self.clock,
            scheduled_ns: now,
            tick: self.tick,
            period_ns: self.period_ns,
        };
        let tick = self.tick;
        self.tick += 1;
        for actor in &mut self.actors {
            actor.tick(&ctx).map_err(|source| HarnessError::Tick {
                actor: actor.name().to_string(),
                tick,
                source,
            })?;
        }
        Ok(())
    }

    /// `n` ticks, stopping at the first failure.
    pub fn ticks(&mut self, n: u64) -> Result<(), HarnessError> {
        (0..n).try_for_each(|_| self.tick())
    }

    /// Moves the clock forward without ticking (a pause, a timeout running out).
    pub fn advance_ns(&mut self, dt_ns: u64) {
        self.sim.advance_to(self.sim.now_ns().saturating_add(dt_ns));
    }

    /// Stops every actor in reverse order, as an executor does: all of them, even after one
    /// failed; the first failure is returned.
    pub fn stop(&mut self) -> Result<(), HarnessError> {
        if !self.running {
            return Err(HarnessError::NotRunning);
        }
        self.running = false;
        // As the executor's stop: no period, the current time.
        let ctx = TickContext {
            clock: &self.clock,
            scheduled_ns: self.sim.now_ns(),
            tick: self.tick,
            period_ns: 0,
        };
        let mut first = Ok(());
        for actor in self.actors.iter_mut().rev() {
            if let Err(source) = actor.stop(&ctx) {
                if first.is_ok() {
                    first = Err(HarnessError::Stop {
                        actor: actor.name().to_string(),
                        source,
                    });
                }
            }
        }
        first
    }

    /// Publishes `msg` on `topic`, for the actors to read on their next tick.
    pub fn publish<T: Message>(&mut self, topic: Topic<T>, msg: &T) -> Result<(), HarnessError> {
        self.publisher(topic)?.publish(msg)?;
        Ok(())
    }

    /// Publishes on `topic` a sample written in place by `fill` (for large messages: a
    /// scan, a map). The slot may hold an older sample: `fill` sets every field it means.
    pub fn publish_with<T: Message>(
        &mut self,
        topic: Topic<T>,
        fill: impl FnOnce(&mut T),
    ) -> Result<(), HarnessError> {
        self.publisher(topic)?.publish_with(fill)?;
        Ok(())
    }

    fn publisher<T: Message>(&mut self, topic: Topic<T>) -> Result<&Publisher<T>, HarnessError> {
        if !self.publishers.contains_key(topic.name) {
            let publisher = self.bus.publisher(topic)?;
            self.publishers.insert(topic.name, Box::new(publisher));
        }
        self.publishers[topic.name]
            .downcast_ref()
            .ok_or(HarnessError::WrongType(topic.name))
    }

    /// Starts collecting what is published on `topic` (watching it again changes nothing).
    /// A topic that keeps its latest sample hands it over at once.
    pub fn watch<T: Message>(&mut self, topic: Topic<T>) -> Result<(), HarnessError> {
        if !self.watched.contains_key(topic.name) {
            let subscriber = self.bus.subscriber(topic)?;
            self.watched.insert(topic.name, Box::new(subscriber));
        }
        self.subscriber(topic).map(|_| ())
    }

    fn subscriber<T: Message>(&self, topic: Topic<T>) -> Result<&Subscriber<T>, HarnessError> {
        self.watched
            .get(topic.name)
            .ok_or(HarnessError::NotWatched(topic.name))?
            .downcast_ref()
            .ok_or(HarnessError::WrongType(topic.name))
    }

    /// The newest sample published on `topic` since the last read (older ones are dropped);
    /// None when nothing was.
    pub fn latest<T: Message>(&self, topic: Topic<T>) -> Result<Option<Received<T>>, HarnessError> {
        Ok(self.subscriber(topic)?.latest()?)
    }

    /// Every sample published on `topic` since the last read, oldest first (as many as the
    /// topic buffers).
    pub fn received<T: Message>(&self, topic: Topic<T>) -> Result<Vec<T>, HarnessError> {
        let subscriber = self.subscriber(topic)?;
        let mut all = Vec::new();
        while let Some(sample) = subscriber.receive()? {
            all.push(*sample);
        }
        Ok(all)
    }

    pub fn now_ns(&self) -> u64 {
        self.sim.now_ns()
    }

    /// Runs so far (the next tick's `TickContext::tick`).
    pub fn tick_count(&self) -> u64 {
        self.tick
    }

    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// The motor-safety hook the actors were given (a geofence engages it).
    pub fn safety(&self) -> &MotorSafety {
        &self.safety
    }

    pub fn robot(&self) -> &RobotConfig {
        &self.robot
    }

    /// The harness's bus, for ports the methods above do not cover (a listener, a
    /// requester). Its robot name is the harness's own, not the robot config's.
    pub fn bus(&self) -> &Bus {
        &self.bus
    }
}
