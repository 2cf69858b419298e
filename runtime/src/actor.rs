//! The actor lifecycle: built with its ports, started, ticked by its executor, stopped.

use crate::bus::{Bus, BusError};
use crate::clock::Clock;
use crate::config::{locate_key, unknown_field, Invalid, RobotConfig, Validate};
use crate::safety::MotorSafety;
use std::any::Any;
use std::collections::HashMap;

/// Why an actor failed.
#[derive(Debug, thiserror::Error)]
pub enum ActorError {
    #[error(transparent)]
    Bus(#[from] BusError),
    #[error("hardware: {0}")]
    Hardware(String),
    #[error("invalid parameters for actor '{actor}': {reason}")]
    Params { actor: String, reason: String },
    /// A section of the robot config the actor reads, refused with its file and line.
    #[error(transparent)]
    Robot(Box<crate::config::ConfigError>),
    #[error("{0}")]
    Failed(String),
}

impl From<crate::config::ConfigError> for ActorError {
    fn from(e: crate::config::ConfigError) -> Self {
        // Boxed: a config error is large, and every tick returns this type.
        ActorError::Robot(Box::new(e))
    }
}

/// One unit of work in a schedule. Actors own their state and share nothing but topics.
///
/// An actor creates its publishers and subscribers when it is built (see [`BuildContext`]),
/// so nothing is allocated or opened once it ticks.
pub trait Actor {
    /// The name the schedule knows it by.
    fn name(&self) -> &str;

    /// Called once before the first tick, and again after a restart.
    fn start(&mut self, _ctx: &TickContext) -> Result<(), ActorError> {
        Ok(())
    }

    /// One step of work, called by the executor on its trigger.
    fn tick(&mut self, ctx: &TickContext) -> Result<(), ActorError>;

    /// Called once when the executor stops, and before a restart.
    fn stop(&mut self, _ctx: &TickContext) -> Result<(), ActorError> {
        Ok(())
    }
}

/// What an actor sees of time when it runs.
pub struct TickContext<'a> {
    pub clock: &'a Clock,
    /// When this run was due (the deadline of a fixed-rate tick, else the wake-up time).
    pub scheduled_ns: u64,
    /// Which run of the executor this is, from 0.
    pub tick: u64,
    /// The executor's period, or 0 for executors that are not periodic.
    pub period_ns: u64,
}

impl TickContext<'_> {
    pub fn now_ns(&self) -> u64 {
        self.clock.now_ns()
    }
}

/// Objects that actors of one executor share, such as one hardware handle used by both the
/// driver's read and write actors.
#[derive(Default)]
pub struct Resources {
    items: HashMap<&'static str, Box<dyn Any>>,
}

impl Resources {
    /// The resource under `key`, made by `make` the first time it is asked for.
    pub fn get_or_try_insert<T: Any + Clone, E>(
        &mut self,
        key: &'static str,
        make: impl FnOnce() -> Result<T, E>,
    ) -> Result<T, E> {
        if let Some(item) = self.items.get(key).and_then(|b| b.downcast_ref::<T>()) {
            return Ok(item.clone());
        }
        let item = make()?;
        self.items.insert(key, Box::new(item.clone()));
        Ok(item)
    }
}

/// What an actor's constructor gets.
pub struct BuildContext<'a> {
    pub bus: &'a Bus,
    pub robot: &'a RobotConfig,
    /// The actor's table from the schedule's `[params.<actor>]`, empty when absent.
    pub params: &'a toml::Table,
    /// The schedule the actor is built from (its file and text name the lines of errors).
    pub schedule: &'a crate::schedule::Schedule,
    pub actor: &'a str,
    pub executor: &'a str,
    /// The run's seed; derive an actor's own generator from it with [`BuildContext::seed_for`].
    pub seed: u64,
    pub clock: &'a Clock,
    pub safety: &'a MotorSafety,
    pub resources: &'a mut Resources,
}

impl BuildContext<'_> {
    /// A seed for this actor's random generator, distinct per actor and fixed for a run seed.
    pub fn seed_for(&self, stream: &str) -> u64 {
        // FNV-1a over the actor name and stream, mixed with the run seed (splitmix64).
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for b in self.actor.bytes().chain([0]).chain(stream.bytes()) {
            h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
        let mut z = h ^ self.seed.wrapping_add(0x9e37_79b9_7f4a_7c15);
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Deserializes the actor's parameters, rejecting unknown keys, and checks them. An
    /// error names the schedule file, the line and the key where the text has them.
    pub fn params<P: serde::de::DeserializeOwned + Validate>(&self) -> Result<P, ActorError> {
        let p = P::deserialize(toml::Value::Table(self.params.clone())).map_err(|e| {
            let key = unknown_field(e.message());
            self.refusal(key.as_deref(), e.message())
        })?;
        p.validate().map_err(|e| self.refused(e))?;
        Ok(p)
    }

    /// A parameter of this actor refused after [`Self::params`] read it (a value checked
    /// where it is converted, such as a duration), with the schedule's file and line.
    pub fn refused(&self, e: Invalid) -> ActorError {
        self.refusal(Some(&e.key), &e.message)
    }

    fn refusal(&self, key: Option<&str>, message: &str) -> ActorError {
        let table = format!("params.{}", self.actor);
        let line = locate_key(&self.schedule.text, &table, key.unwrap_or(""));
        let at = match line {
            Some(line) => format!("{}:{line}: ", self.schedule.source.display()),
            None => format!("{}: ", self.schedule.source.display()),
        };
        let key = key.map(|k| format!("key '{k}': ")).unwrap_or_default();
        ActorError::Params {
            actor: self.actor.to_string(),
            reason: format!("{at}{key}{message}"),
        }
    }
}

/// Makes an actor of one kind.
pub type ActorFactory = fn(&mut BuildContext) -> Result<Box<dyn Actor>, ActorError>;

/// The actor kinds a schedule may name.
#[derive(Default, Clone)]
pub struct ActorRegistry {
    factories: std::collections::BTreeMap<&'static str, ActorFactory>,
    renamed: std::collections::BTreeMap<&'static str, &'static str>,
}

impl ActorRegistry {
    pub fn register(&mut self, kind: &'static str, factory: ActorFactory) {
        self.factories.insert(kind, factory);
    }

    /// Records that kind `old` is now called `new`: a schedule naming `old` is refused with
    /// a pointer to `new`.
    pub fn rename(&mut self, old: &'static str, new: &'static str) {
        self.renamed.insert(old, new);
    }

    /// The kind that replaced a renamed one.
    pub fn renamed_to(&self, old: &str) -> Option<&'static str> {
        self.renamed.get(old).copied()
    }

    pub fn get(&self, kind: &str) -> Option<ActorFactory> {
        self.factories.get(kind).copied()
    }

    pub fn kinds(&self) -> impl Iterator<Item = &'static str> + '_ {
        self.factories.keys().copied()
    }
}
