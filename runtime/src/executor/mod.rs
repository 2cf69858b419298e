//! Executors: an ordered list of actors run on one trigger, with telemetry and supervision.
//!
//! [`Executor`] holds what both ways of running share: building the actors, ticking them in
//! order with failures contained, and the stats. [`threaded`] runs each executor on its own
//! thread in real time; [`lockstep`] runs them all in one loop on a simulated clock.

pub mod bare_timer;
pub mod lockstep;
pub mod threaded;

use crate::actor::{Actor, ActorError, ActorRegistry, BuildContext, Resources, TickContext};
use crate::bus::{Bus, BusError, Publisher};
use crate::clock::{monotonic_ns, Clock};
use crate::config::RobotConfig;
use crate::msg::{write_name, ExecutorStats, RuntimeEvent, RuntimeEventKind, TriggerKind};
use crate::safety::MotorSafety;
use crate::schedule::{ExecutorSpec, FailurePolicy, Schedule, TriggerSpec};
use crate::stats::ExecutorTimer;
use crate::topic::{topics, Origin};
use std::panic::{catch_unwind, AssertUnwindSafe};

/// Why an executor could not be built or run.
#[derive(Debug, thiserror::Error)]
pub enum ExecutorError {
    /// The actor's error is part of the message, not also a `source`: printed with its
    /// chain, the cause would otherwise show twice.
    #[error("executor '{executor}': cannot build actor '{actor}': {error}")]
    Build {
        executor: String,
        actor: String,
        error: ActorError,
    },
    #[error("executor '{executor}': actor '{actor}' failed to start: {reason}")]
    Start {
        executor: String,
        actor: String,
        reason: String,
    },
    #[error("executor '{executor}': {source}")]
    Bus { executor: String, source: BusError },
    #[error("executor '{executor}': cannot start its thread: {source}")]
    Spawn {
        executor: String,
        source: std::io::Error,
    },
    #[error("executor '{executor}' gave up after actor '{actor}' failed: {reason}")]
    GaveUp {
        executor: String,
        actor: String,
        reason: String,
    },
    /// An on-message executor on a topic that no actor of the schedule publishes, that
    /// other processes do not send ([`crate::topic::Origin::Actors`]) and that the schedule
    /// does not list in its `external_inputs`: it would never run.
    #[error(
        "{}{}: executor '{executor}' is woken by topic '{topic}', which no actor of the \
         schedule publishes: it would never run (list the topic in the schedule's \
         external_inputs if another process publishes it)",
        path.display(),
        line.map(|l| format!(":{l}")).unwrap_or_default()
    )]
    NeverWoken {
        path: std::path::PathBuf,
        /// The line of the executor's `trigger`, where the schedule's text has it.
        line: Option<usize>,
        executor: String,
        topic: String,
    },
}

/// Refuses `schedule` when one of its on-message executors waits on a topic that is not in
/// `published` (every topic its executors' actors made a publisher for), is no external
/// input and is not among the schedule's `external_inputs`. Only known once every executor
/// is built: what an actor publishes can depend on its parameters.
pub fn check_triggers(schedule: &Schedule, published: &[&str]) -> Result<(), ExecutorError> {
    for spec in &schedule.executors {
        let TriggerSpec::OnMessage { topic } = &spec.trigger else {
            continue;
        };
        let external = topics::find(topic).is_some_and(|t| t.origin == Origin::External)
            || schedule.external_inputs.contains(topic);
        if !external && !published.contains(&topic.as_str()) {
            return Err(ExecutorError::NeverWoken {
                path: schedule.source.clone(),
                line: schedule.executor_line(&spec.name, "trigger"),
                executor: spec.name.clone(),
                topic: topic.clone(),
            });
        }
    }
    Ok(())
}

/// What the caller should do after a run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RunOutcome {
    Continue,
    /// The failure policy asks to stop the daemon.
    StopDaemon {
        actor: String,
        reason: String,
    },
}

/// Everything an executor needs from the run it belongs to.
pub struct RunContext<'a> {
    pub schedule: &'a Schedule,
    pub robot: &'a RobotConfig,
    pub registry: &'a ActorRegistry,
    pub clock: Clock,
    pub safety: MotorSafety,
    pub seed: u64,
}

/// An ordered list of actors and their supervision.
pub struct Executor {
    name: String,
    trigger: TriggerSpec,
    policy: FailurePolicy,
    max_restarts: u32,
    actors: Vec<Box<dyn Actor>>,
    publishes: Vec<&'static str>,
    clock: Clock,
    safety: MotorSafety,
    timer: ExecutorTimer,
    stats_out: Publisher<ExecutorStats>,
    events_out: Publisher<RuntimeEvent>,
    stats_period_ns: u64,
    next_stats_ns: u64,
    tick: u64,
    restarts: u32,
    holds_safety: bool,
}

