//! Lockstep: the same schedule in one loop on a simulated clock, as fast as the CPU allows.
//!
//! Fixed-rate executors run at their deadlines in simulated time (ties in schedule order).
//! After each run, every on-message executor whose topic received, and every on-demand
//! executor that was asked, runs at once, in schedule order, until none is due. With one
//! thread and a seeded driver, a run is a pure function of its seed and inputs.

use super::{check_triggers, Executor, ExecutorError, RunContext, RunOutcome};
use crate::actor::ActorRegistry;
use crate::bus::{AnySubscriber, Bus, Listener, Transport};
use crate::clock::{Clock, SimClock};
use crate::config::RobotConfig;
use crate::msg::ExecutorStats;
use crate::safety::MotorSafety;
use crate::schedule::Schedule;
use crate::schedule::TriggerSpec;
use crate::topic::topics;

/// Bound on cascaded runs after one tick, so executors that trigger each other cannot hang.
const MAX_CASCADE: usize = 64;

#[allow(clippy::large_enum_variant)] // one per executor, built once
enum Due {
    Rate { period_ns: u64, next_ns: u64 },
    Message { probe: Box<dyn AnySubscriber> },
    Demand { listener: Listener },
}

struct Slot {
    exec: Executor,
    due: Due,
}

/// A schedule running in simulated time.
pub struct Lockstep {
    clock: SimClock,
    slots: Vec<Slot>,
}

impl Lockstep {
    /// Builds and starts every executor of the schedule on one bus. `run.clock` must be the
    /// simulated clock that [`Lockstep::clock`] then returns. An on-message executor that
    /// nothing would wake is refused ([`ExecutorError::NeverWoken`]) before any starts.
    pub fn start(run: &RunContext, bus: &Bus) -> Result<Self, ExecutorError> {
        let Clock::Simulated(clock) = run.clock.clone() else {
            panic!("lockstep needs a simulated clock");
        };
        let mut slots = Vec::new();
        for spec in &run.schedule.executors {
            let bus_err = |source| ExecutorError::Bus {
                executor: spec.name.clone(),
                source,
            };
            let exec = Executor::build(spec, run, bus)?;
            let due = match &spec.trigger {
                TriggerSpec::FixedRate { .. } => {
                    let period_ns = spec.trigger.period_ns();
                    Due::Rate {
                        period_ns,
                        next_ns: clock.now_ns() + period_ns,
                    }
                }
                TriggerSpec::OnMessage { topic } => {
                    let info = topics::find(topic).expect("schedule validation checked the topic");
                    Due::Message {
                        probe: (info.open)(bus).map_err(bus_err)?,
                    }
                }
                TriggerSpec::OnDemand => Due::Demand {
                    listener: bus.request_listener(&spec.name).map_err(bus_err)?,
                },
            };
            slots.push(Slot { exec, due });
        }
        let published: Vec<_> = slots
            .iter()
            .flat_map(|s| s.exec.publishes())
            .copied()
            .collect();
        check_triggers(run.schedule, &published)?;
        for slot in &mut slots {
            slot.exec.start()?;
        }
        Ok(Self { clock, slots })
    }

    /// Starts `schedule` on a bus of its own inside this process, on a simulated clock at 0:
    /// what tests and scenarios want (no machine-wide state, nothing another run can see).
    pub fn start_local(
        schedule: &Schedule,
        robot: &RobotConfig,
        registry: &ActorRegistry,
        safety: MotorSafety,
        seed: u64,
    ) -> Result<(Bus, Self), ExecutorError> {
        let bus = Bus::new(Transport::Local, &robot.name, "lockstep").map_err(|source| {
            ExecutorError::Bus {
                executor: String::new(),
                source,
            }
        })?;
        let run = RunContext {
            schedule,
            robot,
            registry,
            clock: Clock::Simulated(SimClock::new(0)),
            safety,
            seed,
        };
        let lockstep = Self::start(&run, &bus)?;
        Ok((bus, lockstep))
    }

    pub fn clock(&self) -> &SimClock {
        &self.clock
    }

    /// The next fixed-rate deadline, or None when the schedule has no periodic executor.
    pub fn next_deadline_ns(&self) -> Option<u64> {
        self.slots
            .iter()
            .filter_map(|s| match s.due {
                Due::Rate { next_ns, .. } => Some(next_ns),
                _ => None,
            })
            .min()
    }

    /// Advances to the next deadline and runs what is due there. Returns the new time.
    pub fn step(&mut self) -> Result<u64, ExecutorError> {
        let Some(t) = self.next_deadline_ns() else {
            // Nothing periodic: only what was asked or published runs.
            self.cascade(self.clock.now_ns())?;
            return Ok(self.clock.now_ns());
        };
        self.clock.advance_to(t);
        for i in 0..self.slots.len() {
            let slot = &mut self.slots[i];
            if let Due::Rate { period_ns, next_ns } = &mut slot.due {
                if *next_ns == t {
                    *next_ns += *period_ns;
                    let outcome = slot.exec.run(t, 0);
                    slot.exec.publish_stats_if_due(t);
                    check(&slot.exec, outcome)?;
                    self.cascade(t)?;
                }
            }
        }
        Ok(t)
    }

    /// Runs until simulated time reaches `end_ns`.
    pub fn run_until(&mut self, end_ns: u64) -> Result<(), ExecutorError> {
        while self.next_deadline_ns().is_some_and(|t| t <= end_ns) {
            self.step()?;
        }
        self.clock.advance_to(end_ns);
        Ok(())
    }

    fn cascade(&mut self, t: u64) -> Result<(), ExecutorError> {
        for _ in 0..MAX_CASCADE {
            let mut ran = false;
            for slot in &mut self.slots {
                let bus_err = |source| ExecutorError::Bus {
                    executor: slot.exec.name().to_string(),
                    source,
                };
                let due = match &mut slot.due {
                    Due::Rate { .. } => false,
                    Due::Message { probe } => probe.latest_stamp_ns().map_err(bus_err)?.is_some(),
                    Due::Demand { listener } => listener.drain().map_err(bus_err)? > 0,
                };
                if due {
                    let outcome = slot.exec.run(t, 0);
                    slot.exec.publish_stats_if_due(t);
                    check(&slot.exec, outcome)?;
                    ran = true;
                }
            }
            if !ran {
                break;
            }
        }
        Ok(())
    }

    /// Stops every executor and returns their totals.
    pub fn stop(mut self) -> Vec<ExecutorStats> {
        let t = self.clock.now_ns();
        self.slots
            .iter_mut()
            .map(|s| {
                s.exec.stop();
                s.exec.publish_stats_now(t);
                s.exec.totals()
            })
            .collect()
    }
}

fn check(exec: &Executor, outcome: RunOutcome) -> Result<(), ExecutorError> {
    match outcome {
        RunOutcome::Continue => Ok(()),
        RunOutcome::StopDaemon { actor, reason } => Err(ExecutorError::GaveUp {
            executor: exec.name().to_string(),
            actor,
            reason,
        }),
    }
}
