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
//!
//! [`BuildContext`]: mbot_runtime::actor::BuildContext
//! [`Transport::Local`]: mbot_runtime::bus::Transport::Local
//! [`Schedule::parse`]: mbot_runtime::schedule::Schedule::parse

mod builder;

pub use builder::HarnessBuilder;

use mbot_runtime::actor::{Actor, ActorError, ActorFactory, TickContext};
use mbot_runtime::bus::{Bus, BusError, Publisher, Received, Subscriber};
use mbot_runtime::clock::{Clock, SimClock};
use mbot_runtime::config::{ConfigError, RobotConfig};
use mbot_runtime::msg::Message;
use mbot_runtime::safety::MotorSafety;
use mbot_runtime::topic::Topic;
use std::any::Any;
use std::collections::HashMap;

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
        HarnessBuilder::new().actor(kind, factory)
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