fn panic_text(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        format!("panicked: {s}")
    } else if let Some(s) = payload.downcast_ref::<String>() {
        format!("panicked: {s}")
    } else {
        "panicked".to_string()
    }
}

impl Executor {
    /// Builds the executor `spec` and its actors on `bus`.
    pub fn build(spec: &ExecutorSpec, run: &RunContext, bus: &Bus) -> Result<Self, ExecutorError> {
        let bus_err = |source| ExecutorError::Bus {
            executor: spec.name.clone(),
            source,
        };
        // The bus may be shared with other executors and with whoever made it: what this
        // executor publishes is what the bus made while it was built.
        let made_before = bus.published_topics().len();
        let mut resources = Resources::default();
        let mut actors = Vec::with_capacity(spec.actors.len());
        for kind in &spec.actors {
            let build_err = |error| ExecutorError::Build {
                executor: spec.name.clone(),
                actor: kind.clone(),
                error,
            };
            let factory = run.registry.get(kind).ok_or_else(|| {
                build_err(ActorError::Failed(format!(
                    "no actor kind '{kind}' is registered"
                )))
            })?;
            let params = run.schedule.params_of(kind);
            let mut ctx = BuildContext {
                bus,
                robot: run.robot,
                params: &params,
                schedule: run.schedule,
                actor: kind,
                executor: &spec.name,
                seed: run.seed,
                clock: &run.clock,
                safety: &run.safety,
                resources: &mut resources,
            };
            actors.push(factory(&mut ctx).map_err(build_err)?);
        }
        let trigger_kind = match spec.trigger {
            TriggerSpec::FixedRate { .. } => TriggerKind::FixedRate,
            TriggerSpec::OnMessage { .. } => TriggerKind::OnMessage,
            TriggerSpec::OnDemand => TriggerKind::OnDemand,
        };
        let period_ns = spec.trigger.period_ns();
        // Loading refused periods outside (0, 60] s.
        let stats_period_ns = crate::duration::saturating_ns_from_s(run.schedule.stats_period_s);
        let stats_out = bus.publisher(topics::EXECUTOR_STATS).map_err(bus_err)?;
        let events_out = bus.publisher(topics::EVENTS).map_err(bus_err)?;
        let publishes = bus.published_topics().split_off(made_before);
        Ok(Self {
            name: spec.name.clone(),
            trigger: spec.trigger.clone(),
            policy: spec.on_failure,
            max_restarts: spec.max_restarts,
            timer: ExecutorTimer::new(&spec.name, trigger_kind, period_ns, actors.len()),
            actors,
            publishes,
            clock: run.clock.clone(),
            safety: run.safety.clone(),
            stats_out,
            events_out,
            stats_period_ns,
            next_stats_ns: 0,
            tick: 0,
            restarts: 0,
            holds_safety: false,
        })
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn trigger(&self) -> &TriggerSpec {
        &self.trigger
    }

    /// The topics this executor (its actors, its stats and events) publishes on.
    pub fn publishes(&self) -> &[&'static str] {
        &self.publishes
    }

    pub fn set_rt(&mut self, fifo: bool, core: Option<usize>) {
        self.timer.set_rt(fifo, core);
    }

    /// Starts every actor in order. A failure here stops nothing that was not started.
    pub fn start(&mut self) -> Result<(), ExecutorError> {
        let now = self.clock.now_ns();
        let ctx = TickContext {
            clock: &self.clock,
            scheduled_ns: now,
            tick: 0,
            period_ns: self.timer.totals().period_ns,
        };
        for actor in &mut self.actors {
            let result = catch_unwind(AssertUnwindSafe(|| actor.start(&ctx)));
            let reason = match result {
                Ok(Ok(())) => continue,
                Ok(Err(e)) => e.to_string(),
                Err(p) => panic_text(p.as_ref()),
            };
            return Err(ExecutorError::Start {
                executor: self.name.clone(),
                actor: actor.name().to_string(),
                reason,
            });
        }
        self.timer.start_window(now);
        self.next_stats_ns = now + self.stats_period_ns;
        self.event(
            RuntimeEventKind::Started,
            "",
            format_args!("{} actors", self.actors.len()),
        );
        Ok(())
    }

    /// Runs every actor once, in order. `scheduled_ns` is when the run was due and `late_ns`
    /// how late it woke; failures are contained and handled by the executor's policy.
    pub fn run(&mut self, scheduled_ns: u64, late_ns: u64) -> RunOutcome {
        let started = monotonic_ns();
        // A clone of the clock is an Arc count, not an allocation; it frees `self` for the
        // failure path.
        let clock = self.clock.clone();
        let ctx = TickContext {
            clock: &clock,
            scheduled_ns,
            tick: self.tick,
            period_ns: self.timer.totals().period_ns,
        };
        let mut outcome = RunOutcome::Continue;
        for i in 0..self.actors.len() {
            let result = catch_unwind(AssertUnwindSafe(|| self.actors[i].tick(&ctx)));
            let reason = match result {
                Ok(Ok(())) => continue,
                Ok(Err(e)) => e.to_string(),
                Err(p) => panic_text(p.as_ref()),
            };
            if let RunOutcome::StopDaemon { actor, reason } = self.handle_failure(i, &ctx, reason) {
                outcome = RunOutcome::StopDaemon { actor, reason };
            }
        }
        self.tick += 1;
        self.timer
            .record(late_ns, monotonic_ns().saturating_sub(started));
        outcome
    }

    /// Motors first, then the report, then the policy.
    fn handle_failure(&mut self, index: usize, ctx: &TickContext, reason: String) -> RunOutcome {
        self.safety.engage();
        self.holds_safety = true;
        self.timer.record_failure();
        let actor = self.actors[index].name().to_string();
        tracing::error!(executor = %self.name, actor = %actor, "actor failed: {reason}; motors stopped");
        self.event(
            RuntimeEventKind::ActorFailed,
            &actor,
            format_args!("{reason}"),
        );
        self.event(
            RuntimeEventKind::MotorsStopped,
            &actor,
            format_args!("after failure of {actor}"),
        );
        let give_up = |why: String| RunOutcome::StopDaemon {
            actor: actor.clone(),
            reason: why,
        };
        if self.policy == FailurePolicy::StopDaemon {
            return give_up(reason);
        }
        if self.restarts >= self.max_restarts {
            return give_up(format!("{reason} (after {} restarts)", self.restarts));
        }
        let target = &mut self.actors[index];
        let restarted = catch_unwind(AssertUnwindSafe(|| {
            // A stop that fails still leaves the actor to be started again.
            let _ = target.stop(ctx);
            target.start(ctx)
        }));
        match restarted {
            Ok(Ok(())) => {
                self.restarts += 1;
                self.timer.record_restart();
                self.event(
                    RuntimeEventKind::ActorRestarted,
                    &actor,
                    format_args!("restart {}", self.restarts),
                );
                if self.holds_safety {
                    self.safety.release();
                    self.holds_safety = false;
                }
                RunOutcome::Continue
            }
            Ok(Err(e)) => give_up(format!("{reason}; restart failed: {e}")),
            Err(p) => give_up(format!("{reason}; restart {}", panic_text(p.as_ref()))),
        }
    }

    /// Publishes the stats window when it is due; returns the time the next one is due.
    pub fn publish_stats_if_due(&mut self, now_ns: u64) -> u64 {
        if now_ns >= self.next_stats_ns {
            let timer = &mut self.timer;
            // A monitor's absence is no failure of the executor: a send error is ignored.
            let _ = self
                .stats_out
                .publish_with(|out| timer.finish_window(now_ns, out));
            self.next_stats_ns = now_ns + self.stats_period_ns;
        }
        self.next_stats_ns
    }

    /// Publishes the current window now (at stop, so the last figures reach monitors).
    pub fn publish_stats_now(&mut self, now_ns: u64) {
        self.next_stats_ns = 0;
        self.publish_stats_if_due(now_ns);
    }

    pub fn record_missed(&mut self, deadlines: u64) {
        self.timer.record_missed(deadlines);
    }

    /// The running totals (ticks, misses, failures, worst lateness).
    pub fn totals(&self) -> ExecutorStats {
        *self.timer.totals()
    }

    /// Stops every actor, in reverse order.
    pub fn stop(&mut self) {
        let now = self.clock.now_ns();
        let ctx = TickContext {
            clock: &self.clock,
            scheduled_ns: now,
            tick: self.tick,
            period_ns: 0,
        };
        for actor in self.actors.iter_mut().rev() {
            match catch_unwind(AssertUnwindSafe(|| actor.stop(&ctx))) {
                Ok(Ok(())) => {}
                Ok(Err(e)) => {
                    tracing::warn!(executor = %self.name, actor = actor.name(), "stop failed: {e}")
                }
                Err(p) => {
                    tracing::warn!(executor = %self.name, actor = actor.name(), "stop {}", panic_text(p.as_ref()))
                }
            }
        }
        self.event(
            RuntimeEventKind::Stopping,
            "",
            format_args!("after {} runs", self.tick),
        );
    }

    fn event(&self, kind: RuntimeEventKind, actor: &str, detail: core::fmt::Arguments<'_>) {
        let now = self.clock.now_ns();
        let mut text = String::new();
        let _ = core::fmt::write(&mut text, detail);
        let _ = self.events_out.publish_with(|e| {
            e.stamp_ns = now;
            e.kind = kind as u32;
            e._reserved = 0;
            write_name(&mut e.executor, &self.name);
            write_name(&mut e.actor, actor);
            write_name(&mut e.detail, &text);
        });
    }
}
